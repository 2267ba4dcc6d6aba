# The law interface: header-only, depended on by both cores and the plugins.
add_library(ebike_law_interface INTERFACE)
add_library(ebike::law_interface ALIAS ebike_law_interface)
target_include_directories(ebike_law_interface INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_compile_features(ebike_law_interface INTERFACE cxx_std_20)
