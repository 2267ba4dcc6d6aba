# Rules override for the bare-metal Arm toolchains (see arm-none-eabi-common.cmake): firmware
# is linked at a fixed address, so targets that ask for POSITION_INDEPENDENT_CODE get none.
set(CMAKE_C_COMPILE_OPTIONS_PIC "")
set(CMAKE_C_COMPILE_OPTIONS_PIE "")
set(CMAKE_CXX_COMPILE_OPTIONS_PIC "")
set(CMAKE_CXX_COMPILE_OPTIONS_PIE "")
