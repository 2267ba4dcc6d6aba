# Extra wiring of ebike_observer_tests (included from tests/CMakeLists.txt): the LMI design
# test runs the real ebike-lmi-design program (service/lmi_design), found through its path.
if(TARGET ebike-lmi-design)
  add_dependencies(ebike_observer_tests ebike-lmi-design)
  target_compile_definitions(ebike_observer_tests PRIVATE
    EBIKE_LMI_DESIGN_TOOL="$<TARGET_FILE:ebike-lmi-design>")
endif()
find_package(Eigen3 REQUIRED NO_MODULE)
target_link_libraries(ebike_observer_tests PRIVATE Eigen3::Eigen)
