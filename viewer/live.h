#pragma once
// The drag's channel of `prism view`: a WebSocket on 127.0.0.1 (Boost.Beast, Debian's
// libboost-dev) that carries the same requests as the HTTP API, without an HTTP request per edit.
// Debian's cpp-httplib 0.11 has no WebSocket, so it listens on a port of its own, which the page
// learns from /api/graph.
//
// A message from the page is one request: {"method": "GET" | "POST", "path": ..., "query": {...},
// "body": "..."}, answered by the server's own handler for that path. The answer is one binary
// message: a 4-byte little-endian length, that many bytes of JSON {"status": ..., "headers": {...}},
// then the body. One connection answers in order; the page opens one per request it keeps in
// flight, so the server evaluates one while it sends another, as with two HTTP requests.
//
// The handshake must carry the printed token in its query and come from the page's own origin:
// a browser sends cookies with a WebSocket handshake from any site, so neither is taken from them.
#include <functional>
#include <map>
#include <memory>
#include <string>

namespace prism::view {

struct LiveRequest {
  std::string method, path, body;
  std::multimap<std::string, std::string> query;
};

struct LiveAnswer {
  int status = 200;
  std::map<std::string, std::string> headers;
  std::string body;
};

// A message of the page as a request; throws prism::Error naming what is wrong. The JSON is read
// under the graph loader's rules (core/json_reader.h: depth, duplicate keys).
LiveRequest parseLiveRequest(const std::string& text);

// Frames an answer as the page reads it: length, header JSON, body.
std::string frameAnswer(const LiveAnswer& a);

class LiveSocket {
 public:
  using Handler = std::function<LiveAnswer(const LiveRequest&)>;
  LiveSocket(Handler handler, std::string token);
  ~LiveSocket();
  // Listens on 127.0.0.1 at any free port and returns it; connections are served on their own
  // threads from then on, until stop(). `origin`: what the page's handshake must send as Origin
  // (the HTTP server's http://127.0.0.1:PORT).
  int start(const std::string& origin);
  void stop();
  int port() const { return port_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
};

}  // namespace prism::view
