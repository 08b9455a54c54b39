// The illumination models of issue 4 against closed forms, invariants and the inputs where their
// math breaks. Conventions (core/shading/model.h): a light adds `response` = pi Cl (N.L) f for a
// BRDF f, so reciprocity is response / (Cl N.L) symmetric in L and V, and the radiance reflected under
// a uniform white sky of radiance 1 is (1/pi) * integral of response(Cl = 1) over the hemisphere.
#include "core/error.h"
#include "core/lights.h"
#include "core/shading/common.h"
#include "core/shading/fresnel.h"
#include "core/shading/model.h"

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <set>
#include <type_traits>

using namespace prism;
using namespace prism::shading;
using nlohmann::json;

// A reader keeps a pointer to its object: one built on a temporary dangled (ASan's
// stack-use-after-scope in Reciprocity.EveryModelThatSeesLightsIsClassified).
static_assert(!std::is_constructible_v<JsonReader, json&&, std::string, std::string>,
              "JsonReader must not be built on a temporary json");

namespace {

constexpr double kPi = 3.14159265358979323846;
const glm::vec3 kUp(0, 0, 1);

std::unique_ptr<Model> make(const json& params) {
  JsonReader r(params, "test", "$");
  auto m = createModel(r);
  r.finish();
  return m;
}

float radians(double degrees) { return float(degrees * kPi / 180.0); }

// Sum of the diffuse and specular red channels for a white surface under a white light.
float response(const Model& m, const glm::vec3& N, const glm::vec3& V, const glm::vec3& L,
               const glm::vec3& T = glm::vec3(1, 0, 0)) {
  SurfacePoint s{N, V, T, glm::vec3(1.0f)};
  const Response r = m.illuminate(s, {L, glm::vec3(1.0f)});
  return r.diffuse.x + r.specular.x;
}

// response / (Cl N.L): the BRDF up to the constant pi.
float brdf(const Model& m, const glm::vec3& V, const glm::vec3& L) { return response(m, kUp, V, L) / L.z; }

glm::vec3 fromAngles(float theta, float phi) {
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

// Reflected radiance under a uniform white sky, viewed at `viewDegrees` from the normal: midpoint
// quadrature in (theta, phi), with the view in the xz plane so phi in [0, pi] is doubled.
double whiteFurnace(const Model& m, double viewDegrees, int steps = 768) {
  const glm::vec3 V = fromAngles(radians(viewDegrees), 0.0f);
  const double dTheta = 0.5 * kPi / steps, dPhi = kPi / steps;
  double sum = 0;
  for (int i = 0; i < steps; ++i) {
    const double theta = (i + 0.5) * dTheta;
    double ring = 0;
    for (int j = 0; j < steps; ++j) ring += response(m, kUp, V, fromAngles(float(theta), float((j + 0.5) * dPhi)));
    sum += ring * std::sin(theta);
  }
  return 2.0 * sum * dTheta * dPhi / kPi;
}

bool finiteNonNegative(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z) && v.x >= 0 && v.y >= 0 && v.z >= 0;
}

std::vector<glm::vec3> randomUpperDirections(int count, float minCosine, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<float> g;
  std::vector<glm::vec3> dirs;
  while (int(dirs.size()) < count) {
    glm::vec3 d = glm::normalize(glm::vec3(g(gen), g(gen), g(gen)));
    d.z = std::fabs(d.z);
    if (d.z > minCosine) dirs.push_back(d);
  }
  return dirs;
}

}  // namespace

// --- Oren-Nayar ------------------------------------------------------------------------------------

TEST(OrenNayar, AtSigmaZeroEqualsLambertBitForBit) {
  auto orenNayar = make({{"model", "oren_nayar"}, {"roughness", 0}, {"Kd", 0.7}, {"Ka", 0.3}});
  auto lambert = make({{"model", "lambert"}, {"Kd", 0.7}, {"Ka", 0.3}});
  std::mt19937 gen(11);
  std::normal_distribution<float> g;
  std::uniform_real_distribution<float> u(0.0f, 3.0f);
  auto randomUnit = [&] { return glm::normalize(glm::vec3(g(gen), g(gen), g(gen))); };
  for (int i = 0; i < 20000; ++i) {
    SurfacePoint s{randomUnit(), randomUnit(), randomUnit(), glm::vec3(u(gen), u(gen), u(gen))};
    const LightSample l{randomUnit(), glm::vec3(u(gen), u(gen), u(gen))};
    const Response a = orenNayar->illuminate(s, l), b = lambert->illuminate(s, l);
    ASSERT_EQ(std::memcmp(&a, &b, sizeof(Response)), 0) << i;
    const glm::vec3 ambientA = orenNayar->ambient(s, l.Cl), ambientB = lambert->ambient(s, l.Cl);
    ASSERT_EQ(std::memcmp(&ambientA, &ambientB, sizeof(glm::vec3)), 0) << i;
  }
}

TEST(OrenNayar, RoughnessBrightensBackscatterAndDarkensNormalLight) {
  // The retro-reflective flattening that makes clay look flat: viewer beside the light.
  auto rough = make({{"model", "oren_nayar"}, {"roughness", 0.5}});
  auto lambert = make({{"model", "lambert"}});
  const glm::vec3 L = fromAngles(radians(60), 0), backscatter = fromAngles(radians(50), 0);
  EXPECT_GT(brdf(*rough, backscatter, L), 1.1f * brdf(*lambert, backscatter, L));
  EXPECT_LT(brdf(*rough, kUp, kUp), brdf(*lambert, kUp, kUp));  // A < 1, B has no azimuth to work with
}

// --- Fresnel ---------------------------------------------------------------------------------------

TEST(Fresnel, ExactDielectricClosedForms) {
  EXPECT_NEAR(fresnelDielectric(1.0f, 1.0f, 1.5f), 0.04f, 1e-6f);
  EXPECT_NEAR(fresnelDielectric(std::cos(radians(60)), 1.0f, 1.5f), 0.0892f, 1e-4f);
  EXPECT_NEAR(fresnelDielectric(std::cos(radians(80)), 1.0f, 1.5f), 0.3877f, 1e-4f);
  EXPECT_EQ(fresnelDielectric(0.0f, 1.0f, 1.5f), 1.0f);  // grazing
  // The same boundary from inside: F(0) is the same, past asin(1/1.5) = 41.81 degrees all is reflected.
  EXPECT_NEAR(fresnelDielectric(1.0f, 1.5f, 1.0f), 0.04f, 1e-6f);
  for (double deg : {41.9, 45.0, 60.0, 89.0})
    EXPECT_EQ(fresnelDielectric(std::cos(radians(deg)), 1.5f, 1.0f), 1.0f) << deg;
  EXPECT_LT(fresnelDielectric(std::cos(radians(41.7)), 1.5f, 1.0f), 1.0f);
  // Schlick is exact at the two ends.
  EXPECT_NEAR(fresnelSchlick(1.0f, 1.0f, 1.5f), 0.04f, 1e-6f);
  EXPECT_EQ(fresnelSchlick(0.0f, 1.0f, 1.5f), 1.0f);
  // And between them the exponent shows: F0 + (1 - F0)(1 - cos)^5 worked out by hand. With
  // (1 - cos)^4, 0.5 gives 0.1, not 0.07.
  EXPECT_NEAR(fresnelSchlick(0.5f, 1.0f, 1.5f), 0.07f, 1e-6f);          // 0.04 + 0.96 * 0.5^5
  EXPECT_NEAR(fresnelSchlick(0.2f, 1.0f, 1.5f), 0.3545728f, 1e-6f);     // 0.04 + 0.96 * 0.8^5
  EXPECT_NEAR(fresnelSchlick(0.8f, 1.0f, 1.5f), 0.0403072f, 1e-6f);     // 0.04 + 0.96 * 0.2^5
  EXPECT_NEAR(fresnelSchlick(0.5f, 1.0f, 2.0f), 0.1388889f, 1e-6f);     // 1/9 + 8/9 * 0.5^5
  EXPECT_NEAR(fresnelF0(1.0f, 2.0f), 1.0f / 9.0f, 1e-7f);
}

TEST(Fresnel, ContinuousAtTheCriticalAngle) {
  // 1 - F closes like the square root of the distance to the critical angle: no jump to 1.
  const double critical = std::asin(1.0 / 1.5);
  float previous = 0.0f;
  for (double below : {1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6}) {
    const float F = fresnelDielectric(float(std::cos(critical - below)), 1.5f, 1.0f);
    EXPECT_GT(F, previous) << below;
    previous = F;
  }
  EXPECT_GT(previous, 0.98f);
  // Approaching along a fine sweep, no step is larger than the square-root law allows.
  float last = fresnelDielectric(float(std::cos(critical - 0.01)), 1.5f, 1.0f);
  for (int i = 1; i <= 1000; ++i) {
    const float F = fresnelDielectric(float(std::cos(critical - 0.01 + i * 1e-5)), 1.5f, 1.0f);
    ASSERT_GE(F, last);
    ASSERT_LT(F - last, 0.05f) << i;
    last = F;
  }
}

// --- Cook-Torrance ---------------------------------------------------------------------------------

TEST(CookTorrance, LectureBeckmannWeightedByCosineIntegratesToQuarterPi) {
  // integral D cos(beta) dw = 2 pi integral_0^{pi/2} D cos sin d(beta); with t = tan^2 the integrand
  // becomes exp(-t/m^2) dt / (8 m^2) times 2 pi, so the result is pi/4 for every m.
  for (float m : {0.05f, 0.2f, 0.5f, 1.0f}) {
    const int steps = 200000;
    const double h = 0.5 * kPi / steps;
    double sum = 0;
    for (int i = 0; i < steps; ++i) {
      const double beta = (i + 0.5) * h;
      sum += beckmannLecture(float(std::cos(beta)), m) * std::cos(beta) * std::sin(beta);
    }
    EXPECT_NEAR(2 * kPi * sum * h / (kPi / 4), 1.0, 1e-3) << "m = " << m;
  }
}

TEST(CookTorrance, MirrorConfigurationIsF0TimesPeakD) {
  // V = L = N: H = N, G = 1, D = 1/(4 m^2), F = ((n - 1)/(n + 1))^2.
  auto m = make({{"model", "cook_torrance"}, {"Kd", 0}, {"Ks", 1}, {"roughness", 0.25}, {"ior", 1.5}});
  EXPECT_NEAR(response(*m, kUp, kUp, kUp), 0.04f / (4 * 0.0625f), 1e-6f);
  auto schlick = make({{"model", "cook_torrance"}, {"Kd", 0}, {"roughness", 0.25}, {"fresnel", "schlick"}});
  EXPECT_NEAR(response(*schlick, kUp, kUp, kUp), 0.04f / (4 * 0.0625f), 1e-6f);
}

TEST(Blinn, MirrorConfigurationIsKsTimesRollOff) {
  // V = L = N: D = 1 for any eccentricity, Gg = 1/N.V = 1, Ff = specularRollOff.
  for (double c : {0.1, 0.5, 1.0}) {
    auto m = make({{"model", "blinn"}, {"Kd", 0}, {"Ks", 0.8}, {"specularRollOff", 0.25}, {"eccentricity", c}});
    EXPECT_NEAR(response(*m, kUp, kUp, kUp), 0.8f * 0.25f, 1e-6f) << c;
  }
  // The poor man's Fresnel brightens the same highlight seen at a grazing angle.
  auto m = make({{"model", "blinn"}, {"Kd", 0}, {"specularRollOff", 0.1}, {"eccentricity", 0.3}});
  const glm::vec3 V = fromAngles(radians(80), 0), mirror = fromAngles(radians(80), float(kPi));
  EXPECT_GT(response(*m, kUp, V, mirror), 5 * response(*m, kUp, kUp, kUp));
}

// The mirror configuration at an angle: V and L at theta either side of N, so H = N (D = 1), the
// V-groove term is 1 (2 N.H min(N.V, N.L) = 2 cos theta > V.H = cos theta) and Gg = 1 / N.V; the
// poor man's Fresnel is the lecture's cube, (1 - V.H)^3 + (1 - (1 - V.H)^3) specularRollOff.
// A square in its place passed every test before (issue 32's campaign, row 8).
TEST(Blinn, MirrorConfigurationAtAnAngleIsTheCubesFresnelOverTheCosine) {
  const double Ks = 0.8, rollOff = 0.1;
  auto m = make({{"model", "blinn"}, {"Kd", 0}, {"Ks", Ks}, {"specularRollOff", rollOff}, {"eccentricity", 0.3}});
  for (double degrees : {30.0, 60.0, 80.0}) {
    const double c = std::cos(degrees * kPi / 180.0), g = (1.0 - c) * (1.0 - c) * (1.0 - c);
    const double expected = Ks / c * (g + (1.0 - g) * rollOff);
    const glm::vec3 V = fromAngles(radians(float(degrees)), 0), L = fromAngles(radians(float(degrees)), float(kPi));
    EXPECT_NEAR(response(*m, kUp, V, L), expected, 1e-5 * expected) << degrees;
  }
}

// Ka and Kd where both are parameters: each scales its own term. Ambient is Ka Ia Cs, and with Ks 0
// the light's response at normal incidence is the Lambert Kd Cl (Oren-Nayar at roughness 0).
// Ka and Kd swapped in blinn_phong's reader passed every test before (the campaign's row 9):
// every other test gave them the defaults or equal values.
TEST(Models, KaAndKdEachScaleTheirOwnTerm) {
  for (const char* name : {"lambert", "oren_nayar", "phong", "blinn_phong", "plastic", "blinn", "cook_torrance", "ward"}) {
    json params = {{"model", name}, {"Ka", 0.3}, {"Kd", 0.7}};
    if (std::string(name) == "oren_nayar") params["roughness"] = 0;
    else if (std::string(name) != "lambert") params["Ks"] = 0;
    auto m = make(params);
    SurfacePoint s{kUp, kUp, glm::vec3(1, 0, 0), glm::vec3(1.0f)};
    EXPECT_NEAR(m->ambient(s, glm::vec3(1.0f)).x, 0.3f, 1e-6f) << name;
    EXPECT_NEAR(m->illuminate(s, {kUp, glm::vec3(1.0f)}).diffuse.x, 0.7f, 1e-6f) << name;
  }
}

// --- Ward ------------------------------------------------------------------------------------------

TEST(Ward, DirectionParameterTurnsTheAnisotropy) {
  // Turning the tangent by 90 degrees is the same as swapping the two roughnesses.
  auto alongX = make({{"model", "ward"}, {"Kd", 0}, {"alpha_x", 0.1}, {"alpha_y", 0.4}, {"direction", {1, 0, 0}}});
  auto alongY = make({{"model", "ward"}, {"Kd", 0}, {"alpha_x", 0.1}, {"alpha_y", 0.4}, {"direction", {0, 1, 0}}});
  auto swapped = make({{"model", "ward"}, {"Kd", 0}, {"alpha_x", 0.4}, {"alpha_y", 0.1}});
  auto fromSurface = make({{"model", "ward"}, {"Kd", 0}, {"alpha_x", 0.1}, {"alpha_y", 0.4}});
  for (const auto& V : randomUpperDirections(50, 0.1f, 3))
    for (const auto& L : randomUpperDirections(20, 0.1f, 4)) {
      const float y = response(*alongY, kUp, V, L), s = response(*swapped, kUp, V, L, glm::vec3(1, 0, 0));
      ASSERT_NEAR(y, s, 1e-4f * std::max(1.0f, s));
      // Without a direction the surface tangent decides; a direction not in the tangent plane is projected.
      ASSERT_NEAR(response(*fromSurface, kUp, V, L, glm::vec3(1, 0, 0)), response(*alongX, kUp, V, L), 1e-6f);
      ASSERT_NEAR(response(*fromSurface, kUp, V, L, glm::vec3(0, 1, 0)), y, 1e-4f * std::max(1.0f, y));
      ASSERT_NEAR(response(*fromSurface, kUp, V, L, glm::normalize(glm::vec3(1, 0, 3))),
                  response(*fromSurface, kUp, V, L, glm::vec3(1, 0, 0)), 1e-4f);
    }
  // And the highlight really stretches along the rougher direction: seen head-on, a light tilted 0.3
  // rad toward the smooth tangent (alpha 0.1) lands far lower on the lobe than one tilted toward the
  // rough one (alpha 0.4), about e^2.1 apart.
  const glm::vec3 towardX = fromAngles(0.3f, 0.0f), towardY = fromAngles(0.3f, float(kPi / 2));
  EXPECT_GT(response(*alongX, kUp, kUp, towardY), 3 * response(*alongX, kUp, kUp, towardX));
  EXPECT_GT(response(*alongY, kUp, kUp, towardX), 3 * response(*alongY, kUp, kUp, towardY));
}

// --- Reciprocity -----------------------------------------------------------------------------------

namespace {
// Which of the registered models are reciprocal. Every model that looks at lights must be in one of
// the two lists, so a new model has to be classified (and then tested).
const std::set<std::string> kReciprocal = {"lambert", "oren_nayar", "blinn", "cook_torrance", "ward", "principled"};
// (R.L)^n and (N.H)^n are symmetric in L and V, but a light adds Cl lobe without the N.L a BRDF's
// response carries, so response / (Cl N.L) = lobe / N.L is not.
const std::set<std::string> kNotReciprocal = {"phong", "blinn_phong", "plastic"};

double worstAsymmetry(const Model& m) {
  double worst = 0;
  const auto views = randomUpperDirections(60, 0.05f, 21), lights = randomUpperDirections(60, 0.05f, 22);
  for (const auto& V : views)
    for (const auto& L : lights) {
      const double a = brdf(m, V, L), b = brdf(m, L, V);
      const double scale = std::max({std::fabs(a), std::fabs(b), 1e-6});
      worst = std::max(worst, std::fabs(a - b) / scale);
    }
  return worst;
}
}  // namespace

TEST(Reciprocity, EveryModelThatSeesLightsIsClassified) {
  for (const auto& info : models()) {
    const json params{{"model", info.name}};
    JsonReader r(params, "t", "$");
    if (!info.create(*std::make_unique<ModelParams>(info, r))->usesLights()) continue;
    EXPECT_TRUE(kReciprocal.count(info.name) + kNotReciprocal.count(info.name) == 1) << info.name;
  }
}

TEST(Reciprocity, HoldsForTheModelsThatClaimIt) {
  const std::vector<json> cases = {
      {{"model", "lambert"}},
      {{"model", "oren_nayar"}, {"roughness", 0.3}},
      {{"model", "oren_nayar"}, {"roughness", 1.0}},
      {{"model", "blinn"}, {"eccentricity", 0.3}, {"specularRollOff", 0.1}},
      {{"model", "blinn"}},
      {{"model", "cook_torrance"}, {"roughness", 0.1}},
      {{"model", "cook_torrance"}, {"roughness", 0.5}, {"fresnel", "schlick"}, {"ior", 2.4}},
      {{"model", "ward"}, {"alpha_x", 0.1}, {"alpha_y", 0.4}},
      {{"model", "principled"}, {"roughness", 0.3}, {"base_color", {0.7, 0.2, 0.1}}},
      {{"model", "principled"}, {"roughness", 0.9}, {"metallic", 1}, {"base_color", {0.9, 0.6, 0.5}}},
  };
  std::set<std::string> covered;
  for (const json& p : cases) {
    covered.insert(p["model"]);
    EXPECT_LT(worstAsymmetry(*make(p)), 1e-4) << p.dump();
  }
  EXPECT_EQ(covered, kReciprocal);
}

TEST(Reciprocity, FailsForTheModelsThatDoNotClaimIt) {
  for (const std::string& name : kNotReciprocal)
    EXPECT_GT(worstAsymmetry(*make({{"model", name}})), 0.1) << name << " became reciprocal: move it";
}

// --- White furnace ---------------------------------------------------------------------------------

TEST(WhiteFurnace, LambertReflectsExactlyWhatArrives) {
  auto m = make({{"model", "lambert"}, {"Kd", 1}});
  for (double view : {0.0, 45.0, 75.0}) EXPECT_NEAR(whiteFurnace(*m, view, 256), 1.0, 1e-3) << view;
}

TEST(WhiteFurnace, EachModelReflectsTheStatedFraction) {
  // Measured with this quadrature at 768^2; 2048^2 agrees to 1e-5, and an independent integration
  // over half vectors agrees for Cook-Torrance to 1e-4 (docs/models.md). Oren-Nayar's qualitative
  // model loses A (1 - A of it) head-on and wins some back with B toward grazing views. Cook-Torrance
  // with F = 1 loses what G shadows and what the lobe sends below the horizon (single scattering
  // only); with glass's F it reflects a few percent. Ward's 1/sqrt(N.L N.V) is cos(theta_v) lower at
  // the mirror direction than a microfacet BRDF's 1/(N.L N.V), so a narrow lobe reflects about
  // cos(theta_v). Blinn's D peaks at 1 rather than being normalised: about 0.31 at c = 0.3.
  struct Case {
    json params;
    double view, expected;
  };
  std::vector<Case> cases = {
      {{{"model", "oren_nayar"}, {"roughness", 0.3}}, 0, 0.89286},
      {{{"model", "oren_nayar"}, {"roughness", 0.3}}, 45, 0.93818},
      {{{"model", "oren_nayar"}, {"roughness", 0.3}}, 75, 0.98372},
      {{{"model", "oren_nayar"}, {"roughness", 1.0}}, 0, 0.62406},
      {{{"model", "oren_nayar"}, {"roughness", 1.0}}, 45, 0.70721},
      {{{"model", "oren_nayar"}, {"roughness", 1.0}}, 75, 0.79078},
      {{{"model", "cook_torrance"}, {"Kd", 0}, {"roughness", 0.1}, {"fresnel", "none"}}, 0, 1.00000},
      {{{"model", "cook_torrance"}, {"Kd", 0}, {"roughness", 0.1}, {"fresnel", "none"}}, 45, 0.99999},
      {{{"model", "cook_torrance"}, {"Kd", 0}, {"roughness", 0.1}, {"fresnel", "none"}}, 75, 0.96988},
      {{{"model", "cook_torrance"}, {"Kd", 0}, {"roughness", 0.5}, {"fresnel", "none"}}, 0, 0.89242},
      {{{"model", "cook_torrance"}, {"Kd", 0}, {"roughness", 0.5}, {"fresnel", "none"}}, 45, 0.86883},
      {{{"model", "cook_torrance"}, {"Kd", 0}, {"roughness", 0.5}, {"fresnel", "none"}}, 75, 0.93437},
      {{{"model", "cook_torrance"}, {"Kd", 0}, {"roughness", 0.5}, {"ior", 1.5}}, 0, 0.03642},
      {{{"model", "cook_torrance"}, {"Kd", 0}, {"roughness", 0.5}, {"ior", 1.5}}, 75, 0.12148},
      {{{"model", "ward"}, {"Kd", 0}, {"Ks", 1}, {"alpha_x", 0.1}, {"alpha_y", 0.1}}, 0, 0.98506},
      {{{"model", "ward"}, {"Kd", 0}, {"Ks", 1}, {"alpha_x", 0.1}, {"alpha_y", 0.1}}, 45, 0.69827},
      {{{"model", "ward"}, {"Kd", 0}, {"Ks", 1}, {"alpha_x", 0.1}, {"alpha_y", 0.1}}, 75, 0.26354},
      {{{"model", "ward"}, {"Kd", 0}, {"Ks", 1}, {"alpha_x", 0.5}, {"alpha_y", 0.5}}, 0, 0.65559},
      {{{"model", "ward"}, {"Kd", 0}, {"Ks", 1}, {"alpha_x", 0.5}, {"alpha_y", 0.5}}, 45, 0.52319},
      {{{"model", "ward"}, {"Kd", 0}, {"Ks", 1}, {"alpha_x", 0.5}, {"alpha_y", 0.5}}, 75, 0.38943},
      {{{"model", "ward"}, {"Kd", 0}, {"Ks", 1}, {"alpha_x", 0.1}, {"alpha_y", 0.4}}, 45, 0.62088},
      {{{"model", "blinn"}, {"Kd", 0}, {"Ks", 1}, {"eccentricity", 0.3}, {"specularRollOff", 1}}, 0, 0.31104},
      {{{"model", "blinn"}, {"Kd", 0}, {"Ks", 1}, {"eccentricity", 0.3}, {"specularRollOff", 1}}, 45, 0.31355},
      {{{"model", "blinn"}, {"Kd", 0}, {"Ks", 1}, {"eccentricity", 0.3}, {"specularRollOff", 1}}, 75, 0.33043},
  };
  // principled's diffuse head-on (FV = 0, RR = r (1 + N.L)) integrates in closed form:
  // 2 int_0^1 [1 - (1 - u)^5 / 2 + r (1 + u) (1 - u)^5] u du = 1 - 1/42 + 5 r / 84. Specular 0 makes F = 0.
  const std::vector<Case> principled = {
      {{{"model", "principled"}, {"specular", 0}, {"roughness", 0}}, 0, 1.0 - 1.0 / 42},
      {{{"model", "principled"}, {"specular", 0}, {"roughness", 0.5}}, 0, 1.0 - 1.0 / 42 + 2.5 / 84},
      {{{"model", "principled"}, {"specular", 0}, {"roughness", 1}}, 0, 1.0 - 1.0 / 42 + 5.0 / 84},
  };
  cases.insert(cases.end(), principled.begin(), principled.end());
  for (const Case& c : cases) {
    const double measured = whiteFurnace(*make(c.params), c.view);
    EXPECT_NEAR(measured, c.expected, 2e-3) << c.params.dump() << " view " << c.view;
  }
}

// --- Stability -------------------------------------------------------------------------------------

namespace {

// Parameter sets that push each model where its math breaks: every numeric parameter in turn at
// 0, 1e-6 and 1e4 (roughness 0, Ward with one roughness 0, Phong's exponent 1e4, ...), every choice,
// and a Ward direction along the normal (nothing left after projecting it into the tangent plane).
std::vector<json> extremeParameterSets(const ModelInfo& info) {
  std::vector<json> sets = {json{{"model", info.name}}};
  for (const auto& p : info.params) {
    if (p.type == "number") {
      for (double v : {0.0, 1e-6, 1e4}) sets.push_back({{"model", info.name}, {p.name, v}});
    } else if (p.type == "choice") {
      for (const auto& c : p.choices) sets.push_back({{"model", info.name}, {p.name, c}});
    } else if (p.type == "vector") {
      sets.push_back({{"model", info.name}, {p.name, {0, 0, 1}}});
      sets.push_back({{"model", info.name}, {p.name, {1e-30, 0, 0}}});
    }
  }
  if (info.name == "ward") {
    sets.push_back({{"model", "ward"}, {"alpha_x", 0}, {"alpha_y", 0}});
    sets.push_back({{"model", "ward"}, {"alpha_x", 0}, {"alpha_y", 1e4}});
  }
  if (info.name == "cook_torrance")
    for (const char* f : {"exact", "schlick", "none"})
      sets.push_back({{"model", "cook_torrance"}, {"roughness", 0}, {"ior", 1}, {"fresnel", f}});
  return sets;
}

struct Geometry {
  std::string what;
  glm::vec3 N, V, L, T;
};

std::vector<Geometry> breakingGeometries() {
  const glm::vec3 N = kUp, T(1, 0, 0);
  const glm::vec3 oblique = glm::normalize(glm::vec3(0.6f, 0.0f, 0.8f));
  std::vector<Geometry> g;
  for (float c : {0.0f, 1e-7f, -1e-7f}) {
    const glm::vec3 horizon = glm::normalize(glm::vec3(1, 0, c)), across = glm::normalize(glm::vec3(-1, 0, c));
    const std::string at = " at cos " + std::to_string(c);
    g.push_back({"N.L" + at, N, oblique, horizon, T});
    g.push_back({"N.V" + at, N, horizon, oblique, T});
    g.push_back({"N.L and N.V" + at, N, horizon, horizon, T});
    g.push_back({"V.H -> 0" + at, N, horizon, across, T});
  }
  g.push_back({"exactly 90 degrees", N, glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), T});
  g.push_back({"V.H = 1e-4", N, glm::normalize(glm::vec3(1, 0, 1e-4f)), glm::normalize(glm::vec3(-1, 0, 1e-4f)), T});
  for (const glm::vec3& V : {kUp, oblique, glm::normalize(glm::vec3(1, 0, 1e-7f))})
    g.push_back({"L = -V", N, V, -V, T});
  // R.V < 0 for Phong: the light on the viewer's side, far from the mirror direction.
  g.push_back({"R.L < 0", N, oblique, glm::normalize(glm::vec3(1, 0, 0.1f)), T});
  g.push_back({"mirror", N, oblique, glm::reflect(-oblique, N), T});
  g.push_back({"V = L = N", N, N, N, T});
  g.push_back({"N = 0", glm::vec3(0.0f), oblique, kUp, T});
  g.push_back({"N = 0, L = V", glm::vec3(0.0f), oblique, oblique, T});
  g.push_back({"T = 0", N, oblique, glm::reflect(-oblique, N), glm::vec3(0.0f)});
  g.push_back({"T along N", N, oblique, glm::reflect(-oblique, N), N});
  g.push_back({"N = 0, T = 0", glm::vec3(0.0f), oblique, kUp, glm::vec3(0.0f)});
  const auto randoms = randomUpperDirections(12, 0.0f, 5);
  for (const auto& V : randoms)
    for (const auto& L : randoms) g.push_back({"random", N, V, L, T});
  return g;
}

}  // namespace

TEST(Stability, EveryModelIsFiniteAndNonNegativeWhereTheMathBreaks) {
  const auto geometries = breakingGeometries();
  int calls = 0;
  for (const auto& info : models()) {
    for (const json& params : extremeParameterSets(info)) {
      std::unique_ptr<Model> m;
      try {
        m = make(params);
      } catch (const Error&) {
        continue;  // refused when the scene is read (ior 0): never reaches the model
      }
      for (const Geometry& g : geometries)
        for (const glm::vec3& Cl : {glm::vec3(1.0f), glm::vec3(0.0f), glm::vec3(1e30f)}) {
          SurfacePoint s{g.N, g.V, g.T, glm::vec3(1.0f)};
          const Response r = m->illuminate(s, {g.L, Cl});
          ++calls;
          // Cl = 1e30 may overflow a legitimately large highlight; only NaN and negatives are bugs there.
          const bool ok = Cl.x < 1e29f ? finiteNonNegative(r.diffuse) && finiteNonNegative(r.specular)
                                       : !(r.diffuse.x < 0 || r.specular.x < 0 || std::isnan(r.diffuse.x) ||
                                           std::isnan(r.specular.x));
          ASSERT_TRUE(ok) << params.dump() << ", " << g.what << ": diffuse " << r.diffuse.x << " specular "
                          << r.specular.x;
          ASSERT_TRUE(finiteNonNegative(m->ambient(s, glm::vec3(1.0f)))) << params.dump() << ", " << g.what;
          ASSERT_TRUE(finiteNonNegative(m->emission(s))) << params.dump() << ", " << g.what;
        }
    }
  }
  EXPECT_GT(calls, 10000);
}

TEST(Stability, LightsAtTheirDegenerateSettingsFeedEveryModelFiniteValues) {
  // A point light at distance 0 (and just off it), a spot with cone delta 0 (and a zero cone), and a
  // spot or distant light with no direction: each either delivers nothing or a finite sample.
  std::vector<Light> lights;
  for (float offset : {0.0f, 1e-7f, 1e-3f}) {
    Light point;
    point.type = LightType::Point;
    point.from = glm::vec3(0, 0, offset);
    lights.push_back(point);
  }
  for (auto [angle, delta] : {std::pair{0.5f, 0.0f}, {0.0f, 0.0f}, {0.5f, 0.5f}}) {
    Light spot;
    spot.type = LightType::Spot;
    spot.from = glm::vec3(0, 0, 2);
    spot.to = glm::vec3(0, 0, 0);
    spot.setCone(angle, delta);
    lights.push_back(spot);
  }
  Light pointlessSpot;
  pointlessSpot.type = LightType::Spot;
  pointlessSpot.from = pointlessSpot.to = glm::vec3(0, 0, 2);
  lights.push_back(pointlessSpot);
  Light pointlessDistant;
  pointlessDistant.type = LightType::Distant;
  pointlessDistant.from = pointlessDistant.to = glm::vec3(1, 1, 1);
  lights.push_back(pointlessDistant);

  const glm::vec3 P(0.0f);
  int delivered = 0;
  for (const Light& light : lights) {
    LightSample sample;
    float distance = -1;
    if (!light.illuminate(P, sample, distance)) continue;
    ++delivered;
    ASSERT_TRUE(finiteNonNegative(sample.Cl)) << lightTypeName(light.type);
    ASSERT_NEAR(glm::length(sample.L), 1.0f, 1e-5f) << lightTypeName(light.type);
    ASSERT_TRUE(distance > 0) << lightTypeName(light.type);
    for (const auto& info : models()) {
      auto m = make({{"model", info.name}});
      SurfacePoint s{kUp, glm::normalize(glm::vec3(0.3f, 0, 1)), glm::vec3(1, 0, 0), glm::vec3(1.0f)};
      const Response r = m->illuminate(s, sample);
      ASSERT_TRUE(finiteNonNegative(r.diffuse) && finiteNonNegative(r.specular)) << info.name;
    }
  }
  // The point light 1e-3 away and the spots with a non-zero cone reach P; the degenerate ones do not.
  EXPECT_GE(delivered, 3);
  LightSample sample;
  float distance;
  EXPECT_FALSE(lights[0].illuminate(P, sample, distance));  // at the light itself
  EXPECT_FALSE(pointlessSpot.illuminate(P, sample, distance));
  EXPECT_FALSE(pointlessDistant.illuminate(P, sample, distance));
}

// --- Batches (the relight shades spans of pixels through them) ------------------------------------

TEST(Batches, EachModelsBatchAddsExactlyWhatItsSingleCallsGive) {
  std::mt19937 gen(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const size_t n = 257;
  const auto lights = randomUpperDirections(int(n), 0.0f, 7), views = randomUpperDirections(int(n), 0.0f, 8);
  std::vector<SurfacePoint> points(n);
  std::vector<LightSample> samples(n);
  std::vector<uint8_t> lit(n);
  for (size_t i = 0; i < n; ++i) {
    points[i] = {kUp, views[i], glm::vec3(1, 0, 0), glm::vec3(u(gen), u(gen), u(gen))};
    lit[i] = u(gen) < 0.8f;
    // What a batch is promised for a point the light does not reach: anything, NaN included.
    samples[i] = {lit[i] ? lights[i] : glm::vec3(NAN), glm::vec3(u(gen), u(gen), u(gen)) * 3.0f};
  }
  for (const auto& info : models()) {
    const auto m = make({{"model", info.name}});
    std::vector<Response> batch(n), single(n);
    for (size_t i = 0; i < n; ++i) batch[i] = single[i] = {glm::vec3(u(gen)), glm::vec3(u(gen))};
    m->illuminateBatch(points.data(), samples.data(), lit.data(), batch.data(), n);
    for (size_t i = 0; i < n; ++i)
      if (lit[i]) Model::addResponse(single[i], m->illuminate(points[i], samples[i]));
    EXPECT_EQ(std::memcmp(batch.data(), single.data(), n * sizeof(Response)), 0) << info.name;
  }
}

TEST(Batches, EachLightsBatchGivesExactlyItsSingleSamples) {
  std::vector<Light> lights;
  for (Falloff f : {Falloff::None, Falloff::Linear, Falloff::InverseSquare}) {
    Light point;
    point.type = LightType::Point;
    point.from = glm::vec3(0.5f, 2.0f, 1.0f);
    point.falloff = f;
    lights.push_back(point);
  }
  Light spot = lights.back();
  spot.type = LightType::Spot;
  spot.to = glm::vec3(0.0f);
  spot.setCone(0.6f, 0.1f);
  lights.push_back(spot);
  Light distant;
  distant.type = LightType::Distant;
  distant.from = glm::vec3(1, 3, 2);
  lights.push_back(distant);

  std::mt19937 gen(9);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  const size_t n = 301;
  std::vector<glm::vec3> P(n);
  for (auto& p : P) p = {u(gen), u(gen) * 0.5f, u(gen)};
  P[17] = lights[0].from;  // at the light: no direction, not lit
  for (const Light& light : lights) {
    std::vector<LightSample> batch(n);
    std::vector<float> distance(n);
    std::vector<uint8_t> lit(n);
    light.illuminate(P.data(), n, batch.data(), distance.data(), lit.data());
    size_t litCount = 0;
    for (size_t i = 0; i < n; ++i) {
      LightSample one;
      float d = 0;
      const bool ok = light.illuminate(P[i], one, d);
      ASSERT_EQ(bool(lit[i]), ok) << lightTypeName(light.type) << " point " << i;
      if (!ok) continue;
      ++litCount;
      EXPECT_EQ(std::memcmp(&batch[i], &one, sizeof one), 0) << lightTypeName(light.type) << " point " << i;
      EXPECT_EQ(std::memcmp(&distance[i], &d, sizeof d), 0) << lightTypeName(light.type) << " point " << i;
    }
    EXPECT_GT(litCount, n / 4) << lightTypeName(light.type);
  }
}
