# Checks on what the compiler generates for production targets, run by ctest.
# Each check has a companion that feeds it a deliberately bad object and expects a failure.
if(NOT EBIKE_BUILD_TESTS)
  return()
endif()
find_program(EBIKE_AARCH64_CXX aarch64-linux-gnu-g++)
find_program(EBIKE_AARCH64_NM aarch64-linux-gnu-nm)

set(check ${CMAKE_CURRENT_SOURCE_DIR}/check_objects.sh)

# Host objects of the fixed core: no heap, no libm, no soft float.
add_test(NAME codegen.host_core_fixed_objects
         COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DCHECK=${check}
                 -DDIR=${CMAKE_BINARY_DIR}/core_fixed -P ${CMAKE_CURRENT_SOURCE_DIR}/check_dir.cmake)
set_tests_properties(codegen.host_core_fixed_objects PROPERTIES LABELS codegen)

if(EBIKE_AARCH64_CXX AND EBIKE_AARCH64_NM)
  add_test(NAME codegen.aarch64_general_regs_only
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cross_check.sh ${PROJECT_SOURCE_DIR}
                   ${CMAKE_BINARY_DIR}/codegen-aarch64)
  set_tests_properties(codegen.aarch64_general_regs_only PROPERTIES LABELS codegen TIMEOUT 900)

  # Companions: each bad object must make a check fail.
  add_test(NAME codegen.bad_float_rejected_by_general_regs_only
           COMMAND ${EBIKE_AARCH64_CXX} -mgeneral-regs-only -O2 -c
                   ${CMAKE_CURRENT_SOURCE_DIR}/bad/general_regs_float.cpp -o ${CMAKE_CURRENT_BINARY_DIR}/bad_float_a64.o)
  set_tests_properties(codegen.bad_float_rejected_by_general_regs_only PROPERTIES WILL_FAIL TRUE LABELS codegen)
  add_test(NAME codegen.bad_soft_float_object_rejected
           COMMAND ${CMAKE_COMMAND} -DCXX=${EBIKE_AARCH64_CXX} -DNM=${EBIKE_AARCH64_NM} -DCHECK=${check}
                   -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/bad/soft_float.cpp -DOBJ=${CMAKE_CURRENT_BINARY_DIR}/bad_soft_float.o
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/expect_rejected.cmake)
  set_tests_properties(codegen.bad_soft_float_object_rejected PROPERTIES LABELS codegen)
endif()

foreach(bad heap_call libm_call)
  set(obj ${CMAKE_CURRENT_BINARY_DIR}/bad_${bad}.o)
  add_test(NAME codegen.bad_${bad}_object_rejected
           COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER} -DNM=${CMAKE_NM} -DCHECK=${check}
                   -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/bad/${bad}.cpp -DOBJ=${obj}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/expect_rejected.cmake)
  set_tests_properties(codegen.bad_${bad}_object_rejected PROPERTIES LABELS codegen)
endforeach()
