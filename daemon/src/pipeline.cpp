// phasecastd's data plane: the receiver thread (pose frames in, forecasts out) and the
// worker threads (one StreamTable each).
#include <cstring>
#include <functional>

#include "phasecast/proto/messages.h"
#include "server.h"
#include "server_threads.h"

namespace phasecast::daemon {

using namespace threads;
using namespace std::chrono_literals;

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
    read_inbox(w, /*wait=*/w.idle() && !w.stopping);  // and the fast lane of each batch
    handle_slow(w);
    if (w.stopping && w.idle()) {
      w.outbox.send(meta(Kind::kDone), zmq::send_flags::none);
      return;
    }
  }
}

void Server::read_inbox(Worker& w, bool wait) {
  for (;;) {
    zmq::message_t head;
    if (!w.inbox.recv(head, wait ? zmq::recv_flags::none : zmq::recv_flags::dontwait)) return;
    wait = false;
    const Meta m = read_meta(head);
    if (m.kind == Kind::kFrame) {
      // Each batch's fast frames are handled before the next batch is read, so a backlog
      // in the inbox (a flood behind a stall) never counts a steady stream's frames of
      // several batches against its fast-lane share at once.
      queue_frames(w, m.parts);
      handle_fast(w);
    } else if (m.kind == Kind::kShed) {  // m.parts topics
      const auto now = Clock::now();
      for (std::uint32_t i = 0; i < m.parts; ++i) {
        zmq::message_t topic;
        (void)w.inbox.recv(topic);
        w.log.dropped(w.table.shed(topic.to_string_view()), now);
      }
    } else if (m.kind == Kind::kCommand) {
      run_in_worker(w, *w.commands.pop());  // now, not behind queued frames: status never waits for a burst
    } else if (m.kind == Kind::kStop) {
      w.stopping = true;
    }
  }
}

void Server::queue_frames(Worker& w, std::uint32_t frames) {
  // `frames` frames of [parts received, topic, payload].
  const auto now = Clock::now();
  for (std::uint32_t i = 0; i < frames; ++i) {
    zmq::message_t count;
    PendingFrame p;
    (void)w.inbox.recv(count);
    (void)w.inbox.recv(p.topic);
    (void)w.inbox.recv(p.payload);
    if (count.size() == sizeof p.parts) std::memcpy(&p.parts, count.data(), sizeof p.parts);
    p.arrived = now;
    switch (w.table.lane_of(p.topic.to_string_view(), p.payload.size())) {
      case StreamTable::Lane::kFast: w.fast.push_back(std::move(p)); break;
      case StreamTable::Lane::kSlow: w.slow.push_back(std::move(p)); break;
      case StreamTable::Lane::kNew: w.fresh.push_back(std::move(p)); break;
    }
  }
}

void Server::handle_fast(Worker& w) {
  if (w.fast.empty()) return;
  for (PendingFrame& p : w.fast) handle(w, p, StreamTable::Lane::kFast);
  w.queued.fetch_sub(w.fast.size(), std::memory_order_relaxed);
  w.fast.clear();
  publish_batch(w);
}

void Server::shed_stale(Worker& w, std::deque<PendingFrame>& lane, StreamTable::Lane which, Clock::time_point now) {
  // A frame that waited longer than this behind other work is shed: its forecast would
  // come too late to be of use (the horizon is 0.5 s), and handling it would delay more.
  constexpr auto kMaxWait = std::chrono::milliseconds(250);
  while (!lane.empty() && now - lane.front().arrived > kMaxWait) {
    PendingFrame& p = lane.front();
    w.table.left_lane(p.topic.to_string_view(), which);
    w.log.dropped(w.table.shed(p.topic.to_string_view()), now);
    overloaded_.fetch_add(1, std::memory_order_relaxed);
    w.queued.fetch_sub(1, std::memory_order_relaxed);
    lane.pop_front();
  }
}

void Server::handle_slow(Worker& w) {
  const auto now = Clock::now();
  shed_stale(w, w.slow, StreamTable::Lane::kSlow, now);
  shed_stale(w, w.fresh, StreamTable::Lane::kNew, now);
  // Streams that exist come before streams that do not: a flood of new ids waits.
  const bool slow = !w.slow.empty();
  auto& lane = slow ? w.slow : w.fresh;
  if (lane.empty()) return;
  handle(w, lane.front(), slow ? StreamTable::Lane::kSlow : StreamTable::Lane::kNew);
  lane.pop_front();
  w.queued.fetch_sub(1, std::memory_order_relaxed);
  publish_batch(w);
}

void Server::handle(Worker& w, PendingFrame& p, StreamTable::Lane lane) {
  const auto now = Clock::now();
  w.table.left_lane(p.topic.to_string_view(), lane);
  const Outcome o = w.table.handle(p.topic.to_string_view(),
                                   {static_cast<const std::uint8_t*>(p.payload.data()), p.payload.size()}, p.parts,
                                   now, w.topic_out, w.payload_out);
  w.latency.observe(Clock::now() - now);
  if (!o.published) {
    w.log.dropped(o, now);
    return;
  }
  // Hand the encoded forecast to ZeroMQ without a copy; it returns the buffer to the
  // pool once the last subscriber's copy is on the wire.
  auto* owned = new std::vector<std::uint8_t>(std::move(w.payload_out));
  w.published.emplace_back(w.topic_out.data(), w.topic_out.size());
  w.published.emplace_back(owned->data(), owned->size(), &BufferPool::release, new BufferPool::Hint{&w.buffers, owned});
  w.payload_out = std::move(*w.buffers.take());
}

void Server::publish_batch(Worker& w) {
  if (w.published.empty()) return;
  w.outbox.send(meta(Kind::kPublish, static_cast<std::uint32_t>(w.published.size() / 2)), zmq::send_flags::sndmore);
  for (std::size_t i = 0; i < w.published.size(); ++i)
    w.outbox.send(w.published[i], i + 1 < w.published.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
  w.published.clear();
}

void Server::run_in_worker(Worker& w, Command& c) {
  switch (c.op) {
    case Op::kReset: {
      // Frames of the stream still queued were sent before the reset: they go with it.
      auto of_stream = [&](const PendingFrame& p) { return proto::pose_topic_stream(p.topic.to_string_view()) == c.stream; };
      const auto erased = std::erase_if(w.fast, of_stream) + std::erase_if(w.slow, of_stream) +
                          std::erase_if(w.fresh, of_stream);
      w.queued.fetch_sub(erased, std::memory_order_relaxed);
      c.existed = w.table.reset(c.stream);
      break;
    }
    case Op::kSetModel:
      w.table.set_model(c.model);
      break;
    case Op::kSnapshot: {
      const auto now = Clock::now();
      if (c.expire)
        if (int n = w.table.expire(now))
          spdlog::info("worker {}: dropped {} stream(s) idle for more than {} s", w.index, n, config_.idle_timeout_s);
      w.table.snapshot(now, c.status);
      c.latency = w.latency;
      break;
    }
  }
  c.done.set_value();
}

}  // namespace phasecast::daemon
