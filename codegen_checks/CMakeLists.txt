# Checks on what the compiler generates for production targets, run by ctest (label codegen).
# Each check has a companion that feeds it a deliberately bad input (an object with a float
# operation, a heap call, a VLA, recursion, a stale generated file, ...) and must see it fail
# for the right reason (expect_fail.sh) or, for a compiler that must refuse, WILL_FAIL.
# Every check and its guarantee: docs/codegen.md.
if(NOT EBIKE_BUILD_TESTS)
  return()
endif()
find_program(EBIKE_AARCH64_CXX aarch64-linux-gnu-g++)
find_program(EBIKE_AARCH64_NM aarch64-linux-gnu-nm)
find_program(EBIKE_AARCH64_SIZE aarch64-linux-gnu-size)
find_program(EBIKE_ARM_EABI_CXX arm-none-eabi-g++)
find_program(EBIKE_ARM_EABI_NM arm-none-eabi-nm)
find_program(EBIKE_ARM_EABI_SIZE arm-none-eabi-size)

set(here ${CMAKE_CURRENT_SOURCE_DIR})
set(out ${CMAKE_CURRENT_BINARY_DIR})
set(check ${here}/check_objects.sh)
set(expect_fail ${here}/expect_fail.sh)
set(budgets ${here}/budgets.txt)
set(heap_re "(malloc|calloc|realloc|free|_Zn[wa][mj].*|_Zd[la]Pv.*)")

function(ebike_codegen_test name)
  add_test(NAME codegen.${name} COMMAND ${ARGN})
  set_tests_properties(codegen.${name} PROPERTIES LABELS codegen)
endfunction()

# --- Host objects -------------------------------------------------------------------------------
# The fixed core's host objects: no heap, no libm, no soft float.
ebike_codegen_test(host_core_fixed_objects
  ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DCHECK=${check} -DDIR=${CMAKE_BINARY_DIR}/core_fixed
  -P ${here}/check_dir.cmake)
# The float core's control-path objects (everything but the simulator and the ride metrics):
# no heap. They may use libm.
ebike_codegen_test(host_core_float_no_heap
  ${here}/heap_check.sh ${CMAKE_NM} ${CMAKE_BINARY_DIR}/core_float "(sim_|eval_)")
ebike_codegen_test(bad_heap_object_rejected_heap_only
  ${expect_fail} --compile ${CMAKE_CXX_COMPILER} ${here}/bad/heap_call.cpp ${out}/bad_heap_only.o -O0 ::
  "_Znw" -- ${check} --heap-only ${CMAKE_NM} ${out}/bad_heap_only.o)

foreach(bad heap_call libm_call)
  set(obj ${out}/bad_${bad}.o)
  ebike_codegen_test(bad_${bad}_object_rejected
    ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER} -DNM=${CMAKE_NM} -DCHECK=${check}
    -DSRC=${here}/bad/${bad}.cpp -DOBJ=${obj} -P ${here}/expect_rejected.cmake)
endforeach()

# The built-in plugins' fixed paths are split out of their host halves: no host object of a
# built-in plugin defines reset_q / step_q (reset_cvt_q / step_cvt_q) of a fixed instance, every
# fixed-path object defines one (the objects the aarch64 check below compiles are the ones the
# modules run). Companion: a host half that defines its fixed step itself.
if(TARGET ebike_builtin_plugins)
  ebike_codegen_test(host_plugin_fixed_split
    ${here}/split_check.sh ${CMAKE_NM} --host ${CMAKE_BINARY_DIR}/plugins/builtin/CMakeFiles
    --fixed ${CMAKE_BINARY_DIR}/plugins/builtin/fixed)
endif()
ebike_codegen_test(bad_fixed_path_in_host_half_rejected
  ${expect_fail} --compile ${CMAKE_CXX_COMPILER} ${here}/bad/fixed_path_in_host_tu.cpp
  ${out}/bad_fixed_path_in_host_tu.o -std=c++20 -O0 -I${PROJECT_SOURCE_DIR}/plugins/sdk/include ::
  "defines a fixed-path function" --
  ${here}/split_check.sh ${CMAKE_NM} --host ${out}/bad_fixed_path_in_host_tu.o)

# --- The daemon's tick: its call graph, with the cores it calls ----------------------------------
# ControlLoop::tick and every function it reaches directly (control_loop.cpp + the limiter and
# conditioning sources of both cores, and for the CVT drivetrain the estimator and the CVT
# limiter, recompiled at -O2 with -fcallgraph-info; the laws are
# reached only through the strategy plugin's virtual calls): no heap reachable, static frames,
# no recursion, every project function it calls compiled in (--must-define); the deepest chain
# (a lower bound: the plugin and the backend are virtual calls) within the "host-tick" budget.
if(TARGET ebike_assistd_core)
  ebike_codegen_test(assistd_tick_callgraph
    ${here}/host_callgraph.sh ${CMAKE_BINARY_DIR}/compile_commands.json ${out}/tick-callgraph
    --open --must-define "^_ZN5ebike" --forbid ${heap_re} --budget-of host-tick ${budgets}
    --entry "ebike::assistd::ControlLoop::tick\\("
    -- "/service/assistd/src/control_loop\\.cpp$"
       "/core_(float|fixed)/src/(safety_limiter|conditioning_[a-z_]+|numerics|cvt_limiter|cvt_ekf|cvt_ekf_simd)\\.cpp$")
  set_tests_properties(codegen.assistd_tick_callgraph PROPERTIES TIMEOUT 600)
endif()
# Companion: a step that allocates is rejected even in --open mode.
ebike_codegen_test(bad_heap_in_tick_rejected
  ${expect_fail} --compile ${CMAKE_CXX_COMPILER} ${here}/bad/heap_in_step.cpp ${out}/host_heap_in_step.o
  -O2 -fcallgraph-info=su :: "forbidden callee _Zn" --
  ${here}/stack_check.sh --open --forbid ${heap_re} --entry "ebike::fixed::Bad::step\\("
  ${out}/host_heap_in_step.ci)

# Companion: a project callee whose source is missing from the graph is rejected.
ebike_codegen_test(bad_missing_source_rejected
  ${expect_fail} --compile ${CMAKE_CXX_COMPILER} ${here}/bad/calls_elsewhere.cpp ${out}/host_calls_elsewhere.o
  -O2 -fcallgraph-info=su :: "is not defined in the files" --
  ${here}/stack_check.sh --open --must-define "^_ZN5ebike" --entry "ebike::fixed::Bad::step\\("
  ${out}/host_calls_elsewhere.ci)

# --- No value-changing float optimisation --------------------------------------------------------
ebike_codegen_test(no_fast_math ${here}/flags_check.sh ${CMAKE_BINARY_DIR}/compile_commands.json)
ebike_codegen_test(bad_fast_math_rejected
  ${expect_fail} "-ffast-math" -- ${here}/flags_check.sh ${here}/fixtures/compile_commands_fast_math.json)

# --- Generated code is regenerated and diffed ----------------------------------------------------
ebike_codegen_test(generated_up_to_date
  ${here}/gen_check.sh ${here}/generated.list ${PROJECT_SOURCE_DIR} ${out}/generated-check)
ebike_codegen_test(generated_fresh_fixture_accepted
  ${here}/gen_check.sh ${here}/fixtures/generated_fresh.list ${PROJECT_SOURCE_DIR} ${out}/generated-fresh)
ebike_codegen_test(bad_generated_stale_rejected
  ${expect_fail} "squares_stale.txt is stale" --
  ${here}/gen_check.sh ${here}/fixtures/generated_stale.list ${PROJECT_SOURCE_DIR} ${out}/generated-stale)

# --- aarch64, -mgeneral-regs-only ----------------------------------------------------------------
if(EBIKE_AARCH64_CXX AND EBIKE_AARCH64_NM)
  set(a64 ${CMAKE_BINARY_DIR}/codegen-aarch64)
  ebike_codegen_test(aarch64_general_regs_only ${here}/cross_check.sh ${PROJECT_SOURCE_DIR} ${a64})
  set_tests_properties(codegen.aarch64_general_regs_only PROPERTIES TIMEOUT 900 FIXTURES_SETUP codegen_a64)
  ebike_codegen_test(aarch64_no_fast_math ${here}/flags_check.sh ${a64}/compile_commands.json)
  set_tests_properties(codegen.aarch64_no_fast_math PROPERTIES FIXTURES_REQUIRED codegen_a64)
  if(EBIKE_AARCH64_SIZE)
    ebike_codegen_test(aarch64_size
      ${here}/size_check.sh ${EBIKE_AARCH64_SIZE} ${a64}/core_fixed/libebike_core_fixed.a aarch64 ${budgets})
    ebike_codegen_test(bad_aarch64_size_over_budget_rejected
      ${expect_fail} "FAIL text [0-9]+ > budget 1024" -- ${here}/size_check.sh ${EBIKE_AARCH64_SIZE}
      ${a64}/core_fixed/libebike_core_fixed.a aarch64 ${here}/fixtures/budgets_tiny.txt)
    set_tests_properties(codegen.aarch64_size codegen.bad_aarch64_size_over_budget_rejected
                         PROPERTIES FIXTURES_REQUIRED codegen_a64)
  endif()

  # The built-in plugins' fixed paths (plugins/builtin/fixed: reset_q / step_q of every law's
  # fixed instance and of cvt_cadence's), built in the same cores-only tree with
  # -mgeneral-regs-only (after the core: same tree, FIXTURES_REQUIRED orders them), one object
  # each, none referencing the heap, a soft-float helper or libm.
  list(LENGTH EBIKE_BUILTIN_FIXED_PATH_TARGETS fixed_path_count)
  ebike_codegen_test(aarch64_plugin_fixed_paths ${here}/cross_check.sh ${PROJECT_SOURCE_DIR} ${a64}
    ebike_builtin_fixed_paths plugins/builtin/fixed ${fixed_path_count})
  set_tests_properties(codegen.aarch64_plugin_fixed_paths PROPERTIES TIMEOUT 900
                       FIXTURES_REQUIRED codegen_a64)
  # Companion: a plugin fixed path with a double operation in its step_q, compiled with the
  # fixed paths' own compile command of that tree, must not compile.
  ebike_codegen_test(bad_plugin_fixed_double_rejected
    ${expect_fail} "incompatible with the use of floating-point types" --
    ${here}/fixed_tu_check.sh ${EBIKE_AARCH64_NM} ${a64}/compile_commands.json
    "/plugins/builtin/fixed/law_plugin_fixed\\.cpp" ${here}/bad/plugin_fixed_double.cpp
    ${out}/bad_plugin_fixed_double.o)
  # ... and the same compile command accepts a good fixed path (cvt_cadence's, compiled as
  # the laws' one is): the companion fails for the double, not for a broken command.
  ebike_codegen_test(plugin_fixed_tu_check_accepts_good
    ${here}/fixed_tu_check.sh ${EBIKE_AARCH64_NM} ${a64}/compile_commands.json
    "/plugins/builtin/fixed/law_plugin_fixed\\.cpp"
    ${PROJECT_SOURCE_DIR}/plugins/builtin/fixed/cvt_cadence_fixed.cpp ${out}/good_plugin_fixed.o)
  set_tests_properties(codegen.bad_plugin_fixed_double_rejected
                       codegen.plugin_fixed_tu_check_accepts_good PROPERTIES FIXTURES_REQUIRED codegen_a64)

  # Companions: each bad object must make a check fail.
  ebike_codegen_test(bad_float_rejected_by_general_regs_only
    ${EBIKE_AARCH64_CXX} -mgeneral-regs-only -O2 -c ${here}/bad/general_regs_float.cpp -o ${out}/bad_float_a64.o)
  set_tests_properties(codegen.bad_float_rejected_by_general_regs_only PROPERTIES WILL_FAIL TRUE)
  ebike_codegen_test(bad_soft_float_object_rejected
    ${CMAKE_COMMAND} -DCXX=${EBIKE_AARCH64_CXX} -DNM=${EBIKE_AARCH64_NM} -DCHECK=${check}
    -DSRC=${here}/bad/soft_float.cpp -DOBJ=${out}/bad_soft_float.o -P ${here}/expect_rejected.cmake)
else()
  message(WARNING "codegen_checks: aarch64-linux-gnu-g++ not found, aarch64 checks skipped "
                  "(scripts/setup-debian.sh installs it)")
endif()

# --- Cortex-M0+ and Cortex-M4, bare metal (core_fixed only) --------------------------------------
# For each: a cross build with stack usage and call graph output (fixture), then the closed-world
# object check (only integer helpers outside the core), the stack bound of the control-path
# entries, the size report against budgets.txt, and the compile flags.
set(entries
  "ebike::codegen::tick\\("
  "ebike::fixed::ConditioningStage::step\\("
  "ebike::law::AssistCommand<ebike::fixed::Numerics> ebike::fixed::[A-Za-z]+::step\\("
  "ebike::fixed::SafetyLimiter::step\\("
  "ebike::fixed::cvt::[A-Za-z]+::step\\(")
# The flags every bare-metal compile of the core must carry (cmake/toolchains/
# arm-none-eabi-common.cmake; docs/codegen.md, "Bare-metal builds: exceptions and RTTI").
set(mcu_required_flags -fno-rtti -fno-exceptions)
if(EBIKE_ARM_EABI_CXX AND EBIKE_ARM_EABI_NM AND EBIKE_ARM_EABI_SIZE)
  foreach(cpu cortex-m0plus cortex-m4)
    set(dir ${CMAKE_BINARY_DIR}/codegen-${cpu})
    ebike_codegen_test(${cpu}_build ${here}/mcu_build.sh ${PROJECT_SOURCE_DIR} ${dir}
      ${PROJECT_SOURCE_DIR}/cmake/toolchains/arm-none-eabi-${cpu}.cmake)
    set_tests_properties(codegen.${cpu}_build PROPERTIES TIMEOUT 900 FIXTURES_SETUP codegen_${cpu})
    ebike_codegen_test(${cpu}_objects
      ${here}/extern_check.sh ${EBIKE_ARM_EABI_NM} ${here}/arm_allowed_externals.txt ${dir}/core_fixed)
    ebike_codegen_test(${cpu}_stack ${here}/mcu_stack.sh ${dir} ${cpu} ${budgets} ${entries})
    ebike_codegen_test(${cpu}_size
      ${here}/size_check.sh ${EBIKE_ARM_EABI_SIZE} ${dir}/core_fixed/libebike_core_fixed.a ${cpu} ${budgets})
    ebike_codegen_test(${cpu}_no_fast_math ${here}/flags_check.sh ${dir}/compile_commands.json)
    # A firmware has no unwinder and no use for typeinfo: every compile of the core carries
    # ${mcu_required_flags}, and no object (the core's, the tick's) references the exception
    # runtime, the unwinder or typeinfo.
    ebike_codegen_test(${cpu}_required_flags ${here}/required_flags_check.sh
      ${dir}/compile_commands.json "/core_fixed/src/[^ ]+\\.cpp" ${mcu_required_flags})
    ebike_codegen_test(${cpu}_no_exception_runtime ${here}/exception_runtime_check.sh
      ${EBIKE_ARM_EABI_NM} ${dir}/core_fixed ${dir}/codegen_tick)
    set_tests_properties(codegen.${cpu}_objects codegen.${cpu}_stack codegen.${cpu}_size
                         codegen.${cpu}_no_fast_math codegen.${cpu}_required_flags
                         codegen.${cpu}_no_exception_runtime
                         PROPERTIES FIXTURES_REQUIRED codegen_${cpu})
  endforeach()

  # Companions, Cortex-M0+ (the scripts are the same for the M4).
  set(m0 ${CMAKE_BINARY_DIR}/codegen-cortex-m0plus)
  set(m0_flags -mcpu=cortex-m0plus -mthumb -mfloat-abi=soft -O2)
  set(su_flags -fstack-usage -fcallgraph-info=su)
  ebike_codegen_test(bad_vla_rejected
    ${expect_fail} "variable length array" -- ${EBIKE_ARM_EABI_CXX} ${m0_flags} -Werror=vla
    -c ${here}/bad/vla.cpp -o ${out}/bad_vla.o)
  ebike_codegen_test(bad_m0plus_float_op_rejected
    ${expect_fail} --compile ${EBIKE_ARM_EABI_CXX} ${here}/bad/float_op.cpp ${out}/bad_m0_float.o ${m0_flags} ::
    "__aeabi_fmul" -- ${here}/extern_check.sh ${EBIKE_ARM_EABI_NM} ${here}/arm_allowed_externals.txt
    ${out}/bad_m0_float.o)
  # Companions of the flags and exception-runtime checks: compile commands without the flags
  # (fixtures/compile_commands_mcu_no_flags.json), an object that throws.
  ebike_codegen_test(bad_mcu_flags_rejected
    ${expect_fail} "lack -fno-rtti" -- ${here}/required_flags_check.sh
    ${here}/fixtures/compile_commands_mcu_no_flags.json "/core_fixed/src/[^ ]+\\.cpp" -fno-rtti -fno-exceptions)
  ebike_codegen_test(bad_m0plus_exception_runtime_rejected
    ${expect_fail} --compile ${EBIKE_ARM_EABI_CXX} ${here}/bad/exception.cpp ${out}/bad_m0_throw_eh.o ${m0_flags} ::
    "references the exception runtime.*|__cxa_throw" -- ${here}/exception_runtime_check.sh ${EBIKE_ARM_EABI_NM}
    ${out}/bad_m0_throw_eh.o)
  ebike_codegen_test(bad_m0plus_exception_rejected
    ${expect_fail} --compile ${EBIKE_ARM_EABI_CXX} ${here}/bad/exception.cpp ${out}/bad_m0_throw.o ${m0_flags} ::
    "FAIL references outside" -- ${here}/extern_check.sh ${EBIKE_ARM_EABI_NM}
    ${here}/arm_allowed_externals.txt ${out}/bad_m0_throw.o)
  foreach(pair "recursion|FAIL recursion" "dynamic_stack|FAIL non-static frame"
               "big_stack|FAIL stack budget exceeded" "indirect_call|indirect call from"
               "heap_in_step|forbidden callee _Zn")
    string(REPLACE "|" ";" pair "${pair}")
    list(GET pair 0 bad)
    list(GET pair 1 why)
    ebike_codegen_test(bad_${bad}_rejected
      ${expect_fail} --compile ${EBIKE_ARM_EABI_CXX} ${here}/bad/${bad}.cpp ${out}/bad_m0_${bad}.o
      ${m0_flags} ${su_flags} :: "${why}" --
      ${here}/stack_check.sh --whole --budget-of cortex-m0plus ${budgets} --forbid ${heap_re}
      --entry "ebike::fixed::Bad::step\\(" ${out}/bad_m0_${bad}.ci)
  endforeach()
  ebike_codegen_test(bad_m0plus_size_over_budget_rejected
    ${expect_fail} "FAIL text [0-9]+ > budget 1024" -- ${here}/size_check.sh ${EBIKE_ARM_EABI_SIZE}
    ${m0}/core_fixed/libebike_core_fixed.a cortex-m0plus ${here}/fixtures/budgets_tiny.txt)
  ebike_codegen_test(bad_m0plus_stack_over_budget_rejected
    ${expect_fail} "FAIL stack budget exceeded: [0-9]+ > 64" --
    ${here}/mcu_stack.sh ${m0} cortex-m0plus ${here}/fixtures/budgets_tiny.txt ${entries})
  set_tests_properties(codegen.bad_m0plus_size_over_budget_rejected
                       codegen.bad_m0plus_stack_over_budget_rejected
                       PROPERTIES FIXTURES_REQUIRED codegen_cortex-m0plus)
else()
  message(WARNING "codegen_checks: arm-none-eabi-g++ not found, Cortex-M checks skipped "
                  "(scripts/setup-debian.sh installs it)")
endif()
