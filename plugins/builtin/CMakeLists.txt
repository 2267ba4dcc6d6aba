# Built-in strategy plugins: every law of the cores (float law + fixed twin, through the
# generic adapter include/ebike/plugin/builtin/law_plugin.hpp; the fixed path of each in
# fixed/), cvt_cadence and "noassist", each a MODULE
# libebike_strategy_<name>.so in ${CMAKE_BINARY_DIR}/plugins, the one directory the daemon and
# the tests load from.
set(EBIKE_PLUGIN_OUTPUT_DIR ${CMAKE_BINARY_DIR}/plugins CACHE INTERNAL "where the built-in plugins are built")
# The fixed paths (reset_q / step_q of every plugin's fixed instance, no floating point: OBJECT
# libraries ebike_builtin_fixed_<law> and ebike_builtin_fixed_cvt_cadence, checked by
# codegen_checks/ for aarch64 -mgeneral-regs-only) and the list of laws, EBIKE_BUILTIN_LAWS.
add_subdirectory(fixed)
set(EBIKE_BUILTIN_PLUGIN_TARGETS "" CACHE INTERNAL "")

# The parameter catalog of the built-in laws (ebike/plugin/builtin/law_params.hpp, header-only,
# no plugin ABI): the adapter's descriptors, and ebike-plugin-check's identity check (a plugin
# named like a law of the cores gets that law's derived tolerance only if it computes it).
add_library(ebike_builtin_law_params INTERFACE)
add_library(ebike::builtin_law_params ALIAS ebike_builtin_law_params)
target_include_directories(ebike_builtin_law_params INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ebike_builtin_law_params INTERFACE ebike::core_float)

add_library(ebike_builtin_law_adapter INTERFACE)
target_include_directories(ebike_builtin_law_adapter INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ebike_builtin_law_adapter INTERFACE
  ebike::plugin_sdk ebike_pluginhost_abi ebike::core_float ebike::core_fixed)

# A strategy plugin module: hidden visibility, only ebike_plugin_entry exported.
function(ebike_add_strategy_plugin target output_name)
  add_library(${target} MODULE ${ARGN})
  set_target_properties(${target} PROPERTIES
    PREFIX "lib" OUTPUT_NAME ${output_name}
    LIBRARY_OUTPUT_DIRECTORY ${EBIKE_PLUGIN_OUTPUT_DIR}
    CXX_VISIBILITY_PRESET hidden C_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  target_link_options(${target} PRIVATE
    -Wl,--version-script=${CMAKE_CURRENT_FUNCTION_LIST_DIR}/exports.map -Wl,--no-undefined)
  set_property(TARGET ${target} APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/exports.map)
  target_compile_definitions(${target} PRIVATE EBIKE_BUILTIN_VERSION="${PROJECT_VERSION}")
  ebike_apply_warnings(${target})
  set(EBIKE_BUILTIN_PLUGIN_TARGETS ${EBIKE_BUILTIN_PLUGIN_TARGETS} ${target} CACHE INTERNAL "")
endfunction()

foreach(law IN LISTS EBIKE_BUILTIN_LAWS)
  ebike_add_strategy_plugin(ebike_strategy_${law} ebike_strategy_${law} law_plugin.cpp)
  target_compile_definitions(ebike_strategy_${law} PRIVATE EBIKE_BUILTIN_LAW="${law}")
  target_link_libraries(ebike_strategy_${law} PRIVATE ebike_builtin_law_adapter
                        ebike_builtin_fixed_${law})
endforeach()

ebike_add_strategy_plugin(ebike_strategy_noassist ebike_strategy_noassist noassist.cpp)
target_link_libraries(ebike_strategy_noassist PRIVATE ebike::plugin_sdk)

# The CVT-drivetrain strategy (plugin ABI 1.1): Heidbuchel's cadence / support law.
ebike_add_strategy_plugin(ebike_strategy_cvt_cadence ebike_strategy_cvt_cadence cvt_cadence.cpp)
target_link_libraries(ebike_strategy_cvt_cadence PRIVATE ebike_builtin_law_adapter
                      ebike_builtin_fixed_cvt_cadence)

# One target that builds them all (the daemon and the tests depend on it).
add_custom_target(ebike_builtin_plugins DEPENDS ${EBIKE_BUILTIN_PLUGIN_TARGETS})

# Installed where assistd.toml's plugin_dir and the systemd unit expect them (not the multiarch
# libdir: one plugin directory per machine).
install(TARGETS ${EBIKE_BUILTIN_PLUGIN_TARGETS} LIBRARY DESTINATION lib/ebike/plugins COMPONENT runtime)
