# assistd: the assist daemon. ebike_assistd_core is everything but main() (the control loop,
# backends, telemetry hub, configuration, the Daemon); the program adds the command line, the
# control socket (when its library exists) and systemd notification.
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig)
if(PkgConfig_FOUND)
  pkg_check_modules(SYSTEMD IMPORTED_TARGET libsystemd)
endif()

add_library(ebike_assistd_core STATIC
  src/control_loop.cpp
  src/backends.cpp
  src/telemetry_hub.cpp
  src/config.cpp
  src/plugin_strategy.cpp
  src/daemon.cpp
  src/notify.cpp)
add_library(ebike::assistd_core ALIAS ebike_assistd_core)
target_include_directories(ebike_assistd_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ebike_assistd_core
  PUBLIC ebike::core_float ebike::core_fixed ebike::pluginhost ebike::scenario_io nlohmann_json::nlohmann_json
         Threads::Threads
  PRIVATE tomlplusplus::tomlplusplus ebike::link)
# Production numerics (the fixed core) unless the build asks for the float reference.
if(EBIKE_FIXED_POINT)
  target_compile_definitions(ebike_assistd_core PUBLIC EBIKE_ASSISTD_DEFAULT_FIXED=1)
else()
  target_compile_definitions(ebike_assistd_core PUBLIC EBIKE_ASSISTD_DEFAULT_FIXED=0)
endif()
if(SYSTEMD_FOUND)
  target_link_libraries(ebike_assistd_core PRIVATE PkgConfig::SYSTEMD)
  target_compile_definitions(ebike_assistd_core PRIVATE EBIKE_HAVE_SYSTEMD=1)
else()
  message(STATUS "assistd: libsystemd not found; sd_notify is a no-op")
endif()
ebike_apply_warnings(ebike_assistd_core)

add_executable(assistd main.cpp)
target_link_libraries(assistd PRIVATE ebike::assistd_core CLI11::CLI11)
ebike_apply_warnings(assistd)
# service/CMakeLists.txt adds control_socket/ before this folder, and plugins/ comes first.
if(TARGET ebike_control_socket)
  target_link_libraries(assistd PRIVATE ebike_control_socket)
  target_compile_definitions(assistd PRIVATE EBIKE_HAVE_CONTROL_SOCKET=1)
endif()
if(TARGET ebike_builtin_plugins)
  add_dependencies(assistd ebike_builtin_plugins)
endif()

include(GNUInstallDirs)
# FULL_SYSCONFDIR: /etc (not /usr/etc) for the /usr prefix of the Debian package (cmake/Packaging.cmake).
install(TARGETS assistd RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR} COMPONENT runtime)
install(FILES assistd.toml DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/assistd COMPONENT runtime)

