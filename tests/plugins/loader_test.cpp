// The plugin host's refusals: every kind of bad plugin, the path policy and the permission
// checks, each with the message naming what was expected and what was found.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <variant>

#include "ebike/pluginhost/plugin_host.hpp"
#include "plugin_test_support.hpp"

namespace ebike::pluginhost {
namespace {

namespace fs = std::filesystem;
using plugintest::bad_file;
using plugintest::copy_plugin;
using plugintest::kBadPluginDir;
using plugintest::TempDir;

class PluginLoaderTest : public ::testing::Test {
 protected:
  // The refusal message of loading `kind` from the bad-plugin directory ("" when it loaded).
  std::string refusal(std::string_view kind) { return plugintest::refusal(host_, kind); }
  static void expect_contains(const std::string& message, const std::string& part) {
    plugintest::expect_contains(message, part);
  }
  PluginHost host_{kBadPluginDir};
};

TEST_F(PluginLoaderTest, GoodControlPluginLoads) {
  // GIVEN the valid base of the bad plugins WHEN loaded THEN it is accepted (so each refusal below is its one defect)
  EXPECT_EQ(refusal("good_ratio"), "");
  ASSERT_NE(host_.find("ratio_half"), nullptr);
  EXPECT_EQ(host_.find("ratio_half")->params.size(), 1u);
}

TEST_F(PluginLoaderTest, MissingEntrySymbolIsRefused) {
  // GIVEN a library without ebike_plugin_entry WHEN loaded THEN refused naming the symbol
  expect_contains(refusal("missing_symbol"), "missing entry symbol 'ebike_plugin_entry'");
}

TEST_F(PluginLoaderTest, OtherAbiMajorIsRefused) {
  // GIVEN a descriptor of ABI major 2 WHEN loaded THEN refused with expected vs actual
  expect_contains(refusal("abi_major2"), "ABI major 2, expected 1");
}

TEST_F(PluginLoaderTest, OversizedAndUndersizedDescriptorsAreRefused) {
  // GIVEN struct_size 8192 and 40 WHEN loaded THEN both refused with the accepted range
  const std::string min = std::to_string(EBIKE_PLUGIN_DESCRIPTOR_SIZE_1_0);
  expect_contains(refusal("oversized"), "struct_size 8192 bytes, expected at least " + min +
                                            " (ABI 1.0) and at most 4096");
  expect_contains(refusal("undersized"), "struct_size 40 bytes, expected at least " + min);
}

TEST_F(PluginLoaderTest, MissingCallbackOfDeclaredNumericIsRefused) {
  // GIVEN a plugin declaring fixed numerics with step_q NULL WHEN loaded THEN refused naming the callback
  expect_contains(refusal("no_step_q"), "declares fixed numerics but step_q is NULL");
}

TEST_F(PluginLoaderTest, NoNumericsIsRefused) {
  // GIVEN numerics 0 WHEN loaded THEN refused
  expect_contains(refusal("no_numerics"), "numerics 0x0 declares no numerics");
}

TEST_F(PluginLoaderTest, TooManyParamsIsRefused) {
  // GIVEN param_count 65 WHEN loaded THEN refused with the limit
  expect_contains(refusal("too_many_params"), "param_count 65, expected at most 64");
}

TEST_F(PluginLoaderTest, BadParameterRangesAreRefused) {
  // GIVEN min > max, a default outside the range and a duplicate parameter WHEN loaded THEN each refused by parameter name
  expect_contains(refusal("bad_range"), "parameter 'gain': min 5 > max 1, expected min <= max");
  expect_contains(refusal("bad_default"), "parameter 'gain': default 2 outside its range [0, 1]");
  expect_contains(refusal("dup_param"), "parameter 'gain' is declared twice");
}

TEST_F(PluginLoaderTest, InvalidNameIsRefused) {
  // GIVEN the name "Bad-Name" WHEN loaded THEN refused with the allowed characters
  expect_contains(refusal("bad_name"), "name 'Bad-Name' has character 'B', expected [a-z0-9_]+");
}

TEST_F(PluginLoaderTest, DuplicateNameIsRefused) {
  // GIVEN two files declaring the name "duplicate" WHEN both are loaded THEN the second is refused naming the first
  EXPECT_EQ(refusal("dup_a"), "");
  expect_contains(refusal("dup_b"), "duplicate plugin name 'duplicate', already loaded from '" +
                                        fs::canonical(bad_file("dup_a")).string() + "'");
  EXPECT_EQ(host_.find("duplicate")->path, fs::canonical(bad_file("dup_a")));
}

TEST_F(PluginLoaderTest, RefusedPluginIsNotListed) {
  // GIVEN a refused plugin WHEN listing THEN it is absent and cannot be created
  (void)refusal("abi_major2");
  EXPECT_TRUE(host_.list().empty());
  EXPECT_TRUE(std::holds_alternative<HostError>(host_.create("ratio_half", Numeric::kFloat)));
}

TEST_F(PluginLoaderTest, LoadAllReportsEveryRefusalAndKeepsTheGoodOnes) {
  // GIVEN the bad-plugin directory WHEN load_all THEN the good ones load and each bad file gives one error
  const auto errors = host_.load_all();
  EXPECT_GE(errors.size(), 11u);
  EXPECT_NE(host_.find("ratio_half"), nullptr);
  EXPECT_NE(host_.find("throwing"), nullptr);
  for (const auto& e : errors)
    EXPECT_EQ(e.message.rfind(kBadPluginDir.string(), 0), 0u) << e.message;
}

class PluginPathPolicyTest : public ::testing::Test {
 protected:
  TempDir dir_;
  fs::path good_ = plugintest::builtin_file("ct");
};

TEST_F(PluginPathPolicyTest, PrivateDirectoryLoads) {
  // GIVEN a 0755 directory with a 0755 copy WHEN loaded by file name THEN accepted
  copy_plugin(good_, dir_.path());
  PluginHost host(dir_.path());
  auto r = host.load(good_.filename());
  ASSERT_TRUE(std::holds_alternative<std::string>(r)) << std::get<HostError>(r).message;
  EXPECT_EQ(std::get<std::string>(r), "ct");
}

TEST_F(PluginPathPolicyTest, GroupWritableDirectoryIsRefused) {
  // GIVEN a group-writable plugin directory WHEN loading THEN refused with the mode
  copy_plugin(good_, dir_.path());
  fs::permissions(dir_.path(), fs::perms(0775));
  PluginHost host(dir_.path());
  auto r = host.load(good_.filename());
  ASSERT_TRUE(std::holds_alternative<HostError>(r));
  EXPECT_NE(std::get<HostError>(r).message.find("is writable by group or others (mode 0775"),
            std::string::npos)
      << std::get<HostError>(r).message;
}

TEST_F(PluginPathPolicyTest, GroupWritableFileIsRefused) {
  // GIVEN a group-writable plugin file WHEN loading THEN refused naming the file and its mode
  const fs::path copy = copy_plugin(good_, dir_.path(), 0775);
  PluginHost host(dir_.path());
  auto r = host.load(copy);
  ASSERT_TRUE(std::holds_alternative<HostError>(r));
  EXPECT_NE(std::get<HostError>(r).message.find("file '" + fs::canonical(copy).string() +
                                                "' is writable by group or others (mode 0775"),
            std::string::npos)
      << std::get<HostError>(r).message;
}

TEST_F(PluginPathPolicyTest, SymlinkEscapingTheDirectoryIsRefused) {
  // GIVEN a symlink inside the plugin dir pointing outside it WHEN loading THEN refused as outside the directory
  const fs::path plugins = dir_.path() / "plugins";
  fs::create_directory(plugins);
  fs::permissions(plugins, fs::perms(0755));
  const fs::path outside = copy_plugin(good_, dir_.path());
  fs::create_symlink(outside, plugins / "libevil.so");
  PluginHost host(plugins);
  auto r = host.load("libevil.so");
  ASSERT_TRUE(std::holds_alternative<HostError>(r));
  EXPECT_NE(std::get<HostError>(r).message.find("resolves to '" + fs::canonical(outside).string() +
                                                "', outside the plugin directory"),
            std::string::npos)
      << std::get<HostError>(r).message;
  auto dotdot = host.load(fs::path("..") / outside.filename());
  ASSERT_TRUE(std::holds_alternative<HostError>(dotdot));
  EXPECT_NE(std::get<HostError>(dotdot).message.find("outside the plugin directory"),
            std::string::npos);
}

TEST_F(PluginPathPolicyTest, MissingFileIsRefused) {
  // GIVEN no such file WHEN loading THEN refused as unresolvable
  PluginHost host(dir_.path());
  auto r = host.load("libnothing.so");
  ASSERT_TRUE(std::holds_alternative<HostError>(r));
  EXPECT_NE(std::get<HostError>(r).message.find("cannot resolve"), std::string::npos);
}

TEST_F(PluginPathPolicyTest, FileNotOwnedByRootIsRefusedWhenRunningAsRoot) {
  // GIVEN the host runs as root and the file belongs to uid 12345 WHEN loading THEN refused naming both uids
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to chown";
  const fs::path copy = copy_plugin(good_, dir_.path());
  ASSERT_EQ(::chown(copy.c_str(), 12345, 12345), 0);
  PluginHost host(dir_.path());
  auto r = host.load(copy);
  ASSERT_TRUE(std::holds_alternative<HostError>(r));
  EXPECT_NE(std::get<HostError>(r).message.find("is owned by uid 12345, expected root (uid 0)"),
            std::string::npos)
      << std::get<HostError>(r).message;
}

}  // namespace
}  // namespace ebike::pluginhost
