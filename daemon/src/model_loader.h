/// @file
/// Model reloads off the main thread. A model file is read, checked and prepared (its
/// basis table built) on a thread of its own, so that control requests and signals are
/// served meanwhile whatever the file is; the main thread is woken through an eventfd
/// when the result is ready. One load at a time.
///
/// Which files a control request may name: only those directly in the configured models
/// directory ([model] dir), found by name, and not through a symbolic link. The errors
/// for a path outside it say nothing about what is there.
#pragma once

#include <condition_variable>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "config.h"
#include "streams.h"

namespace phasecast::daemon {

/// The file a request's `model` names: `requested` (a name, or a path whose directory is
/// `models_dir`) inside models_dir. Throws Error, saying only that it is refused, when
/// models_dir is empty or the file would lie anywhere else.
std::filesystem::path model_in_dir(const std::string& requested, const std::filesystem::path& models_dir);

class ModelLoader {
 public:
  struct Job {
    std::filesystem::path path;
    bool follow_symlink = true;  ///< false for a file a request named
    bool force = false;          ///< a new channel layout may replace the served one
    std::string origin;          ///< who asked, for the log ("SIGHUP", "control")
  };
  struct Result {
    Job job;
    std::shared_ptr<const ServingModel> model;  ///< null when the load failed
    std::string error;
  };

  explicit ModelLoader(const DaemonConfig& config);
  ~ModelLoader();  // waits for a load in progress (bounded: a regular file of capped size)
  ModelLoader(const ModelLoader&) = delete;
  ModelLoader& operator=(const ModelLoader&) = delete;

  /// Readable (poll) when a result is ready for take().
  int ready_fd() const { return event_fd_; }
  bool busy() const { return busy_; }
  /// Start loading; false (and nothing started) while another load is in progress.
  bool start(Job job);
  /// The finished load, once ready_fd() was readable; it frees the loader for the next.
  std::optional<Result> take();

 private:
  void run();

  DaemonConfig config_;
  int event_fd_ = -1;
  bool busy_ = false;  // main thread only: started and not yet taken
  std::mutex mutex_;
  std::condition_variable wake_;
  std::optional<Job> job_;        // under mutex_
  std::optional<Result> result_;  // under mutex_
  bool stop_ = false;             // under mutex_
  std::thread thread_;
};

}  // namespace phasecast::daemon
