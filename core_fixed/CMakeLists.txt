# The Q-format core: production numerics. No floating point in its object code, no heap,
# no platform code. Sources are picked up from src/.
file(GLOB EBIKE_CORE_FIXED_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ebike_core_fixed STATIC ${EBIKE_CORE_FIXED_SOURCES})
add_library(ebike::core_fixed ALIAS ebike_core_fixed)
target_include_directories(ebike_core_fixed PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(ebike_core_fixed PUBLIC ebike::law_interface)
set_target_properties(ebike_core_fixed PROPERTIES LINKER_LANGUAGE CXX POSITION_INDEPENDENT_CODE ON)
ebike_apply_warnings(ebike_core_fixed)
# PUBLIC: the header's Ekf must see the same value in every translation unit that includes it.
if(EBIKE_FIXED_CVT_ZOH)
  target_compile_definitions(ebike_core_fixed PUBLIC EBIKE_FIXED_CVT_ZOH=1)
endif()
