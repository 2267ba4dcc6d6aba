# Raspberry Pi OS 64-bit / Debian arm64 (Pi 3, 4, 5: Cortex-A53, A72, A76) with Debian's cross
# compiler g++-aarch64-linux-gnu. docs/cross.md.
#
# Code generation: the compiler's default, -march=armv8-a (the Debian arm64 baseline), so that
# one binary runs on every 64-bit Pi; EBIKE_AARCH64_TUNE (e.g. cortex-a72) adds -mtune only,
# which changes scheduling, never the instructions the binary may use.
#
# Libraries: Debian multiarch. Headers of header-only libraries come from /usr/include (the
# cross compiler searches it last), foreign libraries from /usr/lib/aarch64-linux-gnu
# (libsystemd-dev:arm64, scripts/setup-debian.sh --cross); pkg-config is pointed at the arm64
# .pc files only, so a host library can never be linked by mistake.
#
# Tests: CMAKE_CROSSCOMPILING_EMULATOR runs the binaries under qemu-user with the cross
# sysroot as the dynamic loader's root, so ctest, gtest_discover_tests and add_test commands
# work in a cross tree unchanged.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(EBIKE_CROSS_TRIPLE aarch64-linux-gnu)
set(CMAKE_C_COMPILER ${EBIKE_CROSS_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${EBIKE_CROSS_TRIPLE}-g++)

set(EBIKE_AARCH64_TUNE "" CACHE STRING "aarch64: -mtune value (empty: the compiler's generic tuning)")
if(EBIKE_AARCH64_TUNE)
  set(CMAKE_C_FLAGS_INIT "-mtune=${EBIKE_AARCH64_TUNE}")
  set(CMAKE_CXX_FLAGS_INIT "-mtune=${EBIKE_AARCH64_TUNE}")
endif()

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)

set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/${EBIKE_CROSS_TRIPLE}/pkgconfig:/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_PATH} "")

find_program(EBIKE_QEMU_AARCH64 qemu-aarch64)
if(EBIKE_QEMU_AARCH64)
  # -cpu cortex-a53: the oldest core this build targets (Pi 3), so an instruction it lacks
  # faults under emulation too instead of passing on qemu's default "max" CPU.
  # LD_LIBRARY_PATH: the cross toolchain's libc (libc6-arm64-cross) before a multiarch
  # libc6:arm64 in /lib/aarch64-linux-gnu (pulled in by libsystemd-dev:arm64): the dynamic
  # loader comes from -L, and a libc of another Debian revision beside it hangs pthread_create.
  set(CMAKE_CROSSCOMPILING_EMULATOR ${EBIKE_QEMU_AARCH64} -cpu cortex-a53 -L /usr/${EBIKE_CROSS_TRIPLE}
      -E LD_LIBRARY_PATH=/usr/${EBIKE_CROSS_TRIPLE}/lib)
endif()
