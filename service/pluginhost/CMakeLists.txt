# The plugin host: loads and validates strategy plugins (dlopen) and wraps their instances
# for the control loop. Used by assistd, ebike-plugin-check and the tests.
add_library(ebike_pluginhost STATIC src/plugin_host.cpp src/validate.cpp)
add_library(ebike::pluginhost ALIAS ebike_pluginhost)
target_include_directories(ebike_pluginhost PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ebike_pluginhost
  PUBLIC ebike::core_float ebike::core_fixed ebike::plugin_sdk
  PRIVATE ${CMAKE_DL_LIBS})
ebike_apply_warnings(ebike_pluginhost)

# The C-struct <-> law-type conversions alone (header-only), for the built-in plugins: the
# float-free fixed half (ebike_pluginhost_abi_q, also used by the plugins' fixed paths) and,
# here, the whole (abi_convert.hpp: the float half too).
include(${CMAKE_CURRENT_SOURCE_DIR}/abi_q.cmake)
add_library(ebike_pluginhost_abi INTERFACE)
target_include_directories(ebike_pluginhost_abi INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ebike_pluginhost_abi INTERFACE ebike_pluginhost_abi_q ebike::core_float ebike::plugin_sdk)

