# Host programs and their libraries: scenario files, the run harness, the simulator program,
# the plugin host, the motor-controller link, the daemon and its control client.
foreach(dir scenario harness simcli pluginhost link control_socket assistd assistctl lmi_design)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
