# Extra wiring of ebike_plugins_tests (created by tests/CMakeLists.txt from tests/plugins/*_test.cpp):
# the deliberately bad test plugins, the paths the tests use, and build dependencies on every
# plugin and the checker. Included at the end of the top-level directory
# (included from tests/CMakeLists.txt), when the test target exists.
if(NOT TARGET ebike_plugins_tests)
  return()
endif()

set(EBIKE_BAD_PLUGIN_DIR ${CMAKE_BINARY_DIR}/tests/bad_plugins)
set(bad_src ${PROJECT_SOURCE_DIR}/tests/plugins/bad)

# The C subset of cmake/EbikeWarnings.cmake (the C++-only options are errors for a C compiler).
function(ebike_plugin_test_c_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Werror -Wconversion -Wsign-conversion -Wdouble-promotion -Wshadow
    -Wcast-align -Wnull-dereference -Wimplicit-fallthrough -Wformat=2 -Wstrict-prototypes)
endfunction()

set(bad_targets)
function(ebike_bad_plugin kind source)
  set(target ebike_test_plugin_${kind})
  add_library(${target} MODULE ${source})
  set_target_properties(${target} PROPERTIES
    PREFIX "lib" OUTPUT_NAME ${kind} LIBRARY_OUTPUT_DIRECTORY ${EBIKE_BAD_PLUGIN_DIR}
    C_STANDARD 99 C_VISIBILITY_PRESET hidden CXX_VISIBILITY_PRESET hidden)
  target_link_libraries(${target} PRIVATE ebike::plugin_sdk)
  if(source MATCHES "\\.c$")
    ebike_plugin_test_c_warnings(${target})
  else()
    ebike_apply_warnings(${target})
  endif()
  if(ARGN)
    target_compile_definitions(${target} PRIVATE ${ARGN})
  endif()
  set(bad_targets ${bad_targets} ${target} PARENT_SCOPE)
endfunction()

ebike_bad_plugin(good_ratio ${bad_src}/bad_plugin.c)
ebike_bad_plugin(missing_symbol ${bad_src}/bad_plugin.c BAD_MISSING_SYMBOL)
ebike_bad_plugin(abi_major2 ${bad_src}/bad_plugin.c BAD_ABI_MAJOR2)
ebike_bad_plugin(oversized ${bad_src}/bad_plugin.c BAD_OVERSIZED)
ebike_bad_plugin(undersized ${bad_src}/bad_plugin.c BAD_UNDERSIZED)
ebike_bad_plugin(no_step_q ${bad_src}/bad_plugin.c BAD_NO_STEP_Q)
ebike_bad_plugin(no_numerics ${bad_src}/bad_plugin.c BAD_NO_NUMERICS)
ebike_bad_plugin(too_many_params ${bad_src}/bad_plugin.c BAD_TOO_MANY_PARAMS)
ebike_bad_plugin(bad_range ${bad_src}/bad_plugin.c BAD_RANGE)
ebike_bad_plugin(bad_default ${bad_src}/bad_plugin.c BAD_DEFAULT)
ebike_bad_plugin(dup_param ${bad_src}/bad_plugin.c BAD_DUP_PARAM)
ebike_bad_plugin(bad_name ${bad_src}/bad_plugin.c "BAD_NAME=\"Bad-Name\"")
ebike_bad_plugin(dup_a ${bad_src}/bad_plugin.c "BAD_NAME=\"duplicate\"")
ebike_bad_plugin(dup_b ${bad_src}/bad_plugin.c "BAD_NAME=\"duplicate\"")
ebike_bad_plugin(fails ${bad_src}/bad_plugin.c BAD_FAILS "BAD_NAME=\"fails\"")
ebike_bad_plugin(inconsistent ${bad_src}/bad_plugin.c BAD_INCONSISTENT "BAD_NAME=\"inconsistent\"")
ebike_bad_plugin(throwing ${bad_src}/throwing_plugin.cpp)
# Named like built-in laws but computing ratio_half (ebike-plugin-check must not grant the
# law's derived tolerance by name): "dob" with a float/fixed gap of 2^13 LSB = 9.8e-4 N·m
# (within dob's 4.5e-2, beyond the generic 1e-4), "torque" with 2^6 LSB = 7.6e-6 N·m (beyond
# torque's 1e-6, within 1e-4; its parameter named like one of the torque law's, so that the
# checker gets as far as comparing outputs); a plugin whose outputs are both -2^-10 N·m.
ebike_bad_plugin(named_dob ${bad_src}/bad_plugin.c "BAD_NAME=\"dob\"" BAD_FIXED_OFFSET_Q=8192)
ebike_bad_plugin(named_torque ${bad_src}/bad_plugin.c "BAD_NAME=\"torque\"" BAD_FIXED_OFFSET_Q=64
                 "BAD_PARAM_NAME=\"torque_factor_level1\"")
ebike_bad_plugin(negative_offset ${bad_src}/bad_plugin.c BAD_NEGATIVE_OFFSET "BAD_NAME=\"negative_offset\"")
# ABI 1.1: a 1.0-sized descriptor (garbage past struct_size), a size between 1.0 and 1.1, an
# unknown drivetrain, a torque plugin with a CVT callback; the CVT test plugins.
ebike_bad_plugin(v10_size ${bad_src}/bad_plugin.c BAD_V10_SIZE "BAD_NAME=\"ratio_v10\"")
ebike_bad_plugin(between_sizes ${bad_src}/bad_plugin.c BAD_BETWEEN_SIZES)
ebike_bad_plugin(unknown_drivetrain ${bad_src}/bad_plugin.c BAD_DRIVETRAIN)
ebike_bad_plugin(torque_with_cvt ${bad_src}/bad_plugin.c BAD_TORQUE_WITH_CVT)
ebike_bad_plugin(cvt_echo ${bad_src}/cvt_plugin.c)
ebike_bad_plugin(cvt_no_step_q ${bad_src}/cvt_plugin.c CVT_NO_STEP_Q)
ebike_bad_plugin(cvt_with_torque ${bad_src}/cvt_plugin.c CVT_WITH_TORQUE)
ebike_bad_plugin(cvt_inconsistent ${bad_src}/cvt_plugin.c CVT_INCONSISTENT "CVT_NAME=\"cvt_inconsistent\"")
ebike_bad_plugin(throwing_cvt ${bad_src}/throwing_plugin.cpp THROWING_CVT)

add_dependencies(ebike_plugins_tests ${bad_targets} ebike_builtin_plugins)
if(TARGET ebike-plugin-check)
  add_dependencies(ebike_plugins_tests ebike-plugin-check)
  target_link_libraries(ebike_plugins_tests PRIVATE ebike_plugin_check)
  target_compile_definitions(ebike_plugins_tests PRIVATE EBIKE_PLUGIN_CHECK_EXE="$<TARGET_FILE:ebike-plugin-check>")
endif()
target_compile_definitions(ebike_plugins_tests PRIVATE
  EBIKE_PLUGIN_DIR="${EBIKE_PLUGIN_OUTPUT_DIR}"
  EBIKE_BAD_PLUGIN_DIR="${EBIKE_BAD_PLUGIN_DIR}"
  EBIKE_BINARY_DIR="${CMAKE_BINARY_DIR}"
  EBIKE_CMAKE_COMMAND="${CMAKE_COMMAND}")
# The built-in plugins' headers (cvt_cadence.hpp: the unit of cvt_cadence_test.cpp).
target_include_directories(ebike_plugins_tests PRIVATE ${PROJECT_SOURCE_DIR}/plugins/builtin/include)
