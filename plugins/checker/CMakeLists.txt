# ebike-plugin-check: loads a plugin with the host's checks and runs its float and fixed
# implementations through the equivalence harness over the scenario suite. The engine is a
# library (ebike_plugin_check) so that the tests can call it without a process.
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)

add_library(ebike_plugin_check STATIC src/check.cpp)
target_include_directories(ebike_plugin_check PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ebike_plugin_check PUBLIC ebike::pluginhost ebike::harness
  PRIVATE ebike::scenario_io ebike::builtin_law_params)
ebike_apply_warnings(ebike_plugin_check)

add_executable(ebike-plugin-check src/main.cpp)
target_link_libraries(ebike-plugin-check PRIVATE ebike_plugin_check CLI11::CLI11 fmt::fmt)
target_compile_definitions(ebike-plugin-check PRIVATE
  EBIKE_DEFAULT_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/core_float/scenarios")
ebike_apply_warnings(ebike-plugin-check)
