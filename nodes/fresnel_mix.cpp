// fresnel_mix: (1 − Kr·F)·A + Kr·F·colour·B with F the Fresnel reflectance at each pixel's angle
// between N and the view direction (from P and the camera). Over the renderer's local and
// reflected passes it is the renderer's Fresnel blend; the weights come from the same
// core/shading/fresnel.h. With an id input every material takes its own reflection from the
// header (prism:materials), as the renderer does.
#include "core/cryptomatte.h"
#include "core/error.h"
#include "core/header_keys.h"
#include "core/plane.h"
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"
#include "nodes/relight.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <functional>
#include <cmath>
#include <glm/geometric.hpp>

namespace prism::nodes {

namespace {

enum Slot { kA, kB, kN, kP, kId, kMask, kCryptomatte, kSlotCount };
const char* const kSlots[] = {"a", "b", "N", "P", "id", "mask", "cryptomatte"};

class FresnelMix : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    where_ = ctx.where();
    uniform_.fresnel = shading::fresnelMethodNamed(ctx.string("method"));
    uniform_.ior = float(ctx.number("ior"));
    uniform_.Kr = float(ctx.number("Kr"));
    uniform_.colour = ctx.colour("color");
    uniform_.blend = true;
    camera_ = ctx.json("camera");
    if (!camera_.is_object()) ctx.fail("camera", "expected an object ({from, to, up, fov} or {\"blender\": {...}}), got " + describeJson(camera_));
    const auto& materials = ctx.json("materials");
    if (!materials.is_object()) ctx.fail("materials", "expected {\"name\": reflection}, got " + describeJson(materials));
    for (auto it = materials.begin(); it != materials.end(); ++it) {
      Reflection r = parseReflection(JsonReader(it.value(), where_, "parameter 'materials'." + it.key()));
      r.blend = true;  // what the node computes: (1 − Kr·F)·A + Kr·F·color·B
      byName_[it.key()] = r;
    }
  }

  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    sameDisplay(ctx, in);
    slot_.assign(kSlotCount, -1);
    for (int s = 0; s < kSlotCount; ++s)
      if (const auto k = ctx.input(kSlots[s])) slot_[s] = int(*k);
    graph::Layout out = sameLayout(ctx, in, 0, 2);
    channels_.assign(kSlotCount, {});
    auto expect = [&](int s, size_t n, const char* what) {
      if (slot_[s] < 0) return;
      const auto& c = in[size_t(slot_[s])].channels;
      if (c.size() != n) ctx.failInput(size_t(slot_[s]), "has channels " + describeChannels(c) + ": expected " + what);
      channels_[s] = c;
    };
    expect(kN, 3, "3 channels (a world-space normal)");
    expect(kP, 3, "3 channels (a world-space position)");
    expect(kId, 1, "1 channel (the material id, as material.id)");
    expect(kMask, 1, "1 channel (a matte scaling Kr)");
    if (slot_[kCryptomatte] >= 0) {
      ranks_ = cryptomatteRanks(ctx, size_t(slot_[kCryptomatte]), in[size_t(slot_[kCryptomatte])].channels);
      if (slot_[kId] >= 0) ctx.failInput(size_t(slot_[kId]), "give either 'cryptomatte' or 'id', not both");
      if (byName_.empty()) ctx.fail("materials", "with a 'cryptomatte' input, give each material's reflection by name");
    } else if (!byName_.empty()) {
      ctx.fail("materials", "materials by name need a 'cryptomatte' input (passes.ViewLayer.CryptoMaterial)");
    }
    channels_[kA] = out.channels;
    // Over the union of every input's data window, each 0 outside its own (compute).
    out.data = dataUnion(in);
    data_ = out.data;
    display_ = out.display;
    // A bad camera stops the graph here, before any node computes or writes.
    if (!camera_.empty())
      parseCamera(JsonReader(camera_, where_, "parameter 'camera'"), std::pair{display_.width(), display_.height()});
    width_ = out.width();
    height_ = out.height();
    return out;
  }

  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded, const std::vector<graph::Layout>& in) const override {
    std::vector<graph::ChannelSet> r(in.size());
    if (demanded.empty()) return r;
    r[size_t(slot_[kA])] = demanded;
    r[size_t(slot_[kB])] = demanded;
    for (int s : {kN, kP, kId, kMask})
      if (slot_[s] >= 0) r[size_t(slot_[s])].insert(channels_[s].begin(), channels_[s].end());
    if (slot_[kCryptomatte] >= 0)
      for (const auto& rank : ranks_) r[size_t(slot_[kCryptomatte])].insert({rank.id, rank.coverage});
    return r;
  }

  bool pointwise() const override { return true; }  // each pixel from its own N, P, A and B

  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& given,
                const graph::ChannelSet& demanded) override {
    std::vector<Image> in;  // on one grid; shared buffers, no copy, where the windows agree already
    for (const Image& im : given) in.push_back(im.empty() ? im : conformTo(im, data_));
    const auto input = [&](int s) -> const Image& { return in[size_t(slot_[s])]; };
    const Camera cam = cameraFor(ctx, input);
    const std::vector<Reflection> byId = reflectionsById(ctx, input);
    Planes planes = planesFor(input, demanded);
    std::vector<Reflection> byRank;  // the reflections a Cryptomatte id may name: the parameters' last
    if (slot_[kCryptomatte] >= 0) byRank = ranksFor(ctx, input(kCryptomatte), planes);
    if (const std::string miss = relight::cameraMismatch(cam, {planes.P[0], planes.P[1], planes.P[2]}, data_);
        !miss.empty())
      ctx.warn(miss);
    const relight::ViewDirections view(cam);
    const size_t w = size_t(width_), npix = size_t(width_) * size_t(height_);
    std::atomic<size_t> unlit{0}, nonFinite{0};
    auto body = [&](const tbb::blocked_range<size_t>& r) {
      PixelCounts counts;
      for (size_t i = r.begin(); i < r.end(); ++i)
        if (planes.ranks.empty()) blendPixel(planes, byId, view, int(i % w) + data_.x0, int(i / w) + data_.y0, i, counts);
        else blendByCoverage(planes, byRank, view, int(i % w) + data_.x0, int(i / w) + data_.y0, i, counts);
      unlit += counts.unlit;
      nonFinite += counts.nonFinite;
    };
    const int threads = ctx.threads > 0 ? ctx.threads : tbb::this_task_arena::max_concurrency();
    tbb::task_arena arena(threads);
    arena.execute([&] { tbb::parallel_for(tbb::blocked_range<size_t>(0, npix, 16384), body); });
    ctx.counters["unlit_pixels"] = double(unlit + nonFinite);
    ctx.counters["non_finite_pixels"] = double(nonFinite);
    if (nonFinite) ctx.warn(std::to_string(size_t(nonFinite)) + " pixels have NaN or Inf in N, P or id; A passes through there");
    Image out(data_, display_);
    out.camera = cam;
    out.attributes = input(kA).attributes;
    for (size_t c = 0; c < planes.channels.size(); ++c) out.addChannel(planes.channels[c], std::move(planes.out[c]));
    return out;
  }

 private:
  using InputOf = std::function<const Image&(int slot)>;

  // The planes one run reads and writes, per demanded channel of A.
  struct Planes {
    const float* N[3];
    const float* P[3];
    const float* id = nullptr;
    const float* mask = nullptr;
    std::vector<std::string> channels;  // demanded, in A's order
    std::vector<const float*> A, B;
    std::vector<int> colourIndex;  // 0, 1, 2 for R, G, B (the reflection colour's component); -1: untinted
    std::vector<std::vector<float>> out;
    // Cryptomatte: per rank, the index into byRank of its id's reflection, and its coverage.
    struct Rank {
      std::vector<uint32_t> reflection;
      const float* coverage;
    };
    std::vector<Rank> ranks;
  };
  struct PixelCounts {
    size_t unlit = 0, nonFinite = 0;
  };

  // The camera: the parameter first, else a header's.
  Camera cameraFor(const graph::ComputeContext& ctx, const InputOf& input) const {
    std::optional<Camera> cam;
    if (!camera_.empty())
      cam = parseCamera(JsonReader(camera_, where_, "parameter 'camera'"), std::pair{display_.width(), display_.height()});
    for (int s : {kP, kN, kA})
      if (!cam && input(s).camera) cam = input(s).camera;
    if (!cam)
      ctx.fail("camera", "the inputs carry no camera in their header; give one as "
                         "{\"from\": [x, y, z], \"to\": [x, y, z], \"up\": [0, 1, 0], \"fov\": degrees}");
    return *cam;
  }

  // With an id input, each material's reflection from the header; otherwise none (the uniform
  // parameters hold everywhere).
  std::vector<Reflection> reflectionsById(const graph::ComputeContext& ctx, const InputOf& input) const {
    std::vector<Reflection> byId;
    if (slot_[kId] < 0) return byId;
    const std::string header = relight::headerMaterials({&input(kId), &input(kN), &input(kP), &input(kA)});
    if (header.empty())
      ctx.fail("id", std::string("the inputs' header has no ") + header::kMaterials +
                         " to take each material's reflection from; leave 'id' out to use method, ior, Kr and color "
                         "everywhere");
    for (const auto& m : relight::parseHeaderMaterials(header, where_)) byId.push_back(m.reflection);
    return byId;
  }

  Planes planesFor(const InputOf& input, const graph::ChannelSet& demanded) const {
    Planes p;
    for (int c = 0; c < 3; ++c) {
      p.N[c] = input(kN).channel(channels_[kN][size_t(c)]).data->data();
      p.P[c] = input(kP).channel(channels_[kP][size_t(c)]).data->data();
    }
    if (slot_[kId] >= 0) p.id = input(kId).channel(channels_[kId][0]).data->data();
    if (slot_[kMask] >= 0) p.mask = input(kMask).channel(channels_[kMask][0]).data->data();
    const size_t npix = size_t(width_) * size_t(height_);
    for (const auto& c : channels_[kA]) {
      if (!demanded.count(c)) continue;
      p.channels.push_back(c);
      p.A.push_back(input(kA).channel(c).data->data());
      p.B.push_back(input(kB).channel(c).data->data());
      const std::string ch = splitChannelName(c).second;
      p.colourIndex.push_back(ch == "R" ? 0 : ch == "G" ? 1 : ch == "B" ? 2 : -1);
      p.out.push_back(std::move(*newPlane(npix)));  // core/plane.h
    }
    return p;
  }

  // Per rank, which reflection each pixel's id names: a manifest name of 'materials' its own, any
  // other id the node's parameters (the last entry).
  std::vector<Reflection> ranksFor(const graph::ComputeContext& ctx, const Image& crypto, Planes& p) const {
    const cryptomatte::Manifest m = cryptomatte::findManifest(crypto.attributes, where_, "input 'cryptomatte'");
    std::vector<Reflection> reflections;
    std::map<uint32_t, uint32_t> indexOf;
    for (const auto& [name, r] : byName_) {
      const uint32_t id = cryptomatte::idOfName(m, name, where_, "parameter 'materials'." + clipInput(name));
      indexOf[id] = uint32_t(reflections.size());
      reflections.push_back(r);
    }
    const uint32_t fallback = uint32_t(reflections.size());
    reflections.push_back(uniform_);
    const size_t n = size_t(width_) * size_t(height_);
    for (const auto& rank : ranks_)
      p.ranks.push_back({cryptomatte::indexPlane(crypto.channel(rank.id).data->data(), n, indexOf, fallback),
                         crypto.channel(rank.coverage).data->data()});
    return reflections;
  }

  // One pixel as the coverage-weighted sum of each rank's blend with its material's reflection:
  // an antialiased edge between a mirror and a matte surface gets each one's share. Where the
  // ranks cover nothing, the parameters' blend.
  void blendByCoverage(Planes& p, const std::vector<Reflection>& reflections, const relight::ViewDirections& view,
                       int x, int y, size_t i, PixelCounts& counts) const {
    const glm::vec3 n(p.N[0][i], p.N[1][i], p.N[2][i]), pos(p.P[0][i], p.P[1][i], p.P[2][i]);
    const bool finite = std::isfinite(n.x + n.y + n.z + pos.x + pos.y + pos.z);
    if (!finite || !(glm::dot(n, n) > 0.0f)) {
      ++(finite ? counts.unlit : counts.nonFinite);
      for (size_t c = 0; c < p.channels.size(); ++c) p.out[c][i] = p.A[c][i];
      return;
    }
    const float cosI = glm::dot(glm::normalize(n), view(x, y, pos));
    const float mask = p.mask ? (std::isfinite(p.mask[i]) ? p.mask[i] : 0.0f) : 1.0f;
    float total = 0.0f;
    for (const auto& r : p.ranks)
      if (std::isfinite(r.coverage[i]) && r.coverage[i] > 0.0f) total += r.coverage[i];
    for (size_t c = 0; c < p.channels.size(); ++c) {
      const float a = p.A[c][i], b = p.B[c][i];
      auto blend = [&](const Reflection& refl) {
        const float t = refl.Kr > 0.0f ? refl.weight(cosI) * mask : 0.0f;
        const float tint = p.colourIndex[c] >= 0 ? refl.colour[p.colourIndex[c]] : 1.0f;
        return t == 0.0f ? a : shading::keepBeside(t) * a + t * tint * b;
      };
      if (!(total > 0.0f)) {
        p.out[c][i] = blend(reflections.back());
        continue;
      }
      float sum = 0.0f;
      for (const auto& r : p.ranks)
        if (std::isfinite(r.coverage[i]) && r.coverage[i] > 0.0f) sum += r.coverage[i] * blend(reflections[r.reflection[i]]);
      p.out[c][i] = sum / total;
    }
  }

  // One pixel: (1 − Kr·F)·A + Kr·F·colour·B in the renderer's order, or A where nothing reflects.
  void blendPixel(Planes& p, const std::vector<Reflection>& byId, const relight::ViewDirections& view, int x,
                  int y, size_t i, PixelCounts& counts) const {
    const glm::vec3 n(p.N[0][i], p.N[1][i], p.N[2][i]), pos(p.P[0][i], p.P[1][i], p.P[2][i]);
    const Reflection* refl = &uniform_;
    const bool finite = std::isfinite(n.x + n.y + n.z + pos.x + pos.y + pos.z);
    bool ok = finite && glm::dot(n, n) > 0.0f;
    if (!ok) ++(finite ? counts.unlit : counts.nonFinite);  // finite: background, N = 0
    if (ok && p.id) {
      const float v = p.id[i];
      if (!(v >= 0.0f) || size_t(v + 0.5f) >= byId.size()) {
        ok = false;
        ++(std::isfinite(v) ? counts.unlit : counts.nonFinite);
      } else {
        refl = &byId[size_t(v + 0.5f)];
      }
    }
    float t = 0.0f;
    bool blend = true;
    if (ok && refl->Kr > 0.0f) {
      const float cosI = glm::dot(glm::normalize(n), view(x, y, pos));
      t = refl->weight(cosI);
      if (p.mask) t *= std::isfinite(p.mask[i]) ? p.mask[i] : 0.0f;
      blend = refl->blend;
    }
    for (size_t c = 0; c < p.channels.size(); ++c) {
      const float a = p.A[c][i], b = p.B[c][i];
      const float tint = p.colourIndex[c] >= 0 ? refl->colour[p.colourIndex[c]] : 1.0f;
      if (t == 0.0f) p.out[c][i] = a;
      else p.out[c][i] = (blend ? shading::keepBeside(t) * a : a) + t * tint * b;
    }
  }

  std::string where_;
  Reflection uniform_;
  nlohmann::json camera_;
  std::map<std::string, Reflection> byName_;
  std::vector<cryptomatte::Rank> ranks_;
  std::vector<int> slot_;
  std::vector<std::vector<std::string>> channels_;
  int width_ = 0, height_ = 0;  // the data window's
  Box data_, display_;
};

}  // namespace

graph::OpSpec fresnelMixOp() {
  return {"fresnel_mix", "(1 - Kr*F)*A + Kr*F*color*B, F the Fresnel reflectance from N and the view direction",
          {{"a", graph::InputArity::One, "what the surface shows head-on (the renderer's local pass)"},
           {"b", graph::InputArity::One, "what it reflects (the reflected pass); same frame and channels as a"},
           {"N", graph::InputArity::One, "world-space normal, 3 channels (passes.N)"},
           {"P", graph::InputArity::One, "world-space position, 3 channels (passes.P), for the view direction"},
           {"id", graph::InputArity::Optional,
            "material id (passes.material): each material's reflection from the header instead of the parameters"},
           {"mask", graph::InputArity::Optional, "one channel multiplying Kr·F (where to apply)"},
           {"cryptomatte", graph::InputArity::Optional,
            "a Cryptomatte layer group (passes.ViewLayer.CryptoMaterial): each material of 'materials' blended with "
            "its own reflection, weighted by its coverage"}},
          {{"method", graph::ParamType::Choice, "exact", "Fresnel: exact dielectric or Schlick's approximation",
            {"exact", "schlick"}},
           {"ior", graph::ParamType::Number, 1.5, "index of refraction (outside is 1)", {}, 1e-3, 100.0},
           {"Kr", graph::ParamType::Number, 1.0, "reflection strength", {}, 0.0, 1e6},
           {"color", graph::ParamType::Colour, 1.0, "tint of B (the reflection color)", {}, 0.0, 1e6},
           {"camera", graph::ParamType::Json, nlohmann::json::object(),
            "{from, to, up, fov}, or {\"blender\": {...}} in Blender's terms (docs/relight.md), when the header has no camera; {}: the header's"},
           {"materials", graph::ParamType::Json, nlohmann::json::object(),
            "with 'cryptomatte': {\"name\": {Kr, fresnel, ior, color}} per manifest material; others take the "
            "parameters above"}},
          [] { return std::make_unique<FresnelMix>(); }};
}

}  // namespace prism::nodes
