# Cortex-M0+ (ARMv6-M: Thumb-1, no FPU, no divide instruction), bare metal, Debian's
# gcc-arm-none-eabi. Fixed core only: cmake -DEBIKE_CORES_ONLY=ON. Every float or double
# operation would become a call to a libgcc soft-float helper (__aeabi_fmul, __aeabi_dadd, ...),
# which codegen_checks/ rejects; integer division becomes __aeabi_idiv / __aeabi_uldivmod.
set(EBIKE_ARM_CPU_FLAGS "-mcpu=cortex-m0plus -mthumb -mfloat-abi=soft")
include(${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi-common.cmake)
