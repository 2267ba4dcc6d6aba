# ebike-lmi-design: offline synthesis of Chen et al.'s LMI gain with the CSDP solver
# (docs/chen-lmi.md). Host-only; needs the `csdp` program at run time, not at build time.
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
add_library(ebike_lmi_design STATIC lmi_design.cpp)
target_include_directories(ebike_lmi_design PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ebike_lmi_design PUBLIC Eigen3::Eigen fmt::fmt)
ebike_apply_warnings(ebike_lmi_design)
add_executable(ebike-lmi-design main.cpp)
target_link_libraries(ebike-lmi-design PRIVATE ebike_lmi_design CLI11::CLI11 tomlplusplus::tomlplusplus)
ebike_apply_warnings(ebike-lmi-design)
