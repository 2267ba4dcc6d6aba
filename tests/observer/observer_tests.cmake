# Extra wiring of ebike_observer_tests (included from tests/CMakeLists.txt): the LMI design
# test runs the real ebike-lmi-design program (service/lmi_design), found through its path.
if(TARGET ebike-lmi-design)
  add_dependencies(ebike_observer_tests ebike-lmi-design)
  target_compile_definitions(ebike_observer_tests PRIVATE
    EBIKE_LMI_DESIGN_TOOL="$<TARGET_FILE:ebike-lmi-design>")
endif()
# Cross trees (tests/cross): the test runs under qemu-user, but std::system's shell is the
# host's, which cannot execute a target binary: the tool is started through the emulator.
set(_launcher "")
if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR)
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR " " _launcher)
  string(APPEND _launcher " ")
endif()
target_compile_definitions(ebike_observer_tests PRIVATE EBIKE_TOOL_LAUNCHER="${_launcher}")
find_package(Eigen3 REQUIRED NO_MODULE)
target_link_libraries(ebike_observer_tests PRIVATE Eigen3::Eigen)
