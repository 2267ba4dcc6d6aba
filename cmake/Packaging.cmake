# Debian packages (CPack DEB), docs/cross.md. Built by scripts/package.sh from a cross tree
# (cmake/toolchains/*): `cpack -G DEB` in that tree writes
#   assistd_<version>_<arch>.deb           daemon, control client, built-in plugins, default
#                                          configuration (conffile), systemd unit, sysusers.d,
#                                          tmpfiles.d, udev rules, maintainer scripts
#   ebike-plugin-sdk_<version>_all.deb     the plugin ABI headers and the CMake package
# The install() rules of the programs live in their folders (component "runtime" or "sdk");
# this file adds the system integration files and the package metadata.
include(GNUInstallDirs)

set(_ebike_systemd_dir ${PROJECT_SOURCE_DIR}/service/systemd)
# Paths under the /usr prefix, the layout of Debian bookworm with merged /usr.
install(FILES ${_ebike_systemd_dir}/assistd.service DESTINATION lib/systemd/system COMPONENT runtime)
install(FILES ${_ebike_systemd_dir}/assistd.sysusers DESTINATION lib/sysusers.d
        RENAME assistd.conf COMPONENT runtime)
install(FILES ${_ebike_systemd_dir}/assistd.tmpfiles DESTINATION lib/tmpfiles.d
        RENAME assistd.conf COMPONENT runtime)
install(FILES ${_ebike_systemd_dir}/60-assistd-devices.rules DESTINATION lib/udev/rules.d COMPONENT runtime)
# The unit's Documentation= points here.
install(FILES ${PROJECT_SOURCE_DIR}/docs/daemon.md ${PROJECT_SOURCE_DIR}/docs/control-protocol.md
              ${PROJECT_SOURCE_DIR}/docs/plugins.md ${PROJECT_SOURCE_DIR}/docs/cross.md
        DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/ebike COMPONENT runtime OPTIONAL)

# Debian architecture names of the targets the toolchains build.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  set(_ebike_deb_arch arm64)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^arm")
  set(_ebike_deb_arch armhf)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64)$")
  set(_ebike_deb_arch amd64)
else()
  set(_ebike_deb_arch ${CMAKE_SYSTEM_PROCESSOR})
endif()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME ebike-assist)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR "ebike-assist")
set(CPACK_PACKAGE_CONTACT "ebike-assist maintainers <maintainers@ebike-assist.invalid>")
# The configuration file installs to an absolute path (/etc/assistd): DESTDIR staging keeps it
# inside the package (without it cpack would write the build host's /etc). The packaged paths
# are then those of CMAKE_INSTALL_PREFIX, which must be /usr for a Debian package.
set(CPACK_SET_DESTDIR ON)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
if(NOT CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  message(STATUS "Packaging: CMAKE_INSTALL_PREFIX is ${CMAKE_INSTALL_PREFIX}; configure with "
                 "-DCMAKE_INSTALL_PREFIX=/usr to build Debian packages (scripts/package.sh does)")
endif()
set(CPACK_PACKAGE_DIRECTORY ${CMAKE_BINARY_DIR}/packages)
set(CPACK_STRIP_FILES ON)
set(CPACK_COMPONENTS_ALL runtime sdk)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE ${_ebike_deb_arch})
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_HOMEPAGE "https://ebike-assist.invalid/")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)

set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME assistd)
set(CPACK_COMPONENT_RUNTIME_DESCRIPTION
    "e-bike assist daemon\n assistd runs one assist strategy plugin in a 1 kHz control loop between a\n backend (simulated bike, recorded ride or the SPI motor-controller link) and the\n EN 15194 safety limiter; assistctl talks to it over its control socket.")
# Dependencies written out rather than computed by dpkg-shlibdeps, which cannot resolve the
# cross toolchain's libstdc++ (/usr/<triple>/lib belongs to no <arch> package). The versions are
# the newest symbol versions the binaries reference, built with Debian 12's GCC 12 and glibc
# 2.36: tests/package/inspect_package.sh checks the ELF files' NEEDED entries and GLIBC_/GLIBCXX_
# versions against this line, so a new dependency cannot slip in unlisted.
set(CPACK_DEBIAN_RUNTIME_PACKAGE_DEPENDS
    "libc6 (>= 2.34), libstdc++6 (>= 12), libgcc-s1 (>= 3.0), libsystemd0")
set(CPACK_DEBIAN_RUNTIME_PACKAGE_RECOMMENDS "systemd")
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SUGGESTS "ebike-plugin-sdk")
set(CPACK_DEBIAN_RUNTIME_PACKAGE_CONTROL_EXTRA
    "${_ebike_systemd_dir}/debian/conffiles;${_ebike_systemd_dir}/debian/postinst;${_ebike_systemd_dir}/debian/prerm;${_ebike_systemd_dir}/debian/postrm")

set(CPACK_DEBIAN_SDK_PACKAGE_NAME ebike-plugin-sdk)
set(CPACK_COMPONENT_SDK_DESCRIPTION
    "e-bike assist strategy plugin SDK\n The C ABI header of assistd's strategy plugins, an optional C++ helper and the\n CMake package ebike_plugin_sdk (find_package(ebike_plugin_sdk CONFIG)).")
set(CPACK_DEBIAN_SDK_PACKAGE_SECTION devel)
# Headers, an INTERFACE target and an ARCH_INDEPENDENT version file, installed to lib/cmake
# (GNUInstallDirs picks no multiarch libdir when cross-compiling): nothing in it depends on the
# architecture, so it is one Architecture: all package, the same from either cross tree.
set(CPACK_DEBIAN_SDK_PACKAGE_ARCHITECTURE all)

include(CPack)
