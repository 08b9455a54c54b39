// The shared illumination models and lights, called directly as the relight nodes will call them.
#include "core/error.h"
#include "core/lights.h"
#include "core/shading/model.h"

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace prism;
using namespace prism::shading;
using nlohmann::json;

namespace {

std::unique_ptr<Model> make(const json& params) {
  JsonReader r(params, "test", "$");
  auto m = createModel(r);
  r.finish();
  return m;
}

bool finiteNonNegative(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z) && v.x >= 0 && v.y >= 0 && v.z >= 0;
}

}  // namespace

TEST(Models, RegistryListsTheLectureModels) {
  std::vector<std::string> names;
  for (const auto& m : models()) names.push_back(m.name);
  EXPECT_EQ(names, (std::vector<std::string>{"constant", "ambient", "lambert", "oren_nayar", "phong", "blinn_phong",
                                             "blinn", "plastic", "cook_torrance", "ward",
                                             "principled"}));
}

TEST(Models, UnknownParameterIsRejectedWithItsPath) {
  json p = {{"model", "phong"}, {"siz", 10}};
  JsonReader r(p, "scene.json", "$.materials.m");
  auto m = createModel(r);
  try {
    r.finish();
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "scene.json: $.materials.m.siz: unknown field");
  }
}

TEST(Models, LambertIsKdCsClCosine) {
  auto m = make({{"model", "lambert"}, {"Kd", 0.6}});
  SurfacePoint s{glm::vec3(0, 0, 1), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), glm::vec3(0.5f, 1.0f, 0.25f)};
  const glm::vec3 L = glm::normalize(glm::vec3(1, 0, 1));
  Response r = m->illuminate(s, {L, glm::vec3(2.0f)});
  EXPECT_NEAR(r.diffuse.x, 0.6f * 0.5f * 2.0f * L.z, 1e-6f);
  EXPECT_NEAR(r.diffuse.z, 0.6f * 0.25f * 2.0f * L.z, 1e-6f);
  EXPECT_EQ(r.specular, glm::vec3(0.0f));
  // The view direction does not matter.
  s.V = glm::normalize(glm::vec3(-1, 1, 1));
  EXPECT_EQ(m->illuminate(s, {L, glm::vec3(2.0f)}).diffuse, r.diffuse);
}

TEST(Models, PhongPeaksAtTheMirrorDirectionAndBlinnAtTheHalfVector) {
  const glm::vec3 N(0, 0, 1), V = glm::normalize(glm::vec3(1, 0, 1));
  const glm::vec3 mirror = glm::reflect(-V, N);
  SurfacePoint s{N, V, glm::vec3(1, 0, 0), glm::vec3(1.0f)};
  for (const char* model : {"phong", "blinn_phong", "plastic"}) {
    auto m = make({{"model", model}, {"Kd", 0}, {"Ks", 1}});
    const float peak = m->illuminate(s, {mirror, glm::vec3(1.0f)}).specular.x;
    EXPECT_NEAR(peak, 1.0f, 1e-5f) << model;
    const glm::vec3 off = glm::normalize(mirror + glm::vec3(0, 0.3f, 0));
    EXPECT_LT(m->illuminate(s, {off, glm::vec3(1.0f)}).specular.x, peak) << model;
  }
}

TEST(Models, ConstantAndAmbientIgnoreLights) {
  auto c = make({{"model", "constant"}, {"Ki", 2}});
  auto a = make({{"model", "ambient"}, {"Ka", 0.5}});
  SurfacePoint s{glm::vec3(0, 0, 1), glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), glm::vec3(0.2f, 0.4f, 0.8f)};
  EXPECT_FALSE(c->usesLights());
  EXPECT_FALSE(a->usesLights());
  EXPECT_EQ(c->emission(s), glm::vec3(0.4f, 0.8f, 1.6f));
  EXPECT_EQ(a->ambient(s, glm::vec3(0.1f)), glm::vec3(0.5f) * glm::vec3(0.1f) * s.Cs);
}

TEST(Models, EveryModelIsFiniteAndNonNegativeWhereTheMathBreaks) {
  std::vector<glm::vec3> dirs = {{0, 0, 1}, {1, 0, 0}, {0, 0, -1}, {1, 0, 1e-7f}, {1, 0, -1e-7f}, {0.6f, 0, 0.8f}};
  std::mt19937 gen(7);
  std::normal_distribution<float> g;
  for (int i = 0; i < 200; ++i) dirs.push_back(glm::normalize(glm::vec3(g(gen), g(gen), g(gen))));
  for (const auto& info : models()) {
    for (const json& extra : {json::object(), json{{"size", 1e4}}, json{{"size", 0}}, json{{"roughness", 0}}}) {
      json p = {{"model", info.name}};
      bool ok = true;
      for (auto& [k, v] : extra.items()) {
        bool declared = false;
        for (const auto& d : info.params) declared = declared || d.name == k;
        ok = ok && declared;
        p[k] = v;
      }
      if (!ok) continue;
      auto m = make(p);
      for (const auto& V : dirs)
        for (const auto& L : dirs) {
          SurfacePoint s{glm::vec3(0, 0, 1), V, glm::vec3(1, 0, 0), glm::vec3(1.0f)};
          Response r = m->illuminate(s, {L, glm::vec3(1.0f)});
          ASSERT_TRUE(finiteNonNegative(r.diffuse) && finiteNonNegative(r.specular))
              << info.name << " " << p.dump() << " V=" << V.x << "," << V.y << "," << V.z;
          ASSERT_TRUE(finiteNonNegative(m->ambient(s, glm::vec3(1.0f))));
          ASSERT_TRUE(finiteNonNegative(m->emission(s)));
        }
    }
  }
}

TEST(Lights, PointAtItsOwnPositionAndZeroDeltaSpotAreSafe) {
  Light point;
  point.type = LightType::Point;
  point.from = glm::vec3(1, 2, 3);
  LightSample s;
  float d;
  EXPECT_FALSE(point.illuminate(point.from, s, d));
  ASSERT_TRUE(point.illuminate(glm::vec3(1, 0, 3), s, d));
  EXPECT_NEAR(s.Cl.x, 0.25f, 1e-6f);
  EXPECT_NEAR(d, 2.0f, 1e-6f);

  Light spot;
  spot.type = LightType::Spot;
  spot.from = glm::vec3(0, 2, 0);
  spot.to = glm::vec3(0, 0, 0);
  spot.setCone(0.5f, 0.0f);  // a hard edge
  ASSERT_TRUE(spot.illuminate(glm::vec3(0.5f, 0, 0), s, d));  // inside
  EXPECT_TRUE(std::isfinite(s.Cl.x) && s.Cl.x > 0);
  EXPECT_FALSE(spot.illuminate(glm::vec3(2, 0, 0), s, d));  // outside
}

TEST(Lights, FalloffModes) {
  for (auto [name, expected] : {std::pair{"none", 1.0f}, {"linear", 0.25f}, {"inverse_square", 0.0625f}}) {
    json j = {{"type", "point"}, {"from", {0, 4, 0}}, {"falloff", name}};
    JsonReader r(j, "t", "$");
    Light l = parseLight(r, 0);
    LightSample s;
    float d;
    ASSERT_TRUE(l.illuminate(glm::vec3(0.0f), s, d));
    EXPECT_NEAR(s.Cl.x, expected, 1e-7f) << name;
  }
}
