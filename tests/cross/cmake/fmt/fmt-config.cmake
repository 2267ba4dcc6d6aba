# Cross builds only (docs/cross.md): fmt as a header-only library. Debian's libfmt-dev ships
# the implementation headers (fmt/format-inl.h), so FMT_HEADER_ONLY compiles the same fmt 9
# into the program instead of linking libfmt.so, which exists only for the host architecture
# unless libfmt-dev:<arch> is installed. The headers are the host package's (/usr/include is
# on the cross compiler's search path); they are architecture-independent.
if(NOT EXISTS /usr/include/fmt/format-inl.h)
  set(fmt_FOUND FALSE)
  set(fmt_NOT_FOUND_MESSAGE "fmt headers missing: install libfmt-dev")
  return()
endif()
set(fmt_VERSION 9.1.0)
if(NOT TARGET fmt::fmt)
  add_library(fmt::fmt INTERFACE IMPORTED)
  set_target_properties(fmt::fmt PROPERTIES INTERFACE_COMPILE_DEFINITIONS FMT_HEADER_ONLY=1)
endif()
if(NOT TARGET fmt::fmt-header-only)
  add_library(fmt::fmt-header-only ALIAS fmt::fmt)
endif()
