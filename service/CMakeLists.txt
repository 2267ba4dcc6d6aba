# Host programs and their libraries: scenario files, the run harness, the simulator program;
# later assistd.
add_subdirectory(scenario)
add_subdirectory(harness)
add_subdirectory(simcli)
