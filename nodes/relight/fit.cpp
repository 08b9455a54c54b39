// Materials fitted from the render (fit.h). Principled's glossy light is linear in its specular
// colour cspec0 for a given roughness: F = cspec0 (1 − FH) + FH, so a light sample reflects
// a + cspec0 (b − a), with a its reflection through cspec0 = 0 and b through cspec0 = 1. Two relights
// per candidate roughness, through a black and a white metal, give both; the colour that fits best
// follows by least squares, and the error with it, from three sums per material and channel.
#include "nodes/relight/fit.h"

#include "core/plane.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>

namespace prism::relight {

namespace {

// A DiffCol below this in every channel is no diffuse lobe: a metal (Cycles writes DiffCol =
// base (1 − metallic)), whose colour only its glossy light shows.
constexpr float kMetalAlbedo = 0.02f;
// Renders cannot tell apart roughnesses whose errors are within this share of the best one's:
// the roughest of them is taken, since under a moved light a too-sharp lobe sparkles where a
// too-broad one only dims. (Within 10 % of the best's glossy error alone, which the diffuse's
// error does not dilute, made seed 3's floor 0.53 for its 1.0 and its relight 0.67 of doing
// nothing for 0.29; docs/relight.md.)
constexpr double kIndistinct = 0.1;
// A fit that leaves more than this share of the glossy light's energy unexplained says little.
constexpr double kUnexplained = 0.5;
// A pixel is trusted where the relight's diffuse light and the render's differ by at most this
// share of the larger, or by this much (radiance, R + G + B) in the dark.
constexpr double kDiffuseTrust = 0.5, kDarkDiffuse = 1e-3;
// A pixel the screen-space shadows darken by more than this share is left out.
constexpr double kUnshadowed = 0.05;
// Cycles' dielectric F0 is 0.08 specular, specular in [0, 1].
constexpr float kDielectricF0PerSpecular = 0.08f;

std::shared_ptr<const shading::Model> probe(float roughness, float colour) {
  const nlohmann::json j = {{"model", "principled"}, {"base_color", {colour, colour, colour}},
                            {"roughness", roughness}, {"metallic", 1.0}, {"specular", 0.5}, {"cs", "diffuse"}};
  return parseMaterial(j, "relight fit", "$", true).model;
}

// Per material and candidate, what the least squares need: with d = b − a and r = g − a per
// pixel and channel, Σ r², Σ r d, Σ d²; and the diffuse's squared error.
struct Sums {
  std::array<double, 3> rr{}, rd{}, dd{};
  double diffuseError = 0.0;
};

// Cycles' DiffCol is base (1 − metallic): none in any channel is a metal's.
bool isMetal(const glm::vec3& albedo) { return std::max({albedo.x, albedo.y, albedo.z}) < kMetalAlbedo; }

float median(std::vector<float> v) {
  if (v.empty()) return 0.0f;
  auto mid = v.begin() + std::ptrdiff_t(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

// Geometric from 0.02 to 1, 12 % apart: a near-mirror's highlight peaks as 1 / roughness^4, so a
// grid even in roughness (0.02, 0.05, ...) puts candidates 40 times apart in peak height where
// the render's mirrors are, and the fit made up the difference in colour.
const std::vector<float>& fitRoughnesses() {
  static const std::vector<float> r = [] {
    std::vector<float> v;
    for (float x = 0.02f; x < 0.995f; x *= 1.12f) v.push_back(x);
    v.push_back(1.0f);
    return v;
  }();
  return r;
}

nlohmann::json FittedMaterial::material() const {
  return {{"model", "principled"},
          {"base_color", {baseColour.x, baseColour.y, baseColour.z}},
          {"roughness", roughness},
          {"metallic", metallic},
          {"specular", specular},
          {"cs", "diffuse"}};
}

std::vector<FittedMaterial> fitMaterials(const Setup& base, const Inputs& in, const std::vector<float>& materialOf,
                                         const std::vector<std::string>& names, const FitTargets& targets,
                                         int threads, size_t samplesPerMaterial) {
  const size_t n = size_t(in.width) * size_t(in.height), count = names.size();
  // The pixels compared: one material's alone, a unit normal (a short one is a mix of directions
  // the relight widens, not a surface the render's highlight can be read from) and finite targets.
  auto usable = [&](size_t i) {
    const float m = materialOf[i];
    if (!(m >= 0.0f) || size_t(m) >= count) return false;
    const glm::vec3 N(in.N[0][i], in.N[1][i], in.N[2][i]);
    if (!(glm::dot(N, N) > kShortNormal * kShortNormal)) return false;
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(targets.diffuse[size_t(c)][i]) || !std::isfinite(targets.specular[size_t(c)][i])) return false;
    return true;
  };
  Setup setup = base;
  setup.perId = true;
  setup.reflections.clear();
  std::vector<float> sampleId(n, -1.0f);
  Inputs probeIn = in;
  probeIn.id = sampleId.data();
  probeIn.coverage = nullptr;
  probeIn.ranks.clear();
  probeIn.beauty = {};
  probeIn.remove.clear();
  std::vector<std::vector<float>> planes(12);
  for (auto& p : planes) p = std::move(*newPlane(n));
  auto outputs = [&](size_t first, bool diffuse) {
    Outputs out;
    for (size_t c = 0; c < 3; ++c) out.specular[c] = planes[first + c].data();
    if (diffuse)
      for (size_t c = 0; c < 3; ++c) out.diffuse[c] = planes[6 + c].data();
    return out;
  };
  // A pixel whose diffuse light the relight gets wrong by more than half, whatever the material's
  // gloss (a shadow the screen-space march misses, or marches where the render had none; a light
  // something off screen hid), says nothing of its gloss: its error would pull the fit toward
  // whatever roughness dims it most.
  for (size_t i = 0; i < n; ++i)
    if (usable(i)) sampleId[i] = materialOf[i];
  // And only pixels no screen-space shadow darkens: the candidates are then relit without
  // marching (the marches are the same for every candidate, and most of a fit's time), exactly
  // for these pixels.
  setup.materials.assign(count, probe(0.5f, 1.0f));
  run(setup, probeIn, outputs(0, true), threads);
  for (size_t c = 0; c < 3; ++c) std::swap(planes[6 + c], planes[9 + c]);  // the marched diffuse
  // Without marching, but with the frame's planes (Inputs::planes), which are no guess: a light
  // behind the back wall lights no candidate, as it lit nothing in the render, and the pixels it
  // would light are not taken below for ones the march shadows (family seed 1's torus: 139 of its
  // 324 pixels left out so; 13 with the planes).
  for (auto& l : setup.lights) {
    l.shadows.steps = 0;
    l.shadows.grid = 1;
  }
  run(setup, probeIn, outputs(3, true), threads);
  const auto trusted = [&](size_t i) {
    double relit = 0, rendered = 0, unshadowed = 0, glossy = 0, glossyUnshadowed = 0;
    for (size_t c = 0; c < 3; ++c) {
      relit += planes[9 + c][i];
      unshadowed += planes[6 + c][i];
      rendered += targets.diffuse[c][i];
      glossy += planes[c][i];
      glossyUnshadowed += planes[3 + c][i];
    }
    return std::fabs(relit - rendered) <= kDiffuseTrust * std::max(relit, rendered) + kDarkDiffuse &&
           unshadowed - relit <= kUnshadowed * unshadowed && glossyUnshadowed - glossy <= kUnshadowed * glossyUnshadowed;
  };
  // Per material, its brightest glossy pixels each for itself (a highlight may be 20 pixels of a
  // floor's 20000, which a stride would mostly miss), and every k-th of the rest, each then
  // standing for k: unbiased sums at a cost that does not grow with the frame.
  std::vector<std::vector<size_t>> pixelsOf(count), distrustedOf(count);
  for (size_t i = 0; i < n; ++i) {
    if (sampleId[i] < 0.0f) continue;
    sampleId[i] = -1.0f;
    (trusted(i) ? pixelsOf : distrustedOf)[size_t(materialOf[i])].push_back(i);
  }
  const auto glossyOf = [&](size_t i) {
    return targets.specular[0][i] + targets.specular[1][i] + targets.specular[2][i];
  };
  const size_t brightest = samplesPerMaterial / 4;
  std::vector<size_t> total(count, 0);
  std::vector<std::vector<std::pair<size_t, double>>> samples(count);  // pixel and the pixels it stands for
  for (size_t m = 0; m < count; ++m) {
    auto& px = pixelsOf[m];
    total[m] = px.size();
    const size_t top = std::min(brightest, px.size());
    std::nth_element(px.begin(), px.begin() + std::ptrdiff_t(top), px.end(),
                     [&](size_t a, size_t b) { return glossyOf(a) > glossyOf(b); });
    for (size_t k = 0; k < top; ++k) samples[m].push_back({px[k], 1.0});
    const size_t rest = px.size() - top, room = samplesPerMaterial - top;
    const size_t stride = rest > room ? (rest + room - 1) / room : 1;
    const size_t taken = (rest + stride - 1) / stride;
    for (size_t k = top; k < px.size(); k += stride) samples[m].push_back({px[k], double(rest) / double(taken)});
    for (const auto& [i, weight] : samples[m]) sampleId[i] = float(m);
  }

  const auto& roughnesses = fitRoughnesses();
  std::vector<std::vector<Sums>> sums(roughnesses.size(), std::vector<Sums>(count));
  for (size_t r = 0; r < roughnesses.size(); ++r) {
    setup.materials.assign(count, probe(roughnesses[r], 1.0f));
    run(setup, probeIn, outputs(0, true), threads);  // white metal: b, and the diffuse
    setup.materials.assign(count, probe(roughnesses[r], 0.0f));
    run(setup, probeIn, outputs(3, false), threads);  // black metal: a
    for (size_t m = 0; m < count; ++m) {
      Sums& s = sums[r][m];
      for (const auto& [i, w] : samples[m])
        for (size_t c = 0; c < 3; ++c) {
          const double a = planes[3 + c][i], b = planes[c][i], g = targets.specular[c][i];
          const double d = b - a, res = g - a, diff = double(planes[6 + c][i]) - targets.diffuse[c][i];
          s.rr[c] += w * res * res;
          s.rd[c] += w * res * d;
          s.dd[c] += w * d * d;
          s.diffuseError += w * diff * diff;
        }
    }
  }

  std::vector<FittedMaterial> fitted(count);
  for (size_t m = 0; m < count; ++m) {
    FittedMaterial& f = fitted[m];
    f.name = names[m];
    f.pixels = total[m];
    f.distrusted = distrustedOf[m].size();
    if (samples[m].empty()) {
      // An id no pixel holds, or one whose every pixel is distrusted: Blender's default roughness,
      // the colour and the metal (or not) its albedo says, reported as unfitted.
      f.constrained = false;
      f.residual = f.glossyResidual = 1.0;
      if (distrustedOf[m].empty()) continue;
      std::array<std::vector<float>, 3> albedo;
      const size_t stride = (distrustedOf[m].size() + samplesPerMaterial - 1) / samplesPerMaterial;
      for (size_t k = 0; k < distrustedOf[m].size(); k += stride)
        for (size_t c = 0; c < 3; ++c) albedo[c].push_back(in.albedo[c][distrustedOf[m][k]]);
      const glm::vec3 colour(median(albedo[0]), median(albedo[1]), median(albedo[2]));
      f.metal = isMetal(colour);
      f.metallic = f.metal ? 1.0f : 0.0f;
      if (!f.metal) f.baseColour = colour;
      continue;
    }
    std::array<std::vector<float>, 3> albedo;
    double glossy = 0.0, diffuse = 0.0;
    for (const auto& [i, w] : samples[m])
      for (size_t c = 0; c < 3; ++c) {
        albedo[c].push_back(in.albedo[c][i]);
        glossy += w * double(targets.specular[c][i]) * targets.specular[c][i];
        diffuse += w * double(targets.diffuse[c][i]) * targets.diffuse[c][i];
      }
    const glm::vec3 colour(median(albedo[0]), median(albedo[1]), median(albedo[2]));
    f.metal = isMetal(colour);
    struct Candidate {
      double error, glossyError;
      glm::vec3 cspec0;
    };
    std::vector<Candidate> candidates;
    for (size_t r = 0; r < roughnesses.size(); ++r) {
      const Sums& s = sums[r][m];
      glm::vec3 c(0.0f);
      if (f.metal) {
        for (int k = 0; k < 3; ++k) c[k] = s.dd[size_t(k)] > 0 ? float(std::clamp(s.rd[size_t(k)] / s.dd[size_t(k)], 0.0, 1.0)) : 0.0f;
      } else {
        const double rd = s.rd[0] + s.rd[1] + s.rd[2], dd = s.dd[0] + s.dd[1] + s.dd[2];
        c = glm::vec3(dd > 0 ? float(std::clamp(rd / dd, 0.0, double(kDielectricF0PerSpecular))) : 0.0f);
      }
      double glossyError = 0.0;
      for (size_t k = 0; k < 3; ++k)
        glossyError += std::max(0.0, s.rr[k] - 2.0 * c[int(k)] * s.rd[k] + double(c[int(k)]) * c[int(k)] * s.dd[k]);
      candidates.push_back({glossyError + s.diffuseError, glossyError, c});
    }
    size_t best = 0;
    for (size_t r = 0; r < candidates.size(); ++r)
      if (candidates[r].error < candidates[best].error) best = r;
    size_t chosen = best;
    for (size_t r = best; r < candidates.size(); ++r)
      if (candidates[r].error <= (1.0 + kIndistinct) * candidates[best].error) chosen = r;
    const Candidate& c = candidates[chosen];
    f.roughness = roughnesses[chosen];
    if (f.metal) {
      f.metallic = 1.0f;
      f.specular = 0.5f;
      f.baseColour = c.cspec0;
    } else {
      f.metallic = 0.0f;
      f.specular = c.cspec0.x / kDielectricF0PerSpecular;
      f.baseColour = colour;
    }
    f.residual = glossy + diffuse > 0 ? std::sqrt(c.error / (glossy + diffuse)) : 1.0;
    f.glossyResidual = glossy > 0 ? std::sqrt(c.glossyError / glossy) : 1.0;
    f.constrained = glossy > 0 && c.glossyError <= kUnexplained * glossy && samples[m].size() >= kFewestFitted;
  }
  return fitted;
}

Clusters clusterByAlbedo(const Inputs& in) {
  constexpr int kBins = 64;
  constexpr float kApart = 0.03f;
  constexpr double kShare = 0.002;
  constexpr size_t kSmallest = 16, kMost = 64;
  const size_t n = size_t(in.width) * size_t(in.height);
  const auto albedoOf = [&](size_t i) { return glm::vec3(in.albedo[0][i], in.albedo[1][i], in.albedo[2][i]); };
  const auto surface = [&](size_t i) {
    const glm::vec3 N(in.N[0][i], in.N[1][i], in.N[2][i]), a = albedoOf(i);
    return glm::dot(N, N) > 0.0f && std::isfinite(N.x + N.y + N.z) && std::isfinite(a.x + a.y + a.z);
  };
  struct Bin {
    size_t count = 0;
    glm::dvec3 sum{0.0};
  };
  std::map<uint32_t, Bin> bins;
  size_t surfaces = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!surface(i)) continue;
    ++surfaces;
    const glm::vec3 a = glm::clamp(albedoOf(i), glm::vec3(0.0f), glm::vec3(1.0f));
    uint32_t key = 0;
    for (int c = 0; c < 3; ++c) key = key * kBins + uint32_t(std::min(kBins - 1, int(a[c] * kBins)));
    Bin& b = bins[key];
    ++b.count;
    b.sum += glm::dvec3(a);
  }
  std::vector<std::pair<uint32_t, Bin>> order(bins.begin(), bins.end());
  std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.second.count > b.second.count; });
  Clusters out;
  const size_t smallest = std::max(kSmallest, size_t(kShare * double(surfaces)));
  for (const auto& [key, b] : order) {
    if (b.count < smallest || out.albedo.size() == kMost) break;
    const glm::vec3 colour(b.sum / double(b.count));
    bool apart = true;
    for (const auto& c : out.albedo) {
      const glm::vec3 d = glm::abs(c - colour);
      apart = apart && std::max({d.x, d.y, d.z}) > kApart;
    }
    if (apart) out.albedo.push_back(colour);
  }
  out.id.assign(n, -1.0f);
  out.pixels.assign(out.albedo.size(), 0);
  for (size_t i = 0; i < n && !out.albedo.empty(); ++i) {
    if (!surface(i)) continue;
    const glm::vec3 a = albedoOf(i);
    size_t nearest = 0;
    float best = std::numeric_limits<float>::infinity();
    for (size_t k = 0; k < out.albedo.size(); ++k) {
      const glm::vec3 d = a - out.albedo[k];
      if (const float d2 = glm::dot(d, d); d2 < best) {
        best = d2;
        nearest = k;
      }
    }
    out.id[i] = float(nearest);
    ++out.pixels[nearest];
  }
  return out;
}

}  // namespace prism::relight
