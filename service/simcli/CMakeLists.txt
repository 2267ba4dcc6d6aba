# ebike-sim: the simulator command line.
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
add_executable(ebike-sim main.cpp)
target_link_libraries(ebike-sim PRIVATE ebike::harness ebike::scenario_io CLI11::CLI11 fmt::fmt)
ebike_apply_warnings(ebike-sim)
