cmake_minimum_required(VERSION 3.25)
project(ebike_assist VERSION 0.1.0 LANGUAGES CXX C)

option(EBIKE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(EBIKE_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(EBIKE_BUILD_TOOLS "Build the host programs (simulator, daemon)" ON)
option(EBIKE_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(EBIKE_FIXED_POINT "Production numerics: the daemon and simulator default to the Q-format core" OFF)
option(EBIKE_CORES_ONLY "Build only the law interface and the fixed-point core (cross builds, codegen checks)" OFF)
# The fixed EKF's exact ZOH costs ~2 KB of code, over the Cortex-M0+ and aarch64 size budgets
# (codegen_checks/budgets.txt): on by default where nothing is budgeted (a native build: the
# test suite then runs it), off in the cross builds (the codegen checks, the Pi package).
if(CMAKE_CROSSCOMPILING)
  set(ebike_fixed_zoh_default OFF)
else()
  set(ebike_fixed_zoh_default ON)
endif()
option(EBIKE_FIXED_CVT_ZOH "Fixed-point CVT EKF: the exact ZOH (matrix exponential; docs/cvt-estimator.md)" ${ebike_fixed_zoh_default})
option(EBIKE_GENERAL_REGS_ONLY "aarch64: compile with -mgeneral-regs-only (any float use is a compile error)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(EbikeWarnings)

if(EBIKE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

if(EBIKE_GENERAL_REGS_ONLY)
  add_compile_options(-mgeneral-regs-only)
endif()

add_subdirectory(plugins/interface)
add_subdirectory(core_fixed)
if(EBIKE_CORES_ONLY)
  # The built-in plugins' fixed paths (no floating point) for the aarch64 codegen check; the
  # full build adds them from plugins/builtin/.
  add_subdirectory(plugins/builtin/fixed)
endif()

if(NOT EBIKE_CORES_ONLY)
  add_subdirectory(core_float)
  add_subdirectory(plugins)
  add_subdirectory(service)
  if(EBIKE_BUILD_TESTS)
    enable_testing()
  endif()
  add_subdirectory(codegen_checks)
  if(EBIKE_BUILD_TESTS)
    add_subdirectory(tests)
  endif()
endif()

# Debian packages (cpack -G DEB; scripts/package.sh).
include(Packaging)
