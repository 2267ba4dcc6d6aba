# Google Benchmark programs. Not run by ctest; scripts/bench.sh builds the ebike_benchmarks
# target, runs every program and prints ratios against baselines measured in the same run.
find_package(benchmark REQUIRED)
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
# daemon_bench needs the daemon library and the built-in plugins: it is added below, only when
# they exist, and stays out of ebike_benchmarks so that scripts/bench.sh does not build the
# daemon (scripts/bench-daemon.sh builds and runs it).
list(FILTER sources EXCLUDE REGEX "/daemon_bench\\.cpp$")
add_custom_target(ebike_benchmarks)
foreach(src ${sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(ebike_${name} ${src})
  # The harness is for chain_bench's harness/* variants (virtual Chain, SI doubles in and out);
  # the other programs use the cores directly and only pay a link.
  target_link_libraries(ebike_${name} PRIVATE ebike::harness ebike::core_float ebike::core_fixed
                        Eigen3::Eigen benchmark::benchmark_main)
  ebike_apply_warnings(ebike_${name})
  add_dependencies(ebike_benchmarks ebike_${name})
endforeach()

# Swap cost on the loop thread (ControlLoop with the built-in plugins, as assistd runs them).
if(TARGET ebike_assistd_core)
  add_executable(ebike_daemon_bench ${CMAKE_CURRENT_SOURCE_DIR}/daemon_bench.cpp)
  target_link_libraries(ebike_daemon_bench PRIVATE ebike_assistd_core benchmark::benchmark_main)
  target_compile_definitions(ebike_daemon_bench PRIVATE EBIKE_BUILTIN_PLUGIN_DIR="${CMAKE_BINARY_DIR}/plugins")
  ebike_apply_warnings(ebike_daemon_bench)
  if(TARGET ebike_builtin_plugins)
    add_dependencies(ebike_daemon_bench ebike_builtin_plugins)
  endif()
endif()
