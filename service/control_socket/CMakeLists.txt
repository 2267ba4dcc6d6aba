# The daemon's control socket (line-delimited JSON over a Unix stream socket,
# docs/control-protocol.md) and the client side of it that assistctl uses.
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)
add_library(ebike_control_socket STATIC src/protocol.cpp src/control_socket.cpp src/control_client.cpp)
add_library(ebike::control_socket ALIAS ebike_control_socket)
# control.hpp and telemetry.hpp (the daemon's API headers) live in assistd/include; they are
# header-only, so this library uses them without linking the daemon (which links this library).
target_include_directories(ebike_control_socket
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/../assistd/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ebike_control_socket PUBLIC nlohmann_json::nlohmann_json Threads::Threads)
# Test-only: where the tests (tests/daemon/control_socket*_test.cpp) find the built client.
# Given to the daemon test binary alone (the condition is evaluated on the consuming target).
target_compile_definitions(ebike_control_socket INTERFACE
  $<$<STREQUAL:$<TARGET_PROPERTY:NAME>,ebike_daemon_tests>:EBIKE_ASSISTCTL_PATH="$<TARGET_FILE:assistctl>">)
ebike_apply_warnings(ebike_control_socket)
