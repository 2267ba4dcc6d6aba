# Scenario files (TOML) → ebike::sim::Scenario. Host-side: uses toml++ and may allocate/throw
# internally; errors come back as values naming the file, line and field.
find_package(tomlplusplus REQUIRED)
add_library(ebike_scenario_io STATIC src/load.cpp)
add_library(ebike::scenario_io ALIAS ebike_scenario_io)
target_include_directories(ebike_scenario_io PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(ebike_scenario_io PUBLIC ebike::core_float PRIVATE tomlplusplus::tomlplusplus)
ebike_apply_warnings(ebike_scenario_io)
