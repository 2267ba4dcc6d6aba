# Google Benchmark programs. Not run by ctest; scripts/bench.sh runs them and prints ratios.
find_package(benchmark REQUIRED)
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(ebike_${name} ${src})
  target_link_libraries(ebike_${name} PRIVATE ebike::core_float ebike::core_fixed benchmark::benchmark_main)
  ebike_apply_warnings(ebike_${name})
endforeach()
