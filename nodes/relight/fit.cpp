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

namespace prism::relight {

namespace {

// A DiffCol below this in every channel is no diffuse lobe: a metal (Cycles writes DiffCol =
// base (1 − metallic)), whose colour only its glossy light shows.
constexpr float kMetalAlbedo = 0.02f;
// Renders cannot tell apart roughnesses whose errors are this close: the roughest of them is
// taken, since under a moved light a too-sharp lobe sparkles where a too-broad one only dims.
constexpr double kIndistinct = 1.1;
// A fit that leaves more than this share of the glossy light's energy unexplained says little.
constexpr double kUnexplained = 0.5;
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

float median(std::vector<float> v) {
  if (v.empty()) return 0.0f;
  auto mid = v.begin() + std::ptrdiff_t(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

const std::vector<float>& fitRoughnesses() {
  static const std::vector<float> r = {0.02f, 0.05f, 0.08f, 0.12f, 0.16f, 0.2f, 0.25f, 0.3f,
                                       0.4f,  0.5f,  0.6f,  0.7f,  0.8f,  0.9f, 1.0f};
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
  std::vector<size_t> total(count, 0);
  for (size_t i = 0; i < n; ++i)
    if (usable(i)) ++total[size_t(materialOf[i])];
  std::vector<float> sampleId(n, -1.0f);
  std::vector<size_t> seen(count, 0);
  std::vector<std::vector<size_t>> samples(count);
  for (size_t i = 0; i < n; ++i) {
    if (!usable(i)) continue;
    const size_t m = size_t(materialOf[i]);
    const size_t stride = (total[m] + samplesPerMaterial - 1) / samplesPerMaterial;
    if (seen[m]++ % stride == 0) {
      sampleId[i] = float(m);
      samples[m].push_back(i);
    }
  }

  Setup setup = base;
  setup.perId = true;
  setup.reflections.clear();
  Inputs probeIn = in;
  probeIn.id = sampleId.data();
  probeIn.coverage = nullptr;
  probeIn.ranks.clear();
  probeIn.beauty = {};
  probeIn.remove.clear();
  std::vector<std::vector<float>> planes(9);
  for (auto& p : planes) p = std::move(*newPlane(n));
  auto outputs = [&](size_t first, bool diffuse) {
    Outputs out;
    for (size_t c = 0; c < 3; ++c) out.specular[c] = planes[first + c].data();
    if (diffuse)
      for (size_t c = 0; c < 3; ++c) out.diffuse[c] = planes[6 + c].data();
    return out;
  };
  const auto& roughnesses = fitRoughnesses();
  std::vector<std::vector<Sums>> sums(roughnesses.size(), std::vector<Sums>(count));
  for (size_t r = 0; r < roughnesses.size(); ++r) {
    setup.materials.assign(count, probe(roughnesses[r], 1.0f));
    run(setup, probeIn, outputs(0, true), threads);  // white metal: b, and the diffuse
    setup.materials.assign(count, probe(roughnesses[r], 0.0f));
    run(setup, probeIn, outputs(3, false), threads);  // black metal: a
    for (size_t m = 0; m < count; ++m) {
      Sums& s = sums[r][m];
      for (size_t i : samples[m])
        for (size_t c = 0; c < 3; ++c) {
          const double a = planes[3 + c][i], b = planes[c][i], g = targets.specular[c][i];
          const double d = b - a, res = g - a, diff = double(planes[6 + c][i]) - targets.diffuse[c][i];
          s.rr[c] += res * res;
          s.rd[c] += res * d;
          s.dd[c] += d * d;
          s.diffuseError += diff * diff;
        }
    }
  }

  std::vector<FittedMaterial> fitted(count);
  for (size_t m = 0; m < count; ++m) {
    FittedMaterial& f = fitted[m];
    f.name = names[m];
    f.pixels = total[m];
    if (samples[m].empty()) {  // an id no pixel holds: Blender's default material, said to be unfitted
      f.constrained = false;
      f.residual = f.glossyResidual = 1.0;
      continue;
    }
    std::array<std::vector<float>, 3> albedo;
    double glossy = 0.0, diffuse = 0.0;
    for (size_t i : samples[m])
      for (size_t c = 0; c < 3; ++c) {
        albedo[c].push_back(in.albedo[c][i]);
        glossy += double(targets.specular[c][i]) * targets.specular[c][i];
        diffuse += double(targets.diffuse[c][i]) * targets.diffuse[c][i];
      }
    const glm::vec3 colour(median(albedo[0]), median(albedo[1]), median(albedo[2]));
    f.metal = std::max({colour.x, colour.y, colour.z}) < kMetalAlbedo;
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
    double best = candidates[0].error;
    for (const auto& c : candidates) best = std::min(best, c.error);
    size_t chosen = 0;
    for (size_t r = 0; r < candidates.size(); ++r)
      if (candidates[r].error <= kIndistinct * best) chosen = r;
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
    f.constrained = glossy > 0 && c.glossyError <= kUnexplained * glossy;
  }
  return fitted;
}

}  // namespace prism::relight
