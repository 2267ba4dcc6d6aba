# Runs CHECK (check_objects.sh) with NM over every object file below DIR.
file(GLOB_RECURSE objects "${DIR}/*.o")
if(NOT objects)
  message(FATAL_ERROR "no object files below ${DIR}: build the target first")
endif()
execute_process(COMMAND ${CHECK} ${NM} ${objects} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "object check failed (${rc})")
endif()
