// A child process owned by the test that started it, for the end-to-end tests (tests/e2e/):
// fork + exec of a real program with its stdout and stderr appended to a log file, optionally
// with changes to the environment it inherits.
//
// Guarantees
// - No leaked children: the destructor SIGKILLs and reaps a child that has not exited, so a
//   failing assertion (or an exception) never leaves a process behind; PR_SET_PDEATHSIG kills
//   the child when the test binary dies without running destructors (crash, SIGKILL), and a
//   child whose parent already died before the prctl exits at once (126).
// - Only async-signal-safe calls between fork and exec: argv, the environment and the log path
//   are all prepared before the fork (the test binary is multi-threaded); the child only calls
//   prctl, getppid, open, dup2, execv/execve and _exit. A failed exec exits with 127.
// - exited() and wait_exit() reap the child; the exit code is 128 + signal for a killed child.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace ebike::test {

class ChildProcess {
 public:
  // fork + exec argv[0] (a path, no PATH search) with arguments argv, stdout and stderr appended
  // to log. env: variables set (or replaced) on top of the test's environment; names in `drop`
  // and those in env are removed from the inherited one first. With neither, the child inherits
  // the test's environment unchanged.
  ChildProcess(const std::vector<std::string>& argv, const std::filesystem::path& log,
               const std::map<std::string, std::string>& env = {},
               const std::vector<std::string>& drop = {}) {
    const bool own_environment = !env.empty() || !drop.empty();
    std::vector<char*> envp;
    if (own_environment) {
      for (char** e = environ; *e != nullptr; ++e) {
        const std::string entry(*e);
        const std::string name = entry.substr(0, entry.find('='));
        if (env.count(name) != 0 || std::find(drop.begin(), drop.end(), name) != drop.end())
          continue;
        env_storage_.push_back(entry);
      }
      for (const auto& [name, value] : env) env_storage_.push_back(name + "=" + value);
      envp.reserve(env_storage_.size() + 1);
      for (auto& e : env_storage_) envp.push_back(e.data());
      envp.push_back(nullptr);
    }
    std::vector<char*> args;
    args.reserve(argv.size() + 1);
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    const std::string log_path = log.string();
    const pid_t parent = ::getpid();
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
    if (pid_ == 0) {
      // Dies with the test binary, even if the test binary is killed.
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(126);
      const int fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
      if (fd >= 0) {
        ::dup2(fd, STDOUT_FILENO);
        ::dup2(fd, STDERR_FILENO);
      }
      if (own_environment)
        ::execve(args[0], args.data(), envp.data());
      else
        ::execv(args[0], args.data());
      ::_exit(127);
    }
  }
  ~ChildProcess() {
    if (!exited()) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  [[nodiscard]] pid_t pid() const { return pid_; }
  void signal(int sig) const { ::kill(pid_, sig); }

  // True once the child has exited (reaps it).
  bool exited() {
    if (exit_code_) return true;
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return true;
    }
    return false;
  }
  // The exit code (128 + signal for a killed child), nullopt if it is still running after
  // timeout (polled every 5 ms).
  std::optional<int> wait_exit(std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (!exited()) {
      if (std::chrono::steady_clock::now() >= until) {
        exited();
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return exit_code_;
  }

 private:
  std::vector<std::string> env_storage_;
  pid_t pid_ = -1;
  std::optional<int> exit_code_;
};

}  // namespace ebike::test
