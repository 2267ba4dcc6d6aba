# One warnings module for every target of the project: ebike_apply_warnings(<target>).
# Warnings are errors. No value-changing float optimisation is ever enabled here.
function(ebike_apply_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Werror
    -Wconversion -Wsign-conversion -Wdouble-promotion -Wshadow -Wold-style-cast
    -Wnon-virtual-dtor -Woverloaded-virtual -Wcast-align -Wnull-dereference
    -Wimplicit-fallthrough -Wformat=2)
endfunction()
