# Extra wiring of ebike_e2e_tests, included from tests/CMakeLists.txt after the daemon's: the
# end-to-end tests run the real programs (assistd, and ebike-link-peer for one link test; the other
# serves the simulated motor controller in-process) and load the built-in plugins, the
# misbehaving test plugins of tests/daemon and the bad plugins of tests/plugins. Those targets are
# defined by the other folders' .cmake files; each is used only when it exists, and the test that
# needs a missing one skips with a message.
if(NOT TARGET ebike_e2e_tests)
  return()
endif()
if(NOT TARGET assistd)
  message(WARNING "ebike_e2e_tests: no assistd target, the end-to-end tests will all skip")
  return()
endif()

target_compile_definitions(ebike_e2e_tests PRIVATE
  EBIKE_ASSISTD_PATH="$<TARGET_FILE:assistd>"
  EBIKE_BUILTIN_PLUGIN_DIR="${CMAKE_BINARY_DIR}/plugins"
  EBIKE_DAEMON_TEST_PLUGIN_DIR="${CMAKE_BINARY_DIR}/tests/daemon_plugins"
  EBIKE_BAD_PLUGIN_DIR="${CMAKE_BINARY_DIR}/tests/bad_plugins")
add_dependencies(ebike_e2e_tests assistd)

foreach(dependency ebike_builtin_plugins
    ebike_test_strategy_slow ebike_test_strategy_misbehave
    ebike_test_plugin_abi_major2 ebike_test_plugin_oversized ebike_test_plugin_missing_symbol
    ebike_test_plugin_undersized ebike_test_plugin_no_step_q ebike_test_plugin_good_ratio)
  if(TARGET ${dependency})
    add_dependencies(ebike_e2e_tests ${dependency})
  endif()
endforeach()
# The CVT test drives the daemon with the real assistctl program.
if(TARGET assistctl)
  target_compile_definitions(ebike_e2e_tests PRIVATE EBIKE_ASSISTCTL_PATH="$<TARGET_FILE:assistctl>")
  add_dependencies(ebike_e2e_tests assistctl)
endif()
if(TARGET ebike-link-peer)
  target_compile_definitions(ebike_e2e_tests PRIVATE EBIKE_LINK_PEER_PATH="$<TARGET_FILE:ebike-link-peer>")
  add_dependencies(ebike_e2e_tests ebike-link-peer)
endif()

# Every program answers --help (exit 0, a usage on stdout) and refuses an unknown option (a
# non-zero exit and a message on stderr), each within 10 s: a program that took --help as an
# argument would start serving instead (ebike-link-peer did, until it used CLI11).
foreach(program assistd assistctl ebike-sim ebike-lmi-design ebike-link-peer ebike-plugin-check)
  if(NOT TARGET ${program})
    continue()
  endif()
  add_test(NAME program_help_${program}
    COMMAND sh -c [=[
out=$(timeout 10 "$1" --help 2>&1) || { echo "$1 --help: exit $?"; printf '%s\n' "$out"; exit 1; }
printf '%s\n' "$out" | grep -qi -e 'usage' -e 'options' || { echo "$1 --help: no usage text"; printf '%s\n' "$out"; exit 1; }
err=$(timeout 10 "$1" --no-such-option-xyz 2>&1 >/dev/null)
rc=$?
if [ "$rc" -eq 0 ] || [ "$rc" -eq 124 ]; then echo "$1 --no-such-option-xyz: exit $rc (0 = accepted, 124 = still running)"; exit 1; fi
[ -n "$err" ] || { echo "$1 --no-such-option-xyz: exit $rc but nothing on stderr"; exit 1; }
echo "$1: --help exit 0; unknown option exit $rc: $err"
]=] sh "$<TARGET_FILE:${program}>")
  set_tests_properties(program_help_${program} PROPERTIES LABELS e2e TIMEOUT 60)
endforeach()

# `systemd-analyze verify` of the shipped unit (where the tool exists): any diagnostic fails the
# test except the one about the ExecStart binary, which is only there once installed
# (/usr/sbin/assistd). The unit's keys are also checked by AssistdUnitFileTest (gtest).
find_program(EBIKE_SYSTEMD_ANALYZE systemd-analyze)
if(EBIKE_SYSTEMD_ANALYZE)
  add_test(NAME assistd_unit_systemd_analyze_verify
    COMMAND sh -c [=[
out=$("$1" verify "$2" 2>&1)
printf '%s\n' "$out"
rest=$(printf '%s\n' "$out" | grep -v -e '^$' -e '^assistd\.service: Command /usr/sbin/assistd is not executable: No such file or directory$')
if [ -n "$rest" ]; then echo "systemd-analyze verify: unexpected diagnostics:"; printf '%s\n' "$rest"; exit 1; fi
echo "systemd-analyze verify: clean (apart from the not yet installed ExecStart binary)"
]=] sh "${EBIKE_SYSTEMD_ANALYZE}" "${PROJECT_SOURCE_DIR}/service/systemd/assistd.service")
  set_tests_properties(assistd_unit_systemd_analyze_verify PROPERTIES LABELS e2e TIMEOUT 60)
else()
  message(STATUS "ebike_e2e_tests: systemd-analyze not found, assistd_unit_systemd_analyze_verify not added")
endif()
