// The assistd program: --help, a short run with --duration-s, configuration errors.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "daemon_test_support.hpp"

namespace ebike::assistd {
namespace {

class AssistdProgramTest : public ::testing::Test {
 protected:
  // Runs the program with a shell command line; returns the exit code, output in out.
  static int run(const std::string& args, std::string& out) {
    const std::string cmd = std::string(EBIKE_ASSISTD_PATH) + " " + args + " 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    if (p == nullptr) return -1;
    char buf[512];
    while (std::fgets(buf, sizeof buf, p) != nullptr) out += buf;
    const int status = pclose(p);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
};

TEST_F(AssistdProgramTest, HelpListsTheFlags) {
  // GIVEN --help WHEN run THEN it exits 0 and lists --config, --numeric and --duration-s
  std::string out;
  EXPECT_EQ(run("--help", out), 0);
  EXPECT_NE(out.find("--config"), std::string::npos);
  EXPECT_NE(out.find("--numeric"), std::string::npos);
  EXPECT_NE(out.find("--duration-s"), std::string::npos);
}

TEST_F(AssistdProgramTest, ShortSimRunWritesTelemetryAndExitsCleanly) {
  // GIVEN the sim backend for 0.3 s at 500 µs with a CSV log WHEN run THEN it exits 0 and the CSV holds about 600 rows
  const auto dir = test::make_plugin_dir("program", {"noassist", "proportional"}, {});
  const auto csv = dir / "t.csv";
  std::string out;
  const int rc = run("--plugin-dir " + dir.string() +
                         " --strategy proportional --numeric fixed --backend sim"
                         " --period-us 500 --duration-s 0.3 --no-realtime --socket " +
                         (dir / "s.sock").string() + " --telemetry-csv " + csv.string(),
                     out);
  EXPECT_EQ(rc, 0) << out;
  std::ifstream in(csv);
  std::string line;
  int rows = -1;  // the header
  while (std::getline(in, line)) ++rows;
  EXPECT_GT(rows, 400) << out;
  EXPECT_LT(rows, 800);
  std::filesystem::remove_all(dir);
}

TEST_F(AssistdProgramTest, ConfigErrorExitsTwoNamingTheKey) {
  // GIVEN a config file with an unknown key WHEN run THEN it exits 2 and names the key
  const auto path = std::filesystem::temp_directory_path() /
                    ("ebike_bad_" + std::to_string(::getpid()) + ".toml");
  std::ofstream(path) << "[loop]\nperiod = 3\n";
  std::string out;
  EXPECT_EQ(run("--config " + path.string(), out), 2);
  EXPECT_NE(out.find("loop.period"), std::string::npos) << out;
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace ebike::assistd
