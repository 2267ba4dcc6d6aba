# assistctl: command-line client of assistd's control socket.
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
add_executable(assistctl main.cpp)
target_link_libraries(assistctl PRIVATE ebike::control_socket CLI11::CLI11 fmt::fmt)
ebike_apply_warnings(assistctl)


include(GNUInstallDirs)
install(TARGETS assistctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
