// WebServer (web_server.h) on websocketpp's asio transport, without TLS. Built as C++17
// (tools/CMakeLists.txt): websocketpp 0.8's templates are not valid C++20.
#define ASIO_STANDALONE
#include "web_server.h"

#include <map>
#include <stdexcept>
#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

namespace phasecast::cli {

using Endpoint = websocketpp::server<websocketpp::config::asio>;
using Hdl = websocketpp::connection_hdl;

struct WebServer::Impl {
  Handlers handlers;
  mutable Endpoint endpoint;      // get_con_from_hdl is not const
  std::map<Client, Hdl> clients;  // run()'s thread only
  std::map<Hdl, Client, std::owner_less<Hdl>> ids;
  Client next = 1;

  Endpoint::connection_ptr connection(Client c) const {
    const auto it = clients.find(c);
    if (it == clients.end()) return nullptr;
    std::error_code ec;
    auto con = endpoint.get_con_from_hdl(it->second, ec);
    return ec ? nullptr : con;
  }
  void http(Hdl h) {
    auto con = endpoint.get_con_from_hdl(h);
    const std::string resource = con->get_resource();
    const Reply r = handlers.http(resource.substr(0, resource.find('?')));
    con->set_status(static_cast<websocketpp::http::status_code::value>(r.status));
    con->append_header("Content-Type", r.content_type);
    con->append_header("Cache-Control", "no-store");
    con->set_body(r.body);
  }
  void open(Hdl h) {
    const Client c = next++;
    clients[c] = h;
    ids[h] = c;
    handlers.opened(c, endpoint.get_con_from_hdl(h)->get_remote_endpoint());
  }
  void close(Hdl h) {
    const auto it = ids.find(h);
    if (it == ids.end()) return;
    const Client c = it->second;
    ids.erase(it);
    clients.erase(c);
    handlers.closed(c);
  }
};

WebServer::WebServer(Handlers handlers) : impl_(std::make_unique<Impl>()) {
  impl_->handlers = std::move(handlers);
  Endpoint& e = impl_->endpoint;
  e.clear_access_channels(websocketpp::log::alevel::all);  // the CLI logs what matters
  e.clear_error_channels(websocketpp::log::elevel::all);
  e.init_asio();
  e.set_reuse_addr(true);
  Impl* impl = impl_.get();
  e.set_http_handler([impl](Hdl h) { impl->http(h); });
  e.set_open_handler([impl](Hdl h) { impl->open(h); });
  e.set_close_handler([impl](Hdl h) { impl->close(h); });
  e.set_fail_handler([impl](Hdl h) { impl->close(h); });
  e.set_message_handler([impl](Hdl h, Endpoint::message_ptr m) {
    const auto it = impl->ids.find(h);
    if (it != impl->ids.end() && m->get_opcode() == websocketpp::frame::opcode::text)
      impl->handlers.message(it->second, m->get_payload());
  });
}

WebServer::~WebServer() = default;

void WebServer::listen(const std::string& address, int port) {
  std::error_code ec;
  const auto ip = asio::ip::make_address(address, ec);
  if (ec) throw std::runtime_error("'" + address + "' is not an IP address (" + ec.message() + ")");
  impl_->endpoint.listen(asio::ip::tcp::endpoint(ip, static_cast<unsigned short>(port)), ec);
  if (ec) throw std::runtime_error("cannot listen on " + address + ":" + std::to_string(port) + ": " + ec.message());
  impl_->endpoint.start_accept(ec);
  if (ec) throw std::runtime_error("cannot accept on " + address + ":" + std::to_string(port) + ": " + ec.message());
}

void WebServer::run() { impl_->endpoint.run(); }

void WebServer::stop() {
  std::error_code ec;
  impl_->endpoint.stop_listening(ec);
  for (const auto& [c, h] : std::map<Client, Hdl>(impl_->clients))
    impl_->endpoint.close(h, websocketpp::close::status::going_away, "phasecast view stops", ec);
  impl_->endpoint.stop();
}

void WebServer::after(long ms, std::function<void()> fn) {
  impl_->endpoint.set_timer(ms, [fn = std::move(fn)](const std::error_code& ec) {
    if (!ec) fn();
  });
}

void WebServer::send(Client client, const std::string& payload, Frame frame) {
  const auto opcode = frame == Frame::kText ? websocketpp::frame::opcode::text : websocketpp::frame::opcode::binary;
  if (auto con = impl_->connection(client)) (void)con->send(payload, opcode);  // an error: it is closing
}

std::size_t WebServer::unsent_bytes(Client client) const {
  auto con = impl_->connection(client);
  return con ? con->get_buffered_amount() : 0;
}

}  // namespace phasecast::cli
