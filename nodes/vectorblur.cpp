// vectorblur: the graph node over motion::vectorBlur (nodes/motion/, docs/motion-blur.md): its
// parameters, and each renderer's motion vectors turned into one convention (toward the previous
// and the next frame, pixels, y down).
#include <algorithm>
#include <cstdio>
#include <string>

#include "core/error.h"
#include "nodes/motion/vectorblur.h"
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

// The channel name's last part ("ViewLayer.Vector.X" -> "X").
std::string leaf(const std::string& c) {
  return splitChannelName(c).second;
}

enum class Convention { Prism, Cycles };

class VectorBlur : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    const auto shutter = ctx.numbers("shutter");
    if (shutter.size() != 2)
      ctx.fail("shutter", "expected [open, close] in frames relative to the frame, got " +
                              std::to_string(shutter.size()) + " number(s)");
    if (!(shutter[1] > shutter[0]))
      ctx.fail("shutter", "expected close after open, got [" + num(shutter[0]) + ", " + num(shutter[1]) + "]");
    // The vectors reach one frame each way; past that the path would be extrapolated.
    if (shutter[0] < -1 || shutter[1] > 1)
      ctx.fail("shutter",
               "expected open and close within [-1, 1] frames (the vectors reach one frame each way), got [" +
                   num(shutter[0]) + ", " + num(shutter[1]) + "]");
    settings_.shutterOpen = float(shutter[0]);
    settings_.shutterClose = float(shutter[1]);
    settings_.samples = ctx.integer("samples");
    const double maxLength = ctx.number("max_length");
    if (!(maxLength >= 0)) ctx.fail("max_length", "expected a length >= 0 in pixels, got " + num(maxLength));
    settings_.maxLength = float(maxLength);
    settings_.path = ctx.string("path") == "linear" ? motion::MotionPath::Linear : motion::MotionPath::Curved;
    convention_ = ctx.string("convention");
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    sameDisplay(ctx, in);
    if (in[0].channels.empty()) ctx.failInput(0, "has no channels");
    motionLayout(ctx, in[1].channels);
    const auto& d = in[2].channels;
    auto has = [&](const char* c) { return std::find(d.begin(), d.end(), c) != d.end(); };
    if (has("Z"))
      depthChannel_ = "Z";
    else if (has("depth.Z"))
      depthChannel_ = "depth.Z";
    else if (d.size() == 1)
      depthChannel_ = d[0];
    else
      ctx.failInput(2, "has channels " + describeChannels(d) +
                           ": expected a depth layer (depth.Z, or one channel: smaller is nearer)");
    return in[0];
  }
  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded,
                                       const std::vector<graph::Layout>& in) const override {
    std::vector<graph::ChannelSet> r(in.size());
    r[0] = demanded;
    r[1].insert(motionChannels_.begin(), motionChannels_.end());
    r[2] = {depthChannel_};
    return r;
  }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    const Image& image = in[0];
    const Box& data = image.dataWindow();
    Image picked(data, image.displayWindow());
    for (const auto& c : image.channels())
      if (demanded.count(c.name)) picked.addChannel(c.name, c.data);
    picked.camera = image.camera;
    picked.attributes = image.attributes;
    const Image mv = conformTo(in[1], data);
    const Image depth = conformTo(in[2], data);
    motion::VectorBlurSettings s = settings_;
    s.threads = ctx.threads;
    motion::VectorBlurStats stats;
    Image out = motion::vectorBlur(picked, planes(mv), *depth.channel(depthChannel_).data, s, &stats);
    ctx.counters["moving_pixels"] = double(stats.movingPixels);
    ctx.counters["uncovered_samples"] = double(stats.uncoveredSamples);
    ctx.counters["clamped_pixels"] = double(stats.clampedPixels);
    if (stats.clampedPixels)
      ctx.warn(std::to_string(stats.clampedPixels) + " pixels move further than max_length (" +
               num(settings_.maxLength) + " px) within the shutter: their blur is shortened");
    return out;
  }

 private:
  // The renderer's own four: u v toward the next frame, bu bv toward the previous.
  template <class Find>
  static bool prismFour(const Find& find) {
    return !find("u").empty() && !find("v").empty() && !find("bu").empty() && !find("bv").empty();
  }
  // Which channels hold what, by convention; the vectors' signs and axes are applied in planes().
  void motionLayout(graph::NodeContext& ctx, const std::vector<std::string>& m) {
    if (m.size() != 2 && m.size() != 4)
      ctx.failInput(1, "has " + std::to_string(m.size()) + " channels " + describeChannels(m) +
                           ": expected 2 (prism's motion.u v) or 4 (Cycles' Vector X Y Z W, or prism's u v toward "
                           "the next frame and u v toward the previous)");
    auto find = [&](const char* name) {
      for (const auto& c : m)
        if (leaf(c) == name) return c;
      return std::string();
    };
    std::string choice = convention_;
    if (choice == "auto") {
      const bool uv = (m.size() == 2 && !find("u").empty() && !find("v").empty()) || prismFour(find);
      const bool xyzw =
          m.size() == 4 && !find("X").empty() && !find("Y").empty() && !find("Z").empty() && !find("W").empty();
      if (!uv && !xyzw)
        ctx.failInput(1, "has channels " + describeChannels(m) +
                             ": their names do not tell the convention (u v or u v bu bv: prism's, X Y Z W: "
                             "Cycles'); give "
                             "'convention'");
      choice = uv ? "prism" : "cycles";
    }
    convention_used_ = choice == "cycles" ? Convention::Cycles : Convention::Prism;
    if (convention_used_ == Convention::Cycles) {
      if (m.size() == 4 && !find("X").empty() && !find("Y").empty() && !find("Z").empty() && !find("W").empty())
        motionChannels_ = {find("X"), find("Y"), find("Z"), find("W")};
      else
        motionChannels_ = m;  // in the layer's order: X Y (Z W)
    } else {
      motionChannels_ = m;  // u v (u v): the layer's order
      if (m.size() == 2 && !find("u").empty() && !find("v").empty()) motionChannels_ = {find("u"), find("v")};
      // The renderer's motion pass, whose file order (EXR sorts names) puts bu bv first.
      if (prismFour(find)) motionChannels_ = {find("u"), find("v"), find("bu"), find("bv")};
    }
  }
  // Every convention to toward-the-previous and toward-the-next frame, pixels, y down.
  motion::MotionPlanes planes(const Image& mv) const {
    const size_t n = mv.pixelCount();
    std::vector<const float*> c;
    for (const auto& name : motionChannels_) c.push_back(mv.channel(name).data->data());
    const bool four = c.size() == 4;
    if (convention_used_ == Convention::Prism)
      return motion::fromPrismMotion(c[0], c[1], four ? c[2] : nullptr, four ? c[3] : nullptr, n);
    return motion::fromCyclesVector(c[0], c[1], four ? c[2] : nullptr, four ? c[3] : nullptr, n);
  }
  motion::VectorBlurSettings settings_;
  std::string convention_;
  Convention convention_used_ = Convention::Prism;
  std::vector<std::string> motionChannels_;
  std::string depthChannel_;
};

}  // namespace

graph::OpSpec vectorblurOp() {
  return {
      "vectorblur",
      "motion blur from motion vectors and depth: a gather over the shutter's times, the nearest surface "
      "landing on each pixel (docs/motion-blur.md)",
      {{"image", graph::InputArity::One, "the unblurred image: any layer; every channel is blurred (premultiplied)"},
       {"motion", graph::InputArity::One,
        "motion vectors, 2 or 4 channels: prism's motion (u v toward the next frame, +v up) or Cycles' Vector "
        "(X Y: previous - current, Z W: current - next, +y up); same frame"},
       {"depth", graph::InputArity::One, "depth.Z (or one channel; smaller is nearer): which surface is in front"}},
      {{"shutter", graph::ParamType::Numbers, nlohmann::json::array({-0.25, 0.25}),
        "[open, close] in frames relative to the frame, within [-1, 1]"},
       {"samples", graph::ParamType::Integer, 32, "times per pixel over the shutter", {}, 1, 1024},
       {"max_length", graph::ParamType::Number, 64.0,
        "pixels: a path straying further from its pixel within the shutter is shortened to this"},
       {"convention",
        graph::ParamType::Choice,
        "auto",
        "auto: from the channel names (u v: prism, X Y Z W: cycles); prism: u v toward the next frame, +v up "
        "(4 channels: then u v toward the previous); cycles: X Y previous - current, Z W current - next, +y up",
        {"auto", "prism", "cycles"}},
       {"path",
        graph::ParamType::Choice,
        "curved",
        "curved: the parabola through the previous, current and next positions; linear: a straight line each "
        "half",
        {"curved", "linear"}}},
      [] { return std::make_unique<VectorBlur>(); }};
}

}  // namespace prism::nodes
