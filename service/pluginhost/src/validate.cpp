#include "validate.hpp"

#include <sys/stat.h>
#include <unistd.h>
#include <algorithm>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <set>
#include <string_view>
#include <system_error>

namespace ebike::pluginhost::detail {
namespace {

namespace fs = std::filesystem;

std::string quoted(const fs::path& p) {
  // Built with append(): GCC 12 raises a false -Wrestrict on "'" + std::string at -O3.
  const std::string text = p.string();
  std::string out;
  out.reserve(text.size() + 2);
  out.push_back('\'');
  out.append(text);
  out.push_back('\'');
  return out;
}

std::string octal_mode(mode_t mode) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%04o", static_cast<unsigned>(mode & 07777));
  return buf;
}

std::string hex(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%x", v);
  return buf;
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// Ownership and write bits of one file or directory.
std::string check_owner_and_mode(const fs::path& p, const char* what) {
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0)
    return std::string("cannot stat ") + what + " " + quoted(p) + ": " + std::strerror(errno);
  if ((st.st_mode & (S_IWGRP | S_IWOTH)) != 0) {
    return std::string(what) + " " + quoted(p) + " is writable by group or others (mode " +
           octal_mode(st.st_mode) + ", expected no group/other write bit, e.g. 0755)";
  }
  const uid_t me = ::geteuid();
  if (st.st_uid != 0 && st.st_uid != me) {
    const std::string expected =
        me == 0 ? "root (uid 0)"
                : "root (uid 0) or the host's user (uid " + std::to_string(me) + ")";
    return std::string(what) + " " + quoted(p) + " is owned by uid " + std::to_string(st.st_uid) +
           ", expected " + expected;
  }
  return {};
}

// The length of a NUL-terminated string of at most `limit` characters, limit + 1 when longer
// (a plugin's string is never scanned past the limit).
std::size_t bounded_length(const char* s, std::size_t limit) noexcept {
  std::size_t n = 0;
  while (n <= limit && s[n] != '\0') ++n;
  return n;
}

std::string check_identifier(const char* s, const char* what) {
  if (s == nullptr) return std::string(what) + " is NULL, expected a [a-z0-9_]+ string";
  const std::size_t n = bounded_length(s, kMaxNameLength);
  if (n == 0) return std::string(what) + " is empty, expected a [a-z0-9_]+ string";
  if (n > kMaxNameLength) {
    return std::string(what) + " is longer than " + std::to_string(kMaxNameLength) + " characters";
  }
  for (std::size_t i = 0; i < n; ++i) {
    const char c = s[i];
    const bool ok = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
    if (!ok)
      return std::string(what) + " '" + std::string(s, n) + "' has character '" + c +
             "', expected [a-z0-9_]+";
  }
  return {};
}

std::string check_text(const char* s, const char* what, std::size_t limit, bool allow_empty) {
  if (s == nullptr) return std::string(what) + " is NULL, expected a string";
  const std::size_t n = bounded_length(s, limit);
  if (n == 0 && !allow_empty) return std::string(what) + " is empty";
  if (n > limit)
    return std::string(what) + " is longer than " + std::to_string(limit) + " characters";
  return {};
}

std::string size_message(std::uint32_t size) {
  return "descriptor struct_size " + std::to_string(size) + " bytes, expected at least " +
         std::to_string(kMinDescriptorSize) + " (ABI " + std::to_string(EBIKE_PLUGIN_ABI_MAJOR) +
         ".0) and at most " + std::to_string(EBIKE_PLUGIN_MAX_DESCRIPTOR_SIZE);
}

std::string set_but_expected_null(const char* what, const char* drivetrain, const char* uses) {
  return std::string(drivetrain) + " drivetrain but " + what + " is set, expected NULL (a " +
         drivetrain + " plugin uses " + uses + ")";
}

// The callbacks the drivetrain and the numerics require, and NULL for the other drivetrain's.
std::string check_callbacks(const ebike_plugin_descriptor& d) {
  if (d.drivetrain != EBIKE_DRIVETRAIN_TORQUE && d.drivetrain != EBIKE_DRIVETRAIN_CVT) {
    return "drivetrain " + std::to_string(d.drivetrain) +
           ", expected EBIKE_DRIVETRAIN_TORQUE (0) or EBIKE_DRIVETRAIN_CVT (1)";
  }
  const bool wants_float = (d.numerics & EBIKE_NUMERIC_FLOAT) != 0;
  const bool wants_fixed = (d.numerics & EBIKE_NUMERIC_FIXED) != 0;
  if (d.drivetrain == EBIKE_DRIVETRAIN_TORQUE) {
    if (wants_float && d.reset_f64 == nullptr)
      return "declares float numerics but reset_f64 is NULL, expected a function";
    if (wants_float && d.step_f64 == nullptr)
      return "declares float numerics but step_f64 is NULL, expected a function";
    if (wants_fixed && d.reset_q == nullptr)
      return "declares fixed numerics but reset_q is NULL, expected a function";
    if (wants_fixed && d.step_q == nullptr)
      return "declares fixed numerics but step_q is NULL, expected a function";
    constexpr const char* kUses = "reset_f64/step_f64/reset_q/step_q";
    if (d.reset_cvt_f64 != nullptr) return set_but_expected_null("reset_cvt_f64", "torque", kUses);
    if (d.step_cvt_f64 != nullptr) return set_but_expected_null("step_cvt_f64", "torque", kUses);
    if (d.reset_cvt_q != nullptr) return set_but_expected_null("reset_cvt_q", "torque", kUses);
    if (d.step_cvt_q != nullptr) return set_but_expected_null("step_cvt_q", "torque", kUses);
    return {};
  }
  if (wants_float && d.reset_cvt_f64 == nullptr)
    return "CVT drivetrain declares float numerics but reset_cvt_f64 is NULL, expected a function";
  if (wants_float && d.step_cvt_f64 == nullptr)
    return "CVT drivetrain declares float numerics but step_cvt_f64 is NULL, expected a function";
  if (wants_fixed && d.reset_cvt_q == nullptr)
    return "CVT drivetrain declares fixed numerics but reset_cvt_q is NULL, expected a function";
  if (wants_fixed && d.step_cvt_q == nullptr)
    return "CVT drivetrain declares fixed numerics but step_cvt_q is NULL, expected a function";
  constexpr const char* kUses = "the *_cvt_* callbacks";
  if (d.reset_f64 != nullptr) return set_but_expected_null("reset_f64", "CVT", kUses);
  if (d.step_f64 != nullptr) return set_but_expected_null("step_f64", "CVT", kUses);
  if (d.reset_q != nullptr) return set_but_expected_null("reset_q", "CVT", kUses);
  if (d.step_q != nullptr) return set_but_expected_null("step_q", "CVT", kUses);
  return {};
}

}  // namespace

ResolvedPath resolve_plugin_path(const fs::path& plugin_dir, const fs::path& file) {
  std::error_code ec;
  const fs::path dir = fs::canonical(plugin_dir, ec);
  if (ec)
    return {{}, "plugin directory " + quoted(plugin_dir) + " cannot be resolved: " + ec.message()};
  if (!fs::is_directory(dir, ec))
    return {{}, "plugin directory " + quoted(dir) + " is not a directory"};
  const fs::path candidate = file.is_absolute() ? file : plugin_dir / file;
  const fs::path real = fs::canonical(candidate, ec);
  if (ec) return {{}, "cannot resolve " + quoted(candidate) + ": " + ec.message()};
  const fs::path rel = real.lexically_relative(dir);
  if (rel.empty() || *rel.begin() == ".." || rel == ".") {
    return {{},
            quoted(candidate) + " resolves to " + quoted(real) + ", outside the plugin directory " +
                quoted(dir)};
  }
  if (!fs::is_regular_file(real, ec)) return {{}, quoted(real) + " is not a regular file"};
  if (std::string e = check_owner_and_mode(real, "file"); !e.empty()) return {{}, e};
  // Every directory from the file's up to the plugin directory: a writable one lets another
  // user swap the file.
  for (fs::path d = real.parent_path();; d = d.parent_path()) {
    if (std::string e = check_owner_and_mode(d, "directory"); !e.empty()) return {{}, e};
    if (d == dir || d == d.parent_path()) break;
  }
  return {real, {}};
}

std::string validate_descriptor(const ebike_plugin_descriptor* descriptor,
                                ebike_plugin_descriptor& out, PluginInfo& info) {
  if (descriptor == nullptr) return "ebike_plugin_entry() returned NULL, expected a descriptor";
  // struct_size, abi_major and abi_minor are the first 8 bytes in every ABI version.
  const std::uint32_t size = descriptor->struct_size;
  if (size < offsetof(ebike_plugin_descriptor, name)) return size_message(size);
  if (descriptor->abi_major != EBIKE_PLUGIN_ABI_MAJOR) {
    return "ABI major " + std::to_string(descriptor->abi_major) + ", expected " +
           std::to_string(EBIKE_PLUGIN_ABI_MAJOR);
  }
  if (size < kMinDescriptorSize || size > EBIKE_PLUGIN_MAX_DESCRIPTOR_SIZE)
    return size_message(size);
  // Between the 1.0 and the 1.1 size the copy below would take part of a field (half a
  // function pointer): no ABI version has such a descriptor.
  if (size > kMinDescriptorSize && size < kDescriptorSize11) {
    return "descriptor struct_size " + std::to_string(size) + " bytes, between ABI " +
           std::to_string(EBIKE_PLUGIN_ABI_MAJOR) + ".0 (" + std::to_string(kMinDescriptorSize) +
           ") and " + std::to_string(EBIKE_PLUGIN_ABI_MAJOR) + ".1 (" +
           std::to_string(kDescriptorSize11) + "), expected one of them or more";
  }
  // A newer minor's descriptor is longer: only our known prefix is read. An older minor's is
  // shorter: the fields it lacks read as zero (a 1.0 plugin is a torque-drivetrain plugin).
  out = ebike_plugin_descriptor{};
  std::memcpy(&out, descriptor, std::min<std::size_t>(size, sizeof out));

  if (std::string e = check_identifier(out.name, "name"); !e.empty()) return e;
  if (std::string e = check_text(out.version, "version", kMaxNameLength, false); !e.empty())
    return e;
  if (std::string e = check_text(out.description, "description", kMaxTextLength, true); !e.empty())
    return e;

  constexpr std::uint32_t kKnown = EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED;
  if (out.numerics == 0) {
    return "numerics 0x0 declares no numerics, expected EBIKE_NUMERIC_FLOAT (0x1) and/or "
           "EBIKE_NUMERIC_FIXED (0x2)";
  }
  if ((out.numerics & ~kKnown) != 0) {
    return "numerics " + hex(out.numerics) + " has unknown bits " + hex(out.numerics & ~kKnown) +
           ", expected a combination of 0x1 (float) and 0x2 (fixed)";
  }
  if (out.create == nullptr) return "create is NULL, expected a function";
  if (out.destroy == nullptr) return "destroy is NULL, expected a function";
  if (std::string e = check_callbacks(out); !e.empty()) return e;
  if (out.param_count > EBIKE_PLUGIN_MAX_PARAMS) {
    return "param_count " + std::to_string(out.param_count) + ", expected at most " +
           std::to_string(EBIKE_PLUGIN_MAX_PARAMS);
  }
  if (out.param_count > 0 && out.params == nullptr) {
    return "params is NULL with param_count " + std::to_string(out.param_count);
  }

  info = PluginInfo{};
  info.name = out.name;
  info.version = out.version;
  info.description = out.description;
  info.abi_major = out.abi_major;
  info.abi_minor = out.abi_minor;
  info.provides_float = (out.numerics & EBIKE_NUMERIC_FLOAT) != 0;
  info.provides_fixed = (out.numerics & EBIKE_NUMERIC_FIXED) != 0;
  info.drivetrain = out.drivetrain == EBIKE_DRIVETRAIN_CVT ? Drivetrain::kCvt : Drivetrain::kTorque;
  std::set<std::string, std::less<>> seen;
  for (std::uint32_t i = 0; i < out.param_count; ++i) {
    const ebike_param_desc& p = out.params[i];
    const std::string where = "parameter " + std::to_string(i);
    if (std::string e = check_identifier(p.name, (where + " name").c_str()); !e.empty()) return e;
    const std::string label = "parameter '" + std::string(p.name) + "'";
    if (!seen.insert(p.name).second) return label + " is declared twice, expected unique names";
    if (std::string e =
            check_text(p.description, (label + " description").c_str(), kMaxTextLength, true);
        !e.empty()) {
      return e;
    }
    if (!std::isfinite(p.min_value) || !std::isfinite(p.max_value) ||
        !std::isfinite(p.default_value)) {
      return label + ": range [" + number(p.min_value) + ", " + number(p.max_value) + "] default " +
             number(p.default_value) + ", expected finite values";
    }
    if (p.min_value > p.max_value) {
      return label + ": min " + number(p.min_value) + " > max " + number(p.max_value) +
             ", expected min <= max";
    }
    if (p.default_value < p.min_value || p.default_value > p.max_value) {
      return label + ": default " + number(p.default_value) + " outside its range [" +
             number(p.min_value) + ", " + number(p.max_value) + "]";
    }
    info.params.push_back(
        ParamInfo{p.name, p.description, p.min_value, p.max_value, p.default_value});
  }
  return {};
}

}  // namespace ebike::pluginhost::detail
