#include "plot.h"

#include <fmt/format.h>
#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "phasecast/error.h"

extern char** environ;

namespace phasecast::cli {

namespace {
constexpr const char* kPython = "/usr/bin/python3";  // Debian's, which has python3-matplotlib
constexpr const char* kScript = "plot_eval.py";

/// The directory of the running binary (empty if /proc is not there).
std::filesystem::path binary_dir() {
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::path() : exe.parent_path();
}
}  // namespace

std::filesystem::path plot_script() {
  if (const char* env = std::getenv("PHASECAST_PLOT_SCRIPT"); env && *env) return env;
  std::vector<std::filesystem::path> candidates;
  if (const auto bin = binary_dir(); !bin.empty()) {
    candidates.push_back(bin / kScript);                                     // installed beside the binary
    candidates.push_back(bin.parent_path() / "share" / "phasecast" / kScript);  // or in the prefix's share/
  }
  candidates.emplace_back(PHASECAST_SOURCE_PLOT_SCRIPT);  // a build tree's sources
  std::string looked;
  for (const auto& c : candidates) {
    if (std::filesystem::exists(c)) return c;
    looked += (looked.empty() ? "" : ", ") + c.string();
  }
  throw Error(fmt::format("{} is in none of {} (set PHASECAST_PLOT_SCRIPT)", kScript, looked));
}

void draw_plot(const std::string& mode, const std::filesystem::path& in, const std::filesystem::path& png) {
  const std::string script = plot_script().string();
  std::vector<std::string> args = {kPython, script, mode, in.string(), png.string()};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string shown = fmt::format("{}", fmt::join(args, " "));
  pid_t pid = 0;
  if (const int err = posix_spawn(&pid, kPython, nullptr, nullptr, argv.data(), environ); err != 0)
    throw Error(fmt::format("plotting: cannot run {}: {}", kPython, std::strerror(err)));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw Error(fmt::format("plotting: waiting for '{}': {}", shown, std::strerror(errno)));
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw Error(fmt::format("plotting failed ('{}' exited {}); is python3-matplotlib installed?", shown,
                            WIFEXITED(status) ? WEXITSTATUS(status) : -1));
}

}  // namespace phasecast::cli
