#pragma once
// `prism view`'s HTTP server (cpp-httplib): the page, its scripts, and the JSON and image API of
// docs/view.md over one Session. It listens on 127.0.0.1 only. Every request must name the
// server's own address as its Host, come from no other origin, and carry the random token printed
// in the URL (the `X-Prism-Token` header; for a request that changes nothing, the `token` query
// too): other users of the machine and pages of other local ports can reach the port but not
// drive it (docs/view.md, "Who can reach it").
#include "viewer/live.h"
#include "viewer/session.h"

#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <string>

namespace httplib {
class Server;
struct Request;
struct Response;
}

namespace prism::view {

// 32 hex digits from the system's random source.
std::string newToken();
// Compares in time independent of where they differ, so the token cannot be guessed by timing.
bool tokenMatches(const std::string& expected, const std::string& given);

// Connections that have not yet sent a request with the token are closed after a deadline, so a
// few that trickle a byte a second cannot hold the server's threads (docs/view.md).
class ConnectionGuard;

class Server {
 public:
  // `webDir` holds index.html, app.js, its modules in js/ and style.css (the repository's viewer/web).
  // `untrustedDeadline`: how long a connection may take to send its first request with the token
  // before it is closed (docs/view.md); tests shorten it.
  Server(Session& session, std::string webDir, std::string token = newToken(),
         std::chrono::milliseconds untrustedDeadline = std::chrono::seconds(5));
  ~Server();
  // Binds 127.0.0.1:port (0: any free port) and returns the port; throws when it cannot. The
  // drag's WebSocket (viewer/live.h) starts listening too, on a port of its own.
  int bind(int port);
  void run();   // serves until stop()
  void stop();  // from any thread
  const std::string& token() const { return token_; }
  std::string url() const;
  // A WebSocket request, answered by the HTTP route of the same method and path (those of a
  // drag); errors are answered as the HTTP server answers them. Also the fuzzing harness's way in.
  LiveAnswer answerLive(const LiveRequest& r);

 private:
  void routes();
  Session& session_;
  std::string webDir_, token_;
  int port_ = 0;
  std::unique_ptr<ConnectionGuard> guard_;  // outlives http_, whose connections it watches
  std::unique_ptr<httplib::Server> http_;
  // The routes a WebSocket request may take ("POST /api/param"): those of a drag.
  std::map<std::string, std::function<void(const httplib::Request&, httplib::Response&)>> liveRoutes_;
  LiveSocket live_;
};

}  // namespace prism::view
