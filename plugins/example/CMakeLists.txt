# An example strategy plugin in plain C99, built OUT OF TREE against the installed SDK:
#   cmake --install <ebike build> --component sdk --prefix /opt/ebike-sdk
#   cmake -S plugins/example -B build-example -DCMAKE_PREFIX_PATH=/opt/ebike-sdk
#   cmake --build build-example
#   ebike-plugin-check build-example/libebike_strategy_gentle_ratio.so
# Not part of the main build (tests/plugins/out_of_tree_test.cpp builds it this way).
cmake_minimum_required(VERSION 3.25)
project(gentle_ratio VERSION 1.0.0 LANGUAGES C)

find_package(ebike_plugin_sdk 1.0 CONFIG REQUIRED)

add_library(gentle_ratio MODULE gentle_ratio.c)
target_link_libraries(gentle_ratio PRIVATE ebike::plugin_sdk)
set_target_properties(gentle_ratio PROPERTIES
  C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
  # Only ebike_plugin_entry (marked EBIKE_PLUGIN_EXPORT in abi.h) is exported.
  C_VISIBILITY_PRESET hidden
  PREFIX "lib" OUTPUT_NAME ebike_strategy_gentle_ratio)
target_compile_options(gentle_ratio PRIVATE
  -Wall -Wextra -Wpedantic -Werror -Wconversion -Wsign-conversion -Wshadow -Wstrict-prototypes
  -Wmissing-prototypes -Wcast-align -Wformat=2)
target_link_options(gentle_ratio PRIVATE -Wl,--no-undefined)

install(TARGETS gentle_ratio LIBRARY DESTINATION lib/ebike/plugins)
