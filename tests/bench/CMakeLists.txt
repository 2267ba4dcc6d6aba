# Google Benchmark programs. Not run by ctest; scripts/bench.sh builds the ebike_benchmarks
# target, runs every program and prints ratios against baselines measured in the same run.
find_package(benchmark REQUIRED)
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
add_custom_target(ebike_benchmarks)
foreach(src ${sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(ebike_${name} ${src})
  # The harness is for chain_bench's harness/* variants (virtual Chain, SI doubles in and out);
  # the other programs use the cores directly and only pay a link.
  target_link_libraries(ebike_${name} PRIVATE ebike::harness ebike::core_float ebike::core_fixed
                        benchmark::benchmark_main)
  ebike_apply_warnings(ebike_${name})
  add_dependencies(ebike_benchmarks ebike_${name})
endforeach()
