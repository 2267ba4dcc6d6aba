#include "ebike/pluginhost/plugin_host.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <system_error>
#include <utility>

#include "ebike/pluginhost/abi_convert.hpp"
#include "validate.hpp"

namespace ebike::pluginhost {

namespace fs = std::filesystem;

// A dlopen()ed library whose descriptor passed validation. Shared by the host's table and by
// every instance created from it: dlclose() runs when the last of them lets go.
class PluginLibrary {
 public:
  PluginLibrary(void* handle, const ebike_plugin_descriptor& descriptor, PluginInfo info) noexcept
      : handle_(handle), descriptor_(descriptor), info_(std::move(info)) {}
  ~PluginLibrary() {
    if (handle_ != nullptr) ::dlclose(handle_);
  }
  PluginLibrary(const PluginLibrary&) = delete;
  PluginLibrary& operator=(const PluginLibrary&) = delete;

  [[nodiscard]] const ebike_plugin_descriptor& descriptor() const noexcept { return descriptor_; }
  [[nodiscard]] const PluginInfo& info() const noexcept { return info_; }

 private:
  void* handle_;
  ebike_plugin_descriptor descriptor_;  // our ABI's prefix, copied at load
  PluginInfo info_;
};

namespace {

template <class Fn, class... Args>
int call_plugin(Fn fn, Args... args) noexcept {
  // A C++ plugin must not let an exception out of a callback (abi.h); one that does is a
  // fault here, not a terminate() of the daemon.
  try {
    return fn(args...);
  } catch (...) {
    return -1;
  }
}

std::string numeric_name(Numeric n) { return n == Numeric::kFloat ? "float" : "fixed"; }

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// An RAII dlopen handle for the time between dlopen and a validated PluginLibrary.
struct DlHandle {
  void* handle = nullptr;
  ~DlHandle() {
    if (handle != nullptr) ::dlclose(handle);
  }
  void* release() noexcept { return std::exchange(handle, nullptr); }
};

}  // namespace

// ---------------------------------------------------------------------------------------------
// StrategyInstance

StrategyInstance::StrategyInstance(std::shared_ptr<const PluginLibrary> library, Numeric numeric,
                                   void* handle, std::vector<double> params) noexcept
    : library_(std::move(library)),
      numeric_(numeric),
      handle_(handle),
      params_(std::move(params)) {}

StrategyInstance::~StrategyInstance() {
  // destroy() first, while library_ still holds the library loaded.
  if (handle_ != nullptr) {
    const auto destroy = library_->descriptor().destroy;
    try {
      destroy(handle_);
    } catch (...) {  // NOLINT(bugprone-empty-catch): a throwing destroy() must not unwind here
    }
  }
}

const PluginInfo& StrategyInstance::info() const noexcept { return library_->info(); }

bool StrategyInstance::is_torque() const noexcept {
  return library_->info().drivetrain == Drivetrain::kTorque;
}

StepStatus StrategyInstance::step(const law::AssistInput<flt::Numerics>& in,
                                  law::AssistCommand<flt::Numerics>& out) noexcept {
  out = {};
  if (numeric_ != Numeric::kFloat || !is_torque()) return StepStatus::kFault;
  const ebike_input_f64 c_in = abi::to_c(in);
  ebike_output_f64 c_out{0.0};
  if (call_plugin(library_->descriptor().step_f64, handle_, &c_in, &c_out) != 0)
    return StepStatus::kFault;
  out = abi::from_c(c_out);
  return StepStatus::kOk;
}

StepStatus StrategyInstance::step(const law::AssistInput<fixed::Numerics>& in,
                                  law::AssistCommand<fixed::Numerics>& out) noexcept {
  out = {};
  if (numeric_ != Numeric::kFixed || !is_torque()) return StepStatus::kFault;
  const ebike_input_q c_in = abi::to_c(in);
  ebike_output_q c_out{0};
  if (call_plugin(library_->descriptor().step_q, handle_, &c_in, &c_out) != 0)
    return StepStatus::kFault;
  out = abi::from_c(c_out);
  return StepStatus::kOk;
}

StepStatus StrategyInstance::reset(const law::AssistSeed<flt::Numerics>& seed) noexcept {
  if (numeric_ != Numeric::kFloat || !is_torque()) return StepStatus::kFault;
  const ebike_seed_f64 c_seed = abi::to_c(seed);
  return call_plugin(library_->descriptor().reset_f64, handle_, &c_seed) == 0 ? StepStatus::kOk
                                                                              : StepStatus::kFault;
}

StepStatus StrategyInstance::reset(const law::AssistSeed<fixed::Numerics>& seed) noexcept {
  if (numeric_ != Numeric::kFixed || !is_torque()) return StepStatus::kFault;
  const ebike_seed_q c_seed = abi::to_c(seed);
  return call_plugin(library_->descriptor().reset_q, handle_, &c_seed) == 0 ? StepStatus::kOk
                                                                            : StepStatus::kFault;
}

// The CVT callbacks exist (validate_descriptor) exactly when the drivetrain is kCvt and the
// numeric was declared, and the torque ones exactly when it is kTorque: checking the drivetrain
// and the numeric is what keeps every call below off a NULL pointer.
StepStatus StrategyInstance::step_cvt(const CvtInputFloat& in, cvt::Command& out) noexcept {
  out = {};
  if (numeric_ != Numeric::kFloat || is_torque()) return StepStatus::kFault;
  const ebike_cvt_input_f64 c_in = abi::to_c(in);
  ebike_cvt_output_f64 c_out{0.0, 0.0};
  if (call_plugin(library_->descriptor().step_cvt_f64, handle_, &c_in, &c_out) != 0)
    return StepStatus::kFault;
  out = abi::from_c(c_out);
  return StepStatus::kOk;
}

StepStatus StrategyInstance::step_cvt(const CvtInputFixed& in, fixed::cvt::Command& out) noexcept {
  out = {};
  if (numeric_ != Numeric::kFixed || is_torque()) return StepStatus::kFault;
  const ebike_cvt_input_q c_in = abi::to_c(in);
  ebike_cvt_output_q c_out{0, 0};
  if (call_plugin(library_->descriptor().step_cvt_q, handle_, &c_in, &c_out) != 0)
    return StepStatus::kFault;
  out = abi::from_c(c_out);
  return StepStatus::kOk;
}

StepStatus StrategyInstance::reset_cvt(const CvtSeedFloat& seed) noexcept {
  if (numeric_ != Numeric::kFloat || is_torque()) return StepStatus::kFault;
  const ebike_cvt_seed_f64 c_seed = abi::to_c(seed);
  return call_plugin(library_->descriptor().reset_cvt_f64, handle_, &c_seed) == 0
             ? StepStatus::kOk
             : StepStatus::kFault;
}

StepStatus StrategyInstance::reset_cvt(const CvtSeedFixed& seed) noexcept {
  if (numeric_ != Numeric::kFixed || is_torque()) return StepStatus::kFault;
  const ebike_cvt_seed_q c_seed = abi::to_c(seed);
  return call_plugin(library_->descriptor().reset_cvt_q, handle_, &c_seed) == 0
             ? StepStatus::kOk
             : StepStatus::kFault;
}

// ---------------------------------------------------------------------------------------------
// PluginHost

struct PluginHost::Impl {
  fs::path plugin_dir;
  // By plugin name. Each entry holds one reference; instances hold the others.
  std::map<std::string, std::shared_ptr<const PluginLibrary>, std::less<>> libraries;
};

PluginHost::PluginHost(fs::path plugin_dir) : impl_(std::make_unique<Impl>()) {
  impl_->plugin_dir = std::move(plugin_dir);
}

PluginHost::~PluginHost() = default;

Result<std::string> PluginHost::load(const fs::path& file) {
  const detail::ResolvedPath resolved = detail::resolve_plugin_path(impl_->plugin_dir, file);
  if (!resolved.error.empty()) return HostError{resolved.error};
  const fs::path& real = resolved.real;
  const std::string where = real.string() + ": ";
  // Loading the same file again is not an error (load_all after load): it is already there.
  for (const auto& [name, library] : impl_->libraries) {
    if (library->info().path == real) return name;
  }

  // RTLD_NOW: an unresolved symbol fails here, not in the middle of a ride. RTLD_LOCAL: a
  // plugin's symbols never interpose another plugin's.
  DlHandle dl;
  ::dlerror();
  dl.handle = ::dlopen(real.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (dl.handle == nullptr) {
    const char* e = ::dlerror();
    return HostError{where + "dlopen failed: " + (e != nullptr ? e : "unknown error")};
  }
  ::dlerror();
  void* symbol = ::dlsym(dl.handle, EBIKE_PLUGIN_ENTRY_SYMBOL);
  if (symbol == nullptr) {
    return HostError{where + "missing entry symbol '" EBIKE_PLUGIN_ENTRY_SYMBOL
                             "', expected an exported C function (EBIKE_PLUGIN_EXPORT)"};
  }
  ebike_plugin_entry_fn entry = nullptr;
  static_assert(sizeof entry == sizeof symbol);
  std::memcpy(&entry, &symbol, sizeof entry);  // POSIX: object pointer to function pointer

  const ebike_plugin_descriptor* descriptor = nullptr;
  try {
    descriptor = entry();
  } catch (...) {
    return HostError{where + "ebike_plugin_entry() threw, expected it to return a descriptor"};
  }
  ebike_plugin_descriptor copy{};
  PluginInfo info;
  if (std::string e = detail::validate_descriptor(descriptor, copy, info); !e.empty())
    return HostError{where + e};
  info.path = real;
  if (const auto it = impl_->libraries.find(info.name); it != impl_->libraries.end()) {
    return HostError{where + "duplicate plugin name '" + info.name + "', already loaded from '" +
                     it->second->info().path.string() + "'"};
  }
  std::string name = info.name;
  impl_->libraries.emplace(
      name, std::make_shared<const PluginLibrary>(dl.release(), copy, std::move(info)));
  return name;
}

std::vector<HostError> PluginHost::load_all() {
  std::vector<HostError> errors;
  std::error_code ec;
  std::vector<fs::path> files;
  for (fs::directory_iterator it(impl_->plugin_dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->path().extension() == ".so") files.push_back(it->path().filename());
  }
  if (ec) {
    errors.push_back(
        HostError{"plugin directory '" + impl_->plugin_dir.string() + "': " + ec.message()});
    return errors;
  }
  std::sort(files.begin(), files.end());  // a deterministic order: the first of two duplicates wins
  for (const fs::path& f : files) {
    Result<std::string> r = load(f);
    if (auto* e = std::get_if<HostError>(&r)) errors.push_back(std::move(*e));
  }
  return errors;
}

std::vector<PluginInfo> PluginHost::list() const {
  std::vector<PluginInfo> out;
  out.reserve(impl_->libraries.size());
  for (const auto& [name, library] : impl_->libraries) out.push_back(library->info());
  return out;
}

const PluginInfo* PluginHost::find(std::string_view name) const {
  const auto it = impl_->libraries.find(name);
  return it == impl_->libraries.end() ? nullptr : &it->second->info();
}

Result<std::unique_ptr<StrategyInstance>> PluginHost::create(
    std::string_view name, Numeric numeric,
    const std::map<std::string, double, std::less<>>& params) {
  const auto it = impl_->libraries.find(name);
  if (it == impl_->libraries.end())
    return HostError{"no plugin named '" + std::string(name) + "' is loaded"};
  const std::shared_ptr<const PluginLibrary>& library = it->second;
  const PluginInfo& info = library->info();
  const bool provided = numeric == Numeric::kFloat ? info.provides_float : info.provides_fixed;
  if (!provided) {
    return HostError{"plugin '" + info.name + "' does not provide " + numeric_name(numeric) +
                     " numerics (provides " + (info.provides_float ? "float" : "fixed") + " only)"};
  }

  std::vector<double> values;
  values.reserve(info.params.size());
  for (const ParamInfo& p : info.params) values.push_back(p.default_value);
  for (const auto& [key, value] : params) {
    const auto p = std::find_if(info.params.begin(), info.params.end(),
                                [&](const ParamInfo& q) { return q.name == key; });
    if (p == info.params.end()) {
      std::string known;
      for (const ParamInfo& q : info.params) known += (known.empty() ? "" : ", ") + q.name;
      return HostError{"plugin '" + info.name + "' has no parameter '" + key +
                       "' (parameters: " + (known.empty() ? "none" : known) + ")"};
    }
    if (!(value >= p->min_value && value <= p->max_value)) {  // also refuses NaN
      return HostError{"plugin '" + info.name + "': parameter '" + key + "' = " + number(value) +
                       " outside [" + number(p->min_value) + ", " + number(p->max_value) + "]"};
    }
    values[static_cast<std::size_t>(p - info.params.begin())] = value;
  }

  std::array<char, 256> error{};
  void* handle = nullptr;
  try {
    handle = library->descriptor().create(static_cast<std::uint32_t>(numeric), values.data(),
                                          static_cast<std::uint32_t>(values.size()), error.data(),
                                          error.size());
  } catch (...) {
    return HostError{"plugin '" + info.name + "': create(" + numeric_name(numeric) + ") threw"};
  }
  error.back() = '\0';
  if (handle == nullptr) {
    return HostError{"plugin '" + info.name + "': create(" + numeric_name(numeric) +
                     ") failed: " + (error[0] != '\0' ? error.data() : "no message")};
  }
  return std::unique_ptr<StrategyInstance>(
      new StrategyInstance(library, numeric, handle, std::move(values)));
}

}  // namespace ebike::pluginhost
