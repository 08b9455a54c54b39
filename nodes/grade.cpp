// grade: out = (in·(gain − lift) + lift + offset)^(1/gamma) on the R, G, B channels of every layer
// (Nuke's Grade with black point 0 and white point 1); other channels (A, X Y Z) pass through.
// Gamma applies to positive values only: a negative value has no real power and stays as is.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include <cmath>

namespace prism::nodes {

namespace {

int component(const std::string& channel) {
  const std::string c = splitChannelName(channel).second;
  return c == "R" ? 0 : c == "G" ? 1 : c == "B" ? 2 : -1;
}

class Grade : public PixelOp {
 public:
  void configure(graph::NodeContext& ctx) override {
    lift_ = ctx.colour("lift");
    gain_ = ctx.colour("gain");
    gamma_ = ctx.colour("gamma");
    offset_ = ctx.colour("offset");
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return sameLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    std::vector<int> comp;
    for (const auto& c : out) comp.push_back(component(c));
    return elementwise(1, out, [comp, lift = lift_, gain = gain_, gamma = gamma_, offset = offset_](
                                   const float* const* src, size_t, size_t c, float* o, size_t n) {
      const float* a = src[c];
      const int k = comp[c];
      if (k < 0) {
        for (size_t i = 0; i < n; ++i) o[i] = a[i];
        return;
      }
      const float scale = gain[k] - lift[k], add = lift[k] + offset[k], inv = 1.0f / gamma[k];
      for (size_t i = 0; i < n; ++i) o[i] = a[i] * scale + add;
      if (inv != 1.0f)
        for (size_t i = 0; i < n; ++i) o[i] = o[i] > 0.0f ? std::pow(o[i], inv) : o[i];
    });
  }

 private:
  glm::vec3 lift_{0}, gain_{1}, gamma_{1}, offset_{0};
};

}  // namespace

graph::OpSpec gradeOp() {
  return {"grade", "(in*(gain-lift) + lift + offset)^(1/gamma) on R G B; other channels pass through",
          {{"input", graph::InputArity::One, "the image"}},
          {{"lift", graph::ParamType::Colour, 0.0, "what black maps to"},
           {"gain", graph::ParamType::Colour, 1.0, "what white maps to"},
           {"gamma", graph::ParamType::Colour, 1.0, "power 1/gamma after lift and gain; > 0", {}, 1e-6, 1e6},
           {"offset", graph::ParamType::Colour, 0.0, "added to every value"}},
          [] { return std::make_unique<Grade>(); }};
}

}  // namespace prism::nodes
