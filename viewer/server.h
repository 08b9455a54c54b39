#pragma once
// `prism view`'s HTTP server (cpp-httplib): the page, its scripts, and the JSON and image API of
// docs/view.md over one Session. It listens on 127.0.0.1 only, and every request must carry the
// random token printed in the URL (query `token`, header `X-Prism-Token`, or the cookie the page
// gets on its first request): other users of the machine can reach the port but not drive it.
#include "viewer/session.h"

#include <memory>
#include <string>

namespace httplib {
class Server;
}

namespace prism::view {

// 32 hex digits from the system's random source.
std::string newToken();
// Compares in time independent of where they differ, so the token cannot be guessed by timing.
bool tokenMatches(const std::string& expected, const std::string& given);

class Server {
 public:
  // `webDir` holds index.html, app.js and style.css (the repository's viewer/web).
  Server(Session& session, std::string webDir, std::string token = newToken());
  ~Server();
  // Binds 127.0.0.1:port (0: any free port) and returns the port; throws when it cannot.
  int bind(int port);
  void run();   // serves until stop()
  void stop();  // from any thread
  const std::string& token() const { return token_; }
  std::string url() const;

 private:
  void routes();
  Session& session_;
  std::string webDir_, token_;
  int port_ = 0;
  std::unique_ptr<httplib::Server> http_;
};

}  // namespace prism::view
