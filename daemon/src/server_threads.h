// Internal to phasecastd's server: the inproc messages between its threads, and the
// workers' state, shared by server.cpp (sockets, control, status) and pipeline.cpp (the
// receiver and worker loops).
#pragma once

#include <fmt/format.h>
#include <pthread.h>
#include <spdlog/spdlog.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstring>
#include <deque>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "metrics.h"
#include "phasecast/error.h"
#include "server.h"

namespace phasecast::daemon {

namespace threads {



// The first frame of every inproc message says what follows.
enum class Kind : char {
  kFrame = 'F',    // receiver -> worker: [meta, then meta.parts x (parts received, topic, payload)]
  kCommand = 'C',  // main -> worker: [meta]; one command waits in the worker's CommandQueue
  kStop = 'S',     // receiver -> worker: queue drained up to here, finish
  kShed = 'L',  // receiver -> worker: [meta, then meta.parts x topic] of frames shed (overloaded)
  kPublish =
      'P',  // worker/main -> receiver: [meta, then meta.parts x (topic, payload)] for the PUB
  kStopAll = 'X',  // main -> receiver: shut down
  kDone = 'D',     // worker -> receiver: finished, nothing more will come
};

struct Meta {
  Kind kind;
  std::uint32_t parts = 0;
};

inline zmq::message_t meta(Kind k, std::uint32_t parts = 0) {
  Meta m{k, parts};
  return zmq::message_t(&m, sizeof m);
}

inline Meta read_meta(const zmq::message_t& msg) {
  Meta m{};
  if (msg.size() == sizeof m) std::memcpy(&m, msg.data(), sizeof m);
  return m;
}

inline std::string worker_endpoint(int i) { return fmt::format("inproc://phasecastd-worker-{}", i); }
inline constexpr const char* kOutbox = "inproc://phasecastd-outbox";

/// Names the calling thread (top -H, perf, gdb show it; Linux keeps 15 characters).
inline void name_this_thread(const std::string& name) {
  ::pthread_setname_np(::pthread_self(), name.substr(0, 15).c_str());
}

/// Printable, bounded form of an id taken from the wire, for logs.
inline std::string printable(std::string_view s) {
  std::string out(s.substr(0, 64));
  for (char& c : out)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
  return s.size() > 64 ? out + "..." : out;
}

inline void bind_or_throw(zmq::socket_t& s, const std::string& endpoint, const char* role) {
  try {
    s.bind(endpoint);
  } catch (const zmq::error_t& e) {
    throw Error(fmt::format("cannot bind the {} socket to {}: {}", role, endpoint, e.what()));
  }
}

/// Forecast buffers handed to ZeroMQ come back here when it has sent them, so the hot
/// path reuses warm memory instead of allocating (and page-faulting) 17 KB per frame.
/// Taken by one worker, returned by ZeroMQ's I/O thread: a short lock, no contention
/// between workers (one pool each).
class BufferPool {
 public:
  using Buffer = std::vector<std::uint8_t>;
  std::unique_ptr<Buffer> take() {
    {
      std::lock_guard lock(mutex_);
      if (!free_.empty()) {
        auto b = std::move(free_.back());
        free_.pop_back();
        return b;
      }
    }
    return std::make_unique<Buffer>();
  }
  void give_back(Buffer* b) {
    std::lock_guard lock(mutex_);
    if (free_.size() < kMaxFree)
      free_.emplace_back(b);
    else
      delete b;
  }
  /// ZeroMQ's free function for a message whose hint is {pool, buffer}.
  static void release(void*, void* hint) {
    auto* h = static_cast<Hint*>(hint);
    h->pool->give_back(h->buffer);
    delete h;
  }
  struct Hint {
    BufferPool* pool;
    Buffer* buffer;
  };

 private:
  // Enough for the forecasts in flight at full load (one batch of a worker: at 6000
  // forecasts/s and 1 ms in flight, about 6); what a burst or a stalled subscriber took
  // beyond it is freed, not kept. 256 kept 4.4 MB per worker, and its scattered buffers
  // pinned as much again of the arena after a stalled subscriber had gone (64: 1.5 MB).
  static constexpr std::size_t kMaxFree = 64;
  std::mutex mutex_;
  std::vector<std::unique_ptr<Buffer>> free_;
};

/// At most one log line per reason per window; the rest are counted and reported
/// with the next line, so a flood of bad frames cannot flood the log.
class DropLog {
 public:
  void dropped(const Outcome& o, Clock::time_point now) {
    Slot& s = slots_[static_cast<int>(o.reason)];
    if (s.logged && now - s.since < kWindow) {
      ++s.suppressed;
      return;
    }
    const std::string more =
        s.suppressed
            ? fmt::format(" ({} more '{}' drops in the last {:.0f} s not logged)", s.suppressed,
                          to_string(o.reason), std::chrono::duration<double>(now - s.since).count())
            : "";
    spdlog::warn("stream '{}': dropped a pose message ({}): {}{}", printable(o.stream),
                 to_string(o.reason), o.detail, more);
    s = Slot{true, now, 0};
  }

 private:
  static constexpr auto kWindow = std::chrono::seconds(5);
  struct Slot {
    bool logged = false;
    Clock::time_point since{};
    std::uint64_t suppressed = 0;
  };
  std::array<Slot, kDropReasons> slots_{};
};

}  // namespace threads

struct Server::Command {
  Op op;
  std::string stream;                         // kReset
  std::shared_ptr<const ServingModel> model;  // kSetModel
  bool expire = false;                        // kSnapshot: drop idle streams first
  bool existed = false;                       // kReset result
  proto::DaemonStatus status;                 // kSnapshot result
  LatencyHistogram latency;                   // kSnapshot result: the worker's, since it started
  std::promise<void> done;
};

/// Commands from the main thread to one worker, in order. The worker pops one for each
/// kCommand message on its inbox, so a command runs where the worker's frames stand then.
class Server::CommandQueue {
 public:
  void push(std::shared_ptr<Command> cmd) {
    const std::lock_guard lock(mutex_);
    queue_.push_back(std::move(cmd));
  }
  std::shared_ptr<Command> pop() {
    const std::lock_guard lock(mutex_);
    auto cmd = std::move(queue_.front());  // a kCommand is sent only after its push
    queue_.pop_front();
    return cmd;
  }

 private:
  std::mutex mutex_;
  std::deque<std::shared_ptr<Command>> queue_;
};

struct Server::PendingFrame {
  std::uint32_t parts = 0;  // ZeroMQ frames the message had
  zmq::message_t topic, payload;
  Clock::time_point arrived;  // read off the inbox
};

struct Server::Worker {
  Worker(int i, zmq::context_t& ctx, std::shared_ptr<const ServingModel> model, const DaemonConfig& config,
         std::shared_ptr<StreamBudget> budget)
      : index(i),
        inbox(ctx, zmq::socket_type::pull),
        outbox(ctx, zmq::socket_type::push),
        table(std::move(model), config, std::move(budget)) {
    inbox.set(zmq::sockopt::rcvhwm,
              0);  // bounded in frames by `queued` (the receiver sheds beyond it)
    inbox.set(zmq::sockopt::linger, 0);
    threads::bind_or_throw(inbox, threads::worker_endpoint(i), "worker inbox");
    outbox.set(zmq::sockopt::sndhwm, config.worker_queue);
    outbox.set(zmq::sockopt::linger, -1);  // in-process: every forecast reaches the receiver
    outbox.connect(threads::kOutbox);
  }
  int index;
  zmq::socket_t inbox, outbox;
  StreamTable table;
  threads::DropLog log;
  std::atomic<std::uint64_t> queued{0};  // frames handed to this worker and not yet handled
  CommandQueue commands;                 // main -> worker; each push is followed by one kCommand
  threads::BufferPool buffers;
  LatencyHistogram latency;  // the hot path's time per frame (this thread writes it, a command reads it)
  // The frames read off the inbox and not yet handled, by lane (StreamTable::lane_of).
  std::vector<PendingFrame> fast;  // handled in one go, oldest first (its capacity is kept)
  std::deque<PendingFrame> slow;   // one at a time between reads of the inbox; shed when too old
  std::deque<PendingFrame> fresh;  // new streams' frames: as `slow`, when `slow` is empty
  bool idle() const { return fast.empty() && slow.empty() && fresh.empty(); }
  bool stopping = false;      // kStop came: finish what is queued, then report done
  std::string topic_out;                   // work space of handle_frames: a forecast's topic...
  std::vector<std::uint8_t> payload_out;   // ...and its encoding
  std::vector<zmq::message_t> published;   // (topic, payload) pairs of one batch
  std::thread thread;
};

}  // namespace phasecast::daemon
