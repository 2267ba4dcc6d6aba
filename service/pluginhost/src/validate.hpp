// Checks of a plugin before any of its code but the entry function runs: the file's path and
// permissions, and every field of the descriptor. Internal to ebike_pluginhost.
//
// Conventions: each check returns an empty string when it passes, otherwise one message that
// names what was expected and what was found ("ABI major 2, expected 1"), without the file
// name (the caller prefixes it).
#pragma once

#include <filesystem>
#include <string>

#include "ebike/plugin/abi.h"
#include "ebike/pluginhost/plugin_host.hpp"

namespace ebike::pluginhost::detail {

// The fields ABI 1.0 defines: everything up to and including step_q.
inline constexpr std::size_t kMinDescriptorSize = EBIKE_PLUGIN_DESCRIPTOR_SIZE_1_0;
// The fields ABI 1.1 defines (drivetrain and the CVT callbacks): our whole descriptor.
inline constexpr std::size_t kDescriptorSize11 = sizeof(ebike_plugin_descriptor);
// Longest name/version accepted (and the bound of every string scan of plugin memory).
inline constexpr std::size_t kMaxNameLength = 64;
inline constexpr std::size_t kMaxTextLength = 1024;

struct ResolvedPath {
  std::filesystem::path real;  // the canonical file, inside the canonical plugin directory
  std::string error;           // empty when the path is acceptable
};

// The path policy: `file` (relative to plugin_dir, or absolute) must resolve inside
// plugin_dir, be a regular file, and neither it nor any directory from it up to plugin_dir
// may be writable by group or others or be owned by anyone but root or this process's user
// (root only, when running as root).
ResolvedPath resolve_plugin_path(const std::filesystem::path& plugin_dir,
                                 const std::filesystem::path& file);

// Validates the descriptor the entry function returned and copies what the host keeps: the
// known prefix of the descriptor (`out`) and the information of `info` (name, version, ...).
std::string validate_descriptor(const ebike_plugin_descriptor* descriptor,
                                ebike_plugin_descriptor& out, PluginInfo& info);

}  // namespace ebike::pluginhost::detail
