# The plugin SDK: the C ABI header (and an optional header-only C++ helper), as an INTERFACE
# target in the build and as an installable CMake package for third parties:
#   cmake --install <build> --component sdk --prefix <prefix>
#   find_package(ebike_plugin_sdk CONFIG REQUIRED)   # with CMAKE_PREFIX_PATH=<prefix>
#   target_link_libraries(my_plugin PRIVATE ebike::plugin_sdk)
# The package version is the ABI version (major.minor.0); a plugin built against 1.x loads in
# any host of ABI major 1 (SameMajorVersion).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

add_library(ebike_plugin_sdk INTERFACE)
add_library(ebike::plugin_sdk ALIAS ebike_plugin_sdk)
target_include_directories(ebike_plugin_sdk INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# Installed as ebike::plugin_sdk, the same name as the in-tree alias.
set_target_properties(ebike_plugin_sdk PROPERTIES EXPORT_NAME plugin_sdk)

# The ABI version, read from the header so that the package can never disagree with it.
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/include/ebike/plugin/abi.h abi_lines
     REGEX "^#define EBIKE_PLUGIN_ABI_(MAJOR|MINOR) [0-9]+")
string(REGEX MATCH "MAJOR ([0-9]+)" _ "${abi_lines}")
set(EBIKE_PLUGIN_ABI_MAJOR ${CMAKE_MATCH_1})
string(REGEX MATCH "MINOR ([0-9]+)" _ "${abi_lines}")
set(EBIKE_PLUGIN_ABI_MINOR ${CMAKE_MATCH_1})
set(EBIKE_PLUGIN_SDK_VERSION ${EBIKE_PLUGIN_ABI_MAJOR}.${EBIKE_PLUGIN_ABI_MINOR}.0 CACHE INTERNAL "plugin SDK version")

set(sdk_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/ebike_plugin_sdk)
install(TARGETS ebike_plugin_sdk EXPORT ebike_plugin_sdkTargets COMPONENT sdk)
install(FILES include/ebike/plugin/abi.h include/ebike/plugin/cxx.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/ebike/plugin COMPONENT sdk)
install(EXPORT ebike_plugin_sdkTargets NAMESPACE ebike:: FILE ebike_plugin_sdkTargets.cmake
        DESTINATION ${sdk_cmake_dir} COMPONENT sdk)
configure_package_config_file(cmake/ebike_plugin_sdkConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/ebike_plugin_sdkConfig.cmake INSTALL_DESTINATION ${sdk_cmake_dir})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/ebike_plugin_sdkConfigVersion.cmake
  VERSION ${EBIKE_PLUGIN_SDK_VERSION} COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ebike_plugin_sdkConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/ebike_plugin_sdkConfigVersion.cmake
        DESTINATION ${sdk_cmake_dir} COMPONENT sdk)
