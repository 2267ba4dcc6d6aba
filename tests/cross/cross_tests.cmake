# Issue 7: the unit and equivalence suite cross-built for the Raspberry Pi targets and run under
# qemu-user (docs/cross.md). Included from tests/CMakeLists.txt in the native tree; adds, per
# architecture (aarch64 = Pi OS 64-bit, armhf = Pi OS 32-bit):
#   cross_<arch>_build     configure + build a cross tree (Release, -j2, the test binaries only)
#                          in <build>/cross/<arch> with scripts/cross-test.sh
#   cross_<arch>_<folder>  that folder's gtest binary run under qemu-<arch> -L /usr/<triple>
# On armhf, long and int_fast32_t are 32 bits wide: the Q-format code's portability is tested
# there. Label: cross. Then tests/package/package_tests.cmake (label package).
if(CMAKE_CROSSCOMPILING)
  return()  # the cross tree itself: no cross tests of cross tests
endif()

option(EBIKE_CROSS_TESTS "Add the cross-build tests under qemu-user (label cross) and the package tests" ON)
if(NOT EBIKE_CROSS_TESTS)
  return()
endif()

# The folders run under emulation: every unit and equivalence folder (issue 7). Never the
# daemon, link, plugins and e2e folders: they time real-time loops and peers that emulation
# cannot time (the package test runs the packaged daemon under qemu instead). Measured under
# qemu-aarch64 (docs/cross.md): the simulator-driven folders take 1-50 s each, the whole list
# about 2 minutes per architecture. EBIKE_CROSS_TEST_FOLDERS narrows it for a quick run by hand.
set(EBIKE_CROSS_TEST_FOLDERS "all"
    CACHE STRING "test folders cross-built and run under qemu-user (all: every unit/equivalence folder)")
if(EBIKE_CROSS_TEST_FOLDERS STREQUAL "all")
  set(_cross_wanted fixed float sim laws equivalence scenario conditioning cvt observer)
else()
  set(_cross_wanted ${EBIKE_CROSS_TEST_FOLDERS})
endif()
# Where the cross trees live (a shared root lets several native trees reuse one cross build).
set(EBIKE_CROSS_BUILD_ROOT ${CMAKE_BINARY_DIR}/cross CACHE PATH "root of the cross build trees")
set(EBIKE_CROSS_ARCHES aarch64 armhf CACHE STRING "cross architectures tested under qemu-user")

set(_cross_folders)
foreach(folder IN LISTS _cross_wanted)
  file(GLOB _sources ${CMAKE_CURRENT_LIST_DIR}/../${folder}/*_test.cpp)
  if(_sources)
    list(APPEND _cross_folders ${folder})
  endif()
endforeach()

set(_cross_script ${PROJECT_SOURCE_DIR}/scripts/cross-test.sh)
set(EBIKE_CROSS_READY_ARCHES "")
foreach(arch IN LISTS EBIKE_CROSS_ARCHES)
  if(arch STREQUAL "aarch64")
    set(_triple aarch64-linux-gnu)
    set(_qemu qemu-aarch64)
  elseif(arch STREQUAL "armhf")
    set(_triple arm-linux-gnueabihf)
    set(_qemu qemu-arm)
  else()
    message(FATAL_ERROR "EBIKE_CROSS_ARCHES: unknown architecture ${arch} (aarch64 | armhf)")
  endif()
  find_program(EBIKE_CROSS_CXX_${arch} ${_triple}-g++)
  find_program(EBIKE_CROSS_QEMU_${arch} ${_qemu})
  if(NOT EBIKE_CROSS_CXX_${arch} OR NOT EBIKE_CROSS_QEMU_${arch} OR NOT EXISTS /usr/src/googletest)
    message(WARNING "cross tests for ${arch} not added: need ${_triple}-g++, ${_qemu} and "
                    "/usr/src/googletest (scripts/setup-debian.sh installs them)")
    continue()
  endif()
  list(APPEND EBIKE_CROSS_READY_ARCHES ${arch})
  set(_dir ${EBIKE_CROSS_BUILD_ROOT}/${arch})
  # A folder whose tests use __int128 (an exact host-side reference) cannot build for a 32-bit
  # target, which has no __int128: left out there, with a warning, until it is portable.
  set(_arch_folders)
  foreach(folder IN LISTS _cross_folders)
    if(arch STREQUAL "armhf")
      file(GLOB _files ${CMAKE_CURRENT_LIST_DIR}/../${folder}/*.cpp ${CMAKE_CURRENT_LIST_DIR}/../${folder}/*.hpp)
      set(_uses_int128 FALSE)
      foreach(f IN LISTS _files)
        file(STRINGS ${f} _hits REGEX "__int128")
        if(_hits)
          set(_uses_int128 TRUE)
        endif()
      endforeach()
      if(_uses_int128)
        message(WARNING "cross tests: tests/${folder} uses __int128, which 32-bit ARM lacks: not run on ${arch}")
        continue()
      endif()
    endif()
    list(APPEND _arch_folders ${folder})
  endforeach()

  # The build uses both cores (-j2): PROCESSORS 2 keeps ctest -j2 from running other tests
  # beside it. The lock serialises it with the package build, which shares the tree.
  add_test(NAME cross_${arch}_build COMMAND bash ${_cross_script} ${arch} ${_dir} build ${_arch_folders})
  set_tests_properties(cross_${arch}_build PROPERTIES
    LABELS cross FIXTURES_SETUP cross_${arch} PROCESSORS 2 RESOURCE_LOCK cross_tree_${arch} TIMEOUT 3600)
  foreach(folder IN LISTS _arch_folders)
    add_test(NAME cross_${arch}_${folder} COMMAND bash ${_cross_script} ${arch} ${_dir} run ${folder})
    set_tests_properties(cross_${arch}_${folder} PROPERTIES
      LABELS cross FIXTURES_REQUIRED cross_${arch} TIMEOUT 1800)
  endforeach()
  # The fixed EKF's bits on this target against the native ones (tests/cvt/ekf_digest_test.cpp
  # writes the hashes of whole rides): the cvt folder's run under qemu writes them too.
  if("cvt" IN_LIST _arch_folders)
    set(_digest_dir ${CMAKE_BINARY_DIR}/ekf-digest)
    if(NOT TEST ekf_digest_native)
      # The files of an earlier run go first: a comparison never reads stale hashes.
      add_test(NAME ekf_digest_clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${_digest_dir})
      set_tests_properties(ekf_digest_clean PROPERTIES LABELS cross FIXTURES_SETUP ekf_digest_clean)
      add_test(NAME ekf_digest_native
               COMMAND ${CMAKE_COMMAND} -E env EBIKE_EKF_DIGEST_OUT=${_digest_dir}/native.txt
                       $<TARGET_FILE:ebike_cvt_tests> --gtest_filter=EkfDigestTest.*)
      set_tests_properties(ekf_digest_native PROPERTIES LABELS cross
        FIXTURES_SETUP ekf_digest_native FIXTURES_REQUIRED ekf_digest_clean)
    endif()
    set_tests_properties(cross_${arch}_cvt PROPERTIES
      ENVIRONMENT EBIKE_EKF_DIGEST_OUT=${_digest_dir}/${arch}.txt
      FIXTURES_SETUP ekf_digest_${arch} FIXTURES_REQUIRED "cross_${arch};ekf_digest_clean")
    add_test(NAME cross_${arch}_ekf_digest
             COMMAND diff -u ${_digest_dir}/native.txt ${_digest_dir}/${arch}.txt)
    set_tests_properties(cross_${arch}_ekf_digest PROPERTIES
      LABELS cross FIXTURES_REQUIRED "ekf_digest_native;ekf_digest_${arch}")
  endif()
endforeach()

include(${CMAKE_CURRENT_LIST_DIR}/../package/package_tests.cmake OPTIONAL)
