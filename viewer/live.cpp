#include "viewer/live.h"

#include "core/error.h"
#include "core/json_reader.h"
#include "viewer/server.h"

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include <sys/socket.h>

#include <atomic>
#include <cstdint>
#include <list>
#include <mutex>
#include <set>
#include <string_view>
#include <thread>

namespace prism::view {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;

namespace {

// The value of `key` in a request target's query ("/live?token=..."); the token is hex, so no
// percent-decoding is needed to compare it.
std::string queryValue(std::string_view target, std::string_view key) {
  const size_t q = target.find('?');
  if (q == std::string_view::npos) return {};
  std::string_view rest = target.substr(q + 1);
  while (!rest.empty()) {
    const size_t amp = rest.find('&');
    const std::string_view part = rest.substr(0, amp);
    const size_t eq = part.find('=');
    if (eq != std::string_view::npos && part.substr(0, eq) == key) return std::string(part.substr(eq + 1));
    if (amp == std::string_view::npos) break;
    rest = rest.substr(amp + 1);
  }
  return {};
}

}  // namespace

LiveRequest parseLiveRequest(const std::string& text) {
  const nlohmann::json j = parseJsonText(text, "live request");
  if (!j.is_object() || !j.contains("path") || !j["path"].is_string())
    throw Error("live request: expected {\"method\": ..., \"path\": ..., \"query\": {...}, \"body\": ...}");
  LiveRequest r;
  r.method = j.value("method", std::string("GET"));
  r.path = j["path"];
  if (j.contains("body")) r.body = j["body"].is_string() ? j["body"].get<std::string>() : j["body"].dump();
  if (j.contains("query")) {
    if (!j["query"].is_object()) throw Error("live request: 'query' must be an object");
    for (const auto& [k, v] : j["query"].items()) r.query.emplace(k, v.is_string() ? v.get<std::string>() : v.dump());
  }
  return r;
}

std::string frameAnswer(const LiveAnswer& a) {
  const std::string head = nlohmann::json{{"status", a.status}, {"headers", a.headers}}.dump();
  std::string out(4, '\0');
  const uint32_t n = uint32_t(head.size());
  for (int i = 0; i < 4; ++i) out[size_t(i)] = char((n >> (8 * i)) & 0xff);
  out += head;
  out += a.body;
  return out;
}

struct LiveSocket::Impl {
  Handler handler;
  std::string token, origin;
  net::io_context io;
  tcp::acceptor acceptor{io};
  std::thread acceptThread;
  std::mutex mutex;
  struct Connection {
    std::thread thread;
    std::atomic<bool> done{false};
  };
  std::list<Connection> connections;  // a list: each thread holds its own entry's `done`
  std::set<int> openSockets;          // shut down by stop(), which wakes their blocking reads
  std::atomic<bool> stopping{false};
  // A page keeps two; a reload opens two more. Past this, a connection is closed unanswered, so
  // that connections which never finish their handshake (anyone on the machine can open one: the
  // token is in the handshake) cannot pile up threads.
  static constexpr size_t kMaxConnections = 32;

  void acceptLoop() {
    while (!stopping) {
      boost::system::error_code ec;
      tcp::socket socket(io);
      acceptor.accept(socket, ec);
      if (ec || stopping) break;
      std::lock_guard<std::mutex> lock(mutex);
      connections.remove_if([](Connection& c) {
        if (!c.done) return false;
        c.thread.join();
        return true;
      });
      if (connections.size() >= kMaxConnections) continue;  // the socket closes here
      openSockets.insert(socket.native_handle());
      Connection& c = connections.emplace_back();
      c.thread = std::thread([this, &c, s = std::move(socket)]() mutable {
        serve(std::move(s));
        c.done = true;
      });
    }
  }

  void serve(tcp::socket accepted) {
    // The stream outlives the erase below: its descriptor must not be closed (and reused by the
    // next connection) while stop() may still find it in openSockets.
    websocket::stream<tcp::socket> ws(std::move(accepted));
    tcp::socket& socket = ws.next_layer();
    const int fd = socket.native_handle();
    try {
      socket.set_option(tcp::no_delay(true));
      beast::flat_buffer buffer;
      http::request<http::string_body> req;
      http::read(socket, buffer, req);
      const bool tokenGiven = tokenMatches(token, queryValue(std::string_view(req.target().data(), req.target().size()), "token"));
      const bool ownPage = req[http::field::origin] == origin;
      if (!websocket::is_upgrade(req) || !tokenGiven || !ownPage) {
        const bool allowed = tokenGiven && ownPage;
        http::response<http::string_body> res{allowed ? http::status::bad_request : http::status::forbidden, req.version()};
        res.set(http::field::content_type, "text/plain");
        res.body() = !tokenGiven ? "403: this prism view needs the token of the URL it printed\n"
                     : !ownPage  ? "403: this prism view's WebSocket opens only from its own page (Origin " + origin + ")\n"
                                 : "prism view: expected a WebSocket upgrade\n";
        res.prepare_payload();
        http::write(socket, res);
      } else {
        ws.accept(req);
        ws.binary(true);
        // One frame per answer: in Beast's default 4 KB fragments a 384x288 RGBA picture reached
        // Chromium's page in 22 ms, in one frame in 15 (PNG, 50 KB: no difference measured).
        ws.auto_fragment(false);
        for (;;) {
          beast::flat_buffer message;
          ws.read(message);
          LiveAnswer answer;
          try {
            answer = handler(parseLiveRequest(beast::buffers_to_string(message.data())));
          } catch (const std::exception& e) {
            answer.status = 400;
            answer.headers["Content-Type"] = "application/json";
            answer.body = nlohmann::json{{"error", e.what()}}.dump();
          }
          ws.write(net::buffer(frameAnswer(answer)));
        }
      }
    } catch (const std::exception&) {
      // The page went away (or stop() shut the socket): nothing to answer.
    }
    std::lock_guard<std::mutex> lock(mutex);
    openSockets.erase(fd);
  }
};

LiveSocket::LiveSocket(Handler handler, std::string token) : impl_(std::make_unique<Impl>()) {
  impl_->handler = std::move(handler);
  impl_->token = std::move(token);
}

LiveSocket::~LiveSocket() { stop(); }

int LiveSocket::start(const std::string& origin) {
  impl_->origin = origin;
  const tcp::endpoint at(net::ip::make_address("127.0.0.1"), 0);
  impl_->acceptor.open(at.protocol());
  impl_->acceptor.bind(at);
  impl_->acceptor.listen();
  port_ = impl_->acceptor.local_endpoint().port();
  impl_->acceptThread = std::thread([this] { impl_->acceptLoop(); });
  return port_;
}

void LiveSocket::stop() {
  if (!impl_ || impl_->stopping.exchange(true)) return;
  // shutdown(2) wakes a thread blocked in accept or read on the same descriptor; closing it
  // from here would race with that thread's use of it.
  if (impl_->acceptor.is_open()) ::shutdown(impl_->acceptor.native_handle(), SHUT_RDWR);
  if (impl_->acceptThread.joinable()) impl_->acceptThread.join();
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    for (int fd : impl_->openSockets) ::shutdown(fd, SHUT_RDWR);
  }
  // The accept thread is gone, so nothing adds to the list any more.
  for (auto& c : impl_->connections) c.thread.join();
  impl_->connections.clear();
}

}  // namespace prism::view
