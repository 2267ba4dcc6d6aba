// The offline LMI design tool (service/lmi_design, ebike-lmi-design): what it synthesises with
// CSDP must satisfy Chen's LMIs (22), (25), (29), checked here by eigenvalues of matrices
// built in this file from the seed's equations (not the tool's code, not the solver's word),
// and must stabilise the loop. Skips when the tool or the `csdp` program is absent.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace ebike {
namespace {

#ifdef EBIKE_LMI_DESIGN_TOOL
constexpr const char* kTool = EBIKE_LMI_DESIGN_TOOL;
#else
constexpr const char* kTool = "";
#endif

bool csdp_available() { return std::system("command -v csdp > /dev/null 2>&1") == 0; }

// "key = value" lines of the tool's TOML output (numbers only).
std::map<std::string, double> read_result(const std::filesystem::path& file) {
  std::map<std::string, double> out;
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line)) {
    const auto eq = line.find(" = ");
    if (eq == std::string::npos) continue;
    std::istringstream value(line.substr(eq + 3));
    double v = 0.0;
    if (value >> v) out[line.substr(0, eq)] = v;
  }
  return out;
}

int run_tool(const std::string& args) {
  // In a cross tree the tool is a target binary: the shell that std::system starts is the
  // host's, so it runs the tool through the same emulator ctest runs this test with.
  const std::string cmd =
      std::string(EBIKE_TOOL_LAUNCHER) + "\"" + kTool + "\" " + args + " > /dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// Largest eigenvalue of each of Chen's LMI matrices at (Q, g, η, η_d, γ1), from the seed:
// eq (14) plant, (22), (25) for z_u, (29) for d1 → z_e (γ1) and v_d → z_u (γ2), and −Q.
std::vector<double> lmi_max_eigenvalues(const std::map<std::string, double>& r) {
  const double b = r.at("radius_m") / r.at("inertia_kg_m2");
  Eigen::Matrix2d a;
  a << 0, 0, -1, 0;
  Eigen::Vector2d bu(b, 0);
  Eigen::Matrix<double, 2, 4> bd;
  bd << b, -b, -b, 0, 0, 0, 0, 1;
  Eigen::Matrix2d q;
  q << r.at("q11"), r.at("q12"), r.at("q12"), r.at("q22");
  Eigen::RowVector2d g(r.at("g1"), r.at("g2"));
  const double eta = r.at("eta");
  const double eta_d = r.at("eta_d");
  const double gamma1 = r.at("gamma1");
  const double gamma2 = r.at("gamma2");
  const double z = r.at("control_bound");
  const double d2 = r.at("rider_bound") * r.at("rider_bound") +
                    r.at("tire_bound") * r.at("tire_bound") +
                    r.at("slope_bound") * r.at("slope_bound") +
                    r.at("command_bound_mps") * r.at("command_bound_mps");
  const Eigen::Matrix2d he = q * a.transpose() + g.transpose() * bu.transpose() + a * q + bu * g;
  std::vector<Eigen::MatrixXd> m;
  Eigen::MatrixXd l22 = Eigen::MatrixXd::Zero(6, 6);  // eq (22)
  l22 << (he + eta * d2 * q), bd, bd.transpose(), -eta * Eigen::Matrix4d::Identity();
  m.push_back(l22);
  // Eq (25), i = z_u: (D_d d)_2 = 0; (C_z Q + D_u g)_2 = g.
  Eigen::MatrixXd l25 = Eigen::MatrixXd::Zero(4, 4);
  l25.topLeftCorner(2, 2) = -z * z * q;
  l25.block(2, 0, 1, 2) = g;
  l25.block(3, 0, 1, 2) = g;
  l25.block(0, 2, 2, 1) = g.transpose();
  l25.block(0, 3, 2, 1) = g.transpose();
  l25(2, 2) = -1.0;
  l25(3, 3) = -eta_d;
  m.push_back(l25);
  // Eq (29), γ1: B_d1 = first three columns, D_d1 = 0, C_z1 Q + D_u1 g = (−q11, −q12).
  Eigen::MatrixXd l29a = Eigen::MatrixXd::Zero(6, 6);
  l29a.topLeftCorner(2, 2) = he;
  l29a.block(0, 2, 2, 3) = bd.leftCols(3);
  l29a.block(2, 0, 3, 2) = bd.leftCols(3).transpose();
  l29a.block(2, 2, 3, 3) = -gamma1 * Eigen::Matrix3d::Identity();
  l29a(5, 0) = l29a(0, 5) = -q(0, 0);
  l29a(5, 1) = l29a(1, 5) = -q(0, 1);
  l29a(5, 5) = -gamma1;
  m.push_back(l29a);
  // Eq (29), γ2: B_d2 = (0, 1)ᵀ, D_d2 = 0, C_z2 Q + D_u2 g = g.
  Eigen::MatrixXd l29b = Eigen::MatrixXd::Zero(4, 4);
  l29b.topLeftCorner(2, 2) = he;
  l29b(1, 2) = l29b(2, 1) = 1.0;
  l29b(2, 2) = -gamma2;
  l29b.block(3, 0, 1, 2) = g;
  l29b.block(0, 3, 2, 1) = g.transpose();
  l29b(3, 3) = -gamma2;
  m.push_back(l29b);
  m.push_back(-q);
  std::vector<double> out;
  for (const auto& x : m) {
    out.push_back(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(x).eigenvalues().maxCoeff());
  }
  return out;
}

class LmiDesignTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (std::string(kTool).empty()) GTEST_SKIP() << "ebike-lmi-design not built";
    if (!csdp_available())
      GTEST_SKIP() << "csdp not found on PATH (Debian package coinor-csdp): LMI design not tested";
    dir_ = std::filesystem::temp_directory_path() /
           ("ebike-lmi-test-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "-" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  void expect_design_holds(const std::map<std::string, double>& r) {
    const auto eig = lmi_max_eigenvalues(r);
    ASSERT_EQ(eig.size(), 5u);
    for (std::size_t i = 0; i < eig.size(); ++i) EXPECT_LT(eig[i], 0.0) << "LMI " << i;
    // k = g Q⁻¹ as the tool says, and A + B_u k is Hurwitz.
    Eigen::Matrix2d q;
    q << r.at("q11"), r.at("q12"), r.at("q12"), r.at("q22");
    const Eigen::RowVector2d k = Eigen::RowVector2d(r.at("g1"), r.at("g2")) * q.inverse();
    EXPECT_NEAR(k(0), r.at("k1"), 1e-9 * (1.0 + std::abs(k(0))));
    EXPECT_NEAR(k(1), r.at("k2"), 1e-9 * (1.0 + std::abs(k(1))));
    const double b = r.at("radius_m") / r.at("inertia_kg_m2");
    Eigen::Matrix2d acl;
    acl << b * k(0), b * k(1), -1.0, 0.0;
    const Eigen::Vector2cd poles = acl.eigenvalues();
    EXPECT_LT(poles(0).real(), 0.0);
    EXPECT_LT(poles(1).real(), 0.0);
    // The same structure as Chen's gain: negative speed feedback, positive integral gain.
    EXPECT_LT(k(0), 0.0);
    EXPECT_GT(k(1), 0.0);
  }
  std::filesystem::path dir_;
};

// GIVEN the seed's EL-168 bounds as printed (z_2,max = 0.6998 beside |rΔW_α| = 3.1812) WHEN synthesised THEN no gain exists: a constant disturbance larger than the control bound cannot be held in a bounded invariant set, so (22) with (25) is infeasible
TEST_F(LmiDesignTest, SeedBoundsAsPrintedAreInfeasible) {
  EXPECT_EQ(run_tool("--work-dir \"" + dir_.string() + "\""), 1);
}

// GIVEN the seed's EL-168 plant and bounds WHEN the tool searches the least feasible control bound THEN the gain it returns satisfies every LMI it was built from and stabilises the loop
TEST_F(LmiDesignTest, LeastFeasibleBoundGainSatisfiesItsLmis) {
  const auto out = dir_ / "result.toml";
  ASSERT_EQ(run_tool("--find-control-bound --work-dir \"" + dir_.string() + "\" -o \"" +
                     out.string() + "\""),
            0);
  const auto r = read_result(out);
  // At least the torque that balances the worst constant disturbance along B_d's first row,
  // Δτ_m + Δτ_r + rΔW_α = 5.03 kgf·m.
  EXPECT_GE(r.at("control_bound"), 0.6998 + 1.1503 + 3.1812);
  expect_design_holds(r);
  RecordProperty("k1", ::testing::PrintToString(r.at("k1")));
  RecordProperty("k2", ::testing::PrintToString(r.at("k2")));
  RecordProperty("control_bound", ::testing::PrintToString(r.at("control_bound")));
}

// GIVEN another bike from a TOML file (heavier inertia, SI bounds, γ2 = 5000: with r/I = 0.029 the γ2 = 500 of the seed leaves no room for the gain) WHEN synthesised at a feasible control bound THEN the gain satisfies its LMIs and stabilises the loop
TEST_F(LmiDesignTest, TomlBikeGainSatisfiesItsLmis) {
  const auto cfg = dir_ / "bike.toml";
  {
    std::ofstream f(cfg);
    f << "[plant]\nradius_m = 0.35\ninertia_kg_m2 = 12.0\n"
         "[bounds]\nrider_torque = 2.0\ntire_torque = 1.0\nslope_torque = 3.0\n"
         "command_speed_mps = 2.0\ncontrol_torque = 40.0\n[design]\ngamma2 = 5000.0\n"
         "eta_points = 15\n";
  }
  const auto out = dir_ / "result.toml";
  ASSERT_EQ(run_tool("-c \"" + cfg.string() + "\" --work-dir \"" + dir_.string() + "\" -o \"" +
                     out.string() + "\""),
            0);
  const auto r = read_result(out);
  EXPECT_DOUBLE_EQ(r.at("radius_m"), 0.35);
  EXPECT_DOUBLE_EQ(r.at("inertia_kg_m2"), 12.0);
  expect_design_holds(r);
}

// GIVEN --help WHEN run THEN the tool documents itself and exits 0
TEST_F(LmiDesignTest, HelpWorks) { EXPECT_EQ(run_tool("--help"), 0); }

}  // namespace
}  // namespace ebike
