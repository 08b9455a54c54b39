#include "viewer/server.h"

#include "core/camera.h"
#include "core/color.h"
#include "core/error.h"
#include "viewer/display.h"

#include <httplib.h>

#include <unistd.h>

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

namespace {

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

nlohmann::json opSpecs(const graph::OpRegistry& ops) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& op : ops.all()) {
    nlohmann::json inputs = nlohmann::json::array(), params = nlohmann::json::array();
    for (const auto& i : op.inputs)
      inputs.push_back({{"name", i.name},
                        {"arity", i.arity == graph::InputArity::One ? "one" : i.arity == graph::InputArity::Optional ? "optional" : "many"},
                        {"doc", i.doc}});
    for (const auto& p : op.params) {
      nlohmann::json j = {{"name", p.name}, {"type", graph::paramTypeName(p.type)}, {"default", p.fallback},
                          {"doc", p.doc}, {"required", p.required()}};
      if (!p.choices.empty()) j["choices"] = p.choices;
      if (std::isfinite(p.min)) j["min"] = p.min;
      if (std::isfinite(p.max)) j["max"] = p.max;
      params.push_back(j);
    }
    out.push_back({{"name", op.name}, {"summary", op.summary}, {"inputs", inputs}, {"params", params}});
  }
  return out;
}

DisplayOptions displayOptions(const httplib::Request& req) {
  DisplayOptions o;
  o.layer = param(req, "layer");
  o.channel = param(req, "channel");
  o.falseColour = param(req, "false") == "1";
  o.exposure = float(number(req, "exposure", 0));
  o.gamma = float(number(req, "gamma", 1));
  if (!(o.gamma > 0)) throw Error("query 'gamma': expected a positive number");
  o.displayView = {param(req, "display"), param(req, "view"), param(req, "look")};
  return o;
}

std::string cookieName(int port) { return "prism_token_" + std::to_string(port); }

std::string cookieToken(const httplib::Request& req, const std::string& name) {
  const std::string cookies = req.get_header_value("Cookie");
  std::istringstream in(cookies);
  for (std::string part; std::getline(in, part, ';');) {
    while (!part.empty() && part.front() == ' ') part.erase(0, 1);
    if (part.rfind(name + "=", 0) == 0) return part.substr(name.size() + 1);
  }
  return {};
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

Server::Server(Session& session, std::string webDir, std::string token)
    : session_(session),
      webDir_(std::move(webDir)),
      token_(std::move(token)),
      http_(std::make_unique<httplib::Server>()),
      live_([this](const LiveRequest& r) { return answerLive(r); }, token_) {
  routes();
}

Server::~Server() = default;

int Server::bind(int port) {
  // Loopback only: the viewer is for the user at this machine.
  port_ = port == 0 ? http_->bind_to_any_port("127.0.0.1") : (http_->bind_to_port("127.0.0.1", port) ? port : -1);
  if (port_ < 0) throw Error("cannot listen on 127.0.0.1:" + std::to_string(port) + " (in use?)");
  live_.start("http://127.0.0.1:" + std::to_string(port_));
  return port_;
}

void Server::run() { http_->listen_after_bind(); }
void Server::stop() {
  http_->stop();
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
  // A response goes out as a header write and a body write; with Nagle's algorithm the body then
  // waits for the header's delayed ACK, about 40 ms on Linux loopback, which was most of a drag
  // update's transfer time (docs/view.md).
  s.set_tcp_nodelay(true);
  s.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    std::string given = param(req, "token");
    if (given.empty()) given = req.get_header_value("X-Prism-Token");
    if (given.empty()) given = cookieToken(req, cookieName(port_));
    if (!tokenMatches(token_, given)) {
      res.status = 403;
      res.set_content("403: this prism view needs the token of the URL it printed\n", "text/plain");
      return httplib::Server::HandlerResponse::Handled;
    }
    // The page's own requests for its script and style carry the token as this cookie.
    res.set_header("Set-Cookie", cookieName(port_) + "=" + token_ + "; Path=/; HttpOnly; SameSite=Strict");
    res.set_header("Cache-Control", "no-store");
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

  s.Get("/api/graph", [this](const httplib::Request&, httplib::Response& res) { sendJson(res, session_.describe()); });
  s.Get("/api/graph.svg", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(layoutSvg(session_.dot()), "image/svg+xml");
  });
  s.Get("/api/version", [this](const httplib::Request&, httplib::Response& res) {
    sendJson(res, {{"version", session_.version()}});
  });
  s.Get("/api/nodes", [this](const httplib::Request&, httplib::Response& res) {
    sendJson(res, opSpecs(session_.ops()));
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
    const auto a = session_.image(node, channels, proxy);
    const auto b = req.has_param("b") ? session_.image(param(req, "b"), session_.layerChannels(param(req, "b"), o.layer)) : nullptr;
    const auto t1 = Clock::now();
    const Picture p = b ? renderDifference(*a, *b, o, parseErrorMetric(param(req, "metric", "abs"))) : renderPicture(*a, o);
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
      body = nlohmann::json::parse(req.body);
    } catch (const std::exception& e) {
      return sendJson(res, errorJson(std::string("request body: expected JSON: ") + e.what()), 400);
    }
    if (!body.is_object() || !body.contains("node") || !body["node"].is_string() || !body.contains("param") ||
        !body["param"].is_string() || !body.contains("value"))
      return sendJson(res, errorJson("request body: expected {\"node\": ..., \"param\": ..., \"value\": ...}"), 400);
    const auto t0 = std::chrono::steady_clock::now();
    try {
      session_.setParam(body["node"], body["param"], body["value"]);
    } catch (const Error& e) {
      return sendJson(res, errorJson(e.what()), 400);
    }
    if (param(req, "image") == "1") {
      res.set_header("X-Prism-Edit-Ms",
                     std::to_string(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()));
      return picture(req, res);
    }
    sendJson(res, {{"version", session_.version()}});
  };
  s.Post("/api/param", edit);
  liveRoutes_["POST /api/param"] = edit;
  s.Post("/api/save", [this](const httplib::Request& req, httplib::Response& res) {
    nlohmann::json body = req.body.empty() ? nlohmann::json::object() : nlohmann::json::parse(req.body);
    const std::string target = body.value("file", std::string());
    sendJson(res, {{"file", session_.save(target)}});
  });
  s.Get("/api/probe", [this](const httplib::Request& req, httplib::Response& res) {
    const auto image = session_.image(param(req, "node"));
    const int x = int(number(req, "x", 0)), y = int(number(req, "y", 0));
    // x and y are in the frame (display window), as the page draws it.
    const Box& d = image->dataWindow();
    const int px = image->displayWindow().x0 + x, py = image->displayWindow().y0 + y;
    nlohmann::json values = nlohmann::json::object();
    const bool inside = d.contains(px, py);
    for (const auto& c : image->channels())
      values[c.name] = inside ? double((*c.data)[size_t(py - d.y0) * size_t(d.width()) + size_t(px - d.x0)]) : 0.0;
    sendJson(res, {{"x", x}, {"y", y}, {"inside", inside}, {"values", values}, {"channels", image->channelNames()}});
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
