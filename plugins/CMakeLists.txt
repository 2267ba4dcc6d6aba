# Strategy plugins. interface/ (the C++ law interface) is added from the top level; here:
# sdk/ (the C ABI header, installed with a CMake package), builtin/ (every law of the cores as
# a plugin), example/ (a plain-C plugin built out of tree by a test), checker/ (ebike-plugin-check).
foreach(dir sdk builtin checker)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
