# The floating-point reference core: laws, limiter and the plant models of the simulator.
# Platform-free: no I/O, no logging, no Linux. Sources are picked up from src/.
file(GLOB EBIKE_CORE_FLOAT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ebike_core_float STATIC ${EBIKE_CORE_FLOAT_SOURCES})
add_library(ebike::core_float ALIAS ebike_core_float)
target_include_directories(ebike_core_float PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
# Eigen (header-only) for the estimators' fixed-size matrices.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
target_link_libraries(ebike_core_float PUBLIC ebike::law_interface Eigen3::Eigen)
set_target_properties(ebike_core_float PROPERTIES LINKER_LANGUAGE CXX POSITION_INDEPENDENT_CODE ON)
ebike_apply_warnings(ebike_core_float)
