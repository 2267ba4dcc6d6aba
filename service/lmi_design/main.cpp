// ebike-lmi-design: re-synthesises Chen et al.'s state-feedback gain k (seed 001, LMIs (22),
// (25), (29)) for a given bike with the CSDP SDP solver, and prints k, the synthesis variables,
// the closed-loop poles and the largest eigenvalue of every LMI at the solution.
#include <fmt/core.h>
#include <unistd.h>

#include <toml++/toml.h>
#include <CLI/CLI.hpp>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include "lmi_design.hpp"

namespace {

using ebike::lmi::DesignInput;

// Reads [plant], [bounds] and [design] of a TOML file into `in`; an error names the field.
bool load_config(const std::string& path, DesignInput& in, std::string& error) {
  toml::table t;
  try {
    t = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    error = fmt::format("{}:{}:{}: {}", path, e.source().begin.line, e.source().begin.column,
                        e.description());
    return false;
  }
  struct Field {
    const char* table;
    const char* key;
    double* value;
  };
  const Field fields[] = {
      {"plant", "radius_m", &in.radius_m},
      {"plant", "inertia_kg_m2", &in.inertia_kg_m2},
      {"bounds", "rider_torque", &in.rider_bound},
      {"bounds", "tire_torque", &in.tire_bound},
      {"bounds", "slope_torque", &in.slope_bound},
      {"bounds", "command_speed_mps", &in.command_bound_mps},
      {"bounds", "control_torque", &in.control_bound},
      {"design", "gamma2", &in.gamma2},
      {"design", "eta_min", &in.eta_min},
      {"design", "eta_max", &in.eta_max},
      {"design", "margin", &in.margin},
  };
  for (const Field& f : fields) {
    const toml::node* n = t.at_path(fmt::format("{}.{}", f.table, f.key)).node();
    if (n == nullptr) continue;
    const auto v = n->value<double>();
    if (!v) {
      error = fmt::format("{}:{}:{}: {}.{}: expected a number", path, n->source().begin.line,
                          n->source().begin.column, f.table, f.key);
      return false;
    }
    *f.value = *v;
  }
  if (const toml::node* n = t.at_path("design.eta_points").node()) {
    const auto v = n->value<int64_t>();
    if (!v || *v < 1 || *v > 1000) {
      error = fmt::format("{}:{}:{}: design.eta_points: expected an integer in 1..1000", path,
                          n->source().begin.line, n->source().begin.column);
      return false;
    }
    in.eta_points = static_cast<int>(*v);
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "ebike-lmi-design: re-synthesise Chen et al.'s LMI multi-objective velocity gain\n"
      "k = [k1 k2] on x = (v - v_d, integral(v_d - v)) from LMIs (22), (25), (29) with the\n"
      "CSDP solver (Debian package coinor-csdp). Defaults are the seed's EL-168 design."};
  DesignInput in;
  std::string config;
  std::string csdp = "csdp";
  std::string work;
  std::string output;
  bool keep = false;
  bool find_bound = false;
  bool hinf_only = false;
  app.add_option("-c,--config", config,
                 "TOML file with [plant] radius_m, inertia_kg_m2; [bounds] rider_torque, "
                 "tire_torque, slope_torque, command_speed_mps, control_torque; [design] gamma2, "
                 "eta_min, eta_max, eta_points, margin (flags below override it)");
  auto* radius = app.add_option("--radius-m", in.radius_m, "wheel radius r [m]");
  auto* inertia = app.add_option("--inertia-kg-m2", in.inertia_kg_m2, "inertia I of eq (1)");
  auto* rider = app.add_option("--rider-bound", in.rider_bound, "rider torque deviation bound");
  auto* tire = app.add_option("--tire-bound", in.tire_bound, "tyre resistance deviation bound");
  auto* slope = app.add_option("--slope-bound", in.slope_bound, "gradient torque bound r·ΔW_α");
  auto* vd = app.add_option("--command-bound-mps", in.command_bound_mps, "v_d,max [m/s]");
  auto* control = app.add_option("--control-bound", in.control_bound, "z_2,max: |τ_b,c| bound");
  auto* gamma2 = app.add_option("--gamma2", in.gamma2, "fixed H-infinity level v_d -> z_u");
  auto* points = app.add_option("--eta-points", in.eta_points, "η grid points (log spaced)");
  app.add_option("--csdp", csdp, "the CSDP program")->capture_default_str();
  app.add_option("--work-dir", work,
                 "where the SDPA problems and solutions go (default: a "
                 "temporary directory)");
  app.add_option("-o,--output", output, "write the result as TOML to this file");
  app.add_flag("--keep", keep, "keep the work directory");
  app.add_flag("--find-control-bound", find_bound,
               "search the least z_2,max for which the LMIs are feasible (from --control-bound "
               "up, 1 % relative) and design there");
  app.add_flag("--hinf-only", hinf_only,
               "only the H-infinity LMIs (29) and Q > 0: no invariant set (22), no output bound "
               "(25)");
  CLI11_PARSE(app, argc, argv);

  if (!config.empty()) {
    // Read the file, then re-apply the flags given on the command line.
    const DesignInput flags = in;
    std::string error;
    if (!load_config(config, in, error)) {
      fmt::print(stderr, "ebike-lmi-design: {}\n", error);
      return 2;
    }
    if (radius->count() > 0) in.radius_m = flags.radius_m;
    if (inertia->count() > 0) in.inertia_kg_m2 = flags.inertia_kg_m2;
    if (rider->count() > 0) in.rider_bound = flags.rider_bound;
    if (tire->count() > 0) in.tire_bound = flags.tire_bound;
    if (slope->count() > 0) in.slope_bound = flags.slope_bound;
    if (vd->count() > 0) in.command_bound_mps = flags.command_bound_mps;
    if (control->count() > 0) in.control_bound = flags.control_bound;
    if (gamma2->count() > 0) in.gamma2 = flags.gamma2;
    if (points->count() > 0) in.eta_points = flags.eta_points;
  }
  if (!(in.radius_m > 0.0) || !(in.inertia_kg_m2 > 0.0) || !(in.control_bound > 0.0) ||
      !(in.gamma2 > 0.0) || !(in.eta_min > 0.0) || !(in.eta_max >= in.eta_min) ||
      in.eta_points < 1) {
    fmt::print(stderr,
               "ebike-lmi-design: radius, inertia, control bound, gamma2 and the η grid "
               "must be positive\n");
    return 2;
  }

  std::filesystem::path dir = work;
  bool temporary = false;
  if (dir.empty()) {
    std::string tmpl = (std::filesystem::temp_directory_path() / "ebike-lmi-XXXXXX").string();
    if (mkdtemp(tmpl.data()) == nullptr) {
      fmt::print(stderr, "ebike-lmi-design: cannot create a temporary directory\n");
      return 2;
    }
    dir = tmpl;
    temporary = true;
  }
  in.state_bounds = !hinf_only;
  const ebike::lmi::Design d = find_bound ? ebike::lmi::least_control_bound(in, csdp, dir, 0.01)
                                          : ebike::lmi::synthesise(in, csdp, dir);
  if (temporary && !keep) std::filesystem::remove_all(dir);

  fmt::print("plant: r/I = {:.6g}, d_max'd_max = {:.6g}; z_2,max = {:.6g}, gamma2 = {:.6g}\n",
             in.radius_m / in.inertia_kg_m2, in.d_max_squared(), in.control_bound, in.gamma2);
  if (!d.feasible) {
    fmt::print(stderr,
               "ebike-lmi-design: {} ({} solves): no gain meets these bounds; "
               "--find-control-bound gives the least feasible z_2,max\n",
               d.message, d.solves);
    return 1;
  }
  fmt::print("k = [{:.6g} {:.6g}]\n", d.k(0), d.k(1));
  fmt::print("gamma1 = {:.6g}, eta = {:.6g}, eta_d = {:.6g}\n", d.vars.gamma1, d.eta, d.vars.eta_d);
  fmt::print("Q = [[{:.6g} {:.6g}] [{:.6g} {:.6g}]], g = [{:.6g} {:.6g}]\n", d.vars.q(0, 0),
             d.vars.q(0, 1), d.vars.q(1, 0), d.vars.q(1, 1), d.vars.g(0), d.vars.g(1));
  fmt::print("closed-loop poles: {:.6g}{:+.6g}i, {:.6g}{:+.6g}i\n", d.poles[0].real(),
             d.poles[0].imag(), d.poles[1].real(), d.poles[1].imag());
  fmt::print("largest LMI eigenvalue at the solution: {:.3g} ({} solves)\n", d.max_lmi_eigenvalue,
             d.solves);
  if (!output.empty()) {
    // stdio, not fmt::output_file: the cross builds use fmt header-only, which has no os.cc.
    std::FILE* f = std::fopen(output.c_str(), "w");
    if (f == nullptr) {
      fmt::print(stderr, "ebike-lmi-design: cannot write {}: {}\n", output, std::strerror(errno));
      return 1;
    }
    fmt::print(f,
               "# ebike-lmi-design result\n[input]\nradius_m = {:.17g}\ninertia_kg_m2 = {:.17g}\n",
               in.radius_m, in.inertia_kg_m2);
    fmt::print(f, "rider_bound = {:.17g}\ntire_bound = {:.17g}\nslope_bound = {:.17g}\n",
               in.rider_bound, in.tire_bound, in.slope_bound);
    fmt::print(f, "command_bound_mps = {:.17g}\ncontrol_bound = {:.17g}\ngamma2 = {:.17g}\n",
               in.command_bound_mps, in.control_bound, in.gamma2);
    fmt::print(f, "[result]\nk1 = {:.17g}\nk2 = {:.17g}\ngamma1 = {:.17g}\neta = {:.17g}\n", d.k(0),
               d.k(1), d.vars.gamma1, d.eta);
    fmt::print(f, "eta_d = {:.17g}\nq11 = {:.17g}\nq12 = {:.17g}\nq22 = {:.17g}\n", d.vars.eta_d,
               d.vars.q(0, 0), d.vars.q(0, 1), d.vars.q(1, 1));
    fmt::print(f, "g1 = {:.17g}\ng2 = {:.17g}\n", d.vars.g(0), d.vars.g(1));
    fmt::print(f, "control_bound = {:.17g}\nstate_bounds = {}\n", in.control_bound,
               in.state_bounds ? "true" : "false");
    const bool write_failed = std::ferror(f) != 0;
    if (std::fclose(f) != 0 || write_failed) {
      fmt::print(stderr, "ebike-lmi-design: writing {} failed\n", output);
      return 1;
    }
  }
  return 0;
}
