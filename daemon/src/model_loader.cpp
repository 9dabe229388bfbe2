#include "model_loader.h"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "phasecast/error.h"

namespace phasecast::daemon {

std::filesystem::path model_in_dir(const std::string& requested, const std::filesystem::path& models_dir) {
  namespace fs = std::filesystem;
  if (models_dir.empty())
    throw Error("a reload may not name a model file: the daemon has no models directory ([model] dir)");
  const Error refused("model '" + requested + "' is refused: a reload may name only a file in the models directory");
  const fs::path p(requested);
  const fs::path name = p.filename();
  if (name.empty() || name == "." || name == "..") throw refused;
  std::error_code ec;
  const fs::path dir = fs::canonical(models_dir, ec);
  if (ec) throw Error("the models directory " + models_dir.string() + " cannot be resolved: " + ec.message());
  if (p.has_parent_path()) {
    // The parent resolved (symbolic links followed, `..` removed) must be the directory itself.
    const fs::path parent = fs::canonical(p.is_absolute() ? p.parent_path() : models_dir / p.parent_path(), ec);
    if (ec || parent != dir) throw refused;
  }
  return dir / name;
}

ModelLoader::ModelLoader(const DaemonConfig& config) : config_(config) {
  event_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (event_fd_ < 0) throw Error(std::string("cannot create the model loader's eventfd: ") + std::strerror(errno));
  thread_ = std::thread([this] { run(); });
}

ModelLoader::~ModelLoader() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_one();
  thread_.join();
  ::close(event_fd_);
}

bool ModelLoader::start(Job job) {
  if (busy_) return false;
  busy_ = true;
  {
    std::lock_guard lock(mutex_);
    job_ = std::move(job);
  }
  wake_.notify_one();
  return true;
}

std::optional<ModelLoader::Result> ModelLoader::take() {
  std::uint64_t count = 0;
  if (::read(event_fd_, &count, sizeof count) != static_cast<ssize_t>(sizeof count)) return std::nullopt;
  std::lock_guard lock(mutex_);
  if (!result_) return std::nullopt;
  std::optional<Result> out = std::move(result_);
  result_.reset();
  busy_ = false;
  return out;
}

void ModelLoader::run() {
  for (;;) {
    Job job;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || job_; });
      if (stop_) return;
      job = std::move(*job_);
      job_.reset();
    }
    Result r{job, nullptr, {}};
    try {
      r.model = ServingModel::load(job.path, config_, job.follow_symlink);
    } catch (const std::exception& e) {
      r.error = e.what();
    }
    {
      std::lock_guard lock(mutex_);
      result_ = std::move(r);
    }
    const std::uint64_t one = 1;
    (void)!::write(event_fd_, &one, sizeof one);
  }
}

}  // namespace phasecast::daemon
