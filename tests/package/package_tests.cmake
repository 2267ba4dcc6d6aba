# Issue 7: the Debian packages (cmake/Packaging.cmake), built for each cross architecture whose
# tools tests/cross/cross_tests.cmake found, and checked (label package; docs/cross.md):
#   package_<arch>_build          scripts/cross-test.sh <arch> <dir> package (the cross tree of
#                                 the cross tests: the cores are compiled once per architecture)
#   package_<arch>_contents       inspect_package.sh: files, conffiles, maintainer scripts,
#                                 architecture, Depends against the binaries' ELF dependencies
#   package_<arch>_rejects_bad    the same inspection fed deliberately broken copies of the
#                                 package (each must be rejected)
#   package_<arch>_daemon         run_packaged_daemon.sh: the unpacked package's assistd under
#                                 qemu against the sim backend: status, strategy swap, shutdown
set(_pkg_dir ${CMAKE_CURRENT_LIST_DIR})
foreach(arch IN LISTS EBIKE_CROSS_READY_ARCHES)
  set(_dir ${EBIKE_CROSS_BUILD_ROOT}/${arch})
  add_test(NAME package_${arch}_build COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/cross-test.sh ${arch} ${_dir} package)
  set_tests_properties(package_${arch}_build PROPERTIES
    LABELS package FIXTURES_SETUP package_${arch} PROCESSORS 2 RESOURCE_LOCK cross_tree_${arch} TIMEOUT 3600)
  add_test(NAME package_${arch}_contents
    COMMAND bash ${_pkg_dir}/inspect_package.sh ${arch} ${_dir}/packages ${PROJECT_SOURCE_DIR})
  add_test(NAME package_${arch}_rejects_bad
    COMMAND bash ${_pkg_dir}/inspect_rejects_bad.sh ${arch} ${_dir}/packages ${PROJECT_SOURCE_DIR})
  add_test(NAME package_${arch}_daemon
    COMMAND bash ${_pkg_dir}/run_packaged_daemon.sh ${arch} ${_dir}/packages)
  set_tests_properties(package_${arch}_contents package_${arch}_rejects_bad package_${arch}_daemon
    PROPERTIES LABELS package FIXTURES_REQUIRED package_${arch} TIMEOUT 300)
  # The daemon runs a 1 kHz loop: not beside the CPU-heavy tests (as the native e2e tests).
  set_tests_properties(package_${arch}_daemon PROPERTIES RUN_SERIAL TRUE)
endforeach()
