# Cross builds only (docs/cross.md): toml++ as the header-only library it is upstream. Debian's
# libtomlplusplus-dev ships every implementation header (toml++/impl/*.inl) beside a host-only
# libtomlplusplus.so; TOML_HEADER_ONLY=1 compiles the same toml++ 3.3 into the program.
if(NOT EXISTS /usr/include/toml++/toml.h)
  set(tomlplusplus_FOUND FALSE)
  set(tomlplusplus_NOT_FOUND_MESSAGE "toml++ headers missing: install libtomlplusplus-dev")
  return()
endif()
set(tomlplusplus_VERSION 3.3.0)
if(NOT TARGET tomlplusplus::tomlplusplus)
  add_library(tomlplusplus::tomlplusplus INTERFACE IMPORTED)
  set_target_properties(tomlplusplus::tomlplusplus PROPERTIES
    INTERFACE_COMPILE_DEFINITIONS TOML_HEADER_ONLY=1)
endif()
