#include "server.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <pthread.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstring>
#include <deque>
#include <fstream>
#include <functional>
#include <future>
#include <mutex>

#include "phasecast/error.h"
#include "phasecast/version.h"

namespace phasecast::daemon {

namespace {

using namespace std::chrono_literals;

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

zmq::message_t meta(Kind k, std::uint32_t parts = 0) {
  Meta m{k, parts};
  return zmq::message_t(&m, sizeof m);
}

Meta read_meta(const zmq::message_t& msg) {
  Meta m{};
  if (msg.size() == sizeof m) std::memcpy(&m, msg.data(), sizeof m);
  return m;
}

std::string worker_endpoint(int i) { return fmt::format("inproc://phasecastd-worker-{}", i); }
constexpr const char* kOutbox = "inproc://phasecastd-outbox";

/// The process's resident set size (Linux /proc), 0 if unavailable.
std::uint64_t resident_bytes() {
  std::ifstream statm("/proc/self/statm");
  std::uint64_t pages = 0, resident = 0;
  if (!(statm >> pages >> resident)) return 0;
  return resident * static_cast<std::uint64_t>(::sysconf(_SC_PAGESIZE));
}

/// Names the calling thread (top -H, perf, gdb show it; Linux keeps 15 characters).
void name_this_thread(const std::string& name) {
  ::pthread_setname_np(::pthread_self(), name.substr(0, 15).c_str());
}

/// Printable, bounded form of an id taken from the wire, for logs.
std::string printable(std::string_view s) {
  std::string out(s.substr(0, 64));
  for (char& c : out)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
  return s.size() > 64 ? out + "..." : out;
}

void bind_or_throw(zmq::socket_t& s, const std::string& endpoint, const char* role) {
  try {
    s.bind(endpoint);
  } catch (const zmq::error_t& e) {
    throw Error(fmt::format("cannot bind the {} socket to {}: {}", role, endpoint, e.what()));
  }
}

void set_heartbeats(zmq::socket_t& s, const DaemonConfig& c) {
  if (c.heartbeat_ivl_ms <= 0) return;
  s.set(zmq::sockopt::heartbeat_ivl, c.heartbeat_ivl_ms);
  s.set(zmq::sockopt::heartbeat_timeout, c.heartbeat_timeout_ms);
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
  static constexpr std::size_t kMaxFree = 4096;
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
  static constexpr auto kWindow = 5s;
  struct Slot {
    bool logged = false;
    Clock::time_point since{};
    std::uint64_t suppressed = 0;
  };
  std::array<Slot, kDropReasons> slots_{};
};

}  // namespace

struct Server::Command {
  Op op;
  std::string stream;                         // kReset
  std::shared_ptr<const ServingModel> model;  // kSetModel
  bool expire = false;                        // kSnapshot: drop idle streams first
  bool existed = false;                       // kReset result
  proto::DaemonStatus status;                 // kSnapshot result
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

struct Server::Worker {
  Worker(int i, zmq::context_t& ctx, std::shared_ptr<const ServingModel> model,
         const DaemonConfig& config)
      : index(i),
        inbox(ctx, zmq::socket_type::pull),
        outbox(ctx, zmq::socket_type::push),
        table(std::move(model), config) {
    inbox.set(zmq::sockopt::rcvhwm,
              0);  // bounded in frames by `queued` (the receiver sheds beyond it)
    inbox.set(zmq::sockopt::linger, 0);
    bind_or_throw(inbox, worker_endpoint(i), "worker inbox");
    outbox.set(zmq::sockopt::sndhwm, config.worker_queue);
    outbox.set(zmq::sockopt::linger, -1);  // in-process: every forecast reaches the receiver
    outbox.connect(kOutbox);
  }
  int index;
  zmq::socket_t inbox, outbox;
  StreamTable table;
  DropLog log;
  std::atomic<std::uint64_t> queued{0};  // frames handed to this worker and not yet handled
  CommandQueue commands;                 // main -> worker; each push is followed by one kCommand
  BufferPool buffers;
  std::string topic_out;                   // work space of handle_frames: a forecast's topic...
  std::vector<std::uint8_t> payload_out;   // ...and its encoding
  std::vector<zmq::message_t> published;   // (topic, payload) pairs of one batch
  std::thread thread;
};

Server::Server(DaemonConfig config)
    : config_(std::move(config)),
      context_(1),
      pose_(context_, zmq::socket_type::sub),
      forecast_(context_, zmq::socket_type::pub),
      control_(context_, zmq::socket_type::rep),
      outbox_(context_, zmq::socket_type::pull),
      main_outbox_(context_, zmq::socket_type::push),
      started_(Clock::now()) {
  config_.validate();
  if (config_.model_path.empty()) config_.model_path = default_model_path();
  model_ = ServingModel::load(config_.model_path, config_);
  const int threads = config_.threads > 0
                          ? config_.threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));

  // Pose frames in: every topic (a wrong one is counted, not silently filtered), a
  // deep queue so a burst is absorbed, and ZeroMQ's own cap far above the payload
  // limit so an oversized frame is dropped by us without disconnecting its sender.
  pose_.set(zmq::sockopt::subscribe, "");
  pose_.set(zmq::sockopt::rcvhwm, config_.rcvhwm);
  pose_.set(zmq::sockopt::maxmsgsize, static_cast<std::int64_t>(config_.hard_max_message_bytes));
  pose_.set(zmq::sockopt::linger, 0);
  set_heartbeats(pose_, config_);
  bind_or_throw(pose_, config_.pose_endpoint, "pose (SUB)");
  // Forecasts out: a PUB never blocks; a subscriber that falls sndhwm messages behind
  // loses messages (its own), never the daemon's time. Linger bounds the shutdown flush.
  forecast_.set(zmq::sockopt::sndhwm, config_.sndhwm);
  forecast_.set(zmq::sockopt::linger, config_.linger_ms);
  set_heartbeats(forecast_, config_);
  bind_or_throw(forecast_, config_.forecast_endpoint, "forecast (PUB)");
  control_.set(zmq::sockopt::maxmsgsize, static_cast<std::int64_t>(1 << 20));
  control_.set(zmq::sockopt::linger, 0);
  bind_or_throw(control_, config_.control_endpoint, "control (REP)");

  outbox_.set(zmq::sockopt::rcvhwm, config_.worker_queue);
  bind_or_throw(outbox_, kOutbox, "outbox");
  main_outbox_.connect(kOutbox);
  for (int i = 0; i < threads; ++i) {
    workers_.push_back(std::make_unique<Worker>(i, context_, model_, config_));
    main_to_worker_.emplace_back(context_, zmq::socket_type::push);
    main_to_worker_.back().set(zmq::sockopt::linger, 0);
    main_to_worker_.back().connect(worker_endpoint(i));
  }
  // Sockets were made here; each is handed to exactly one thread (thread start is the
  // full memory barrier ZeroMQ asks for when a socket changes threads).
  for (auto& w : workers_) w->thread = std::thread([this, &w] { worker_loop(*w); });
  receiver_ = std::thread([this] { receiver_loop(); });

  const Model& m = *model_->model;
  spdlog::info(
      "phasecastd {} serving {} (crc32 {:08x}: D = {}, J = {}, C = {}, {} Hz, trained by {})",
      phasecast::version(), config_.model_path.string(), m.crc32, m.channel_count(),
      m.style_count(), m.phases, m.rate_hz, m.producer);
  spdlog::info(
      "forecasts: {} steps of {:.4f} s ({} s), preset {}, lambda {}, gate {}, gap limit {} s",
      model_->steps, model_->dt_s, config_.horizon_s, config_.preset, model_->estimator.forgetting,
      model_->estimator.gate_level, model_->estimator.max_gap_s);
  spdlog::info("pose in {} (SUB), forecasts out {} (PUB), control {} (REP); {} worker threads",
               config_.pose_endpoint, config_.forecast_endpoint, config_.control_endpoint, threads);
  spdlog::info(
      "limits: payload {} bytes, {} streams, idle timeout {} s, pose queue {}, worker queue {}, "
      "subscriber queue {}",
      config_.max_payload_bytes, config_.max_streams, config_.idle_timeout_s, config_.rcvhwm,
      config_.worker_queue, config_.sndhwm);
}

Server::~Server() {
  if (!stopped_) shutdown();
  // Close every socket and terminate the context (which waits out the PUB's linger and
  // frees what is still queued) while the workers' buffer pools still exist.
  for (auto& w : workers_) {
    w->inbox.close();
    w->outbox.close();
  }
  for (auto& s : main_to_worker_) s.close();
  control_.close();
  outbox_.close();
  main_outbox_.close();
  context_.close();
}

/// The receiver thread's sockets to the workers and the batches being gathered for them.
struct Server::Receiver {
  std::vector<zmq::socket_t> to_worker;
  // Frames read in one burst go to each worker as one multipart batch, and forecasts
  // come back the same way: one hand-off (and at most one wake-up) per burst instead of
  // per frame. A burst is what has already arrived, so batching adds no latency.
  std::vector<std::vector<zmq::message_t>> batch;  // per worker: (parts, topic, payload) per frame
  std::vector<std::uint32_t> batch_frames;         // per worker: frames in its batch
  bool reading = true;                             // until kStopAll
  int done = 0;                                    // workers that have finished
};

void Server::receiver_loop() {
  name_this_thread("pcd-receiver");
  const int n = static_cast<int>(workers_.size());
  Receiver rx;
  for (int i = 0; i < n; ++i) {
    rx.to_worker.emplace_back(context_, zmq::socket_type::push);
    rx.to_worker.back().set(zmq::sockopt::sndhwm, 0);  // bounded by Worker::queued (frames), not by ZeroMQ
    rx.to_worker.back().set(zmq::sockopt::linger, 0);
    rx.to_worker.back().connect(worker_endpoint(i));
  }
  rx.batch.resize(static_cast<std::size_t>(n));
  rx.batch_frames.assign(static_cast<std::size_t>(n), 0);
  while (rx.done < n) {
    std::vector<zmq::pollitem_t> items = {{static_cast<void*>(outbox_), 0, ZMQ_POLLIN, 0}};
    if (rx.reading) items.push_back({static_cast<void*>(pose_), 0, ZMQ_POLLIN, 0});
    zmq::poll(items, -1ms);
    if (items[0].revents & ZMQ_POLLIN) forward_outbox(rx);  // forecasts first: somebody waits for them
    if (!rx.reading || items.size() < 2 || !(items[1].revents & ZMQ_POLLIN)) continue;
    read_poses(rx);
    hand_out(rx);
  }
  forecast_.close();  // waits up to linger_ms for queued forecasts to leave
}

void Server::forward_outbox(Receiver& rx) {
  for (int burst = 0; burst < 1024; ++burst) {
    zmq::message_t head;
    if (!outbox_.recv(head, zmq::recv_flags::dontwait)) break;
    const Meta m = read_meta(head);
    if (m.kind == Kind::kPublish) {  // m.parts (topic, payload) pairs
      for (std::uint32_t i = 0; i < m.parts; ++i) {
        zmq::message_t topic, payload;
        (void)outbox_.recv(topic);
        (void)outbox_.recv(payload);
        forecast_.send(topic, zmq::send_flags::sndmore | zmq::send_flags::dontwait);
        forecast_.send(payload, zmq::send_flags::dontwait);
      }
    } else if (m.kind == Kind::kStopAll && rx.reading) {
      rx.reading = false;  // nothing more comes in; every queued frame is still handled
      pose_.close();
      for (auto& s : rx.to_worker) s.send(meta(Kind::kStop), zmq::send_flags::none);
    } else if (m.kind == Kind::kDone) {
      ++rx.done;
    }
  }
}

void Server::read_poses(Receiver& rx) {
  const std::hash<std::string_view> hash;
  for (int burst = 0; burst < 1024; ++burst) {
    zmq::message_t topic;
    if (!pose_.recv(topic, zmq::recv_flags::dontwait)) break;
    std::uint32_t parts = 1;
    zmq::message_t payload;
    bool more = topic.more();
    while (more) {  // keep the first two frames, count the rest
      zmq::message_t part;
      (void)pose_.recv(part);
      more = part.more();
      if (++parts == 2) payload = std::move(part);
    }
    const auto w = hash(proto::pose_topic_stream(topic.to_string_view())) % rx.batch.size();
    rx.batch[w].emplace_back(&parts, sizeof parts);
    rx.batch[w].push_back(std::move(topic));
    rx.batch[w].push_back(std::move(payload));
    ++rx.batch_frames[w];
  }
}

void Server::hand_out(Receiver& rx) {
  for (std::size_t w = 0; w < rx.batch.size(); ++w) {
    auto& batch = rx.batch[w];
    const std::uint32_t frames = rx.batch_frames[w];
    if (batch.empty()) continue;
    // Never wait for a worker: a full queue sheds this batch (counted) instead of
    // stalling every stream behind it. An idle worker takes any batch, even one larger
    // than the limit.
    Worker& worker = *workers_[w];
    zmq::socket_t& to = rx.to_worker[w];
    const std::uint64_t queued = worker.queued.load(std::memory_order_relaxed);
    if (queued > 0 && queued + frames > static_cast<std::uint64_t>(config_.worker_queue)) {
      overloaded_.fetch_add(frames, std::memory_order_relaxed);
      // Tell the worker which streams lost a frame, so that their own counters show
      // it: only the topics go, and they are not counted as queued work.
      to.send(meta(Kind::kShed, frames), zmq::send_flags::sndmore);
      for (std::uint32_t i = 0; i < frames; ++i)
        to.send(batch[3 * i + 1], i + 1 < frames ? zmq::send_flags::sndmore : zmq::send_flags::none);
    } else {
      worker.queued.fetch_add(frames, std::memory_order_relaxed);
      to.send(meta(Kind::kFrame, frames), zmq::send_flags::sndmore);
      for (std::size_t i = 0; i < batch.size(); ++i)
        to.send(batch[i], i + 1 < batch.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
    }
    batch.clear();
    rx.batch_frames[w] = 0;
  }
}

void Server::worker_loop(Worker& w) {
  name_this_thread(fmt::format("pcd-worker-{}", w.index));
  for (;;) {
    zmq::message_t head;
    if (!w.inbox.recv(head)) continue;
    const Meta m = read_meta(head);
    if (m.kind == Kind::kFrame) {
      handle_frames(w, m.parts);
    } else if (m.kind == Kind::kShed) {  // m.parts topics
      const auto now = Clock::now();
      for (std::uint32_t i = 0; i < m.parts; ++i) {
        zmq::message_t topic;
        (void)w.inbox.recv(topic);
        w.log.dropped(w.table.shed(topic.to_string_view()), now);
      }
    } else if (m.kind == Kind::kCommand) {
      run_in_worker(w, *w.commands.pop());
    } else if (m.kind == Kind::kStop) {
      w.outbox.send(meta(Kind::kDone), zmq::send_flags::none);
      return;
    }
  }
}

void Server::handle_frames(Worker& w, std::uint32_t frames) {
  // `frames` frames of [parts received, topic, payload]; their forecasts go back as one batch.
  const auto now = Clock::now();
  for (std::uint32_t i = 0; i < frames; ++i) {
    zmq::message_t count, topic, payload;
    (void)w.inbox.recv(count);
    (void)w.inbox.recv(topic);
    (void)w.inbox.recv(payload);
    std::uint32_t parts = 0;
    if (count.size() == sizeof parts) std::memcpy(&parts, count.data(), sizeof parts);
    const Outcome o = w.table.handle(topic.to_string_view(),
                                     {static_cast<const std::uint8_t*>(payload.data()), payload.size()}, parts, now,
                                     w.topic_out, w.payload_out);
    if (!o.published) {
      w.log.dropped(o, now);
      continue;
    }
    // Hand the encoded forecast to ZeroMQ without a copy; it returns the buffer to the
    // pool once the last subscriber's copy is on the wire.
    auto* owned = new std::vector<std::uint8_t>(std::move(w.payload_out));
    w.published.emplace_back(w.topic_out.data(), w.topic_out.size());
    w.published.emplace_back(owned->data(), owned->size(), &BufferPool::release, new BufferPool::Hint{&w.buffers, owned});
    w.payload_out = std::move(*w.buffers.take());
  }
  w.queued.fetch_sub(frames, std::memory_order_relaxed);
  if (w.published.empty()) return;
  w.outbox.send(meta(Kind::kPublish, static_cast<std::uint32_t>(w.published.size() / 2)), zmq::send_flags::sndmore);
  for (std::size_t i = 0; i < w.published.size(); ++i)
    w.outbox.send(w.published[i], i + 1 < w.published.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
  w.published.clear();
}

void Server::run_in_worker(Worker& w, Command& c) {
  switch (c.op) {
    case Op::kReset:
      c.existed = w.table.reset(c.stream);
      break;
    case Op::kSetModel:
      w.table.set_model(c.model);
      break;
    case Op::kSnapshot: {
      const auto now = Clock::now();
      if (c.expire)
        if (int n = w.table.expire(now))
          spdlog::info("worker {}: dropped {} stream(s) idle for more than {} s", w.index, n, config_.idle_timeout_s);
      w.table.snapshot(now, c.status);
      break;
    }
  }
  c.done.set_value();
}

void Server::run_command(const std::shared_ptr<Command>& cmd, int worker) {
  workers_[worker]->commands.push(cmd);
  main_to_worker_[worker].send(meta(Kind::kCommand), zmq::send_flags::none);
}

std::vector<std::shared_ptr<Server::Command>> Server::broadcast(
    Op op, const std::function<void(Command&)>& fill) {
  std::vector<std::shared_ptr<Command>> cmds;
  for (int i = 0; i < static_cast<int>(workers_.size()); ++i) {
    auto c = std::make_shared<Command>();
    c->op = op;
    fill(*c);
    run_command(c, i);
    cmds.push_back(c);
  }
  return cmds;
}

proto::DaemonStatus Server::gather_status(bool expire) {
  const auto cmds = broadcast(Op::kSnapshot, [&](Command& c) { c.expire = expire; });
  proto::DaemonStatus total;
  total.uptime_s = std::chrono::duration<double>(Clock::now() - started_).count();
  total.model = config_.model_path.string();
  total.channels = model_->model->channels;
  total.rss_bytes = resident_bytes();
  total.threads = static_cast<int>(workers_.size());
  for (auto& c : cmds) {
    if (c->done.get_future().wait_for(5s) != std::future_status::ready) {
      spdlog::error("a worker did not answer a status request within 5 s");
      continue;
    }
    proto::DaemonStatus& s = c->status;
    total.frames_in += s.frames_in;
    total.forecasts_out += s.forecasts_out;
    total.streams_created += s.streams_created;
    total.streams_expired += s.streams_expired;
    for (const auto& [reason, count] : s.dropped) total.dropped[reason] += count;
    std::move(s.streams.begin(), s.streams.end(), std::back_inserter(total.streams));
  }
  if (const auto shed = overloaded_.load(std::memory_order_relaxed)) {
    total.dropped[to_string(Drop::kOverloaded)] += shed;
    total.frames_in += shed;
  }
  std::sort(total.streams.begin(), total.streams.end(),
            [](const auto& a, const auto& b) { return a.stream < b.stream; });
  return total;
}

void Server::publish_status(const proto::DaemonStatus& status) {
  const auto payload = proto::encode_status(status);
  main_outbox_.send(meta(Kind::kPublish, 1), zmq::send_flags::sndmore);
  main_outbox_.send(zmq::buffer(proto::kStatusTopic), zmq::send_flags::sndmore);
  main_outbox_.send(zmq::buffer(payload), zmq::send_flags::none);
}

void Server::log_stats(const proto::DaemonStatus& s, double interval_s) {
  proto::DaemonStatus& last = last_logged_;
  std::uint64_t dropped = 0, dropped_before = 0;
  for (const auto& [r, n] : s.dropped) dropped += n;
  for (const auto& [r, n] : last.dropped) dropped_before += n;
  std::string reasons;
  for (const auto& [r, n] : s.dropped) reasons += fmt::format(" {}={}", r, n);
  spdlog::info(
      "stats: {} streams, {:.0f} frames/s in, {:.0f} forecasts/s out, {} dropped in the last "
      "{:.0f} s; "
      "totals: {} in, {} out, {} dropped{}{}",
      s.streams.size(), (s.frames_in - last.frames_in) / interval_s,
      (s.forecasts_out - last.forecasts_out) / interval_s, dropped - dropped_before, interval_s,
      s.frames_in, s.forecasts_out, dropped, reasons.empty() ? "" : " (",
      reasons.empty() ? "" : reasons.substr(1) + ")");
  last = s;
  last.streams.clear();
}

proto::ControlReply Server::reload(const std::filesystem::path& path) {
  std::shared_ptr<const ServingModel> fresh;
  try {
    fresh = ServingModel::load(path, config_);
  } catch (const std::exception& e) {
    spdlog::error("reload rejected, still serving {}: {}", model_->path.string(), e.what());
    return proto::ControlReply{false, e.what(), std::nullopt, std::nullopt, std::nullopt};
  }
  for (auto& c : broadcast(Op::kSetModel, [&](Command& c) { c.model = fresh; }))
    c->done.get_future().wait();
  model_ = fresh;
  config_.model_path = path;
  const Model& m = *fresh->model;
  spdlog::info(
      "reloaded: now serving {} (crc32 {:08x}: D = {}, J = {}); every stream restarts on it",
      path.string(), m.crc32, m.channel_count(), m.style_count());
  return proto::ControlReply{true, {}, std::nullopt, std::nullopt, path.string()};
}

proto::ControlReply Server::handle_control(std::span<const std::uint8_t> request) {
  auto decoded = proto::decode_control(request);
  if (auto* rej = std::get_if<proto::Rejection>(&decoded)) {
    spdlog::warn("control: bad request ({}): {}", proto::to_string(rej->reason), rej->detail);
    return proto::ControlReply{false,
                               fmt::format("{}: {}", proto::to_string(rej->reason), rej->detail),
                               std::nullopt, std::nullopt, std::nullopt};
  }
  const proto::ControlRequest& req = std::get<proto::ControlRequest>(decoded);
  if (req.cmd == "status") {
    proto::ControlReply r;
    r.status = gather_status(false);
    return r;
  }
  if (req.cmd == "reset") {
    auto c = std::make_shared<Command>();
    c->op = Op::kReset;
    c->stream = *req.stream;
    run_command(c, static_cast<int>(std::hash<std::string_view>{}(c->stream) % workers_.size()));
    c->done.get_future().wait();
    spdlog::info("control: reset stream '{}'{}", c->stream,
                 c->existed ? "" : " (it did not exist)");
    proto::ControlReply r;
    r.existed = c->existed;
    return r;
  }
  return reload(req.model ? std::filesystem::path(*req.model) : config_.model_path);
}

void Server::shutdown() {
  stopped_ = true;
  main_outbox_.send(meta(Kind::kStopAll), zmq::send_flags::none);
  receiver_.join();
  for (auto& w : workers_) w->thread.join();
}

int Server::run(int signal_fd) {
  const auto status_every = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(config_.status_interval_s));
  auto next_status = Clock::now() + status_every;
  auto last_stats = Clock::now();
  for (;;) {
    std::vector<zmq::pollitem_t> items = {{static_cast<void*>(control_), 0, ZMQ_POLLIN, 0},
                                          {nullptr, signal_fd, ZMQ_POLLIN, 0}};
    const auto wait = std::max(Clock::duration::zero(), next_status - Clock::now());
    zmq::poll(items, std::chrono::duration_cast<std::chrono::milliseconds>(wait) + 1ms);
    if (items[1].revents & ZMQ_POLLIN) {
      signalfd_siginfo info{};
      if (::read(signal_fd, &info, sizeof info) == static_cast<ssize_t>(sizeof info)) {
        if (info.ssi_signo == SIGHUP) {
          spdlog::info("SIGHUP: reloading {}", config_.model_path.string());
          reload(config_.model_path);
        } else {
          spdlog::info("{}: shutting down (flushing queued frames)",
                       strsignal(static_cast<int>(info.ssi_signo)));
          shutdown();
          // The workers have finished: their tables may be read from here.
          proto::DaemonStatus total;
          for (const auto& w : workers_) w->table.snapshot(Clock::now(), total);
          std::uint64_t dropped = overloaded_.load();
          for (const auto& [r, n] : total.dropped) dropped += n;
          spdlog::info("stopped after {:.1f} s: {} pose messages in, {} forecasts out, {} dropped",
                       std::chrono::duration<double>(Clock::now() - started_).count(),
                       total.frames_in + overloaded_.load(), total.forecasts_out, dropped);
          return 0;
        }
      }
    }
    if (items[0].revents & ZMQ_POLLIN) {
      std::vector<zmq::message_t> parts;
      zmq::message_t part;
      do {
        if (!control_.recv(part)) break;
        parts.push_back(std::move(part));
      } while (parts.back().more());
      proto::ControlReply reply =
          parts.size() == 1
              ? handle_control({static_cast<const std::uint8_t*>(parts[0].data()), parts[0].size()})
              : proto::ControlReply{false,
                                    "a control request is one ZeroMQ frame holding a msgpack map",
                                    std::nullopt, std::nullopt, std::nullopt};
      control_.send(zmq::buffer(proto::encode_control_reply(reply)), zmq::send_flags::none);
    }
    if (Clock::now() >= next_status) {
      const proto::DaemonStatus s = gather_status(/*expire=*/true);
      publish_status(s);
      const double since = std::chrono::duration<double>(Clock::now() - last_stats).count();
      if (config_.stats_log_interval_s > 0 && since >= config_.stats_log_interval_s) {
        log_stats(s, since);
        last_stats = Clock::now();
      }
      next_status += status_every;
      if (next_status < Clock::now()) next_status = Clock::now() + status_every;
    }
  }
}

}  // namespace phasecast::daemon
