// The relight's span kernel: every pixel of a row lit span by span from the passes, with the
// renderer's lights, models and shading rules.
#include "core/error.h"
#include "core/shading/common.h"
#include "core/shading/rules.h"
#include "nodes/relight.h"
#include "nodes/relight/planes.h"
#include "nodes/relight/screen_shadows.h"

#include <emmintrin.h>
#include <pmmintrin.h>
#include <cstdio>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <xmmintrin.h>

#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <glm/vector_relational.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <memory>
#include <optional>

namespace prism::relight {

ViewDirections::ViewDirections(const Camera& camera) : f_(camera.frame()) {
  const float c = std::cos(2.0f * camera.tanHalfFov() / float(camera.height));
  cosPixel2_ = c * c;
}

std::vector<RelightLight> expandAreaLights(const std::vector<RelightLight>& lights, int side) {
  std::vector<RelightLight> out;
  int direct = 0;
  for (const RelightLight& l : lights) {
    if (l.light.type == LightType::Ambient) {
      out.push_back(l);
      continue;
    }
    if (!l.light.area) {
      out.push_back(l);
      out.back().group = direct++;
      continue;
    }
    const std::vector<Light> samples = areaSamples(l.light, side);
    // The light's four corner strata first: the kernel's shadows of the rest follow theirs where
    // they agree.
    std::vector<size_t> order;
    for (size_t corner : {size_t(0), size_t(side - 1), size_t(side * (side - 1)), size_t(side * side - 1)})
      if (std::find(order.begin(), order.end(), corner) == order.end()) order.push_back(corner);
    for (size_t k = 0; k < samples.size(); ++k)
      if (std::find(order.begin(), order.end(), k) == order.end()) order.push_back(k);
    for (size_t k = 0; k < order.size(); ++k) {
      RelightLight s = l;
      s.light = samples[order[k]];
      s.shadows.grid = 1;
      s.group = direct;
      s.sampleArea = l.light.area->area() / float(samples.size());
      s.areaSample = int(k);
      out.push_back(std::move(s));
    }
    ++direct;
  }
  return out;
}

std::vector<const Light*> directLights(const std::vector<RelightLight>& lights) {
  std::vector<const Light*> out;
  for (const auto& l : lights)
    if (l.light.type != LightType::Ambient) out.push_back(&l.light);
  return out;
}

// Turned from unit `n` toward unit `t` by at most `angle` radians: t itself where it is that near.
static glm::vec3 toward(const glm::vec3& n, const glm::vec3& t, float angle) {
  const float c = glm::dot(n, t);
  if (c >= std::cos(angle)) return t;
  const glm::vec3 w = t - c * n;
  const float len2 = glm::dot(w, w);
  if (!(len2 > 1e-12f)) return n;  // t opposite n: no one direction to turn in
  return std::cos(angle) * n + std::sin(angle) * (w / std::sqrt(len2));
}

// The cone's half angle is sqrt(3) times the normals' rms angle acos(1 / (1 + s)): the corners
// of a pixel whose normals vary linearly across it (a smooth curved surface) lie that far out.
shading::Response reflectableBound(const shading::Model& model, const shading::SurfacePoint& sp,
                                   const shading::LightSample& l) {
  const float cone = std::min(1.5707963f, 1.7320508f * std::acos(1.0f / (1.0f + sp.spread)));
  shading::SurfacePoint at = sp;
  at.spread = 0.0f;
  shading::Response best = model.illuminate(at, l);
  for (const glm::vec3& target : {shading::halfVector(sp.V, l.L, sp.N), l.L}) {
    at.N = toward(sp.N, target, cone);
    const shading::Response r = model.illuminate(at, l);
    best.diffuse = glm::max(best.diffuse, r.diffuse);
    best.specular = glm::max(best.specular, r.specular);
  }
  return best;
}

namespace {

// Clamps r to the bound per part and channel; true where it took off more than rounding.
bool clampToBound(shading::Response& r, const shading::Response& bound) {
  const auto over = [](const glm::vec3& v, const glm::vec3& b) {
    return glm::any(glm::greaterThan(v, b * 1.001f + glm::vec3(1e-9f)));
  };
  const bool clamped = over(r.diffuse, bound.diffuse) || over(r.specular, bound.specular);
  r.diffuse = glm::min(r.diffuse, bound.diffuse);
  r.specular = glm::min(r.specular, bound.specular);
  return clamped;
}

struct LightPlan {
  const Light* light;
  ScreenShadows shadows;
  size_t direct;     // index among the direct lights (per-light outputs)
  float sampleArea;  // an area light's sample: the surface it stands for; 0 for a light of its own
  bool accumulate;   // adds to the passes of the plan before it (the same area light's samples)
  glm::vec3 axis;    // an area light's sample: the normal it emits along (once, not per shading)
  int areaSample;    // RelightLight::areaSample: 0-3 its light's corners, -1 a light of its own
};
// An area light's corner samples: where all four reach a pixel or none does, so do the others.
constexpr int kAreaCorners = 4;

bool finite3(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// All components finite, without a branch each: x * 0 is (signed) zero for every finite x and
// NaN for an infinity or a NaN, and a sum of zeros is zero.
bool allFinite(const glm::vec3& a, const glm::vec3& b, const glm::vec3& c) {
  const glm::vec3 z = a * 0.0f + b * 0.0f + c * 0.0f;
  return z.x + z.y + z.z == 0.0f;
}

glm::vec3 load(const Planes3& p, size_t i) { return {p[0][i], p[1][i], p[2][i]}; }

// The outputs are written once and not read again here: non-temporal stores skip reading each
// line into the cache before it is overwritten (measured: the 4-light kernel 5% faster).
inline void streamStore(float* p, float v) {
  int bits;
  std::memcpy(&bits, &v, sizeof bits);
  _mm_stream_si32(reinterpret_cast<int*>(p), bits);
}

void store(const OutPlanes3& p, size_t i, const glm::vec3& v) {
  if (!p[0]) return;
  streamStore(p[0] + i, v.x);
  streamStore(p[1] + i, v.y);
  streamStore(p[2] + i, v.z);
}

// An area light's later samples add to what its first stored (plainly: the line is being read).
void add(const OutPlanes3& p, size_t i, const glm::vec3& v) {
  if (!p[0]) return;
  p[0][i] += v.x;
  p[1][i] += v.y;
  p[2][i] += v.z;
}

}  // namespace

size_t pixelShadings(const Setup& setup, const Inputs& in, size_t i, PixelShading (&out)[kMaxRanks], bool& unknown,
                     float& covered) {
  size_t count = 0;
  unknown = false;
  covered = 0.0f;
  if (!in.ranks.empty()) {
    for (const auto& r : in.ranks)
      if (r.coverage[i] > 0.0f && std::isfinite(r.coverage[i])) covered += r.coverage[i];
    for (const auto& r : in.ranks) {
      const float coverage = r.coverage[i], m = r.material[i];
      if (!(coverage > 0.0f) || !std::isfinite(coverage) || !(m >= 0.0f)) continue;
      const size_t k = size_t(m + 0.5f);
      if (k >= setup.materials.size() || count == kMaxRanks) {
        unknown = true;
        continue;
      }
      out[count++] = {k, coverage};
    }
    return count;
  }
  size_t k = 0;
  if (setup.perId) {
    k = size_t(in.id[i] + 0.5f);
    if (k >= setup.materials.size()) {
      unknown = true;
      return 0;
    }
  }
  float coverage = 1.0f;
  if (in.coverage) coverage = std::isfinite(in.coverage[i]) ? in.coverage[i] : 0.0f;
  out[count++] = {k, coverage};
  return count;
}

namespace {

class Relighter {
 public:
  Relighter(const Setup& s, const Inputs& in, const Outputs& out)
      : s_(s), in_(in), out_(out), view_(s.camera) {
    size_t direct = 0;
    for (const auto& l : s.lights) {
      if (l.light.type == LightType::Ambient) {
        Ia_ += l.light.ambient();
        continue;
      }
      const size_t output = l.group >= 0 ? size_t(l.group) : direct;
      const bool accumulate = !plans_.empty() && l.group >= 0 && plans_.back().direct == output;
      const glm::vec3 axis = l.sampleArea > 0.0f ? glm::normalize(l.light.to - l.light.from) : glm::vec3(0.0f);
      plans_.push_back({&l.light, l.shadows, output, l.sampleArea, accumulate, axis,
                        s.adaptiveShadows && l.shadows.enabled ? l.areaSample : -1});
      ++direct;
      anyShadows_ = anyShadows_ || l.shadows.enabled;
    }
    for (const LightPlan& p : plans_) {
      pointLights_.push_back(*p.light);
      pointLights_.back().radius = 0.0f;
    }
    wantAmbient_ = out.ambient[0] || out.lighting[0] || out.beauty[0];
    wantLights_ = out.diffuse[0] || out.specular[0] || out.lighting[0] || out.beauty[0];
    for (const auto& p : out.lightDiffuse) wantLights_ = wantLights_ || p[0];
    for (const auto& p : out.lightSpecular) wantLights_ = wantLights_ || p[0];
    if (anyShadows_ && wantLights_) {
      shadowMap_.emplace(s, in);
      // A light marched over each pixel's footprint marches its grid only where a shadow's edge
      // is: where the pixel's centre and its eight neighbours' centres do not all agree.
      // At a reduced shadow resolution every shadowed light keeps its centres, for the pixels
      // between the marched ones.
      centres_.resize(plans_.size());
      for (size_t l = 0; l < plans_.size(); ++l)
        if (plans_[l].shadows.enabled &&
            ((s.adaptiveShadows && plans_[l].shadows.grid > 1) || s.shadowFactor > 1))
          centres_[l].assign(size_t(in.width) * size_t(in.height), kUnknown);
    }
    // What the inner loop would otherwise ask per pixel: each column's film offset (a division)
    // and each material's virtual flags.
    filmX_.resize(size_t(in.width));
    for (size_t x = 0; x < filmX_.size(); ++x) filmX_[x] = view_.frame().filmX(float(int(x) + in.x0) + 0.5f);
    for (const auto& m : s.materials) {
      usesTangent_.push_back(m && m->usesTangent());
      usesLights_.push_back(m && m->usesLights());
    }
    // A span holds kSpan shadings: one per pixel, or one per rank of a pixel by coverage, and one
    // more where a silhouette pixel splits a material between its two surfaces.
    shadingsPerPixel_ = std::max<size_t>(1, in.ranks.size()) + 1;
    const CameraFrame& f = view_.frame();
    forward_ = f.forward;
    if (s.pixelFilter > 0.0f) {
      // Cycles' filter_table (scene/film.cpp) doubles a Blackman-Harris width: its samples fall on
      // [-w, w] pixels about the centre. A lobe whose reach (Model::specularLobeWidth) is within
      // that footprint's view angle varies across it: those materials' highlights are averaged.
      pixelAngle_ = 2.0f * s.camera.tanHalfFov() / float(s.camera.height);
      for (const auto& m : s.materials) lobeWidth_.push_back(m && m->usesLights() ? m->specularLobeWidth() : 0.0f);
      footprintOffsets_ = blackmanHarrisOffsets(s.pixelFilter, s.footprintStrata);
      for (const glm::vec2& o : footprintOffsets_) offsetVariance_ += o.x * o.x / float(footprintOffsets_.size());
    }
  }

  // A row is lit span by span, in stages: every pixel read and checked (the unlit ones finished
  // there), then per light, the light sampled for all lit pixels of the span at once and each run
  // of one material shaded by one call of its model. Per pixel the sums still run over the lights
  // in order, so the result is what lighting each pixel on its own gives, bit for bit.
  void rows(int y0, int y1, Counts& c) const {
    const size_t w = size_t(in_.width);
    auto span = std::make_unique<Span>();
    for (int y = y0; y < y1; ++y) {
      const float filmY = view_.frame().filmY(float(y + in_.y0) + 0.5f);
      for (size_t x0 = 0; x0 < w;) {
        const size_t x1 = read(*span, x0, w, size_t(y), filmY, c);
        if (wantLights_) light(*span, c);
        write(*span);
        x0 = x1;
      }
    }
  }

 private:
  static constexpr size_t kSpan = 256;
  // Depths at or past this are the sky's (Cycles writes 1e10 where a sample missed).
  static constexpr float kFarDepth = 1e9f;
  static constexpr size_t kPrefetchAhead = 64;  // floats: four cache lines
  // A narrow lobe is averaged over the footprint where its core, 4 alpha, comes within this many
  // of the half vector's turns across the footprint of the centre's half vector (docs/relight.md,
  // "Highlights narrower than a pixel").
  static constexpr float kTailReaches = 3.0f;
  // The lit pixels of a span, one array per quantity.
  struct Span {
    size_t count = 0;
    std::array<size_t, kSpan> index;  // pixel index
    std::array<uint32_t, kSpan> material;
    std::array<shading::SurfacePoint, kSpan> sp;
    std::array<glm::vec3, kSpan> P, ambient;
    std::array<shading::Response, kSpan> sum;  // diffuse and specular over the lights so far
    std::array<float, kSpan> keep;
    // One light at a time:
    std::array<shading::LightSample, kSpan> sample;
    std::array<float, kSpan> distance;
    std::array<uint8_t, kSpan> lit;
    std::array<shading::Response, kSpan> response;
    std::array<std::pair<uint32_t, uint32_t>, kSpan> runs;  // [begin, end) of one material
    bool anySpread = false;  // a short normal: its light is checked against reflectableBound
    bool anyNarrow = false;  // a lobe narrower than the pixel filter: averaged over its footprint
    std::array<uint8_t, kSpan> narrow;
    // An area light's corners so far, a bit each: which were marched and which reached the shading.
    std::array<uint8_t, kSpan> cornersKnown, cornersLit;
    std::array<glm::vec3, kSpan> dNdx, dNdy;  // the normal's change per pixel, where narrow
    std::array<float, kSpan> reach;            // where narrow: how far the half vector turns over the footprint
    // 1 where the shading is of the other surface of a silhouette pixel (splitEdge): the pixel's
    // own centre, marched or shared, is not its shadow.
    std::array<uint8_t, kSpan> other;
  };

  // How the unit normal turns per pixel across x and y, from the neighbours on the same surface
  // (normals within 30 degrees): a curved surface's highlight moves across the footprint with it.
  void normalGradient(size_t x, size_t y, const glm::vec3& N, glm::vec3& dx, glm::vec3& dy) const {
    const size_t w = size_t(in_.width), h = size_t(in_.height);
    auto unit = [&](long nx, long ny, glm::vec3& out) {
      if (nx < 0 || ny < 0 || nx >= long(w) || ny >= long(h)) return false;
      const size_t i = size_t(ny) * w + size_t(nx);
      const glm::vec3 n = load(in_.N, i);
      const float l2 = glm::dot(n, n);
      if (!(l2 >= kEdgeNormal * kEdgeNormal) || load(in_.P, i) == glm::vec3(0.0f)) return false;
      out = n / std::sqrt(l2);
      return glm::dot(out, N) > 0.866f;
    };
    auto along = [&](long ax, long ay) {
      glm::vec3 plus(0.0f), minus(0.0f);
      const bool p = unit(long(x) + ax, long(y) + ay, plus), m = unit(long(x) - ax, long(y) - ay, minus);
      if (p && m) return 0.5f * (plus - minus);
      if (p) return plus - N;
      if (m) return N - minus;
      return glm::vec3(0.0f);
    };
    dx = along(1, 0);
    dy = along(0, 1);
  }

  // Sub-pixel offsets at the centres of kStrata x kStrata strata of equal weight under a
  // Blackman-Harris of width w as Cycles samples it (support [-w, w]): each stratum's centre by the
  // window's inverse cumulative distribution, per axis.
  static std::vector<glm::vec2> blackmanHarrisOffsets(float width, int kStrata) {
    constexpr int kTable = 1024;
    const float support = 2.0f * width;
    std::vector<double> cdf(kTable + 1, 0.0);
    for (int k = 0; k < kTable; ++k) {
      const double u = (k + 0.5) / kTable, v = 2.0 * 3.14159265358979 * u;
      cdf[size_t(k) + 1] = cdf[size_t(k)] + 0.35875 - 0.48829 * std::cos(v) + 0.14128 * std::cos(2 * v) -
                           0.01168 * std::cos(3 * v);
    }
    std::vector<float> axis;
    for (int k = 0; k < kStrata; ++k) {
      const double target = (k + 0.5) / kStrata * cdf[kTable];
      size_t j = 0;
      while (j + 1 < cdf.size() && cdf[j + 1] < target) ++j;
      const double frac = (target - cdf[j]) / std::max(1e-12, cdf[j + 1] - cdf[j]);
      axis.push_back(float(((double(j) + frac) / kTable - 0.5) * support));
    }
    std::vector<glm::vec2> offsets;
    for (float dy : axis)
      for (float dx : axis) offsets.push_back({dx, dy});
    return offsets;
  }

  // The specular light of shading j averaged over the pixel filter's footprint: at each offset the
  // camera ray meets the pixel's tangent plane, and the lobe is evaluated there from that ray and
  // that point's own light sample. Near grazing the plane runs off; a point further than four
  // footprints from P keeps P.
  glm::vec3 footprintSpecular(const Span& s, size_t j, const Light& light, const shading::Model& model) const {
    const size_t w = size_t(in_.width), i = s.index[j];
    const float px = float(int(i % w) + in_.x0) + 0.5f, py = float(int(i / w) + in_.y0) + 0.5f;
    const CameraFrame& f = view_.frame();
    const glm::vec3 P = s.P[j], N = s.sp[j].N;
    const float reach = 4.0f * 2.0f * s_.pixelFilter * glm::length(P - f.position) * 2.0f * f.halfHeight /
                        float(s_.camera.height);
    shading::SurfacePoint sp = s.sp[j];
    // The footprint's normals, the centre's carried along the gradient, hold the part of the
    // pixel's spread that a normal turning linearly across it makes: only the rest widens the lobe.
    const float explained =
        0.5f * offsetVariance_ * (glm::dot(s.dNdx[j], s.dNdx[j]) + glm::dot(s.dNdy[j], s.dNdy[j]));
    sp.spread = std::max(0.0f, sp.spread - explained);
    // Each sample stands for its stratum of the footprint, (2w / 6) pixels a side: the sample is a
    // source as wide as the half vector's turn across the stratum, for the lobe
    // (Model::specularFromAreas widens a microfacet lobe by a source's angular radius, normalised),
    // so a lobe far narrower than a stratum is spread over it, not met or missed by its centre.
    // The turn is measured, from the half vectors one stratum apart: the view's, the light's (a
    // near light turns as much as the view) and the normal's turns all enter it.
    const float stratum = 2.0f * s_.pixelFilter / float(s_.footprintStrata);
    auto halfVectorAt = [&](float ox, float oy, glm::vec3& H) {
      const glm::vec3 dir = f.direction(f.filmX(px + ox), f.filmY(py + oy));
      const glm::vec3 at = onTangentPlane(f, dir, P, N, reach);
      shading::LightSample ls;
      float distance = 0.0f;
      if (!light.illuminate(at, ls, distance)) return false;
      const glm::vec3 n = glm::normalize(N + ox * s.dNdx[j] + oy * s.dNdy[j]);
      // The half vector in the normal's frame: what the lobe sees turn.
      const glm::vec3 h = glm::normalize(ls.L - dir);
      H = h - glm::dot(h, n) * n;
      return true;
    };
    glm::vec3 h0, hx, hy;
    float turn = 0.0f;
    if (halfVectorAt(0.0f, 0.0f, h0)) {
      if (halfVectorAt(stratum, 0.0f, hx)) turn = std::max(turn, glm::length(hx - h0));
      if (halfVectorAt(0.0f, stratum, hy)) turn = std::max(turn, glm::length(hy - h0));
    }
    // The stratum spreads the half vector uniformly over `turn` a side: a variance of turn^2 / 12
    // per axis, which adds to the lobe's as Toksvig's spread does, alpha'^2 = alpha^2 + 2 var (the
    // material's alpha from its lobe's reach, 4 alpha). The source's angular radius is what widens
    // alpha to alpha' in specularFromAreas' linear widening (alpha + radius).
    const float alpha = 0.25f * lobeWidth_[s.material[j]];
    const float radius = std::sqrt(alpha * alpha + turn * turn / 6.0f) - alpha;
    const float solidAngle = 3.14159265f * radius * radius;
    glm::vec3 sum(0.0f);
    for (const glm::vec2& o : footprintOffsets_) {
      const glm::vec3 dir = f.direction(f.filmX(px + o.x), f.filmY(py + o.y));
      const glm::vec3 at = onTangentPlane(f, dir, P, N, reach);
      sp.V = -dir;
      sp.N = glm::normalize(N + o.x * s.dNdx[j] + o.y * s.dNdy[j]);
      shading::LightSample sample;
      float distance = 0.0f;
      if (!light.illuminate(at, sample, distance) || !shading::aboveHorizon(sp.N, sample.L)) continue;
      sum += model.specularFromAreas(sp, &sample, &solidAngle, 1);
    }
    return sum / float(footprintOffsets_.size());
  }

  // The squared length of the covered samples' mean normal. Cycles averages its Normal pass over
  // all of a pixel's samples, a miss adding 0, so an edge pixel's normal is as short as its
  // coverage even on a flat surface; divided by the coverage (where one is known) that is the
  // covered part's. Prism's own N is the covered samples' mean already: there the quotient
  // exceeds 1 and is taken as 1, which forgoes the spread of partly covered pixels.
  static float coveredLength2(float nl2, float coverage) {
    if (coverage > 0.0f && coverage < 1.0f) nl2 /= coverage * coverage;
    return std::min(nl2, 1.0f);
  }

  // Reads pixels from x0 on while the span has room for a pixel's most shadings (its ranks, and
  // one more where a silhouette splits a material between its surfaces); returns where it stopped.
  size_t read(Span& s, size_t x0, size_t x1, size_t y, float filmY, Counts& c) const {
    s.count = 0;
    s.anySpread = false;
    s.anyNarrow = false;
    const Planes3 inN = in_.N, inP = in_.P, inAlbedo = in_.albedo;
    const bool checkBeauty = out_.beauty[0] != nullptr;
    // Eleven input planes stream in at once, more than the hardware prefetcher follows: each
    // cache line of each plane is asked for a few lines ahead of its use.
    const float* streams[] = {inN[0], inN[1], inN[2], inP[0], inP[1], inP[2], inAlbedo[0], inAlbedo[1], inAlbedo[2],
                              in_.id, in_.coverage};
    const size_t rowEnd = (y + 1) * size_t(in_.width);
    size_t x = x0;
    for (; x < x1 && s.count + shadingsPerPixel_ <= kSpan; ++x) {
      const size_t i = y * size_t(in_.width) + x;
      if (i % 16 == 0 && i + kPrefetchAhead < rowEnd)
        for (const float* p : streams)
          if (p) __builtin_prefetch(p + i + kPrefetchAhead);
      const glm::vec3 N = load(inN, i), P = load(inP, i), Cs = load(inAlbedo, i);
      bool finiteBeauty = true;
      if (checkBeauty) {
        for (int k = 0; k < 4; ++k)
          if (in_.beauty[k] && !std::isfinite(in_.beauty[k][i])) finiteBeauty = false;
        for (const auto& r : in_.remove)
          if (!finite3(load(r, i))) finiteBeauty = false;
      }
      if (!allFinite(N, P, Cs) || !finiteBeauty || (in_.id && !std::isfinite(in_.id[i]))) {
        ++c.nonFinite;
        unlit(i, false);
        continue;
      }
      const float nl2 = glm::dot(N, N);
      if ((nl2 == 0.0f && P == glm::vec3(0.0f)) || (in_.id && in_.id[i] < 0.0f)) {
        ++c.background;
        unlit(i, true);
        continue;
      }
      if (!(nl2 > 0.0f)) {
        ++c.nonFinite;  // a hit without a normal: nothing can be lit
        unlit(i, true);
        continue;
      }
      glm::vec3 position = P;
      // A normal but no position: never lit as if it sat at the world origin.
      if (P == glm::vec3(0.0f) && !recoverPosition(x, y, filmX_[x], filmY, position, c)) {
        ++c.noPosition;
        unlit(i, true);
        continue;
      }
      PixelShading shadings[kMaxRanks];
      bool unknown = false;
      float covered = 0.0f;
      const size_t count = pixelShadings(s_, in_, i, shadings, unknown, covered);
      if (count == 0) {
        ++(unknown ? c.unknownId : c.background);
        unlit(i, true);
        continue;
      }
      const glm::vec3 colour = coveredColour(Cs, covered);
      // Each part of the pixel is shaded on a surface: the pixel's own (its P, the direction of its
      // mean normal, widened by the normal's spread) or, on a silhouette where the pixel filter
      // mixed two surfaces (edgeSurfaces), each on its own.
      Surface surfaces[2];
      Part parts[kMaxRanks + 1];
      size_t partCount = 0;
      Surface& own = surfaces[0];
      // A pixel-filtered normal is shorter than 1 where the pixel's samples saw different normals
      // (a crease, a bump): shaded with its direction, each lobe widened by the spread its length
      // implies (Toksvig), so a highlight that no sample's normal holds is not lined up on the mean.
      own.N = std::fabs(nl2 - 1.0f) < 1e-6f ? N : N / std::sqrt(nl2);
      const float length2 = coveredLength2(nl2, in_.ranks.empty() ? shadings[0].coverage : covered);
      own.spread = shading::normalSpread(length2);
      own.P = position;
      own.Cs = colour;
      if (length2 < kShortNormal * kShortNormal) ++c.shortNormals;
      const bool split = nl2 < kEdgeNormal * kEdgeNormal &&
                         splitEdge(x, y, N, position, colour, shadings, count, surfaces, parts, partCount);
      if (split) {
        ++c.edgesSplit;
      } else {
        for (size_t e = 0; e < count; ++e) parts[partCount++] = {shadings[e].material, shadings[e].coverage, 0};
      }
      for (size_t on = 0; on < (split ? 2u : 1u); ++on)
        surfaces[on].V = view_.at(filmX_[x], filmY, surfaces[on].P);
      bool gradientDone[2] = {false, false};
      glm::vec3 dNdx[2] = {glm::vec3(0.0f), glm::vec3(0.0f)}, dNdy[2] = {glm::vec3(0.0f), glm::vec3(0.0f)};
      for (size_t e = 0; e < partCount; ++e) {
        const auto [k, coverage, on] = parts[e];
        const Surface& surface = surfaces[on];
        const size_t j = s.count++;
        shading::SurfacePoint& sp = s.sp[j];
        sp = shading::SurfacePoint{};
        sp.N = surface.N;
        sp.spread = surface.spread;
        sp.V = surface.V;
        sp.Cs = surface.Cs;
        s.anySpread = s.anySpread || sp.spread > 0.0f;
        // The passes hold no tangent: the renderer's own fallback frame (anisotropic models differ).
        sp.T = usesTangent_[k] ? shading::fallbackTangent(sp.N) : glm::vec3(1, 0, 0);
        const float keep = k < s_.reflections.size() ? s_.reflections[k].keep(glm::dot(sp.N, sp.V)) : 1.0f;
        s.index[j] = i;
        s.material[j] = uint32_t(k);
        s.narrow[j] = 0;
        s.other[j] = uint8_t(on);
        if (!lobeWidth_.empty() && lobeWidth_[k] > 0.0f) {
          // The reflection turns by the view's angle and twice the normal's across each pixel of
          // the filter's footprint ([-w, w]): a lobe narrower than that is averaged over it.
          if (!gradientDone[on]) {
            normalGradient(x, y, sp.N, dNdx[on], dNdy[on]);
            gradientDone[on] = true;
          }
          const float turn =
              pixelAngle_ + 2.0f * std::sqrt(std::max(glm::dot(dNdx[on], dNdx[on]), glm::dot(dNdy[on], dNdy[on])));
          if (lobeWidth_[k] < 2.0f * s_.pixelFilter * turn) {
            s.narrow[j] = 1;
            s.reach[j] = s_.pixelFilter * turn;
            s.dNdx[j] = dNdx[on];
            s.dNdy[j] = dNdy[on];
            s.anyNarrow = true;
          }
        }
        s.P[j] = surface.P;
        s.keep[j] = keep * coverage;
        s.ambient[j] = wantAmbient_ && Ia_ != glm::vec3(0.0f) ? s_.materials[k]->ambient(sp, Ia_) : glm::vec3(0.0f);
        s.sum[j] = shading::Response{};
      }
    }
    return x;
  }

  // One surface a pixel's part is shaded on, and the part: a material's share of the pixel on
  // surfaces[surface].
  struct Surface {
    glm::vec3 N{0.0f}, P{0.0f}, V{0.0f}, Cs{0.0f};
    float spread = 0.0f;
  };
  struct Part {
    size_t material;
    float coverage;
    uint8_t surface;
  };

  // A silhouette pixel: the pixel filter averaged Cycles' Normal over the samples of two surfaces,
  // the one its single Position and Depth sample hit and one beyond or in front of it, so its
  // mean normal points between them and is short. Shaded with that direction, a highlight lines
  // up that neither surface has (a rim brighter than either side, or a highlight where the
  // nearer half holds it lost). Where the neighbours (eight, then sixteen) show both surfaces with
  // whole normals (|N| >= kEdgeNormal), each surface takes their mean normal and colour, the other
  // surface also their position. The share a of the pixel's own surface comes from the coverage
  // by material where the surfaces' materials differ, else from the albedo where their colours
  // do, else from N = a n0 + (1 - a) n1; what of N that leaves (at most kEdgeResidual) turns the
  // normal of the surface that turns more. Fails (and the pixel is shaded as before) on a surface
  // one pixel wide, where the two surfaces face alike, and where a third surface, a crease or a
  // repeated material takes part (docs/relight.md, "Silhouettes: two surfaces in one pixel").
  bool splitEdge(size_t x, size_t y, const glm::vec3& N, const glm::vec3& P, const glm::vec3& Cs,
                 const PixelShading* shadings, size_t count, Surface (&surfaces)[2], Part* parts,
                 size_t& partCount) const {
    const size_t w = size_t(in_.width), h = size_t(in_.height);
    const float tolerance = sameSurfaceTolerance(P, view_.frame().position);
    const glm::vec3 mean = glm::normalize(N);
    glm::vec3 sumN[2] = {glm::vec3(0.0f), glm::vec3(0.0f)}, sumC[2] = {glm::vec3(0.0f), glm::vec3(0.0f)};
    glm::vec3 sumP(0.0f);
    int found[2] = {0, 0};
    long nearest[2] = {-1, -1};  // a neighbour of each surface, the nearest ring's, one sharing a row or column first
    int nearestRing[2] = {0, 0};
    auto visit = [&](long dx, long dy, int ring) {
      const long nx = long(x) + dx, ny = long(y) + dy;
      if (nx < 0 || ny < 0 || nx >= long(w) || ny >= long(h)) return;
      const size_t k = size_t(ny) * w + size_t(nx);
      const glm::vec3 Nk = load(in_.N, k), Pk = load(in_.P, k);
      const float l2 = glm::dot(Nk, Nk);
      const glm::vec3 Ck = load(in_.albedo, k);
      if (!(l2 >= kEdgeNormal * kEdgeNormal) || !finite3(Nk) || !finite3(Pk) || !finite3(Ck) || Pk == glm::vec3(0.0f))
        return;
      if (in_.id && !(in_.id[k] >= 0.0f && (!s_.perId || in_.id[k] < float(s_.materials.size())))) return;
      const glm::vec3 nk = Nk / std::sqrt(l2);
      // Of the pixel's own surface where each lies on the other's tangent plane, the pixel's by
      // its mean normal's direction: at the silhouette of a surface in front, the ray grazes it,
      // so a point behind lies on its tangent plane too.
      const glm::vec3 gap = P - Pk;
      const int on = std::fabs(glm::dot(gap, nk)) <= tolerance && std::fabs(glm::dot(gap, mean)) <= tolerance ? 0 : 1;
      sumN[on] += nk;
      sumC[on] += Ck;
      if (on == 1) sumP += Pk;
      ++found[on];
      if (nearest[on] < 0 || (ring == nearestRing[on] && (dx == 0 || dy == 0))) {
        nearest[on] = long(k);
        nearestRing[on] = ring;
      }
    };
    // The eight neighbours; where they lack one of the surfaces (a silhouette running diagonally,
    // whose neighbours outside are edge pixels too), the ring of sixteen round them as well.
    for (int ring = 1; ring <= 2 && (found[0] == 0 || found[1] == 0); ++ring)
      for (long dy = -ring; dy <= ring; ++dy)
        for (long dx = -ring; dx <= ring; ++dx)
          if (std::max(std::labs(dx), std::labs(dy)) == ring) visit(dx, dy, ring);
    if (found[0] == 0 || found[1] == 0) return false;
    // Neighbours of one surface facing opposite ways (a fin a pixel thick) have no mean direction.
    for (const glm::vec3& sum : sumN)
      if (!(glm::dot(sum, sum) > 1e-6f)) return false;
    const glm::vec3 n0 = glm::normalize(sumN[0]), n1 = glm::normalize(sumN[1]);
    const glm::vec3 d = n0 - n1;
    const float d2 = glm::dot(d, d);
    if (!(d2 >= kEdgeTurn * kEdgeTurn)) return false;
    glm::vec3 colour[2] = {sumC[0] / float(found[0]), sumC[1] / float(found[1])};
    // The share of the pixel's own surface, from what mixes linearly in the pixel: the normals
    // (N = a n0 + (1 - a) n1), or where the two surfaces' colours differ, the albedo, which unlike
    // the normals does not turn across a curved surface's part of the pixel.
    float share = std::clamp(glm::dot(N - n1, d) / d2, 0.0f, 1.0f);
    const glm::vec3 dc = colour[0] - colour[1];
    if (glm::dot(dc, dc) > kEdgeColour * kEdgeColour)
      share = std::clamp(glm::dot(Cs - colour[1], dc) / glm::dot(dc, dc), 0.0f, 1.0f);

    // Each surface's material: its neighbour's (the top rank by coverage, or the id; the pixel's
    // own id is its one sample's, which hit its own surface).
    const float materials = float(s_.materials.size());
    auto materialAt = [&](size_t k) -> long {
      if (!in_.ranks.empty()) {
        const float m = in_.ranks[0].material[k], cov = in_.ranks[0].coverage[k];
        return cov > 0.0f && m >= 0.0f && m < materials ? long(m + 0.5f) : -1;
      }
      return s_.perId ? (in_.id[k] >= 0.0f && in_.id[k] < materials ? long(in_.id[k] + 0.5f) : -1) : 0;
    };
    const size_t i = y * w + x;
    const long material[2] = {in_.ranks.empty() ? materialAt(i) : materialAt(size_t(nearest[0])),
                              materialAt(size_t(nearest[1]))};
    if (material[0] < 0 || material[1] < 0 || size_t(material[1]) >= s_.materials.size()) return false;
    // Each part to its surface; a material both surfaces have is split between them by the share.
    size_t n = 0;
    if (in_.ranks.empty()) {
      const float coverage = shadings[0].coverage;
      parts[n++] = {shadings[0].material, coverage * share, 0};
      parts[n++] = {size_t(material[1]), coverage * (1.0f - share), 1};
    } else {
      bool splitOne = false;  // the span holds one part more than the pixel's ranks, no more
      for (size_t e = 0; e < count; ++e) {
        const long k = long(shadings[e].material);
        const float coverage = shadings[e].coverage;
        if (k == material[0] && k == material[1]) {
          if (splitOne) return false;  // two ranks of one material: a Cryptomatte that repeats an id
          splitOne = true;
          parts[n++] = {size_t(k), coverage * share, 0};
          parts[n++] = {size_t(k), coverage * (1.0f - share), 1};
        } else if (k == material[0] || k == material[1]) {
          parts[n++] = {size_t(k), coverage, uint8_t(k == material[1])};
        } else {
          return false;  // a third material: a third surface
        }
      }
      float byMaterial[2] = {0.0f, 0.0f};
      for (size_t e = 0; e < n; ++e) byMaterial[parts[e].surface] += parts[e].coverage;
      // The coverage by material says the share itself where the surfaces' materials differ.
      if (byMaterial[0] + byMaterial[1] > 0.0f) share = byMaterial[0] / (byMaterial[0] + byMaterial[1]);
    }
    const glm::vec3 residual = N - (n1 + share * d);
    if (!(glm::dot(residual, residual) <= kEdgeResidual * kEdgeResidual)) return false;
    // The neighbours' normals are a pixel off the pixel's own samples: what of N the two means do
    // not explain goes to the surface that turns more across its neighbours (on a ball before a
    // wall, all of it to the ball's rim, whose part of the pixel faces further from the eye).
    float turns[2];
    for (int on = 0; on < 2; ++on) {
      const glm::vec3 m = sumN[on] / float(found[on]);  // of unit normals: 1 - |m|^2 is their spread
      turns[on] = std::max(0.0f, 1.0f - glm::dot(m, m)) + 1e-6f;
    }
    const float byShare = share * turns[0] + (1.0f - share) * turns[1];
    const glm::vec3 own = glm::normalize(n0 + residual * (turns[0] / byShare)),
                    other = glm::normalize(n1 + residual * (turns[1] / byShare));
    // The colours: the neighbours', scaled per channel to the pixel's own mix of them.
    const glm::vec3 mix = share * colour[0] + (1.0f - share) * colour[1];
    for (int c = 0; c < 3; ++c) {
      const float scale = mix[c] > 1e-6f ? Cs[c] / mix[c] : 1.0f;
      colour[0][c] *= scale;
      colour[1][c] *= scale;
    }
    surfaces[0] = {own, P, glm::vec3(0.0f), colour[0], 0.0f};
    surfaces[1] = {other, sumP / float(found[1]), glm::vec3(0.0f), colour[1], 0.0f};
    partCount = n;
    return true;
  }

  // P for an edge pixel whose one Position sample missed (P = 0) while its normal, filtered over
  // all samples, says a surface covers part of it: on its pixel ray at the depth where that is
  // finite, else the position of the first neighbour (of eight) that has one, which is where the
  // covered part lies to within a pixel.
  bool recoverPosition(size_t x, size_t y, float filmX, float filmY, glm::vec3& P, Counts& c) const {
    const size_t w = size_t(in_.width), h = size_t(in_.height), i = y * w + x;
    if (in_.depth) {
      const float z = in_.depth[i];
      if (std::isfinite(z) && z > 0.0f && z < kFarDepth) {
        const glm::vec3 ray = view_.frame().direction(filmX, filmY);
        const float axial = glm::dot(ray, forward_);
        if (axial > 0.0f) {
          P = view_.frame().position + ray * (z / axial);
          ++c.positionFromDepth;
          return true;
        }
      }
    }
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const long nx = long(x) + dx, ny = long(y) + dy;
        if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 || nx >= long(w) || ny >= long(h)) continue;
        const glm::vec3 q = load(in_.P, size_t(ny) * w + size_t(nx));
        if (q != glm::vec3(0.0f) && finite3(q)) {
          P = q;
          ++c.positionFromNeighbour;
          return true;
        }
      }
    return false;
  }

  void light(Span& s, Counts& c) const {
    const size_t n = s.count;
    // Runs of one material along the span (light-independent), each shaded by one model call
    // per light. Materials that ignore lights are asked nothing.
    size_t runs = 0;
    for (size_t j = 0; j < n;) {
      const uint32_t k = s.material[j];
      size_t end = j + 1;
      while (end < n && s.material[end] == k) ++end;
      if (usesLights_[k]) s.runs[runs++] = {uint32_t(j), uint32_t(end)};
      j = end;
    }
    for (size_t l = 0; l < plans_.size(); ++l) {
      const LightPlan& lp = plans_[l];
      lp.light->illuminate(s.P.data(), n, s.sample.data(), s.distance.data(), s.lit.data());
      for (size_t j = 0; j < n; ++j) s.lit[j] = s.lit[j] & shading::aboveHorizon(s.sp[j].N, s.sample[j].L);
      const OutPlanes3 none{};
      const OutPlanes3& pd = lp.direct < out_.lightDiffuse.size() ? out_.lightDiffuse[lp.direct] : none;
      const OutPlanes3& ps = lp.direct < out_.lightSpecular.size() ? out_.lightSpecular[lp.direct] : none;
      const bool alone =
          lp.shadows.enabled || pd[0] || ps[0] || s.anySpread || s.anyNarrow || lp.sampleArea > 0.0f;
      // The common case adds straight into the pixels' sums; a light with screen-space shadows or
      // its own passes needs each pixel's response on its own first.
      shading::Response* into = alone ? s.response.data() : s.sum.data();
      if (alone) std::fill(s.response.begin(), s.response.begin() + n, shading::Response{});
      if (lp.areaSample == 0) {
        std::fill(s.cornersKnown.begin(), s.cornersKnown.begin() + n, uint8_t(0));
        std::fill(s.cornersLit.begin(), s.cornersLit.begin() + n, uint8_t(0));
      }
      // An area light's sample reflects through the lobe widened by its solid angle (below), so the
      // batch gives it the diffuse alone.
      for (size_t r = 0; r < runs; ++r) {
        const auto [j0, j1] = s.runs[r];
        const auto& model = *s_.materials[s.material[j0]];
        if (lp.sampleArea > 0.0f) model.illuminateDiffuseBatch(&s.sp[j0], &s.sample[j0], &s.lit[j0], into + j0, j1 - j0);
        else model.illuminateBatch(&s.sp[j0], &s.sample[j0], &s.lit[j0], into + j0, j1 - j0);
      }
      if (!alone) continue;
      for (size_t j = 0; j < n;) {
        const size_t i = s.index[j];
        glm::vec3 ld(0.0f), ls(0.0f);
        for (; j < n && s.index[j] == i; ++j) {  // a pixel's shadings, one per rank
          shading::Response& unshadowed = s.response[j];
          bool averaged = false;  // over the footprint
          if (lp.sampleArea > 0.0f) {
            // A sample of an area light reflects as the patch of surface it stands for: its solid
            // angle from here, A_k cos(emission) / d^2, widens the lobe.
            if (s.lit[j]) {
              const float d = std::max(s.distance[j], 1e-6f);
              const float solidAngle = lp.sampleArea * std::max(0.0f, glm::dot(-s.sample[j].L, lp.axis)) / (d * d);
              unshadowed.specular =
                  s_.materials[s.material[j]]->specularFromAreas(s.sp[j], &s.sample[j], &solidAngle, 1);
            }
          } else if (s.narrow[j]) {
            // Averaged over the footprint, where a neighbour's highlight reaches this pixel too.
            // Only where the lobe's core can reach into the footprint: beyond it, the centre's
            // lobe is its tail, which varies across the footprint as smoothly as a wide lobe does.
            const float farthest = lobeWidth_[s.material[j]] + kTailReaches * s.reach[j];
            if (s.lit[j] && (farthest >= 1.5707963f ||
                             glm::dot(shading::halfVector(s.sp[j].V, s.sample[j].L, s.sp[j].N), s.sp[j].N) >=
                                 std::cos(farthest))) {
              unshadowed.specular = footprintSpecular(s, j, pointLights_[l], *s_.materials[s.material[j]]) *
                                    sizeRatio(pointLights_[l], s.P[j], s.sample[j].Cl);
              averaged = true;
              ++c.footprint;
            }
          }
          if (!s.lit[j] || (unshadowed.diffuse == glm::vec3(0.0f) && unshadowed.specular == glm::vec3(0.0f))) continue;
          // The bound is of the centre's widened lobe; a footprint's average evaluates the
          // footprint's own normals and is not held to it (a narrow lobe left to its centre is).
          if (s.sp[j].spread > 0.0f && !averaged &&
              clampToBound(unshadowed, reflectableBound(*s_.materials[s.material[j]], s.sp[j], s.sample[j])))
            ++c.bounded;
          float visible = 1.0f;
          if (lp.shadows.enabled) {
            constexpr uint8_t kAll = (1u << kAreaCorners) - 1;
            const bool cornersAgree = lp.areaSample >= kAreaCorners && s.cornersKnown[j] == kAll &&
                                      (s.cornersLit[j] == 0 || s.cornersLit[j] == kAll);
            const bool gridCentres = s_.adaptiveShadows && lp.shadows.grid > 1;
            uint8_t uniform = cornersAgree ? (s.cornersLit[j] ? kLit : kShadowed) : kNoInfo;
            if (uniform == kNoInfo && s_.shadowFactor > 1 && !s.other[j]) {
              uniform = fromMarchedCentres(l, i);
              c.shadowsShared += uniform != kNoInfo;
              // A marched pixel's own centre is its one march where it marches no grid.
              if (uniform == kNoInfo && !gridCentres && isMarchedCentre(i)) uniform = centre(l, i);
            }
            if (uniform == kNoInfo && gridCentres && !s.other[j]) uniform = uniformCentres(l, i);
            c.areaShared += cornersAgree;
            if (uniform == kNoInfo) {
              visible = shadowMap_->visibility(s.P[j], s.sp[j].N, s.sample[j].L, s.distance[j], lp.shadows);
              c.shadowGrids += gridCentres;
            } else {
              visible = uniform == kLit ? 1.0f : 0.0f;
            }
            if (lp.areaSample >= 0 && lp.areaSample < kAreaCorners) {
              s.cornersKnown[j] |= uint8_t(1u << lp.areaSample);
              if (visible > 0.0f) s.cornersLit[j] |= uint8_t(1u << lp.areaSample);
            }
            if (visible < 1.0f) ++c.shadowed;
            if (visible == 0.0f) continue;
          }
          const shading::Response r = {unshadowed.diffuse * visible, unshadowed.specular * visible};
          shading::Model::addResponse(s.sum[j], r);
          ld += s.keep[j] * r.diffuse;
          ls += s.keep[j] * r.specular;
        }
        if (lp.accumulate) {
          add(pd, i, ld);
          add(ps, i, ls);
        } else {
          store(pd, i, ld);
          store(ps, i, ls);
        }
      }
    }
  }

  void write(const Span& s) const {
    for (size_t j = 0; j < s.count;) {
      const size_t i = s.index[j];
      glm::vec3 ambient(0.0f), diffuse(0.0f), specular(0.0f);
      for (; j < s.count && s.index[j] == i; ++j) {  // a pixel's shadings, one per rank
        const float keep = s.keep[j];
        ambient += s.ambient[j] * keep;
        diffuse += s.sum[j].diffuse * keep;
        specular += s.sum[j].specular * keep;
      }
      store(out_.ambient, i, ambient);
      store(out_.diffuse, i, diffuse);
      store(out_.specular, i, specular);
      const glm::vec3 lighting = ambient + diffuse + specular;
      store(out_.lighting, i, lighting);
      if (out_.beauty[0]) {
        glm::vec3 b(in_.beauty[0][i], in_.beauty[1][i], in_.beauty[2][i]);
        for (const auto& r : in_.remove) b -= load(r, i);
        b += lighting;
        out_.beauty[0][i] = b.x;
        out_.beauty[1][i] = b.y;
        out_.beauty[2][i] = b.z;
        if (out_.beauty[3]) out_.beauty[3][i] = in_.beauty[3] ? in_.beauty[3][i] : 1.0f;
      }
    }
  }

  void unlit(size_t i, bool finiteBeauty) const {
    const glm::vec3 zero(0.0f);
    store(out_.ambient, i, zero);
    store(out_.diffuse, i, zero);
    store(out_.specular, i, zero);
    store(out_.lighting, i, zero);
    for (const auto& p : out_.lightDiffuse) store(p, i, zero);
    for (const auto& p : out_.lightSpecular) store(p, i, zero);
    if (out_.beauty[0]) {
      // Nothing was lit here, so nothing of the old light is taken away either: the beauty as it was.
      for (int c = 0; c < 4; ++c)
        if (out_.beauty[c]) {
          const float v = in_.beauty[c] ? in_.beauty[c][i] : (c == 3 ? 1.0f : 0.0f);
          out_.beauty[c][i] = finiteBeauty && std::isfinite(v) ? v : 0.0f;
        }
    }
  }

  // One pixel's centre marched toward plan l's light: kLit or kShadowed, or kNoInfo where the
  // pixel has no surface or faces away from the light. Made once per pixel, on first asking by
  // any thread: a relaxed byte, the same whichever thread writes it.
  static constexpr uint8_t kUnknown = 0, kLit = 1, kShadowed = 2, kNoInfo = 3;
  uint8_t centre(size_t l, size_t i) const {
    uint8_t* slot = &centres_[l][i];
    uint8_t v = __atomic_load_n(slot, __ATOMIC_RELAXED);
    if (v != kUnknown) return v;
    const glm::vec3 P = load(in_.P, i), N = load(in_.N, i);
    v = kNoInfo;
    shading::LightSample sample;
    float distance = 0.0f;
    const float n2 = glm::dot(N, N);
    if (finite3(P) && n2 > 0.0f && std::isfinite(n2) && P != glm::vec3(0.0f) &&
        pointLights_[l].illuminate(P, sample, distance)) {
      const glm::vec3 n = N / std::sqrt(n2);
      if (shading::aboveHorizon(n, sample.L))
        v = shadowMap_->occluded(P, n, sample.L, distance, plans_[l].shadows) ? kShadowed : kLit;
    }
    __atomic_store_n(slot, v, __ATOMIC_RELAXED);
    return v;
  }
  // Whether pixel i is one of those whose centre is marched at Setup::shadowFactor.
  bool isMarchedCentre(size_t i) const {
    const size_t w = size_t(in_.width), f = size_t(s_.shadowFactor);
    return (i % w) % f == 0 && (i / w) % f == 0;
  }
  // Between the marched centres: kLit or kShadowed where the marched centres round pixel i (the
  // two or four whose rows and columns bracket it, the one where it shares a row or a column) are
  // all on its surface, as the bounce's gathers are shared (onSameSurface), and agree; kNoInfo
  // (march) otherwise, and on a marched pixel. A shadow narrower than the centres' spacing falling
  // between them is lost (docs/relight.md, "Shadows at a reduced resolution").
  uint8_t fromMarchedCentres(size_t l, size_t i) const {
    const size_t w = size_t(in_.width), h = size_t(in_.height), f = size_t(s_.shadowFactor);
    const size_t x = i % w, y = i / w, x0 = x - x % f, y0 = y - y % f;
    if (x == x0 && y == y0) return kNoInfo;
    const glm::vec3 P = load(in_.P, i), N = load(in_.N, i);
    const float n2 = glm::dot(N, N);
    if (!(n2 > 0.0f) || !finite3(P) || !std::isfinite(n2)) return kNoInfo;
    const glm::vec3 n = N / std::sqrt(n2);
    const float tolerance = sameSurfaceTolerance(P, view_.frame().position);
    uint8_t agreed = kUnknown;
    for (size_t cy = y0; cy <= (y == y0 ? y0 : y0 + f); cy += f)
      for (size_t cx = x0; cx <= (x == x0 ? x0 : x0 + f); cx += f) {
        if (cx >= w || cy >= h) continue;
        const size_t k = cy * w + cx;
        const glm::vec3 Pk = load(in_.P, k), Nk = load(in_.N, k);
        const float nk2 = glm::dot(Nk, Nk);
        if (!(nk2 > 0.0f) || !finite3(Pk)) return kNoInfo;
        const glm::vec3 nk = Nk / std::sqrt(nk2);
        if (!onSameSurface(P, n, Pk, nk, tolerance)) return kNoInfo;
        const uint8_t v = centre(l, k);
        if (v == kNoInfo || (agreed != kUnknown && v != agreed)) return kNoInfo;
        agreed = v;
      }
    return agreed == kUnknown ? kNoInfo : agreed;
  }
  // kLit or kShadowed where pixel i's centre and every neighbour's with a surface facing the light
  // agree; kNoInfo (march the grid) where they differ or the pixel's own centre says nothing. A
  // marched centre at a reduced shadow resolution asks the marched centres round it, a step of
  // shadowFactor away, whose marches the pixels between take.
  uint8_t uniformCentres(size_t l, size_t i) const {
    const uint8_t own = centre(l, i);
    if (own == kNoInfo) return kNoInfo;
    const size_t w = size_t(in_.width), h = size_t(in_.height), x = i % w, y = i / w;
    const size_t step = s_.shadowFactor > 1 && isMarchedCentre(i) ? size_t(s_.shadowFactor) : 1;
    for (size_t ny = y >= step ? y - step : y; ny <= y + step && ny < h; ny += step)
      for (size_t nx = x >= step ? x - step : x; nx <= x + step && nx < w; nx += step) {
        const uint8_t v = centre(l, ny * w + nx);
        if (v != kNoInfo && v != own) return kNoInfo;
      }
    return own;
  }

  const Setup& s_;
  const Inputs& in_;
  const Outputs& out_;
  ViewDirections view_;
  std::vector<LightPlan> plans_;
  // Each plan's light without its radius, for the footprint's points (footprintSpecular), and
  // what the radius makes of the pixel's own light against it (sizeRatio): a spot's cone taken
  // over its disc costs 64 of its evaluations near the cone's edge, which varies across the pixel
  // filter's footprint as little as the light's falloff does.
  std::vector<Light> pointLights_;
  // At most 1: where the disc reaches past the point's cone (a spot's blurred edge), the point's
  // light at the centre goes to 0 while the disc's does not, and their ratio would scale the
  // footprint's few points the point still lights without bound (family seed 4: 40,323 where
  // Cycles has 0.8). There the footprint gives the point's light, less than the disc's.
  static glm::vec3 sizeRatio(const Light& point, const glm::vec3& P, const glm::vec3& Cl) {
    shading::LightSample sample;
    float distance = 0.0f;
    if (!point.illuminate(P, sample, distance)) return glm::vec3(0.0f);
    const glm::vec3 c = sample.Cl;
    auto ratio = [](float disc, float centre) { return centre > 0.0f ? std::min(1.0f, disc / centre) : 0.0f; };
    return {ratio(Cl.x, c.x), ratio(Cl.y, c.y), ratio(Cl.z, c.z)};
  }
  glm::vec3 Ia_{0.0f};
  bool anyShadows_ = false, wantAmbient_ = false, wantLights_ = false;
  std::optional<ScreenShadowMap> shadowMap_;  // only where a light asks for screen-space shadows
  mutable std::vector<std::vector<uint8_t>> centres_;  // per plan marching a grid: each pixel's centre()
  std::vector<float> filmX_;
  size_t shadingsPerPixel_ = 2;  // the most one pixel adds to a span
  glm::vec3 forward_{0.0f};
  std::vector<uint8_t> usesTangent_, usesLights_;
  std::vector<float> lobeWidth_;  // per material, where there is a pixel filter (else empty)
  float pixelAngle_ = 0.0f;
  std::vector<glm::vec2> footprintOffsets_;
  float offsetVariance_ = 0.0f;  // of the footprint's offsets along x (or y), pixels^2
};

}  // namespace

Counts run(const Setup& setup, const Inputs& in, const Outputs& out, int threads) {
  if (setup.materials.empty()) throw Error("internal: relight without a material");
  if (setup.perId && !in.id && in.ranks.empty()) throw Error("internal: per-id relight without a material id pass");
  if (in.ranks.size() > kMaxRanks) throw Error("internal: relight by coverage takes at most " + std::to_string(kMaxRanks) + " ranks");
  const Relighter relighter(setup, in, out);
  std::atomic<size_t> background{0}, nonFinite{0}, unknownId{0}, shadowed{0}, fromDepth{0}, fromNeighbour{0},
      noPosition{0}, shortNormals{0}, edgesSplit{0}, bounded{0}, footprint{0}, shadowGrids{0}, areaShared{0},
      shadowsShared{0};
  auto body = [&](const tbb::blocked_range<int>& r) {
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
    Counts c;
    relighter.rows(r.begin(), r.end(), c);
    _mm_sfence();  // the streamed stores are visible before the task counts as done
    background += c.background;
    nonFinite += c.nonFinite;
    unknownId += c.unknownId;
    shadowed += c.shadowed;
    fromDepth += c.positionFromDepth;
    fromNeighbour += c.positionFromNeighbour;
    noPosition += c.noPosition;
    shortNormals += c.shortNormals;
    edgesSplit += c.edgesSplit;
    bounded += c.bounded;
    footprint += c.footprint;
    shadowGrids += c.shadowGrids;
    areaShared += c.areaShared;
    shadowsShared += c.shadowsShared;
  };
  const int n = threads > 0 ? threads : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(n);
  arena.execute([&] { tbb::parallel_for(tbb::blocked_range<int>(0, in.height, 4), body); });
  Counts c;
  c.background = background;
  c.nonFinite = nonFinite;
  c.unknownId = unknownId;
  c.shadowed = shadowed;
  c.positionFromDepth = fromDepth;
  c.positionFromNeighbour = fromNeighbour;
  c.noPosition = noPosition;
  c.shortNormals = shortNormals;
  c.edgesSplit = edgesSplit;
  c.bounded = bounded;
  c.footprint = footprint;
  c.shadowGrids = shadowGrids;
  c.areaShared = areaShared;
  c.shadowsShared = shadowsShared;
  return c;
}

std::string cameraMismatch(const Camera& camera, const Planes3& P, const Box& data) {
  const Reprojection r = checkReprojection(camera, P.data(), data.width(), data.height(), data.x0, data.y0);
  if (r.median <= 1) return "";
  char b[96];
  std::snprintf(b, sizeof b, "%.1f pixels", r.median);
  return std::string("the camera does not put P on its own pixels (median error ") + b + " over " +
         std::to_string(r.pixels) + " sampled pixels); check " + r.cause;
}

}  // namespace prism::relight
