# Shared part of the bare-metal Arm toolchains (Debian's gcc-arm-none-eabi + newlib): included by
# arm-none-eabi-cortex-m0plus.cmake and arm-none-eabi-cortex-m4.cmake after they set
# EBIKE_ARM_CPU_FLAGS. Only the fixed core is built for these targets (configure with
# -DEBIKE_CORES_ONLY=ON): static libraries, no program is linked, so CMake's compiler checks
# build a static library instead of an executable.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_AR arm-none-eabi-ar CACHE FILEPATH "")
set(CMAKE_RANLIB arm-none-eabi-ranlib CACHE FILEPATH "")
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# One section per function so that the linker of a firmware can drop what it does not call. No
# RTTI and no exceptions: a firmware has no unwinder (codegen.<cpu>_required_flags checks every
# compile command for both, codegen.<cpu>_no_exception_runtime every object for the runtime;
# docs/codegen.md "Bare-metal builds: exceptions and RTTI").
set(CMAKE_C_FLAGS_INIT "${EBIKE_ARM_CPU_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT "${EBIKE_ARM_CPU_FLAGS} -ffunction-sections -fdata-sections -fno-rtti -fno-exceptions")

# The fixed core asks for position-independent code (it is also linked into host plugins);
# bare-metal firmware is linked at a fixed address, so PIC would only add GOT indirections
# and distort the size report. The override file empties the PIC flags after GCC sets them.
set(CMAKE_USER_MAKE_RULES_OVERRIDE ${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi-rules.cmake)

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
