// Issue 17: the Owen-scrambled Sobol sampler, the three indirect methods (gather, path, photon)
// against closed forms and against each other, the error's slope against spp, and the disc shape
// of a light with a radius.
#include "core/image_io.h"
#include "core/lights.h"
#include "renderer/photon_map.h"
#include "renderer/render.h"
#include "renderer/sampler.h"
#include "tests/support.h"

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <set>

using namespace prism;
using namespace prism::test;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

RenderResult renderJson(const json& scene, RenderOptions opt = {}) {
  return render(parseScene(scene, "indirect-test.json"), opt);
}

double rmse(const Image& a, const Image& b, const std::string& prefix) {
  double sum = 0;
  size_t n = 0;
  for (const char* c : {"R", "G", "B"}) {
    const auto &x = plane(a, prefix + c), &y = plane(b, prefix + c);
    for (size_t i = 0; i < x.size(); ++i, ++n) sum += double(x[i] - y[i]) * double(x[i] - y[i]);
  }
  return std::sqrt(sum / double(n));
}

double mean(const Image& img, const std::string& name) {
  const auto& p = plane(img, name);
  double s = 0;
  for (float v : p) s += v;
  return s / double(p.size());
}

// ---- the sampler ----

// Whether points (x[i], y[i]), i < 2^m, put exactly one point in every elementary interval of
// area 2^-m: [a/2^j, (a+1)/2^j) x [b/2^(m-j), (b+1)/2^(m-j)) for every j.
bool isZeroNet(const std::vector<uint32_t>& x, const std::vector<uint32_t>& y, int m) {
  for (int j = 0; j <= m; ++j) {
    std::set<uint64_t> cells;
    for (size_t i = 0; i < x.size(); ++i) {
      const uint64_t cx = j == 0 ? 0 : x[i] >> (32 - j), cy = m - j == 0 ? 0 : y[i] >> (32 - (m - j));
      if (!cells.insert((cx << 32) | cy).second) return false;
    }
  }
  return true;
}

}  // namespace

TEST(Sampler, EveryPairOfDimensionsIsAZeroNetAtEachPowerOfTwo) {
  for (uint64_t key : {0ull, 7ull, 123456789ull})
    for (int m : {4, 8, 10}) {
      const uint32_t n = 1u << m;
      for (uint32_t pair = 0; pair < 6; ++pair) {
        std::vector<uint32_t> x(n), y(n);
        for (uint32_t i = 0; i < n; ++i) {
          renderer::Sampler s(key, i, 2 * pair);
          x[i] = s.next();
          y[i] = s.next();
        }
        EXPECT_TRUE(isZeroNet(x, y, m)) << "key " << key << " pair " << pair << " 2^" << m;
      }
    }
}

TEST(Sampler, ANetIsWhatTheTestCatches) {
  // The check above fails for points that are not a net: independent uniform numbers.
  std::vector<uint32_t> x(256), y(256);
  uint64_t z = 1;
  for (size_t i = 0; i < x.size(); ++i) {
    z = renderer::sobol::mix64(z + i);
    x[i] = uint32_t(z);
    y[i] = uint32_t(z >> 32);
  }
  EXPECT_FALSE(isZeroNet(x, y, 8));
}

TEST(Sampler, DeterministicAndDecorrelatedBetweenPixelsAndPairs) {
  // The same (key, index, dimension) gives the same number in any order of calls.
  renderer::Sampler a(42, 5), b(42, 5, 6);
  for (int d = 0; d < 6; ++d) a.next();
  EXPECT_EQ(a.next(), b.next());
  // Neighbouring pixels' and one pixel's pairs' first numbers are uncorrelated: the sample
  // correlation of 4096 of them stays near 0 (|r| < 4/sqrt(n) is far beyond chance).
  const int n = 4096;
  auto correlation = [&](auto first, auto second) {
    double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    for (int i = 0; i < n; ++i) {
      const double x = first(i), y = second(i);
      sx += x, sy += y, sxx += x * x, syy += y * y, sxy += x * y;
    }
    const double cov = sxy / n - sx / n * sy / n;
    return cov / std::sqrt((sxx / n - sx / n * sx / n) * (syy / n - sy / n * sy / n));
  };
  const double pixels = correlation([](int i) { return renderer::Sampler(uint64_t(i), 0).uniform(); },
                                    [](int i) { return renderer::Sampler(uint64_t(i) + 1, 0).uniform(); });
  const double pairs = correlation([](int i) { return renderer::Sampler(9, uint32_t(i), 4).uniform(); },
                                   [](int i) { return renderer::Sampler(9, uint32_t(i), 6).uniform(); });
  EXPECT_LT(std::fabs(pixels), 4.0 / std::sqrt(double(n)));
  EXPECT_LT(std::fabs(pairs), 4.0 / std::sqrt(double(n)));
}

namespace {

// A finite diffuse floor under a uniform sky, no lights, seen from above: a plane never sees
// itself, so every point's indirect light is Kd·Cs·sky exactly, at any depth.
json skyScene(const std::string& method, int samples, int depth = 1) {
  return {{"prism_scene", 1},
          {"camera",
           {{"from", {0, 3, 0.001}}, {"to", {0, 0, 0}}, {"fov", 45}, {"near", 0.1}, {"far", 50}, {"resolution", {48, 36}}}},
          {"background", {0.5, 0.8, 1.0}},
          {"settings",
           {{"spp", 1}, {"indirect_samples", samples}, {"indirect_depth", depth}, {"indirect_method", method}}},
          {"materials", {{"floor", {{"model", "lambert"}, {"Cs", {0.8, 0.6, 0.4}}, {"Kd", 0.9}}}}},
          {"lights", json::array()},
          {"objects", {{{"type", "plane"}, {"size", 4}, {"material", "floor"}}}}};
}

const float kSkyIndirect[3] = {0.9f * 0.8f * 0.5f, 0.9f * 0.6f * 0.8f, 0.9f * 0.4f * 1.0f};

void expectExactSky(const RenderResult& r) {
  const auto& id = plane(r.image, "material.id");
  int floor = 0;
  for (size_t i = 0; i < id.size(); ++i) {
    if (id[i] != 0.0f) continue;
    ++floor;
    for (int c = 0; c < 3; ++c)
      ASSERT_NEAR(plane(r.image, std::string("indirect.") + "RGB"[c])[i], kSkyIndirect[c], 1e-5f) << i;
  }
  EXPECT_EQ(floor, 48 * 36);
  EXPECT_LE(passIdentityError(r.image), 1e-5);
}

}  // namespace

TEST(IndirectMethods, GatherAndPathGiveTheSkyClosedFormExactly) {
  expectExactSky(renderJson(skyScene("gather", 4, 2)));
  RenderResult path = renderJson(skyScene("path", 0, 3));
  expectExactSky(path);
  // One hemisphere ray per camera sample, whatever indirect_samples says.
  EXPECT_EQ(path.stats.indirectRays, uint64_t(48 * 36));
}

TEST(IndirectMethods, PhotonFinalGatherGivesTheSkyClosedFormExactly) {
  // The gather's rays see the sky itself; the map (one bounce less) is built but unused here.
  RenderResult r = renderJson(skyScene("photon", 2, 2));
  EXPECT_GT(r.stats.photons, 0u);
  expectExactSky(r);
}

// The photon map's own estimate at the first hit. Sky photons land on the floor with a uniform
// density ρ; the estimate's bias bound: 0 for a uniform density at points farther than the radius
// from the floor's edge (every pixel here: the frame sees |x|, |z| < 1.25 of a floor to 2), for
// both estimators (the radius's Σp/πr², and the k nearest's (k−1) photons over π r_k², whose
// expectation is ρ). What remains is noise, ≈ 1/sqrt(photons in the disc) per pixel, which the
// test bounds at 4x, and 4x its mean over the frame.
TEST(IndirectMethods, PhotonEstimateConvergesToTheSkyClosedForm) {
  for (const bool nearest : {false, true}) {
    json s = skyScene("photon", 0, 1);
    s["settings"]["photon_final_gather"] = false;
    s["settings"]["photon_count"] = 400000;
    if (nearest)
      s["settings"]["photon_nearest"] = 100;
    else
      s["settings"]["photon_radius"] = 0.12;
    RenderResult r = renderJson(s);
    EXPECT_EQ(r.stats.indirectRays, 0u);
    EXPECT_LE(passIdentityError(r.image), 1e-5);
    // Of N sky photons, N·A/(4πR²) land on an area A of the floor's top (R: the scene's bounding
    // radius, 2√2, the disc they are shot through): the density the estimate's disc sees.
    const double R = 2.0 * std::sqrt(2.0), density = 400000.0 / (4 * M_PI * R * R);
    const double perDisc = nearest ? 99.0 : density * M_PI * 0.12 * 0.12;
    const double relNoise = 1.0 / std::sqrt(perDisc);
    for (int c = 0; c < 3; ++c) {
      const std::string name = std::string("indirect.") + "RGB"[c];
      const double m = mean(r.image, name);
      double sq = 0;
      for (float v : plane(r.image, name)) sq += (v - kSkyIndirect[c]) * (v - kSkyIndirect[c]);
      const double relRms = std::sqrt(sq / double(plane(r.image, name).size())) / kSkyIndirect[c];
      EXPECT_NEAR(m / kSkyIndirect[c], 1.0, 0.03) << name << (nearest ? " nearest" : " radius");
      EXPECT_LT(relRms, 4 * relNoise) << name;
    }
  }
}

namespace {

// graphs/scenes/cornell.json at a small size; `lambert`: the mirror ball made Lambert, as the
// Cycles comparison (../shared/data/blender/cornell/cornell_lambert.json).
json cornell(int w, int h, bool lambert) {
  json s = json::parse(test::readText(test::sourcePath("graphs/scenes/cornell.json")));
  s["camera"]["resolution"] = {w, h};
  if (lambert) s["materials"]["mirror"] = {{"model", "lambert"}, {"Cs", {0.9, 0.9, 0.9}}, {"Kd", 1.0}, {"Ka", 0}};
  return s;
}

}  // namespace

TEST(IndirectMethods, PathMatchesGatherOnTheCornellBox) {
  for (const bool lambert : {true, false}) {
    json g = cornell(24, 24, lambert), p = g;
    p["settings"]["indirect_method"] = "path";
    RenderOptions opt;
    opt.spp = 256;
    RenderResult gather = renderJson(g, opt);
    opt.spp = 1024;
    RenderResult path = renderJson(p, opt);
    EXPECT_LE(passIdentityError(gather.image), 1e-5);
    EXPECT_LE(passIdentityError(path.image), 1e-5);
    // The frame's mean indirect light, per channel: its noise is well under 1% at these counts.
    for (const char* c : {"R", "G", "B"}) {
      const double a = mean(gather.image, std::string("indirect.") + c), b = mean(path.image, std::string("indirect.") + c);
      EXPECT_NEAR(b / a, 1.0, 0.02) << c << (lambert ? " lambert" : " mirror") << " " << a << " " << b;
    }
    // And pixel by pixel, to within the two renders' noise.
    EXPECT_LT(rmse(gather.image, path.image, "indirect."), 0.25 * mean(gather.image, "indirect.G"));
  }
}

TEST(IndirectMethods, PhotonMapIsNearGatherOnTheCornellBox) {
  // Biased (the radius blurs, the corners lose light), so a loose bound: the frame's mean.
  json g = cornell(24, 24, true), p = g;
  p["settings"]["indirect_method"] = "photon";
  p["settings"]["photon_count"] = 100000;
  RenderOptions opt;
  opt.spp = 64;
  RenderResult gather = renderJson(g, opt), photon = renderJson(p, opt);
  EXPECT_LE(passIdentityError(photon.image), 1e-5);
  EXPECT_GT(photon.stats.photons, 10000u);
  for (const char* c : {"R", "G", "B"}) {
    const double a = mean(gather.image, std::string("indirect.") + c), b = mean(photon.image, std::string("indirect.") + c);
    EXPECT_NEAR(b / a, 1.0, 0.08) << c << " " << a << " " << b;
  }
}

TEST(IndirectMethods, SameBitsForOneAndTwoThreads) {
  for (const char* method : {"path", "photon"}) {
    json s = cornell(20, 20, false);
    s["settings"]["indirect_method"] = method;
    s["settings"]["photon_count"] = 20000;
    RenderOptions opt;
    opt.spp = 8;
    opt.threads = 1;
    RenderResult one = renderJson(s, opt);
    opt.threads = 2;
    RenderResult two = renderJson(s, opt);
    ASSERT_EQ(one.image.channelNames(), two.image.channelNames());
    for (size_t c = 0; c < one.image.channels().size(); ++c)
      ASSERT_EQ(*one.image.channels()[c].data, *two.image.channels()[c].data)
          << method << " " << one.image.channels()[c].name;
  }
}

TEST(IndirectMethods, RussianRouletteKeepsTheMean) {
  // Roulette from the first bounce against none, at depth 4: the same mean within noise, and
  // fewer indirect rays.
  json a = cornell(16, 16, true);
  a["settings"]["indirect_method"] = "path";
  a["settings"]["indirect_depth"] = 4;
  a["settings"]["roulette_depth"] = 64;
  json b = a;
  b["settings"]["roulette_depth"] = 0;
  RenderOptions opt;
  opt.spp = 1024;
  RenderResult full = renderJson(a, opt), roulette = renderJson(b, opt);
  EXPECT_LT(roulette.stats.indirectRays, full.stats.indirectRays * 3 / 4);
  for (const char* c : {"R", "G", "B"}) {
    const double x = mean(full.image, std::string("indirect.") + c), y = mean(roulette.image, std::string("indirect.") + c);
    EXPECT_NEAR(y / x, 1.0, 0.03) << c;
  }
}

// The error of the Cornell beauty against a many-sample reference, fitted as a power of spp:
// with the Sobol sampler the slope is at most −0.55 for gather and path alike (random numbers
// gave −0.50). The reference is the mean of two path renders, and its own noise is taken out of
// each error (e² = measured² − σ², σ² = RMSE(A, B)²/4), so the high-spp points are not flattened
// by it. Loose: the exact slopes are in bench/ (docs/performance.md).
TEST(Sampling, CornellBeautyErrorFallsFasterThanOneOverRootSpp) {
  auto at = [](const char* method, int spp, uint32_t seed) {
    json s = cornell(20, 20, true);
    s["settings"]["indirect_method"] = method;
    RenderOptions opt;
    opt.spp = spp;
    opt.seed = seed;
    opt.passes = {"beauty"};
    return renderJson(s, opt).image;
  };
  const Image a = at("path", 2048, 7), b = at("path", 2048, 8);
  Image reference(a.dataWindow(), a.displayWindow());
  for (const char* c : {"R", "G", "B"}) {
    std::vector<float> m(plane(a, c));
    for (size_t i = 0; i < m.size(); ++i) m[i] = 0.5f * (m[i] + plane(b, c)[i]);
    reference.addChannel(c, std::move(m));
  }
  const double refVariance = std::pow(rmse(a, b, ""), 2) / 4;
  for (const char* method : {"gather", "path"}) {
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    const int spps[] = {4, 16, 64, 256};
    for (int spp : spps) {
      const double e2 = std::pow(rmse(at(method, spp, 1), reference, ""), 2) - refVariance;
      ASSERT_GT(e2, 0.0) << method << " " << spp;
      const double x = std::log(double(spp)), y = 0.5 * std::log(e2);
      sx += x, sy += y, sxx += x * x, sxy += x * y;
    }
    const double n = 4, slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    EXPECT_LE(slope, -0.55) << method;
    EXPECT_GE(slope, -1.2) << method;  // past −1 the reference, not the render, would be measured
    std::printf("%s: error slope %.3f\n", method, slope);
  }
}

// ---- light shapes ----

namespace {

// A Lambert floor under a light of radius r at height h, shadows off: diffuse is the light alone.
json discScene(const std::string& shape, double radius) {
  return {{"prism_scene", 1},
          {"camera",
           {{"from", {0, 2, 2}}, {"to", {0, 0, 0}}, {"fov", 60}, {"near", 0.1}, {"far", 50}, {"resolution", {40, 30}}}},
          {"materials", {{"floor", {{"model", "lambert"}, {"Kd", 1.0}}}}},
          {"lights",
           {{{"type", "point"}, {"from", {0.3, 0.5, 0}}, {"intensity", 2}, {"radius", radius}, {"shape", shape},
             {"shadows", false}}}},
          {"objects", {{{"type", "plane"}, {"size", 20}, {"material", "floor"}}}}};
}

// The irradiance a disc of radius r, radiance L, centred at c and facing P, gives a surface at P
// of normal N: ∫ L cosθ_P cosθ_disc / t² dA, by the midpoint rule in polar coordinates.
double discIrradiance(const glm::dvec3& P, const glm::dvec3& N, const glm::dvec3& c, double r, double L) {
  const glm::dvec3 w = glm::normalize(P - c);  // the disc's normal, toward P
  const glm::dvec3 a = glm::normalize(glm::cross(w, std::fabs(w.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0)));
  const glm::dvec3 b = glm::cross(w, a);
  const int nr = 400, nphi = 400;
  double E = 0;
  for (int i = 0; i < nr; ++i)
    for (int j = 0; j < nphi; ++j) {
      const double rho = (i + 0.5) / nr * r, phi = (j + 0.5) / nphi * 2 * M_PI;
      const glm::dvec3 q = c + rho * (std::cos(phi) * a + std::sin(phi) * b);
      const glm::dvec3 d = q - P;
      const double t = glm::length(d);
      const double cosP = glm::dot(N, d) / t, cosQ = glm::dot(w, -d) / t;
      if (cosP > 0) E += L * cosP * cosQ / (t * t) * rho * (r / nr) * (2 * M_PI / nphi);
    }
  return E;
}

}  // namespace

TEST(LightShape, DiscIrradianceIsTheSpheresTimesDSquaredOverDSquaredPlusRSquared) {
  // The derivation, checked numerically: a disc of radius r and radiance L facing P at distance
  // d gives a surface tilted by θ (all of the disc above its horizon) E = π L r² cos θ / (d² + r²);
  // a sphere of the same r and L gives π L r² cos θ / d², which is what a point light of
  // intensity I = π L r² gives from the centre. So E_disc = d²/(d² + r²) · E_sphere.
  const double r = 0.3, L = 1.7;
  for (const double tilt : {0.0, 0.4, 0.9}) {
    const glm::dvec3 c(0, 0, 0), P(0.2, -1.0, 0.1), N = glm::normalize(glm::dvec3(std::sin(tilt), 1.0, 0.2));
    const double d = glm::length(P - c), cosT = glm::dot(N, glm::normalize(c - P));
    const double sphere = M_PI * L * r * r * cosT / (d * d);
    EXPECT_NEAR(discIrradiance(P, N, c, r, L) / sphere, d * d / (d * d + r * r), 1e-4) << tilt;
  }
  // The renderer: the disc's diffuse pass is the sphere's times d²/(d² + r²), pixel by pixel.
  const double radius = 0.25;
  RenderOptions opt;
  opt.passes = {"diffuse", "P"};
  RenderResult sphere = renderJson(discScene("sphere", radius), opt), disc = renderJson(discScene("disc", radius), opt);
  const auto &ds = plane(sphere.image, "diffuse.R"), &dd = plane(disc.image, "diffuse.R");
  int checked = 0;
  double maxRatio = 0, minRatio = 1;
  for (size_t i = 0; i < ds.size(); ++i) {
    if (!(ds[i] > 0)) continue;
    const glm::vec3 P(plane(sphere.image, "P.X")[i], plane(sphere.image, "P.Y")[i], plane(sphere.image, "P.Z")[i]);
    const double d2 = double(glm::dot(P - glm::vec3(0.3f, 0.5f, 0.0f), P - glm::vec3(0.3f, 0.5f, 0.0f)));
    const double expected = d2 / (d2 + radius * radius);
    EXPECT_NEAR(dd[i] / ds[i], expected, 1e-5) << i;
    maxRatio = std::max(maxRatio, dd[i] / double(ds[i]));
    minRatio = std::min(minRatio, dd[i] / double(ds[i]));
    ++checked;
  }
  EXPECT_GT(checked, 1000);
  EXPECT_LT(minRatio, 0.85);  // the light is close enough to the floor for the shapes to differ
  // Radius 0: both shapes are the point light, to the bit.
  RenderResult s0 = renderJson(discScene("sphere", 0.0), opt), d0 = renderJson(discScene("disc", 0.0), opt);
  EXPECT_EQ(plane(s0.image, "diffuse.R"), plane(d0.image, "diffuse.R"));
}

TEST(LightShape, BatchedAndSingleDiscLightGiveTheSameBits) {
  Light l;
  l.type = LightType::Point;
  l.from = {0.1f, 1.0f, -0.2f};
  l.radius = 0.3f;
  l.shape = LightShape::Disc;
  std::vector<glm::vec3> P;
  for (int i = 0; i < 37; ++i) P.push_back({0.05f * float(i), 0.0f, -0.03f * float(i)});
  std::vector<shading::LightSample> batch(P.size());
  std::vector<float> dist(P.size());
  std::vector<uint8_t> lit(P.size());
  l.illuminate(P.data(), P.size(), batch.data(), dist.data(), lit.data());
  for (size_t i = 0; i < P.size(); ++i) {
    shading::LightSample one;
    float d;
    ASSERT_EQ(l.illuminate(P[i], one, d), bool(lit[i]));
    EXPECT_EQ(one.Cl, batch[i].Cl) << i;
    EXPECT_EQ(d, dist[i]) << i;
  }
}

// ---- bad input ----

namespace {

void expectRefused(const std::function<void(json&)>& edit, const std::vector<std::string>& words) {
  const std::string dir = test::scratchDir();
  json s = skyScene("gather", 1);
  s["lights"] = {{{"type", "point"}, {"from", {0, 2, 0}}, {"radius", 0.1}}};
  edit(s);
  const std::string file = dir + "/scene.json", out = dir + "/out.exr";
  test::writeText(file, s.dump(2));
  const auto r = test::runPrism("render " + file + " -o " + out + " -q", 60);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("prism: error: " + file + ": "), std::string::npos) << r.output;
  for (const auto& w : words) EXPECT_NE(r.output.find(w), std::string::npos) << w << " in " << r.output;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace

TEST(IndirectInput, BadSettingsAndShapesAreRefusedByName) {
  expectRefused([](json& s) { s["settings"]["indirect_method"] = "photons"; },
                {"$.settings.indirect_method", "gather", "path", "photon"});
  expectRefused([](json& s) { s["settings"]["photon_count"] = -5; }, {"$.settings.photon_count"});
  expectRefused([](json& s) { s["settings"]["photon_radius"] = -0.1; }, {"$.settings.photon_radius"});
  expectRefused([](json& s) { s["settings"]["photon_nearest"] = 1; }, {"$.settings.photon_nearest"});
  expectRefused([](json& s) { s["settings"]["roulette_depth"] = -1; }, {"$.settings.roulette_depth"});
  expectRefused([](json& s) { s["lights"][0]["shape"] = "square"; }, {"$.lights[0].shape", "sphere", "disc"});
}

// Issue 32, case 17: the k nearest photons' estimate, alone, on photons of a known density. For
// points of a Poisson process of density ρ, π r_k² ρ is Gamma(k) distributed and E[(k−1)/(π r_k²)]
// = ρ exactly; k/(π r_k²) is k/(k−1) too bright (1 % at k = 100), which the render test's 3 %
// could not see. 2 M photons of total power 1 on the unit square: the mean estimate over 160000
// points inside it (farther than any disc's radius from the edges) is 1 within the noise of
// ~1.6 M photons' worth of independent discs, 1/sqrt(1.6e6) ≈ 0.08 % (this seed: see the figure).
TEST(IndirectMethods, NearestPhotonEstimateIsUnbiasedForAKnownDensity) {
  constexpr size_t kPhotons = 2000000;
  std::mt19937_64 rng(20261224);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<renderer::Photon> photons(kPhotons);
  for (auto& p : photons) {
    p.P = {u(rng), u(rng), 0.0f};
    p.power = glm::vec3(1.0f / float(kPhotons));
    p.wi = p.N = {0.0f, 0.0f, 1.0f};
  }
  for (const int k : {50, 100}) {
    renderer::PhotonSettings settings;
    settings.nearest = k;
    const renderer::PhotonMap map(photons, settings);
    double sum = 0;
    size_t n = 0;
    constexpr int kSide = 400;
    for (int y = 0; y < kSide; ++y)
      for (int x = 0; x < kSide; ++x) {
        const glm::vec3 P{0.05f + 0.9f * (float(x) + 0.5f) / kSide, 0.05f + 0.9f * (float(y) + 0.5f) / kSide, 0.0f};
        sum += map.irradiance(P, {0.0f, 0.0f, 1.0f}).x;
        ++n;
      }
    const double mean = sum / double(n);
    std::printf("[ figure ] photon k-nearest estimate, k = %d: mean %.5f of the density (k/(k-1) would be %.5f)\n", k,
                mean, double(k) / double(k - 1));
    EXPECT_NEAR(mean, 1.0, 1e-3) << "k = " << k;
  }
}
