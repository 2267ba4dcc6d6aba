// Chen et al. LMI synthesis through CSDP; see lmi_design.hpp.
#include "lmi_design.hpp"

#include <fmt/core.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>

#include <sys/wait.h>

namespace ebike::lmi {

Plant chen_plant(const DesignInput& in) {
  const double b = in.radius_m / in.inertia_kg_m2;
  Plant p;
  p.a << 0.0, 0.0, -1.0, 0.0;
  p.bu << b, 0.0;
  p.bd << b, -b, -b, 0.0, 0.0, 0.0, 0.0, 1.0;
  p.cz << -1.0, 0.0, 0.0, 0.0;
  p.dd << 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0;
  p.du << 0.0, 1.0;
  return p;
}

std::vector<Eigen::MatrixXd> lmi_matrices(const DesignInput& in, const Plant& p, double eta,
                                          const Variables& v) {
  using Eigen::MatrixXd;
  const Eigen::Matrix2d he =
      p.a * v.q + v.q * p.a.transpose() + p.bu * v.g + v.g.transpose() * p.bu.transpose();
  std::vector<MatrixXd> out;
  if (in.state_bounds) {  // (22)
    MatrixXd m = MatrixXd::Zero(6, 6);
    m.topLeftCorner(2, 2) = he + eta * in.d_max_squared() * v.q;
    m.topRightCorner(2, 4) = p.bd;
    m.bottomLeftCorner(4, 2) = p.bd.transpose();
    m.bottomRightCorner(4, 4) = -eta * Eigen::Matrix4d::Identity();
    out.push_back(m);
  }
  if (in.state_bounds) {  // (25), i = 2 (z_u): (D_d d)_2 = 0, so the η_d term multiplying d vanishes
    const Eigen::RowVector2d row = p.cz.row(1) * v.q + p.du(1) * v.g;
    const double dd_sq = p.dd.row(1).squaredNorm() * in.d_max_squared();  // 0 for Chen's D_d
    MatrixXd m = MatrixXd::Zero(4, 4);
    m.topLeftCorner(2, 2) = ((1.0 + v.eta_d) * dd_sq - in.control_bound * in.control_bound) * v.q;
    m.block(2, 0, 1, 2) = row;
    m.block(3, 0, 1, 2) = row;
    m.block(0, 2, 2, 1) = row.transpose();
    m.block(0, 3, 2, 1) = row.transpose();
    m(2, 2) = -1.0;
    m(3, 3) = -v.eta_d;
    out.push_back(m);
  }
  {  // (29), γ1: d1 = (δτ_m, δτ_r, rδW_α) → z_e
    const Eigen::RowVector2d row = p.cz.row(0) * v.q + p.du(0) * v.g;
    MatrixXd m = MatrixXd::Zero(6, 6);
    m.topLeftCorner(2, 2) = he;
    m.block(0, 2, 2, 3) = p.bd.leftCols(3);
    m.block(2, 0, 3, 2) = p.bd.leftCols(3).transpose();
    m.block(2, 2, 3, 3) = -v.gamma1 * Eigen::Matrix3d::Identity();
    m.block(5, 0, 1, 2) = row;
    m.block(0, 5, 2, 1) = row.transpose();
    m.block(5, 2, 1, 3) = p.dd.block(0, 0, 1, 3);
    m.block(2, 5, 3, 1) = p.dd.block(0, 0, 1, 3).transpose();
    m(5, 5) = -v.gamma1;
    out.push_back(m);
  }
  {  // (29), γ2: d2 = v_d → z_u
    const Eigen::RowVector2d row = p.cz.row(1) * v.q + p.du(1) * v.g;
    MatrixXd m = MatrixXd::Zero(4, 4);
    m.topLeftCorner(2, 2) = he;
    m.block(0, 2, 2, 1) = p.bd.col(3);
    m.block(2, 0, 1, 2) = p.bd.col(3).transpose();
    m(2, 2) = -in.gamma2;
    m.block(3, 0, 1, 2) = row;
    m.block(0, 3, 2, 1) = row.transpose();
    m(3, 2) = p.dd(1, 3);
    m(2, 3) = p.dd(1, 3);
    m(3, 3) = -in.gamma2;
    out.push_back(m);
  }
  out.push_back(-v.q);  // Q ≻ 0
  return out;
}

namespace {

constexpr int kVars = 7;  // q11, q12, q22, g1, g2, η_d, γ1

Variables from_y(const double* y) {
  Variables v;
  v.q << y[0], y[1], y[1], y[2];
  v.g << y[3], y[4];
  v.eta_d = y[5];
  v.gamma1 = y[6];
  return v;
}

Variables zero_vars() {
  const double y[kVars] = {0, 0, 0, 0, 0, 0, 0};
  return from_y(y);
}

}  // namespace

std::string sdpa_problem(const DesignInput& in, double eta) {
  // Every LMI block is affine in y: M(y) = M0 + Σ y_i M_i, so M_i = M(e_i) − M(0). CSDP's dual
  // form is Σ y_i A_i − C ⪰ 0; "M(y) ≺ 0" becomes A_i = −M_i, C = M0 + margin·I.
  const Plant p = chen_plant(in);
  const auto m0 = lmi_matrices(in, p, eta, zero_vars());
  std::vector<std::vector<Eigen::MatrixXd>> mi(kVars);
  for (int i = 0; i < kVars; ++i) {
    double y[kVars] = {0, 0, 0, 0, 0, 0, 0};
    y[i] = 1.0;
    const auto mv = lmi_matrices(in, p, eta, from_y(y));
    for (std::size_t b = 0; b < mv.size(); ++b)
      mi[static_cast<std::size_t>(i)].push_back(mv[b] - m0[b]);
  }
  std::ostringstream s;
  s.precision(17);
  const std::size_t blocks = m0.size() + 1;  // + the diagonal block (η_d ≥ margin, γ1 ≥ 0)
  s << kVars << "\n" << blocks << "\n";
  for (const auto& m : m0) s << m.rows() << " ";
  s << "-2\n";
  for (int i = 0; i < kVars; ++i) s << (i == kVars - 1 ? 1 : 0) << (i == kVars - 1 ? "\n" : " ");
  auto emit = [&](int mat, std::size_t block, const Eigen::MatrixXd& m) {
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      for (Eigen::Index c = r; c < m.cols(); ++c)
        if (m(r, c) != 0.0)
          s << mat << " " << block + 1 << " " << r + 1 << " " << c + 1 << " " << m(r, c) << "\n";
  };
  for (std::size_t b = 0; b < m0.size(); ++b) {
    emit(0, b, m0[b] + in.margin * Eigen::MatrixXd::Identity(m0[b].rows(), m0[b].cols()));
    for (int i = 0; i < kVars; ++i) emit(i + 1, b, -mi[static_cast<std::size_t>(i)][b]);
  }
  const std::size_t diag = m0.size() + 1;
  s << "0 " << diag << " 1 1 " << in.margin << "\n";
  s << "6 " << diag << " 1 1 1\n";
  s << "7 " << diag << " 2 2 1\n";
  return s.str();
}

std::optional<Variables> parse_solution(const std::string& text) {
  std::istringstream s(text);
  double y[kVars];
  for (double& value : y) {
    if (!(s >> value) || !std::isfinite(value)) return std::nullopt;
  }
  return from_y(y);
}

void closed_loop_poles(const Plant& p, const Eigen::RowVector2d& k, std::complex<double> out[2]) {
  const Eigen::Matrix2d acl = p.a + p.bu * k;
  const Eigen::EigenSolver<Eigen::Matrix2d> es(acl);
  out[0] = es.eigenvalues()(0);
  out[1] = es.eigenvalues()(1);
}

Design synthesise(const DesignInput& in, const std::string& csdp,
                  const std::filesystem::path& work) {
  Design best;
  const Plant p = chen_plant(in);
  std::filesystem::create_directories(work);
  for (int n = 0; n < in.eta_points; ++n) {
    const double f = in.eta_points > 1 ? static_cast<double>(n) / (in.eta_points - 1) : 0.0;
    const double eta = in.eta_min * std::pow(in.eta_max / in.eta_min, f);
    const auto problem = work / fmt::format("chen_eta{}.dat-s", n);
    const auto solution = work / fmt::format("chen_eta{}.sol", n);
    const auto log = work / fmt::format("chen_eta{}.log", n);
    {
      std::ofstream o(problem);
      o << sdpa_problem(in, eta);
    }
    std::filesystem::remove(solution);
    const std::string cmd = fmt::format("\"{}\" \"{}\" \"{}\" > \"{}\" 2>&1", csdp,
                                        problem.string(), solution.string(), log.string());
    const int rc = std::system(cmd.c_str());
    ++best.solves;
    // CSDP: 0 solved, 3 partial success; anything else is infeasible or failed.
    const int status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    if (status != 0 && status != 3) continue;
    std::ifstream sol(solution);
    std::stringstream text;
    text << sol.rdbuf();
    const auto vars = parse_solution(text.str());
    if (!vars) continue;
    // Accept only what the LMIs confirm at the solution (not the solver's word).
    double worst = -std::numeric_limits<double>::infinity();
    for (const auto& m : lmi_matrices(in, p, eta, *vars)) {
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(m);
      worst = std::max(worst, es.eigenvalues().maxCoeff());
    }
    if (!(worst < 0.0)) continue;
    if (!best.feasible || vars->gamma1 < best.vars.gamma1) {
      best.feasible = true;
      best.eta = eta;
      best.vars = *vars;
      best.k = vars->g * vars->q.inverse();
      best.max_lmi_eigenvalue = worst;
      closed_loop_poles(p, best.k, best.poles);
    }
  }
  best.message = best.feasible ? "feasible" : "no feasible η on the grid";
  return best;
}

Design least_control_bound(DesignInput& in, const std::string& csdp,
                           const std::filesystem::path& work, double tolerance) {
  int solves = 0;
  double lo = 0.0;
  double hi = in.control_bound;
  Design at_hi = synthesise(in, csdp, work);
  solves += at_hi.solves;
  for (int i = 0; i < 30 && !at_hi.feasible; ++i) {
    lo = hi;
    hi *= 2.0;
    in.control_bound = hi;
    at_hi = synthesise(in, csdp, work);
    solves += at_hi.solves;
  }
  if (!at_hi.feasible) {
    at_hi.solves = solves;
    return at_hi;
  }
  while (hi - lo > tolerance * hi) {
    const double mid = 0.5 * (lo + hi);
    in.control_bound = mid;
    Design d = synthesise(in, csdp, work);
    solves += d.solves;
    if (d.feasible) {
      hi = mid;
      at_hi = d;
    } else {
      lo = mid;
    }
  }
  in.control_bound = hi;
  at_hi.solves = solves;
  return at_hi;
}

}  // namespace ebike::lmi
