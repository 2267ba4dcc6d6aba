// Optional C++ helper for writing a strategy plugin against abi.h: a C++ instance class behind
// the C callbacks, with every exception caught at the boundary.
//
// Conventions
// - Header-only, depends only on abi.h and the standard library (a third party gets it with the
//   SDK package; nothing of the ebike cores is needed).
// - The plugin writes a class derived from ebike::plugin::Instance, overriding the callbacks of
//   the numerics it provides, and a factory function
//     std::unique_ptr<ebike::plugin::Instance> make(std::uint32_t numeric, const double* values,
//                                                   std::uint32_t count);
//   that may throw (the message becomes create()'s error). Then
//     static const ebike_plugin_descriptor kDescriptor =
//         ebike::plugin::make_descriptor<&make>("name", "1.0.0", "what it does",
//                                               EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED, kParams);
//     extern "C" const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &kDescriptor; }
//   A CVT-drivetrain plugin (ABI 1.1) overrides the *_cvt_* callbacks instead and uses
//   make_cvt_descriptor with the same arguments.
// - Threads as in abi.h: the factory and the destructor run on the management thread; reset()
//   and step() on the control thread, where an exception (which a real-time callback must not
//   throw anyway) becomes a non-zero return (a fault for the host), never an unwind into C.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <exception>
#include <memory>

#include "ebike/plugin/abi.h"

namespace ebike::plugin {

// Return codes of the callbacks (any non-zero value is a fault for the host).
inline constexpr int kOk = 0;
inline constexpr int kNotProvided = 1;  // a numeric the instance was not created for
inline constexpr int kException = 2;    // the callback threw

// One strategy instance in one numeric. The defaults return kNotProvided so that an instance
// only overrides the numeric it was created for.
class Instance {
 public:
  Instance() = default;
  Instance(const Instance&) = delete;
  Instance& operator=(const Instance&) = delete;
  virtual ~Instance() = default;

  // Distinct names rather than overloads: an override of one numeric does not hide the other.
  virtual int reset_f64(const ebike_seed_f64& /*seed*/) { return kNotProvided; }
  virtual int step_f64(const ebike_input_f64& /*in*/, ebike_output_f64& /*out*/) {
    return kNotProvided;
  }
  virtual int reset_q(const ebike_seed_q& /*seed*/) { return kNotProvided; }
  virtual int step_q(const ebike_input_q& /*in*/, ebike_output_q& /*out*/) { return kNotProvided; }
  // CVT drivetrain (ABI 1.1; descriptors from make_cvt_descriptor).
  virtual int reset_cvt_f64(const ebike_cvt_seed_f64& /*seed*/) { return kNotProvided; }
  virtual int step_cvt_f64(const ebike_cvt_input_f64& /*in*/, ebike_cvt_output_f64& /*out*/) {
    return kNotProvided;
  }
  virtual int reset_cvt_q(const ebike_cvt_seed_q& /*seed*/) { return kNotProvided; }
  virtual int step_cvt_q(const ebike_cvt_input_q& /*in*/, ebike_cvt_output_q& /*out*/) {
    return kNotProvided;
  }
};

using Factory = std::unique_ptr<Instance> (*)(std::uint32_t numeric, const double* values,
                                              std::uint32_t count);

namespace detail {

// Copies a message into the host's error buffer, truncated and always NUL-terminated.
inline void write_error(char* error, std::size_t error_size, const char* message) noexcept {
  if (error == nullptr || error_size == 0) return;
  const std::size_t n = std::strlen(message);
  const std::size_t copied = n < error_size - 1 ? n : error_size - 1;
  std::memcpy(error, message, copied);
  error[copied] = '\0';
}

template <Factory Make>
struct Callbacks {
  static void* create(std::uint32_t numeric, const double* values, std::uint32_t count, char* error,
                      std::size_t error_size) noexcept {
    try {
      std::unique_ptr<Instance> instance = Make(numeric, values, count);
      if (!instance) write_error(error, error_size, "the factory returned no instance");
      return instance.release();
    } catch (const std::exception& e) {
      write_error(error, error_size, e.what());
    } catch (...) {
      write_error(error, error_size, "unknown exception in create()");
    }
    return nullptr;
  }
  static void destroy(void* instance) noexcept {
    // A destructor that throws is a bug in the plugin; it must not unwind into the host.
    try {
      delete static_cast<Instance*>(instance);
    } catch (...) {  // NOLINT(bugprone-empty-catch): nothing better to do on the way out
    }
  }
  static int reset_f64(void* instance, const ebike_seed_f64* seed) noexcept {
    try {
      return static_cast<Instance*>(instance)->reset_f64(*seed);
    } catch (...) {
      return kException;
    }
  }
  static int step_f64(void* instance, const ebike_input_f64* in, ebike_output_f64* out) noexcept {
    try {
      return static_cast<Instance*>(instance)->step_f64(*in, *out);
    } catch (...) {
      return kException;
    }
  }
  static int reset_q(void* instance, const ebike_seed_q* seed) noexcept {
    try {
      return static_cast<Instance*>(instance)->reset_q(*seed);
    } catch (...) {
      return kException;
    }
  }
  static int step_q(void* instance, const ebike_input_q* in, ebike_output_q* out) noexcept {
    try {
      return static_cast<Instance*>(instance)->step_q(*in, *out);
    } catch (...) {
      return kException;
    }
  }
  static int reset_cvt_f64(void* instance, const ebike_cvt_seed_f64* seed) noexcept {
    try {
      return static_cast<Instance*>(instance)->reset_cvt_f64(*seed);
    } catch (...) {
      return kException;
    }
  }
  static int step_cvt_f64(void* instance, const ebike_cvt_input_f64* in,
                          ebike_cvt_output_f64* out) noexcept {
    try {
      return static_cast<Instance*>(instance)->step_cvt_f64(*in, *out);
    } catch (...) {
      return kException;
    }
  }
  static int reset_cvt_q(void* instance, const ebike_cvt_seed_q* seed) noexcept {
    try {
      return static_cast<Instance*>(instance)->reset_cvt_q(*seed);
    } catch (...) {
      return kException;
    }
  }
  static int step_cvt_q(void* instance, const ebike_cvt_input_q* in,
                        ebike_cvt_output_q* out) noexcept {
    try {
      return static_cast<Instance*>(instance)->step_cvt_q(*in, *out);
    } catch (...) {
      return kException;
    }
  }
};

}  // namespace detail

// A complete descriptor for a C++ plugin. `params` (param_count entries) must have static
// storage: the host reads it for the library's life.
template <Factory Make>
constexpr ebike_plugin_descriptor make_descriptor(const char* name, const char* version,
                                                  const char* description, std::uint32_t numerics,
                                                  const ebike_param_desc* params,
                                                  std::uint32_t param_count) noexcept {
  using C = detail::Callbacks<Make>;
  return ebike_plugin_descriptor{
      static_cast<std::uint32_t>(sizeof(ebike_plugin_descriptor)),
      EBIKE_PLUGIN_ABI_MAJOR,
      EBIKE_PLUGIN_ABI_MINOR,
      name,
      version,
      description,
      numerics,
      param_count,
      params,
      &C::create,
      &C::destroy,
      &C::reset_f64,
      &C::step_f64,
      &C::reset_q,
      &C::step_q,
      EBIKE_DRIVETRAIN_TORQUE,
      nullptr,
      nullptr,
      nullptr,
      nullptr,
  };
}

// The same with a static C array of parameters.
template <Factory Make, std::size_t ParamCount>
constexpr ebike_plugin_descriptor make_descriptor(
    const char* name, const char* version, const char* description, std::uint32_t numerics,
    const ebike_param_desc (&params)[ParamCount]) noexcept {
  return make_descriptor<Make>(name, version, description, numerics, params,
                               static_cast<std::uint32_t>(ParamCount));
}

// The same for a plugin without parameters.
template <Factory Make>
constexpr ebike_plugin_descriptor make_descriptor(const char* name, const char* version,
                                                  const char* description,
                                                  std::uint32_t numerics) noexcept {
  return make_descriptor<Make>(name, version, description, numerics, nullptr, 0u);
}

// A complete descriptor for a C++ plugin of the CVT drivetrain (ABI 1.1): the *_cvt_* callbacks
// of the numerics it declares, the torque callbacks NULL (the host refuses anything else).
template <Factory Make>
constexpr ebike_plugin_descriptor make_cvt_descriptor(const char* name, const char* version,
                                                      const char* description,
                                                      std::uint32_t numerics,
                                                      const ebike_param_desc* params,
                                                      std::uint32_t param_count) noexcept {
  using C = detail::Callbacks<Make>;
  const bool has_float = (numerics & EBIKE_NUMERIC_FLOAT) != 0;
  const bool has_fixed = (numerics & EBIKE_NUMERIC_FIXED) != 0;
  return ebike_plugin_descriptor{
      static_cast<std::uint32_t>(sizeof(ebike_plugin_descriptor)),
      EBIKE_PLUGIN_ABI_MAJOR,
      EBIKE_PLUGIN_ABI_MINOR,
      name,
      version,
      description,
      numerics,
      param_count,
      params,
      &C::create,
      &C::destroy,
      nullptr,
      nullptr,
      nullptr,
      nullptr,
      EBIKE_DRIVETRAIN_CVT,
      has_float ? &C::reset_cvt_f64 : nullptr,
      has_float ? &C::step_cvt_f64 : nullptr,
      has_fixed ? &C::reset_cvt_q : nullptr,
      has_fixed ? &C::step_cvt_q : nullptr,
  };
}

}  // namespace ebike::plugin
