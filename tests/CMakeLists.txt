# Test suite. One GoogleTest executable per subfolder (fewer links on a 2-core machine);
# each *_test.cpp covers one header. Shared fakes and scenarios live in support/.
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(ebike_test_support INTERFACE)
target_include_directories(ebike_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_definitions(ebike_test_support INTERFACE
  EBIKE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" EBIKE_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")

function(ebike_test_folder folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp
       ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
  if(NOT sources)
    return()
  endif()
  set(target ebike_${folder}_tests)
  add_executable(${target} ${sources})
  target_link_libraries(${target} PRIVATE ebike_test_support GTest::gtest_main ${ARGN})
  ebike_apply_warnings(${target})
  # The daemon, link and end-to-end tests run real-time loops and peers: ctest runs them one
  # at a time, not beside the CPU-heavy equivalence runs.
  if(folder MATCHES "^(daemon|link|e2e)$")
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${folder} RUN_SERIAL TRUE)
  else()
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${folder})
  endif()
endfunction()

ebike_test_folder(fixed ebike::core_fixed)
ebike_test_folder(float ebike::core_float)
ebike_test_folder(sim ebike::core_float ebike::scenario_io)
ebike_test_folder(laws ebike::core_float ebike::core_fixed)
ebike_test_folder(equivalence ebike::harness ebike::scenario_io)
ebike_test_folder(scenario ebike::harness ebike::scenario_io)
ebike_test_folder(conditioning ebike::harness ebike::scenario_io)
# Issue 5: the CVT plant, its estimator and its control law (float and fixed).
ebike_test_folder(cvt ebike::core_float ebike::core_fixed ebike::scenario_io)
# Issue 6: observer-based and robust laws (Fan DOB / repetitive control, Chen LMI).
ebike_test_folder(observer ebike::harness ebike::scenario_io)
if(TARGET ebike_observer_tests)
  include(${CMAKE_CURRENT_SOURCE_DIR}/observer/observer_tests.cmake OPTIONAL)
endif()
# Daemon-side folders: each links what exists (targets appear as the service grows).
foreach(folder plugins link daemon)
  set(libs)
  foreach(lib ebike_pluginhost ebike_link ebike_assistd_core ebike_control_socket ebike_harness ebike_scenario_io)
    if(TARGET ${lib})
      list(APPEND libs ${lib})
    endif()
  endforeach()
  ebike_test_folder(${folder} ${libs})
endforeach()
ebike_test_folder(e2e ${libs})

# Extra wiring of the folders whose tests build test plugins or run the programs.
if(TARGET ebike_plugins_tests)
  include(${CMAKE_CURRENT_SOURCE_DIR}/plugins/plugins_tests.cmake)
endif()
if(TARGET ebike_daemon_tests)
  include(${CMAKE_CURRENT_SOURCE_DIR}/daemon/daemon_tests.cmake)
  if(TARGET assistctl)
    add_dependencies(ebike_daemon_tests assistctl)
  endif()
endif()
include(${CMAKE_CURRENT_SOURCE_DIR}/e2e/e2e_tests.cmake)

# Issue 7: the test suite cross-built and run under qemu-user (tests/cross/).
include(${CMAKE_CURRENT_SOURCE_DIR}/cross/cross_tests.cmake OPTIONAL)

add_subdirectory(compile_fail)
if(EBIKE_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
