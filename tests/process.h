/// @file
/// Real processes and loopback ports for integration tests: spawn a program with its
/// output in a log file, signal it, wait for it with a bound, kill it if the test fails.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace phasecast::test {

/// A TCP port on 127.0.0.1 that was free a moment ago (the kernel picks it).
/// n distinct free loopback TCP ports: each socket stays bound until all n are chosen,
/// so the kernel cannot hand the same port out twice (it did: a daemon given three
/// endpoints refused two of them being one).
inline std::vector<int> free_ports(int n) {
  std::vector<int> fds, ports;
  for (int i = 0; i < n; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = 0;
    socklen_t len = sizeof addr;
    const bool ok = fd >= 0 && ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0 &&
                    ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0;
    if (fd >= 0) fds.push_back(fd);
    if (!ok) {
      for (const int f : fds) ::close(f);
      throw std::runtime_error("cannot find a free port");
    }
    ports.push_back(ntohs(addr.sin_port));
  }
  for (const int f : fds) ::close(f);
  return ports;
}

inline std::string endpoint(int port) { return "tcp://127.0.0.1:" + std::to_string(port); }

/// n distinct free loopback endpoints (free_ports).
inline std::vector<std::string> free_endpoints(int n) {
  std::vector<std::string> out;
  for (const int port : free_ports(n)) out.push_back(endpoint(port));
  return out;
}

/// A per-test scratch directory, removed at the end.
class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("phasecast-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter()++));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  static int& counter() {
    static int c = 0;
    return c;
  }
  std::filesystem::path path_;
};

class Process {
 public:
  /// Start argv[0] with stdout and stderr appended to `log`.
  Process(std::vector<std::string> argv, std::filesystem::path log) : log_(std::move(log)) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log_.c_str(), O_WRONLY | O_CREAT | O_APPEND,
                                     0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    std::vector<char*> args;
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    const int rc = posix_spawn(&pid_, args[0], &actions, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw std::runtime_error("cannot start " + argv[0]);
  }
  ~Process() {
    if (!exit_code_) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  void signal(int sig) const { ::kill(pid_, sig); }
  pid_t pid() const { return pid_; }

  /// The exit code (128 + signal if killed by one), or nullopt if still running after `timeout`.
  std::optional<int> wait_for(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!exit_code_) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_)
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      else if (std::chrono::steady_clock::now() > deadline)
        return std::nullopt;
      else
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return exit_code_;
  }
  bool running() { return !wait_for(std::chrono::milliseconds(0)); }

  std::string log() const {
    std::ifstream in(log_);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

 private:
  pid_t pid_ = -1;
  std::filesystem::path log_;
  std::optional<int> exit_code_;
};

/// Run a program to completion (bounded); returns its exit code, output in `log`.
inline int run(std::vector<std::string> argv, const std::filesystem::path& log,
               std::chrono::milliseconds timeout = std::chrono::seconds(120)) {
  Process p(std::move(argv), log);
  const auto rc = p.wait_for(timeout);
  if (!rc) throw std::runtime_error("timed out: " + p.log());
  return *rc;
}

}  // namespace phasecast::test
