/// @file
/// phasecastd's sockets and threads around the per-stream logic (streams.h).
///
///   pose SUB ──> receiver ──inproc PUSH──> worker i (StreamTable) ──inproc PUSH──┐
///                (routes by stream id)                                            v
///   forecast PUB <──────────────── receiver (also the only PUB user) <── outbox PULL
///   control ROUTER <──> main thread (status timer, reset, signals) <──> model loader thread
///   every handshake on the three ──> gatekeeper thread (ZAP: connection limit, CURVE keys)
///
/// Each stream id always goes to the same worker, so its frames stay in order and its
/// state has one owner: no lock is shared by the streams on the hot path. A ZeroMQ
/// socket is used by one thread only; threads talk through inproc sockets.
#pragma once

#include <atomic>
#include <deque>
#include <functional>
#include <memory>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "config.h"
#include "gatekeeper.h"
#include "metrics.h"
#include "model_loader.h"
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
  struct PendingFrame;  // a frame read off a worker's inbox, waiting in one of its lanes
  enum class Op { kReset, kSetModel, kSnapshot };  // what a Command asks a worker to do
  struct Command;
  class CommandQueue;
  struct Receiver;
  void receiver_loop();
  void forward_outbox(Receiver& rx);  // forecasts to the PUB; stop and done markers
  void read_poses(Receiver& rx);      // a burst of pose frames into per-worker batches
  void hand_out(Receiver& rx);        // the batches to the workers, or shed when a queue is full
  void worker_loop(Worker& w);
  /// Everything on the worker's inbox into its lanes, commands run (waiting for the first
  /// message when `wait`).
  void read_inbox(Worker& w, bool wait);
  void queue_frames(Worker& w, std::uint32_t frames);  // a batch off the inbox into the lanes
  void handle_fast(Worker& w);                         // every fast frame, its forecasts out as one batch
  void handle_slow(Worker& w);  // one slow frame (or new, when none is slow), after shedding stale ones
  void shed_stale(Worker& w, std::deque<PendingFrame>& lane, StreamTable::Lane which, Clock::time_point now);
  void handle(Worker& w, PendingFrame& p, StreamTable::Lane lane);  // one frame, its forecast to the batch
  void publish_batch(Worker& w);
  void run_in_worker(Worker& w, Command& c);            // a command, on the worker's thread
  // Control (control.cpp). An envelope is the routing frames a reply goes back with.
  using Envelope = std::vector<zmq::message_t>;
  static constexpr std::size_t kMaxControlBytes = 64 << 10;  ///< a larger request is refused with a reply
  void serve_control();  // one request off the ROUTER, answered or left to finish_reload()
  void send_reply(Envelope& envelope, const proto::ControlReply& reply);
  /// The reply, or none when it waits for a reload (the envelope is kept for it).
  std::optional<proto::ControlReply> handle_control(std::span<const std::uint8_t> request, Envelope& envelope);
  proto::ControlReply reset(const std::string& stream);
  void reload_on_signal();  // SIGHUP: the configured model, now or after the load in progress
  void reload_keys_on_signal();  // SIGHUP: the client certificate lists re-read (errors keep the old)
  void finish_reload();     // the loader's result installed (or refused) and answered
  proto::ControlReply install(const ModelLoader::Result& done);
  /// Every worker's counters and streams (`latency`: their histograms summed into it).
  proto::DaemonStatus gather_status(bool expire, LatencyHistogram* latency = nullptr);
  /// The status of this interval, to the status topic, the metrics and the stats log.
  void report_status(Clock::time_point& last_stats);
  void publish_status(const proto::DaemonStatus& status);
  void log_stats(const proto::DaemonStatus& status, double interval_s);
  /// Send a command to one worker (it sets cmd->done when it has run it).
  void run_command(const std::shared_ptr<Command>& cmd, int worker);
  /// The same command (filled in by `fill`) to every worker.
  std::vector<std::shared_ptr<Command>> broadcast(Op op, const std::function<void(Command&)>& fill);
  void shutdown();
  /// The forecast PUB's high-water mark: zmq.subscriber_queue_bytes over one forecast's size.
  int subscriber_hwm() const;
  /// Give freed heap back to the system (malloc_trim), at most every kTrimEvery: memory a
  /// burst or a stalled subscriber took returns once they are gone.
  void return_memory();

  DaemonConfig config_;
  std::shared_ptr<const ServingModel> model_;
  zmq::context_t context_;
  std::unique_ptr<Gatekeeper> gatekeeper_;   // admits connections to the three public sockets
  std::unique_ptr<Metrics> metrics_;         // the /metrics page ([metrics] endpoint), or none
  zmq::socket_t pose_, forecast_, control_;  // the three public sockets (control: ROUTER)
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
  ModelLoader loader_;
  std::optional<Envelope> reload_waiter_;  // the request the load in progress answers
  bool sighup_pending_ = false;            // a SIGHUP came during a load: reload after it
  Clock::time_point last_trim_{};          // return_memory()
};

}  // namespace phasecast::daemon
