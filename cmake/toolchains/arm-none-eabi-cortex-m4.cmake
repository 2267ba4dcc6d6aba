# Cortex-M4 (ARMv7E-M: Thumb-2, hardware divide, DSP), bare metal, Debian's gcc-arm-none-eabi.
# Fixed core only: cmake -DEBIKE_CORES_ONLY=ON. The fixed core must not use the FPU even on an
# M4F, so it is built with the soft-float ABI and no FPU: any float operation becomes a libgcc
# helper call that codegen_checks/ rejects.
set(EBIKE_ARM_CPU_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=soft")
include(${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi-common.cmake)
