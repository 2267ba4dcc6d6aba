# The fixed paths of the built-in plugins: for every law of the cores and for cvt_cadence, the
# translation unit that holds reset_q / step_q (reset_cvt_q / step_cvt_q) of the plugin's fixed
# instance and nothing with floating point, as an OBJECT library that the plugin module links.
# Added by plugins/builtin/CMakeLists.txt in the full build and by the top-level CMakeLists.txt
# in the cores-only cross trees, where codegen_checks/cross_check.sh builds them for aarch64
# with -mgeneral-regs-only (any floating-point operation is a compile error) and checks their
# objects (docs/codegen.md, "Plugins"). Dependencies: the fixed core, the plugin SDK headers
# (in a cores-only tree the SDK target does not exist: its include directory is used) and the
# float-free half of the host's ABI conversions, ebike::pluginhost_abi_q
# (ebike/pluginhost/abi_convert_q.hpp; defined by service/pluginhost/abi_q.cmake, included
# here because service/ is not part of a cores-only tree).

# The same order and names as flt::AllLaws (tests/plugins/builtin_test.cpp checks that every
# law of the registry has its plugin file).
set(EBIKE_BUILTIN_LAWS nmt ct sppt dppt cgpt proportional power torque cadence emtb hybrid walk dob rc_time rc_angle lmi)
set(EBIKE_BUILTIN_LAWS ${EBIKE_BUILTIN_LAWS} PARENT_SCOPE)

if(TARGET ebike::plugin_sdk)
  set(sdk ebike::plugin_sdk)
else()
  add_library(ebike_builtin_fixed_sdk INTERFACE)
  target_include_directories(ebike_builtin_fixed_sdk INTERFACE ${PROJECT_SOURCE_DIR}/plugins/sdk/include)
  set(sdk ebike_builtin_fixed_sdk)
endif()

include(${PROJECT_SOURCE_DIR}/service/pluginhost/abi_q.cmake)

add_custom_target(ebike_builtin_fixed_paths)
# Every fixed-path target (codegen_checks/ counts their objects in the cross tree).
set(EBIKE_BUILTIN_FIXED_PATH_TARGETS "" CACHE INTERNAL "")
function(ebike_builtin_fixed_path target source)
  add_library(${target} OBJECT ${source})
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/../include)
  target_link_libraries(${target} PRIVATE ${sdk} ebike::core_fixed ebike::pluginhost_abi_q)
  # As the plugin modules: position-independent, hidden (only ebike_plugin_entry is exported).
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  ebike_apply_warnings(${target})
  add_dependencies(ebike_builtin_fixed_paths ${target})
  set(EBIKE_BUILTIN_FIXED_PATH_TARGETS ${EBIKE_BUILTIN_FIXED_PATH_TARGETS} ${target} CACHE INTERNAL "")
endfunction()

foreach(law IN LISTS EBIKE_BUILTIN_LAWS)
  ebike_builtin_fixed_path(ebike_builtin_fixed_${law} law_plugin_fixed.cpp)
  target_compile_definitions(ebike_builtin_fixed_${law} PRIVATE EBIKE_BUILTIN_LAW="${law}")
endforeach()
ebike_builtin_fixed_path(ebike_builtin_fixed_cvt_cadence cvt_cadence_fixed.cpp)
