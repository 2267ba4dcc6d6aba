# Must-not-compile tests: each *.cpp here is a translation unit that must be rejected by the
# compiler, for the intended reason.
#
# Per case <name>.cpp:
# - compile_fail.<name>: builds the TU and passes only if the compiler output matches the
#   case's "// EXPECTED-ERROR: <regex>" line (a successful build prints no such diagnostic,
#   so it fails the test; a failure for another reason, e.g. a typo, fails it too).
#   Without an EXPECTED-ERROR line the test falls back to WILL_FAIL.
# - compile_fail_control.<name>: builds the same TU with -DEBIKE_COMPILE_FAIL_CONTROL, where
#   the bad line is replaced by a valid one, with the project warnings (-Werror); it must
#   compile. Together they show that exactly the bad line is rejected.
# The builds run `cmake --build` on this build tree, so they share a RESOURCE_LOCK.
file(GLOB cases CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(case ${cases})
  get_filename_component(name ${case} NAME_WE)

  set(target compile_fail_${name})
  add_library(${target} OBJECT EXCLUDE_FROM_ALL ${case})
  target_link_libraries(${target} PRIVATE ebike::core_fixed ebike::core_float)
  ebike_apply_warnings(${target})
  add_test(NAME compile_fail.${name}
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target ${target})
  # Re-read the expectation when the case file changes.
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${case})
  file(STRINGS ${case} expected REGEX "^// EXPECTED-ERROR: ")
  if(expected)
    list(GET expected 0 expected)
    string(REGEX REPLACE "^// EXPECTED-ERROR: " "" expected "${expected}")
    set_tests_properties(compile_fail.${name} PROPERTIES PASS_REGULAR_EXPRESSION "${expected}")
  else()
    set_tests_properties(compile_fail.${name} PROPERTIES WILL_FAIL TRUE)
  endif()
  set_tests_properties(compile_fail.${name} PROPERTIES LABELS compile_fail
                       RESOURCE_LOCK ebike_build_tree)

  set(control compile_fail_control_${name})
  add_library(${control} OBJECT EXCLUDE_FROM_ALL ${case})
  target_link_libraries(${control} PRIVATE ebike::core_fixed ebike::core_float)
  target_compile_definitions(${control} PRIVATE EBIKE_COMPILE_FAIL_CONTROL)
  ebike_apply_warnings(${control})
  add_test(NAME compile_fail_control.${name}
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target ${control})
  set_tests_properties(compile_fail_control.${name} PROPERTIES LABELS compile_fail
                       RESOURCE_LOCK ebike_build_tree)
endforeach()
