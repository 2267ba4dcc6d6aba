# ebike::pluginhost_abi_q: the float-free half of the plugin ABI conversions (header-only,
# ebike/pluginhost/abi_convert_q.hpp and cvt_io_q.hpp): the fixed core and the SDK header, never
# the float core. Included from here (service/pluginhost/CMakeLists.txt) and from
# plugins/builtin/fixed/CMakeLists.txt, which is also built in the cores-only cross trees where
# service/ is not added (codegen_checks/cross_check.sh: the plugins' fixed paths for aarch64
# -mgeneral-regs-only); whichever comes first defines it.
if(NOT TARGET ebike_pluginhost_abi_q)
  add_library(ebike_pluginhost_abi_q INTERFACE)
  add_library(ebike::pluginhost_abi_q ALIAS ebike_pluginhost_abi_q)
  target_include_directories(ebike_pluginhost_abi_q INTERFACE ${CMAKE_CURRENT_LIST_DIR}/include)
  target_link_libraries(ebike_pluginhost_abi_q INTERFACE ebike::core_fixed)
  if(TARGET ebike::plugin_sdk)
    target_link_libraries(ebike_pluginhost_abi_q INTERFACE ebike::plugin_sdk)
  else()
    # Cores-only tree: no SDK target, only its header directory.
    target_include_directories(ebike_pluginhost_abi_q INTERFACE ${PROJECT_SOURCE_DIR}/plugins/sdk/include)
  endif()
endif()
