# Extra wiring of ebike_daemon_tests, included from tests/CMakeLists.txt: the test plugins (MODULEs built from this folder
# into their own directory), the built-in plugins and the assistd program it runs.
if(NOT TARGET ebike_daemon_tests)
  return()
endif()
set(daemon_test_plugin_dir ${CMAKE_BINARY_DIR}/tests/daemon_plugins)
foreach(plugin slow misbehave)
  add_library(ebike_test_strategy_${plugin} MODULE ${PROJECT_SOURCE_DIR}/tests/daemon/test_plugins.cpp)
  set_target_properties(ebike_test_strategy_${plugin} PROPERTIES
    PREFIX "lib" OUTPUT_NAME ebike_test_strategy_${plugin}
    LIBRARY_OUTPUT_DIRECTORY ${daemon_test_plugin_dir}
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  string(TOUPPER ${plugin} upper)
  target_compile_definitions(ebike_test_strategy_${plugin} PRIVATE EBIKE_TEST_PLUGIN_${upper}=1)
  target_link_libraries(ebike_test_strategy_${plugin} PRIVATE ebike::plugin_sdk)
  ebike_apply_warnings(ebike_test_strategy_${plugin})
  add_dependencies(ebike_daemon_tests ebike_test_strategy_${plugin})
endforeach()
target_compile_definitions(ebike_daemon_tests PRIVATE
  EBIKE_DAEMON_TEST_PLUGIN_DIR="${daemon_test_plugin_dir}"
  EBIKE_BUILTIN_PLUGIN_DIR="${CMAKE_BINARY_DIR}/plugins"
  EBIKE_ASSISTD_PATH="$<TARGET_FILE:assistd>")
if(TARGET ebike_builtin_plugins)
  add_dependencies(ebike_daemon_tests ebike_builtin_plugins)
endif()
add_dependencies(ebike_daemon_tests assistd)
