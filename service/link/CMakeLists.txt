# The motor-controller link of seed 002 (docs/link.md): frame codec, spidev and stream
# transports, the daemon backend, and a simulated motor MCU for tests and development.
find_package(Threads REQUIRED)
add_library(ebike_link STATIC
  src/frame.cpp src/transport.cpp src/stream_transport.cpp src/spidev_transport.cpp
  src/link_backend.cpp src/simulated_motor_controller.cpp)
add_library(ebike::link ALIAS ebike_link)
# backend.hpp is a header of the daemon, and its Drivetrain enum the plugin host's
# (ebike/pluginhost/drivetrain.hpp, dependency-free); both taken by path so the link does not
# depend on the order in which service/ adds its folders.
target_include_directories(ebike_link PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  ${CMAKE_CURRENT_SOURCE_DIR}/../assistd/include ${CMAKE_CURRENT_SOURCE_DIR}/../pluginhost/include)
target_link_libraries(ebike_link PUBLIC ebike::core_float Threads::Threads)
ebike_apply_warnings(ebike_link)

if(NOT DEFINED EBIKE_BUILD_TOOLS OR EBIKE_BUILD_TOOLS)
  find_package(CLI11 REQUIRED)
  add_executable(ebike-link-peer tools/link_peer_main.cpp)
  target_link_libraries(ebike-link-peer PRIVATE ebike_link CLI11::CLI11)
  ebike_apply_warnings(ebike-link-peer)
endif()
