/// @file
/// A small HTTP and WebSocket server on one port (websocketpp on standalone asio, one
/// thread), for `phasecast view`. The header is plain C++17 and holds no websocketpp type:
/// websocketpp 0.8 does not compile as C++20, so web_server.cpp is built as C++17 on its
/// own and the rest of the CLI only sees this interface.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace phasecast::cli {

class WebServer {
 public:
  struct Reply {
    int status = 200;
    std::string content_type = "text/plain";
    std::string body;
  };
  using Client = std::uint64_t;  ///< one WebSocket connection, numbered from 1 in order of arrival
  struct Handlers {
    std::function<Reply(const std::string& path)> http;             ///< a plain GET (path without the query)
    std::function<void(Client, const std::string& address)> opened;  ///< a WebSocket connected
    std::function<void(Client)> closed;                              ///< and left (it is gone when called)
    std::function<void(Client, const std::string& text)> message;    ///< a text message from it
  };

  explicit WebServer(Handlers handlers);
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  /// Listen on ADDRESS:PORT (an IPv4 or IPv6 address). Throws std::runtime_error naming
  /// the address and why (in use, not an address, not permitted).
  void listen(const std::string& address, int port);
  /// Run the handlers and timers on the calling thread until stop().
  void run();
  /// Close every connection and return from run() (call it on run()'s thread: a timer).
  void stop();
  /// Call `fn` on run()'s thread after `ms` milliseconds.
  void after(long ms, std::function<void()> fn);

  /// Send `payload` to `client` (nothing if it has gone) as one message: a text frame, or a
  /// binary one. websocketpp checks the UTF-8 of every text frame it sends, which for the
  /// view's states (JSON, 60 a second) was a tenth of the bridge's CPU: they go as binary
  /// frames of UTF-8 JSON, and the page decodes them itself.
  enum class Frame { kText, kBinary };
  void send(Client client, const std::string& payload, Frame frame = Frame::kText);
  /// Bytes queued to `client` and not yet written to its socket (0 if it has gone).
  std::size_t unsent_bytes(Client client) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace phasecast::cli
