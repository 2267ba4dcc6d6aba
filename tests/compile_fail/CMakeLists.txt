# Must-not-compile tests: each *.cpp here is a translation unit that must be rejected by the
# compiler. Each becomes a ctest that builds it and expects failure (WILL_FAIL).
file(GLOB cases CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(case ${cases})
  get_filename_component(name ${case} NAME_WE)
  set(target compile_fail_${name})
  add_library(${target} OBJECT EXCLUDE_FROM_ALL ${case})
  target_link_libraries(${target} PRIVATE ebike::core_fixed ebike::core_float)
  add_test(NAME compile_fail.${name}
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target ${target})
  set_tests_properties(compile_fail.${name} PROPERTIES WILL_FAIL TRUE LABELS compile_fail)
endforeach()
