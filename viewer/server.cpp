#include "viewer/server.h"

#include "core/camera.h"
#include "core/color.h"
#include "core/error.h"
#include "core/json_reader.h"
#include "viewer/display.h"

#include <httplib.h>

#include <sys/socket.h>
#include <netinet/in.h>
#include <unistd.h>

#include <algorithm>
#include <condition_variable>
#include <filesystem>
#include <set>
#include <mutex>
#include <thread>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>

namespace prism::view {

// cpp-httplib 0.11 keeps its accepted sockets to itself (the hook that sees them is private), so
// the guard finds them as the kernel lists them: every socket of this process whose local end is
// the server's port and which has a peer. A connection first seen more than the deadline ago that
// has sent no request with the token is shut down; the thread reading it wakes to an end of
// stream and closes it as any connection that ended.
class ConnectionGuard {
 public:
  using Clock = std::chrono::steady_clock;
  explicit ConnectionGuard(Clock::duration deadline) : deadline_(deadline) {}
  ~ConnectionGuard() { stop(); }
  void start(int port) {
    port_ = port;
    watchdog_ = std::thread([this] { watch(); });
  }
  void stop() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    if (watchdog_.joinable()) watchdog_.join();
  }
  // A request with the token came from this peer port: the connection is the user's and keeps
  // no deadline. On loopback no two open connections to one port share a peer port.
  void trust(int peerPort) {
    std::lock_guard<std::mutex> lock(mutex_);
    trustedPorts_[peerPort] = Clock::now();
    for (auto& [fd, c] : open_)
      if (c.peerPort == peerPort) c.trusted = true;
  }

 private:
  struct Connection {
    int peerPort;
    Clock::time_point seen;
    bool trusted;
  };
  static int portOf(const sockaddr_storage& a) {
    return a.ss_family == AF_INET ? ntohs(reinterpret_cast<const sockaddr_in*>(&a)->sin_port) : -1;
  }
  // The peer port of `fd` where it is a connection accepted on our port, else -1.
  int acceptedPeerPort(int fd) const {
    sockaddr_storage local{}, peer{};
    socklen_t n = sizeof local;
    if (getsockname(fd, reinterpret_cast<sockaddr*>(&local), &n) != 0 || portOf(local) != port_) return -1;
    n = sizeof peer;
    if (getpeername(fd, reinterpret_cast<sockaddr*>(&peer), &n) != 0) return -1;  // the listening socket
    return portOf(peer);
  }
  void scan() {
    // Before the listing: a connection trusted after it may not be in it yet, and keeps its trust.
    const Clock::time_point now = Clock::now();
    std::map<int, int> live;  // fd -> peer port
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator("/proc/self/fd", ec)) {
      char* end = nullptr;
      const long fd = std::strtol(e.path().filename().c_str(), &end, 10);
      if (*end) continue;
      if (const int peer = acceptedPeerPort(int(fd)); peer >= 0) live[int(fd)] = peer;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = open_.begin(); it != open_.end();) {
      const auto l = live.find(it->first);
      it = l == live.end() || l->second != it->second.peerPort ? open_.erase(it) : std::next(it);
    }
    std::set<int> ports;
    for (const auto& [fd, peer] : live) {
      ports.insert(peer);
      Connection& c = open_.try_emplace(fd, Connection{peer, now, false}).first->second;
      if (trustedPorts_.count(peer)) c.trusted = true;  // new, or trusted since the last scan
      if (c.trusted || now - c.seen < deadline_) continue;
      // The same connection still (its peer port read again just now), past its deadline.
      ::shutdown(fd, SHUT_RDWR);
      c.trusted = true;  // shut once
    }
    // A trusted port whose connection this listing no longer shows has closed, unless it was
    // trusted after the listing began (its connection was accepted since).
    for (auto p = trustedPorts_.begin(); p != trustedPorts_.end();)
      p = ports.count(p->first) || p->second >= now ? std::next(p) : trustedPorts_.erase(p);
  }
  void watch() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stop_) {
      lock.unlock();
      scan();
      lock.lock();
      wake_.wait_for(lock, std::chrono::milliseconds(250), [this] { return stop_; });
    }
  }
  const Clock::duration deadline_;
  int port_ = -1;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::map<int, Connection> open_;  // by file descriptor
  std::map<int, Clock::time_point> trustedPorts_;  // peer port -> when a request with the token came
  bool stop_ = false;
  std::thread watchdog_;
};

namespace {

// Threads for requests: more than a browser keeps connections open (6 per host), so that untrusted
// connections waiting out their deadline leave threads for the page.
constexpr size_t kRequestThreads = 64;

nlohmann::json errorJson(const std::string& message) { return {{"error", message}}; }

void sendJson(httplib::Response& res, const nlohmann::json& j, int status = 200) {
  res.status = status;
  res.set_content(j.dump(), "application/json");
}

std::string param(const httplib::Request& req, const std::string& name, const std::string& fallback = {}) {
  return req.has_param(name.c_str()) ? req.get_param_value(name.c_str()) : fallback;
}

double number(const httplib::Request& req, const std::string& name, double fallback) {
  if (!req.has_param(name.c_str())) return fallback;
  const std::string text = req.get_param_value(name.c_str());
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end || !std::isfinite(v)) throw Error("query '" + name + "': expected a number, got '" + text + "'");
  return v;
}

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot read");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Graphviz lays the graph out; the page draws its SVG and finds nodes by their <title>.
std::string layoutSvg(const std::string& dot) {
  char name[] = "/tmp/prism-view-XXXXXX.dot";
  const int fd = mkstemps(name, 4);
  if (fd < 0) throw Error("cannot create a temporary file for dot");
  const bool wrote = ::write(fd, dot.data(), dot.size()) == ssize_t(dot.size());
  ::close(fd);
  std::string svg;
  if (wrote) {
    if (FILE* p = popen(("dot -Tsvg " + std::string(name) + " 2>&1").c_str(), "r")) {
      char buf[8192];
      for (size_t n; (n = fread(buf, 1, sizeof buf, p)) > 0;) svg.append(buf, n);
      const int status = pclose(p);
      std::remove(name);
      if (status != 0) throw Error("dot -Tsvg failed (is Graphviz installed?): " + svg.substr(0, 300));
      return svg;
    }
  }
  std::remove(name);
  throw Error("cannot run dot -Tsvg");
}

// An edit's place in the history: `step`, an id the edits of one drag share so that undo takes the
// drag back whole, and `seq`, their order, so that a move delivered late does not undo a later one.
EditStep editStep(const nlohmann::json& body) {
  EditStep step;
  if (body.contains("step")) {
    if (!body["step"].is_string() || body["step"].get<std::string>().empty() || body["step"].get<std::string>().size() > 64)
      throw Error("request body: 'step' must be a string of 1 to 64 characters (an id shared by one drag's edits)");
    step.id = body["step"].get<std::string>();
  }
  if (body.contains("seq")) {
    if (!body["seq"].is_number_integer() || body["seq"].get<int64_t>() < 0)
      throw Error("request body: 'seq' must be a whole number of at least 0 (the edit's order within its step)");
    if (step.id.empty()) throw Error("request body: 'seq' needs a 'step'");
    step.seq = body["seq"].get<int64_t>();
  }
  return step;
}

DisplayOptions displayOptions(const httplib::Request& req) {
  DisplayOptions o;
  o.layer = param(req, "layer");
  o.channel = param(req, "channel");
  o.falseColour = param(req, "false") == "1";
  o.exposure = float(number(req, "exposure", 0));
  o.gamma = float(number(req, "gamma", 1));
  if (!(o.gamma > 0)) throw Error("query 'gamma': expected a positive number");
  if (req.has_param("low")) o.low = number(req, "low", 0);
  if (req.has_param("high")) o.high = number(req, "high", 1);
  if (o.low && o.high && !(*o.high > *o.low))
    throw Error("query 'high': expected a number above low (" + std::to_string(*o.low) + ")");
  o.displayView = {param(req, "display"), param(req, "view"), param(req, "look")};
  return o;
}

// Why a request is refused before any handler runs, or "" where it may go on. The token alone
// does not make a request the page's own: a page of another local port, or of a name that a DNS
// rebinding points at 127.0.0.1, can make the browser send requests too. So the Host must be the
// server's own address, an Origin (sent with every cross-origin request) the page's own, and
// Sec-Fetch-Site, where the browser sends it, same-origin or none (a person typing the URL).
std::string refusal(const httplib::Request& req, int port) {
  const std::string self = "127.0.0.1:" + std::to_string(port), named = "localhost:" + std::to_string(port);
  const std::string host = req.get_header_value("Host");
  if (host != self && host != named)
    return "403: this prism view answers requests to http://" + self + " only (Host: " + clipInput(host) + ")\n";
  if (req.has_header("Origin")) {
    const std::string origin = req.get_header_value("Origin");
    if (origin != "http://" + self && origin != "http://" + named)
      return "403: this prism view answers its own page only (Origin: " + clipInput(origin) + ")\n";
  }
  if (req.has_header("Sec-Fetch-Site")) {
    const std::string site = req.get_header_value("Sec-Fetch-Site");
    if (site != "same-origin" && site != "none")
      return "403: this prism view answers its own page only (Sec-Fetch-Site: " + clipInput(site) + ")\n";
  }
  return {};
}

// The token a request carries: the X-Prism-Token header, or for a request that changes nothing
// the `token` query parameter too (the printed URL, a picture's address). A request that changes
// something must carry it in the header: a page of another origin cannot set one (it would need
// a CORS preflight that this server never grants). No cookie is taken: a browser sends cookies to
// every port of 127.0.0.1 from a page of any of them.
std::string givenToken(const httplib::Request& req) {
  if (req.has_header("X-Prism-Token")) return req.get_header_value("X-Prism-Token");
  const bool changes = req.method != "GET" && req.method != "HEAD";
  return changes ? std::string() : param(req, "token");
}

// The page's modules under js/: a lower-case name of letters and '_' (no dot, no slash), so no
// request reaches another file of the folder or outside it.
bool isModuleName(const std::string& name) {
  if (name.empty() || name.size() > 32) return false;
  return std::all_of(name.begin(), name.end(), [](char c) { return (c >= 'a' && c <= 'z') || c == '_'; });
}

// The page's script, its modules and its style hold nothing of the session, and the page loads
// them by address without the token; everything else needs it.
bool isPublicAsset(const httplib::Request& req) {
  if (req.method != "GET") return false;
  if (req.path == "/app.js" || req.path == "/style.css") return true;
  const std::string prefix = "/js/", suffix = ".js";
  return req.path.size() > prefix.size() + suffix.size() && req.path.compare(0, prefix.size(), prefix) == 0 &&
         req.path.compare(req.path.size() - suffix.size(), suffix.size(), suffix) == 0 &&
         isModuleName(req.path.substr(prefix.size(), req.path.size() - prefix.size() - suffix.size()));
}

}  // namespace

std::string newToken() {
  std::random_device rd;  // /dev/urandom on Linux
  std::string t;
  char buf[9];
  for (int i = 0; i < 4; ++i) {
    std::snprintf(buf, sizeof buf, "%08x", unsigned(rd()));
    t += buf;
  }
  return t;
}

bool tokenMatches(const std::string& expected, const std::string& given) {
  if (expected.empty() || given.size() != expected.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < expected.size(); ++i) diff |= (unsigned char)(expected[i] ^ given[i]);
  return diff == 0;
}

Server::Server(Session& session, std::string webDir, std::string token, std::chrono::milliseconds untrustedDeadline)
    : session_(session),
      webDir_(std::move(webDir)),
      token_(std::move(token)),
      // A browser sends its first request at once; one that trickles its header is cut here.
      guard_(std::make_unique<ConnectionGuard>(untrustedDeadline)),
      http_(std::make_unique<httplib::Server>()),
      live_([this](const LiveRequest& r) { return answerLive(r); }, token_) {
  routes();
  // The page's busy sign shows the node computing and how far it is (a render's tiles).
  setProgressObserver(&session_);
  // and lists the warnings the terminal prints (each once, not once per evaluation).
  graph::setWarningObserver(&session_);
}

Server::~Server() {
  setProgressObserver(nullptr);
  graph::setWarningObserver(nullptr);
}

int Server::bind(int port) {
  // Loopback only: the viewer is for the user at this machine.
  port_ = port == 0 ? http_->bind_to_any_port("127.0.0.1") : (http_->bind_to_port("127.0.0.1", port) ? port : -1);
  if (port_ < 0) throw Error("cannot listen on 127.0.0.1:" + std::to_string(port) + " (in use?)");
  live_.start("http://127.0.0.1:" + std::to_string(port_));
  guard_->start(port_);
  return port_;
}

void Server::run() { http_->listen_after_bind(); }
void Server::stop() {
  http_->stop();
  guard_->stop();
  live_.stop();
}

LiveAnswer Server::answerLive(const LiveRequest& r) {
  const auto route = liveRoutes_.find(r.method + " " + r.path);
  if (route == liveRoutes_.end())
    throw Error("live request " + r.method + " " + r.path + ": expected GET /api/image or POST /api/param");
  httplib::Request req;
  req.method = r.method;
  req.path = r.path;
  req.params = httplib::Params(r.query.begin(), r.query.end());
  req.body = r.body;
  httplib::Response res;
  try {
    route->second(req, res);
  } catch (const std::exception& e) {
    sendJson(res, errorJson(e.what()), 400);  // as the HTTP server's exception handler answers
  }
  LiveAnswer a;
  a.status = res.status < 0 ? 200 : res.status;
  for (const auto& [k, v] : res.headers) a.headers[k] = v;
  a.body = std::move(res.body);
  return a;
}

std::string Server::url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/?token=" + token_; }

void Server::routes() {
  httplib::Server& s = *http_;
  s.set_payload_max_length(16 << 20);
  s.new_task_queue = [] { return new httplib::ThreadPool(kRequestThreads); };
  // A response goes out as a header write and a body write; with Nagle's algorithm the body then
  // waits for the header's delayed ACK, about 40 ms on Linux loopback, which was most of a drag
  // update's transfer time (docs/view.md).
  s.set_tcp_nodelay(true);
  s.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    std::string why = refusal(req, port_);
    if (why.empty() && !isPublicAsset(req) && !tokenMatches(token_, givenToken(req)))
      why = req.method == "GET" || req.method == "HEAD"
                ? "403: this prism view needs the token of the URL it printed\n"
                : "403: a request that changes something needs the token in its X-Prism-Token header\n";
    if (!why.empty()) {
      res.status = 403;
      res.set_content(why, "text/plain");
      return httplib::Server::HandlerResponse::Handled;
    }
    guard_->trust(req.remote_port);
    res.set_header("Cache-Control", "no-store");
    // The page is not to be framed by another (clickjacking) nor to run script from anywhere
    // but itself: an SVG or a name that slipped through would still not execute.
    res.set_header("X-Frame-Options", "DENY");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Content-Security-Policy",
                   "default-src 'self'; script-src 'self'; connect-src 'self' ws://127.0.0.1:*; img-src 'self' data: blob:; "
                   "style-src 'self' 'unsafe-inline'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'");
    return httplib::Server::HandlerResponse::Unhandled;
  });
  s.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      sendJson(res, errorJson(e.what()), 400);
    }
  });
  auto file = [this](const std::string& name, const std::string& type) {
    return [this, name, type](const httplib::Request&, httplib::Response& res) {
      res.set_content(readFile(webDir_ + "/" + name), type.c_str());
    };
  };
  s.Get("/", file("index.html", "text/html; charset=utf-8"));
  s.Get("/app.js", file("app.js", "text/javascript; charset=utf-8"));
  s.Get("/style.css", file("style.css", "text/css; charset=utf-8"));
  // app.js imports the page's modules from js/ (ES modules, no build step).
  s.Get(R"(/js/([a-z_]+)\.js)", [this](const httplib::Request& req, httplib::Response& res) {
    const std::string name = req.matches[1];
    if (!isModuleName(name)) {
      res.status = 404;
      return;
    }
    res.set_content(readFile(webDir_ + "/js/" + name + ".js"), "text/javascript; charset=utf-8");
  });

  s.Get("/api/graph", [this](const httplib::Request&, httplib::Response& res) { sendJson(res, session_.describe()); });
  s.Get("/api/graph.svg", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(layoutSvg(session_.dot()), "image/svg+xml");
  });
  // The history rides on the version poll, so that every page's title and undo buttons follow
  // another page's edits and saves.
  s.Get("/api/version", [this](const httplib::Request&, httplib::Response& res) {
    sendJson(res, {{"version", session_.version()}, {"history", session_.historyState()}, {"warnings", session_.warningCount()}});
  });
  // The warnings after the page's last (?since=N), for its list.
  s.Get("/api/warnings", [this](const httplib::Request& req, httplib::Response& res) {
    const double since = number(req, "since", 0);
    if (since < 0 || since != std::floor(since))
      throw Error("query 'since': expected a whole number of at least 0 (the warnings seen), got " + clipInput(param(req, "since")));
    sendJson(res, {{"warnings", session_.warnings(uint64_t(since))}, {"count", session_.warningCount()}});
  });
  // While a picture is computed the page asks what the session is doing (Session::busy); never
  // waits for the evaluation's lock.
  s.Get("/api/busy", [this](const httplib::Request&, httplib::Response& res) { sendJson(res, session_.busy()); });
  s.Get("/api/nodes", [this](const httplib::Request&, httplib::Response& res) {
    sendJson(res, graph::describeOps(session_.ops()));
  });
  s.Get("/api/display", [](const httplib::Request&, httplib::Response& res) {
    const DisplayChoices c = displayChoices();
    nlohmann::json views = nlohmann::json::object();
    for (size_t i = 0; i < c.displays.size(); ++i) views[c.displays[i]] = c.views[i];
    sendJson(res, {{"displays", c.displays}, {"views", views}, {"looks", c.looks}, {"default", c.defaultDisplay}});
  });
  auto picture = [this](const httplib::Request& req, httplib::Response& res) {
    const std::string node = param(req, "node");
    const DisplayOptions o = displayOptions(req);
    const uint64_t version = session_.version();
    // Where the time goes, for the page's latency figures (bench/view_latency.js).
    using Clock = std::chrono::steady_clock;
    auto ms = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
    // scale s < 1: the picture at s times the frame's size, computed there where the nodes allow
    // (a proxy, Session::image), for a page drawing it at that zoom while a parameter is dragged.
    const double scale = number(req, "scale", 1);
    if (!(scale > 0 && scale <= 1)) throw Error("query 'scale': expected a number over 0 and at most 1");
    const auto t0 = Clock::now();
    // Only the layer on screen is computed (a relight's beauty, not its every light's passes).
    const std::vector<std::string> channels = session_.layerChannels(node, o.layer);
    const Box frame = session_.frameOf(node);
    std::optional<Frame> proxy;
    if (scale < 1 && !req.has_param("b"))
      proxy = Frame{std::max(1, int(std::ceil(frame.width() * scale))), std::max(1, int(std::ceil(frame.height() * scale)))};
    // quality=preview: a drag's cheaper picture where the graph has one (Session::image); the
    // page asks the full one when the drag settles.
    const std::string quality = param(req, "quality", "full");
    if (quality != "full" && quality != "preview")
      throw Error("query 'quality': expected full or preview, got '" + clipInput(quality) + "'");
    bool previewed = false;
    const auto a = session_.image(node, channels, proxy, quality == "preview", &previewed);
    // B's layer may be named apart from A's (blayer), as when relit's beauty is compared with a
    // Cycles render's ViewLayer.Combined.
    const std::string bLayer = param(req, "blayer", o.layer);
    const auto b = req.has_param("b") ? session_.image(param(req, "b"), session_.layerChannels(param(req, "b"), bLayer)) : nullptr;
    const auto t1 = Clock::now();
    Picture p = b ? renderDifference(*a, *b, o, parseErrorMetric(param(req, "metric", "abs")), bLayer)
                  : renderPicture(*a, o);
    // overlay=LAYER: that layer of the same node tints the picture where it is large (a relight's
    // residual: where its relight cannot be trusted).
    if (req.has_param("overlay") && !b) {
      const std::string layer = param(req, "overlay");
      const std::vector<std::string> overChannels = session_.layerChannels(node, layer);
      const auto over = session_.image(node, overChannels, proxy, quality == "preview");
      std::optional<double> high;
      if (req.has_param("overlay_high")) {
        high = number(req, "overlay_high", 0);
        if (!(*high > 0)) throw Error("query 'overlay_high': expected a number above 0");
      }
      res.set_header("X-Prism-Overlay-High", std::to_string(overlayMagnitude(p, *over, overChannels, high)));
    }
    const auto t2 = Clock::now();
    res.set_header("X-Prism-Evaluate-Ms", std::to_string(ms(t0, t1)));
    res.set_header("X-Prism-Display-Ms", std::to_string(ms(t1, t2)));
    // The frame the picture stands for, which the page draws it over.
    res.set_header("X-Prism-Frame-Width", std::to_string(frame.width()));
    res.set_header("X-Prism-Frame-Height", std::to_string(frame.height()));
    res.set_header("X-Prism-Width", std::to_string(p.width));
    res.set_header("X-Prism-Height", std::to_string(p.height));
    res.set_header("X-Prism-Mode", p.mode);
    res.set_header("X-Prism-Low", std::to_string(p.low));
    res.set_header("X-Prism-High", std::to_string(p.high));
    res.set_header("X-Prism-Mean", std::to_string(p.mean));
    res.set_header("X-Prism-Version", std::to_string(version));
    res.set_header("X-Prism-Quality", previewed ? "preview" : "full");
    const std::string format = param(req, "format", "rgba");
    if (format == "png") {
      const auto png = encodePng(p, int(number(req, "level", 1)));
      res.set_header("X-Prism-Encode-Ms", std::to_string(ms(t2, Clock::now())));
      res.set_content(reinterpret_cast<const char*>(png.data()), png.size(), "image/png");
    } else if (format == "rgba") {
      res.set_header("X-Prism-Encode-Ms", "0");
      res.set_content(reinterpret_cast<const char*>(p.rgba.data()), p.rgba.size(), "application/octet-stream");
    } else if (format == "rgb") {
      // A picture's alpha is always 255: a quarter of the bytes is dropped here and put back by the page.
      std::string rgb(p.rgba.size() / 4 * 3, '\0');
      for (size_t i = 0, n = p.rgba.size() / 4; i < n; ++i)
        std::memcpy(&rgb[i * 3], &p.rgba[i * 4], 3);
      res.set_header("X-Prism-Encode-Ms", std::to_string(ms(t2, Clock::now())));
      res.set_content(std::move(rgb), "application/octet-stream");
    } else {
      throw Error("query 'format': expected rgb, rgba or png, got '" + format + "'");
    }
  };
  s.Get("/api/image", picture);
  liveRoutes_["GET /api/image"] = picture;
  s.Get("/api/live", [this](const httplib::Request&, httplib::Response& res) { sendJson(res, {{"port", live_.port()}}); });
  // With ?image=1 and /api/image's query, the answer to an accepted edit is the new picture: a
  // drag's update is one round trip instead of two (docs/view.md).
  auto edit = [this, picture](const httplib::Request& req, httplib::Response& res) {
    nlohmann::json body;
    try {
      body = parseJsonText(req.body, "request body");
    } catch (const std::exception& e) {
      return sendJson(res, errorJson(e.what()), 400);
    }
    if (!body.is_object() || !body.contains("node") || !body["node"].is_string() || !body.contains("param") ||
        !body["param"].is_string() || !body.contains("value"))
      return sendJson(res, errorJson("request body: expected {\"node\": ..., \"param\": ..., \"value\": ...}"), 400);
    EditStep step;
    try {
      step = editStep(body);
    } catch (const Error& e) {
      return sendJson(res, errorJson(e.what()), 400);
    }
    const auto t0 = std::chrono::steady_clock::now();
    bool applied = true;
    try {
      applied = session_.setParam(body["node"], body["param"], body["value"], step);
    } catch (const Error& e) {
      return sendJson(res, errorJson(e.what()), 400);
    }
    if (param(req, "image") == "1") {
      res.set_header("X-Prism-Edit-Ms",
                     std::to_string(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()));
      res.set_header("X-Prism-Applied", applied ? "1" : "0");
      return picture(req, res);
    }
    sendJson(res, {{"version", session_.version()}, {"applied", applied}, {"history", session_.historyState()}});
  };
  s.Post("/api/param", edit);
  liveRoutes_["POST /api/param"] = edit;
  s.Post("/api/save", [this](const httplib::Request& req, httplib::Response& res) {
    const nlohmann::json body = req.body.empty() ? nlohmann::json::object() : parseJsonText(req.body, "request body");
    if (!body.is_object()) throw Error("request body: expected {\"file\": ...}");
    const std::string target = body.value("file", std::string());
    const std::string written = session_.save(target);
    sendJson(res, {{"file", written}, {"history", session_.historyState()}});
  });
  // POST, as every change: the pre-routing check then takes the token from the header alone, which
  // a page of another origin cannot set.
  for (const bool undo : {true, false})
    s.Post(undo ? "/api/undo" : "/api/redo", [this, undo](const httplib::Request&, httplib::Response& res) {
      if (undo) session_.undo();
      else session_.redo();
      sendJson(res, {{"version", session_.version()}, {"history", session_.historyState()}});
    });
  s.Get("/api/probe", [this](const httplib::Request& req, httplib::Response& res) {
    // With `layer`, the layer on screen and whatever else of the node is held already: a hover
    // over a relight asked every channel of it, its whole recipe with every light's passes (3 s at
    // 1080p), before a drag's first edit could run. Without, every channel.
    const std::string node = param(req, "node");
    std::vector<std::string> wanted;
    if (req.has_param("layer")) {
      wanted = session_.heldChannels(node);
      for (const auto& c : session_.layerChannels(node, param(req, "layer")))
        if (std::find(wanted.begin(), wanted.end(), c) == wanted.end()) wanted.push_back(c);
    }
    const auto image = session_.image(node, wanted);
    // x and y are in the frame (display window), as the page draws it: whole pixels inside it.
    const Box& frame = image->displayWindow();
    const auto coordinate = [&](const char* name, int size) {
      const double v = number(req, name, 0);
      if (v != std::floor(v) || v < 0 || v >= size)
        throw Error(std::string("query '") + name + "': expected a whole pixel from 0 to " + std::to_string(size - 1) +
                    ", got " + clipInput(param(req, name)));
      return int(v);
    };
    const int x = coordinate("x", frame.width()), y = coordinate("y", frame.height());
    // w and h: the mean over that rectangle from (x, y), the page's dragged area. A pixel outside
    // the data window is 0, as one probed alone reads; a NaN or an infinity is left out of the
    // mean and counted, so one bad pixel does not hide what the rest hold.
    const auto extent = [&](const char* name, int room) {
      const double v = number(req, name, 1);
      if (v != std::floor(v) || v < 1 || v > room)
        throw Error(std::string("query '") + name + "': expected a whole number of pixels from 1 to " + std::to_string(room) +
                    " (to the frame's edge), got " + clipInput(param(req, name)));
      return int(v);
    };
    const int w = extent("w", frame.width() - x), h = extent("h", frame.height() - y);
    const Box& d = image->dataWindow();
    const int px = frame.x0 + x, py = frame.y0 + y;
    nlohmann::json values = nlohmann::json::object(), nonFinite = nlohmann::json::object();
    const bool inside = d.contains(px, py);
    for (const auto& c : image->channels()) {
      double sum = 0;
      int64_t finite = 0, bad = 0;
      for (int j = py; j < py + h; ++j)
        for (int i = px; i < px + w; ++i) {
          const double v = d.contains(i, j) ? double((*c.data)[size_t(j - d.y0) * size_t(d.width()) + size_t(i - d.x0)]) : 0.0;
          if (std::isfinite(v)) {
            sum += v;
            ++finite;
          } else if (w * h == 1) {
            sum = v;  // one pixel: its value as it is
            finite = 1;
          } else {
            ++bad;
          }
        }
      values[c.name] = finite ? sum / double(finite) : 0.0;
      if (bad) nonFinite[c.name] = bad;
    }
    sendJson(res, {{"x", x}, {"y", y}, {"w", w}, {"h", h}, {"inside", inside}, {"values", values},
                   {"non_finite", nonFinite}, {"channels", image->channelNames()}});
  });
  // The float values of what the page shows of a node's layer, binned (viewer/display.h): the
  // page's histogram, of the values, not of the 8-bit picture that the display transform clamps.
  s.Get("/api/histogram", [this](const httplib::Request& req, httplib::Response& res) {
    const std::string node = param(req, "node"), layer = param(req, "layer"), scale = param(req, "scale", "linear");
    if (scale != "linear" && scale != "log")
      throw Error("query 'scale': expected linear or log (log2 of the positive values), got '" + clipInput(scale) + "'");
    const double bins = number(req, "bins", 256);
    if (bins != std::floor(bins)) throw Error("query 'bins': expected a whole number, got " + clipInput(param(req, "bins")));
    const auto image = session_.image(node, session_.layerChannels(node, layer));
    const Histogram h = histogramOf(*image, layer, param(req, "channel"), int(std::clamp(bins, -1.0, 1e6)), scale == "log");
    sendJson(res, {{"channels", h.channels}, {"counts", h.counts}, {"low", h.low}, {"high", h.high},
                   {"scale", scale}, {"not_positive", h.notPositive}, {"non_finite", h.nonFinite}, {"far", h.far}});
  });
  s.Get("/api/camera", [this](const httplib::Request& req, httplib::Response& res) {
    // The camera travels with any channel: the layer on screen is enough.
    const std::string node = param(req, "node");
    const auto image = session_.image(node, session_.layerChannels(node, param(req, "layer", "beauty")));
    if (!image->camera) return sendJson(res, nullptr);
    const CameraFrame f = image->camera->frame();
    auto v = [](const glm::vec3& a) { return nlohmann::json{a.x, a.y, a.z}; };
    sendJson(res, {{"position", v(f.position)}, {"right", v(f.right)}, {"up", v(f.up)}, {"forward", v(f.forward)},
                   {"halfWidth", f.halfWidth}, {"halfHeight", f.halfHeight}, {"width", f.width}, {"height", f.height}});
  });
}

}  // namespace prism::view
