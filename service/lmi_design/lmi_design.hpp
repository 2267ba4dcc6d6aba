// Offline synthesis of Chen et al.'s multi-objective state feedback (seed 001, sec. 3): the
// LMIs (22) invariant set, (25) regulated-output bound on z_u and (29) H∞ levels γ1 (d1 → z_e,
// minimised) and γ2 (v_d → z_u, fixed), written as an SDPA sparse problem, solved by CSDP
// (Debian package coinor-csdp), and k = g Q⁻¹ recovered from the solution.
//
// Conventions
// - Plant of Chen eq (14) with B_u = r/I: x = (v − v_d, ∫(v_d − v)), u = τ_b,c,
//   d = (δτ_m, δτ_r, rδW_α, v_d), z = (z_e, z_u). Units are the caller's: Chen uses SI for
//   r, I and v, and kgf·m for the torque bounds (docs/chen-lmi.md).
// - An LMI "M ≺ 0" is imposed as −M − margin·I ⪰ 0 (strictness margin), Q ⪰ margin·I, η_d ≥ margin.
// - η of (22) multiplies Q (bilinear): it is fixed per solve and searched on a log grid.
// - Host-only code: allocates, runs a process, throws nothing (errors as values).
#pragma once

#include <Eigen/Dense>

#include <complex>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace ebike::lmi {

struct DesignInput {
  double radius_m = 0.1524;              // Chen nomenclature r
  double inertia_kg_m2 = 0.9;            // Chen nomenclature I
  double rider_bound = 0.6998;           // Δτ_m (Chen sec. 2.4, kgf·m)
  double tire_bound = 1.1503;            // Δτ_r
  double slope_bound = 3.1812;           // rΔW_α
  double command_bound_mps = 5.0 / 3.6;  // v_d,max
  double control_bound = 0.6998;         // z_2,max = τ_b,rate (Chen sec. 4.1)
  double gamma2 = 500.0;                 // fixed γ2 (Chen sec. 4.2)
  double eta_min = 1e-4;                 // η grid (log spaced)
  double eta_max = 1e2;
  int eta_points = 25;
  double margin = 1e-6;
  // false: only the H∞ LMIs (29) and Q ≻ 0 (no invariant set (22), no output bound (25)).
  bool state_bounds = true;
  [[nodiscard]] double d_max_squared() const noexcept {
    return rider_bound * rider_bound + tire_bound * tire_bound + slope_bound * slope_bound +
           command_bound_mps * command_bound_mps;
  }
};

// Chen eq (14).
struct Plant {
  Eigen::Matrix2d a;
  Eigen::Vector2d bu;
  Eigen::Matrix<double, 2, 4> bd;
  Eigen::Matrix2d cz;
  Eigen::Matrix<double, 2, 4> dd;
  Eigen::Vector2d du;
};
Plant chen_plant(const DesignInput& in);

// The synthesis variables.
struct Variables {
  Eigen::Matrix2d q = Eigen::Matrix2d::Identity();
  Eigen::RowVector2d g = Eigen::RowVector2d::Zero();
  double eta_d = 1.0;
  double gamma1 = 1.0;
};

// The matrices that must be negative definite: (22), (25) for z_u (both only with
// state_bounds), (29) for γ1, (29) for γ2, and −Q. Sizes 6, 4, 6, 4, 2.
std::vector<Eigen::MatrixXd> lmi_matrices(const DesignInput& in, const Plant& p, double eta,
                                          const Variables& v);

// The SDPA sparse text of the problem "minimise γ1" for a fixed η.
std::string sdpa_problem(const DesignInput& in, double eta);

// Variables from a CSDP solution file (its first line is y).
std::optional<Variables> parse_solution(const std::string& text);

struct Design {
  bool feasible = false;
  double eta = 0.0;
  Variables vars;
  Eigen::RowVector2d k = Eigen::RowVector2d::Zero();
  std::complex<double> poles[2];
  double max_lmi_eigenvalue = 0.0;  // max over every LMI of its largest eigenvalue (< 0)
  int solves = 0;
  std::string message;
};

// Solves on the η grid with `csdp`, keeps the feasible solution of least γ1.
Design synthesise(const DesignInput& in, const std::string& csdp,
                  const std::filesystem::path& work);

// The least control bound z_2,max for which the LMIs are feasible (doubling from
// in.control_bound, then bisection to a relative `tolerance`), and the design there.
Design least_control_bound(DesignInput& in, const std::string& csdp,
                           const std::filesystem::path& work, double tolerance);

// Closed-loop poles of A + B_u k.
void closed_loop_poles(const Plant& p, const Eigen::RowVector2d& k, std::complex<double> out[2]);

}  // namespace ebike::lmi
