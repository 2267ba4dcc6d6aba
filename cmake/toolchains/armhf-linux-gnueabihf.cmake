# Raspberry Pi OS 32-bit / Debian armhf on a Pi 2 v1.1, 3, 4 or 400 (Cortex-A7/A53/A72 in
# AArch32 state) with Debian's cross compiler g++-arm-linux-gnueabihf. docs/cross.md.
#
# Code generation: -march=armv7-a+neon-vfpv4 -mfloat-abi=hard -mthumb. Every Pi from the Pi 2 on
# has VFPv4 with 32 double registers and NEON (the compiler's Debian default, armv7-a+fp, is
# VFPv3-D16 and leaves half the FPU unused). Not for the Pi 1 / Zero / Zero W (ARMv6, no NEON):
# binaries built here stop with SIGILL there. Raspberry Pi OS 32-bit userland is ARMv6 +
# VFPv2, but its libc and libstdc++ have the same ABI (EABI, hard-float, VFP argument passing),
# so these binaries link against Debian's armhf libraries here and run on Pi OS there.
# Here long and int_fast32_t are 32 bits wide: the Q-format code's 64-bit intermediates must not
# rely on long (the cross tests exercise exactly that).
#
# Libraries, pkg-config and the qemu emulator for tests: as in aarch64-linux-gnu.cmake.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR armv7l)
set(EBIKE_CROSS_TRIPLE arm-linux-gnueabihf)
set(CMAKE_C_COMPILER ${EBIKE_CROSS_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${EBIKE_CROSS_TRIPLE}-g++)

set(EBIKE_ARMHF_ARCH_FLAGS "-march=armv7-a+neon-vfpv4 -mfloat-abi=hard -mthumb")
set(CMAKE_C_FLAGS_INIT "${EBIKE_ARMHF_ARCH_FLAGS}")
set(CMAKE_CXX_FLAGS_INIT "${EBIKE_ARMHF_ARCH_FLAGS}")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)

set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/${EBIKE_CROSS_TRIPLE}/pkgconfig:/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_PATH} "")

find_program(EBIKE_QEMU_ARM qemu-arm)
if(EBIKE_QEMU_ARM)
  # -cpu cortex-a7: the oldest core this build targets (Pi 2), so an instruction it lacks
  # faults under emulation too instead of passing on qemu's default "max" CPU.
  # LD_LIBRARY_PATH: the cross libc before a multiarch libc6:armhf (aarch64-linux-gnu.cmake).
  set(CMAKE_CROSSCOMPILING_EMULATOR ${EBIKE_QEMU_ARM} -cpu cortex-a7 -L /usr/${EBIKE_CROSS_TRIPLE}
      -E LD_LIBRARY_PATH=/usr/${EBIKE_CROSS_TRIPLE}/lib)
endif()
