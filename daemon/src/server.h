/// @file
/// phasecastd's sockets and threads around the per-stream logic (streams.h).
///
///   pose SUB ──> receiver ──inproc PUSH──> worker i (StreamTable) ──inproc PUSH──┐
///                (routes by stream id)                                            v
///   forecast PUB <──────────────── receiver (also the only PUB user) <── outbox PULL
///   control REP <──> main thread (status timer, reload, reset, signals)
///
/// Each stream id always goes to the same worker, so its frames stay in order and its
/// state has one owner: no lock is shared by the streams on the hot path. A ZeroMQ
/// socket is used by one thread only; threads talk through inproc sockets.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "config.h"
#include "streams.h"

namespace phasecast::daemon {

class Server {
 public:
  /// Loads the model and binds every socket; throws Error (which endpoint, which file).
  explicit Server(DaemonConfig config);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Serve until SIGINT or SIGTERM arrives on `signal_fd` (a signalfd for SIGINT,
  /// SIGTERM and SIGHUP, which the caller has blocked in every thread); SIGHUP reloads.
  /// Returns the process exit code.
  int run(int signal_fd);

 private:
  struct Worker;
  enum class Op { kReset, kSetModel, kSnapshot };  // what a Command asks a worker to do
  struct Command;
  class CommandQueue;
  struct Receiver;
  void receiver_loop();
  void forward_outbox(Receiver& rx);  // forecasts to the PUB; stop and done markers
  void read_poses(Receiver& rx);      // a burst of pose frames into per-worker batches
  void hand_out(Receiver& rx);        // the batches to the workers, or shed when a queue is full
  void worker_loop(Worker& w);
  void handle_frames(Worker& w, std::uint32_t frames);  // a batch of frames in, its forecasts out
  void run_in_worker(Worker& w, Command& c);            // a command, on the worker's thread
  proto::ControlReply handle_control(std::span<const std::uint8_t> request);
  proto::ControlReply reload(const std::filesystem::path& path);
  proto::DaemonStatus gather_status(bool expire);
  void publish_status(const proto::DaemonStatus& status);
  void log_stats(const proto::DaemonStatus& status, double interval_s);
  /// Send a command to one worker (it sets cmd->done when it has run it).
  void run_command(const std::shared_ptr<Command>& cmd, int worker);
  /// The same command (filled in by `fill`) to every worker.
  std::vector<std::shared_ptr<Command>> broadcast(Op op, const std::function<void(Command&)>& fill);
  void shutdown();

  DaemonConfig config_;
  std::shared_ptr<const ServingModel> model_;
  zmq::context_t context_;
  zmq::socket_t pose_, forecast_, control_;  // the three public sockets
  zmq::socket_t outbox_;                     // PULL: forecasts and markers for the PUB (receiver)
  zmq::socket_t main_outbox_;                // PUSH into outbox_ (main thread: status, stop)
  std::vector<zmq::socket_t>
      main_to_worker_;  // PUSH into each worker's inbox (main thread: commands)
  std::vector<std::unique_ptr<Worker>> workers_;
  std::thread receiver_;
  std::atomic<std::uint64_t> overloaded_{0};
  std::chrono::steady_clock::time_point started_;
  bool stopped_ = false;
  proto::DaemonStatus last_logged_;  // counters at the last stats line (main thread)
};

}  // namespace phasecast::daemon
