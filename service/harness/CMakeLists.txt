# Host-side run harness: a law + limiter chain in either numeric, closed-loop scenario runs,
# and the float-vs-fixed equivalence comparison.
add_library(ebike_harness STATIC src/chain.cpp src/run.cpp)
add_library(ebike::harness ALIAS ebike_harness)
target_include_directories(ebike_harness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ebike_harness PUBLIC ebike::core_float ebike::core_fixed)
ebike_apply_warnings(ebike_harness)
