#pragma once
// A scene as read from its JSON file (docs/scene-format.md): camera, materials, lights, objects.
#include "core/camera.h"
#include "core/lights.h"
#include "core/shading/model.h"
#include "core/shading/reflection.h"

#include <glm/mat4x4.hpp>
#include <glm/vec2.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace prism {

struct Material {
  std::string name;
  std::unique_ptr<shading::Model> model;
  glm::vec3 Cs{1.0f};
  std::string texture;  // absolute path, empty for none; multiplies Cs
  Reflection reflection;
  nlohmann::json json;  // as authored (texture made absolute), for the file header
};

enum class ShapeType { Sphere, Plane, Box, Mesh };

// Triangles in world space. Normals per vertex (smooth) or empty (flat, the geometric normal).
struct TriangleMesh {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;
  std::vector<glm::vec2> uvs;
  std::vector<uint32_t> indices;  // 3 per triangle
};

struct Object {
  ShapeType type;
  std::string name;
  int material = 0;
  // Sphere: world-space centre and radius (a sphere's transform must be a similarity).
  glm::vec3 center{0.0f};
  float radius = 1.0f;
  // Sphere orientation for its uv parameterisation (and the tangent anisotropic models use).
  glm::mat3 frame{1.0f};
  TriangleMesh mesh;  // plane, box, mesh
  std::string file;   // mesh: the OBJ it came from
};

struct RenderSettings {
  int spp = 1;
  int reflectionDepth = 2;  // mirror bounces along a path
  int indirectSamples = 0;  // hemisphere samples at the first hit per camera sample; 0: none
  int indirectDepth = 1;    // diffuse bounces along a path
  int overscan = 0;         // pixels rendered beyond the frame on each side
};

// Overscan bound: a border this wide already exceeds any blur or shadow march a node reaches for,
// and it keeps every data window's pixel count far below the renderer's seed space.
constexpr int kMaxOverscan = 4096;

struct Scene {
  std::string file;
  Camera camera;
  glm::vec3 background{0.0f};
  std::vector<Material> materials;
  std::vector<Light> lights;
  nlohmann::json lightsJson;  // as authored, each with its name, for the file header
  std::vector<Object> objects;
  RenderSettings settings;
  std::vector<std::string> files;  // the OBJ and texture files it reads, absolute
  // The frame its curves were evaluated at (core/animation.h), and the shot's frames
  // (settings.frames) where the file gives them.
  int frame = 1;
  std::optional<std::pair<int, int>> frames;
  bool animated = false;  // it holds curves
};

// Throws prism::Error naming the file and the JSON path of the first problem. The curves are
// evaluated at `frame`, else at the first of settings.frames, else at frame 1.
Scene loadScene(const std::string& file, std::optional<int> frame = std::nullopt);
// Per material, its texture file ("" for none), in material order: what Textures and
// checkTextureFiles take.
std::vector<std::string> textureFiles(const Scene& scene);
Scene parseScene(const nlohmann::json& json, const std::string& file, std::optional<int> frame = std::nullopt);

}  // namespace prism
