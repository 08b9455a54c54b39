#include "renderer/scene.h"

#include "core/error.h"
#include "core/oiio.h"

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtx/transform.hpp>
#include <tiny_obj_loader.h>

#include <cmath>
#include <filesystem>
#include <map>

namespace fs = std::filesystem;

namespace prism {

namespace {

constexpr int kSceneVersion = 1;

std::string resolvePath(const std::string& sceneFile, const std::string& path) {
  fs::path p(path);
  if (p.is_absolute()) return p.string();
  return (fs::path(sceneFile).parent_path() / p).lexically_normal().string();
}

// "transform": {"translate": [x,y,z], "rotate": [rx,ry,rz] (degrees, applied X then Y then Z),
// "scale": s or [sx,sy,sz]} or {"matrix": [16 numbers, row-major, column vectors]}.
glm::mat4 parseTransform(JsonReader& r) {
  if (r.has("matrix")) {
    const auto& m = r.raw("matrix");
    if (!m.is_array() || m.size() != 16)
      r.fail("matrix", "expected 16 numbers (row-major), got " + describeJson(m));
    glm::mat4 out;
    for (int row = 0; row < 4; ++row)
      for (int col = 0; col < 4; ++col) {
        if (!m[row * 4 + col].is_number()) r.fail("matrix", "expected 16 numbers");
        out[col][row] = m[row * 4 + col].get<float>();
      }
    r.finish();
    return out;
  }
  glm::vec3 scale(1.0f);
  if (r.has("scale")) {
    scale = r.raw("scale").is_number() ? glm::vec3(float(r.positive("scale"))) : r.vec3("scale");
    if (!(scale.x > 0 && scale.y > 0 && scale.z > 0)) r.fail("scale", "expected positive scale factors");
  }
  const glm::vec3 rot = glm::radians(r.vec3("rotate", glm::vec3(0.0f)));
  const glm::vec3 t = r.point("translate", glm::vec3(0.0f));
  r.finish();
  glm::mat4 m = glm::translate(t);
  m = m * glm::rotate(rot.z, glm::vec3(0, 0, 1)) * glm::rotate(rot.y, glm::vec3(0, 1, 0)) *
      glm::rotate(rot.x, glm::vec3(1, 0, 0));
  return m * glm::scale(scale);
}

void transformMesh(TriangleMesh& mesh, const glm::mat4& m) {
  const glm::mat3 normalMatrix = glm::transpose(glm::inverse(glm::mat3(m)));
  for (auto& p : mesh.positions) p = glm::vec3(m * glm::vec4(p, 1.0f));
  for (auto& n : mesh.normals) n = glm::normalize(normalMatrix * n);
}

void addQuad(TriangleMesh& mesh, glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d) {
  const uint32_t base = uint32_t(mesh.positions.size());
  mesh.positions.insert(mesh.positions.end(), {a, b, c, d});
  mesh.uvs.insert(mesh.uvs.end(), {{0, 0}, {1, 0}, {1, 1}, {0, 1}});
  mesh.indices.insert(mesh.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
}

TriangleMesh makePlane(float sx, float sz) {
  TriangleMesh m;
  const float x = sx / 2, z = sz / 2;
  // Counter-clockwise seen from +y, so the geometric normal is +y.
  addQuad(m, {-x, 0, z}, {x, 0, z}, {x, 0, -z}, {-x, 0, -z});
  return m;
}

TriangleMesh makeBox(glm::vec3 size) {
  TriangleMesh m;
  const glm::vec3 h = size * 0.5f;
  const glm::vec3 p[8] = {{-h.x, -h.y, -h.z}, {h.x, -h.y, -h.z}, {h.x, h.y, -h.z}, {-h.x, h.y, -h.z},
                          {-h.x, -h.y, h.z},  {h.x, -h.y, h.z},  {h.x, h.y, h.z},  {-h.x, h.y, h.z}};
  addQuad(m, p[4], p[5], p[6], p[7]);  // +z
  addQuad(m, p[1], p[0], p[3], p[2]);  // -z
  addQuad(m, p[5], p[1], p[2], p[6]);  // +x
  addQuad(m, p[0], p[4], p[7], p[3]);  // -x
  addQuad(m, p[7], p[6], p[2], p[3]);  // +y
  addQuad(m, p[0], p[1], p[5], p[4]);  // -y
  return m;
}

TriangleMesh loadObj(JsonReader& r, const std::string& file) {
  if (!fs::exists(file)) r.fail("file", "OBJ file not found: " + file);
  tinyobj::ObjReader reader;
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  if (!reader.ParseFromFile(file, config)) r.fail("file", "cannot read OBJ " + file + ": " + reader.Error());
  const auto& attrib = reader.GetAttrib();
  TriangleMesh mesh;
  bool allNormals = true;
  for (const auto& shape : reader.GetShapes())
    for (const auto& idx : shape.mesh.indices) allNormals = allNormals && idx.normal_index >= 0;
  for (const auto& shape : reader.GetShapes()) {
    for (const auto& idx : shape.mesh.indices) {
      mesh.indices.push_back(uint32_t(mesh.positions.size()));
      mesh.positions.emplace_back(attrib.vertices[3 * idx.vertex_index], attrib.vertices[3 * idx.vertex_index + 1],
                                  attrib.vertices[3 * idx.vertex_index + 2]);
      if (allNormals)
        mesh.normals.emplace_back(attrib.normals[3 * idx.normal_index], attrib.normals[3 * idx.normal_index + 1],
                                  attrib.normals[3 * idx.normal_index + 2]);
      if (idx.texcoord_index >= 0)
        mesh.uvs.emplace_back(attrib.texcoords[2 * idx.texcoord_index], attrib.texcoords[2 * idx.texcoord_index + 1]);
      else
        mesh.uvs.emplace_back(0.0f, 0.0f);
    }
  }
  if (mesh.indices.empty()) r.fail("file", "OBJ " + file + " has no triangles");
  return mesh;
}

Material parseMaterial(JsonReader r, const std::string& name, const std::string& sceneFile) {
  Material m;
  m.name = name;
  m.Cs = r.colour("Cs", glm::vec3(1.0f));
  if (r.has("texture")) {
    m.texture = resolvePath(sceneFile, r.string("texture"));
    if (!fs::exists(m.texture)) r.fail("texture", "texture file not found: " + m.texture);
    oiio::PlanarPixels header;
    std::string error;
    if (!oiio::api().readHeader(m.texture, header, error))
      r.fail("texture", "cannot read texture " + m.texture + ": " + error);
  }
  if (r.has("reflection")) m.reflection = parseReflection(r.object("reflection"));
  m.model = shading::createModel(r);
  r.finish();
  return m;
}

Object parseObject(JsonReader r, const std::map<std::string, int>& materialIndex, const std::string& sceneFile) {
  Object o;
  const std::string type = r.choice("type", {"sphere", "plane", "box", "mesh"});
  o.name = r.string("name", type);
  const std::string material = r.string("material");
  auto it = materialIndex.find(material);
  if (it == materialIndex.end()) r.fail("material", "no material named \"" + material + "\" in $.materials");
  o.material = it->second;
  glm::mat4 xf(1.0f);
  if (r.has("transform")) {
    JsonReader t = r.object("transform");
    xf = parseTransform(t);
  }

  if (type == "sphere") {
    o.type = ShapeType::Sphere;
    const glm::vec3 c = r.point("center", glm::vec3(0.0f));
    const float radius = float(r.positive("radius", 1.0));
    const glm::mat3 l(xf);
    const float sx = glm::length(l[0]), sy = glm::length(l[1]), sz = glm::length(l[2]);
    if (std::fabs(sx - sy) > 1e-4f * sx || std::fabs(sx - sz) > 1e-4f * sx)
      r.fail("transform", "a sphere's transform must scale uniformly (it is an analytic sphere)");
    o.center = glm::vec3(xf * glm::vec4(c, 1.0f));
    o.radius = radius * sx;
    o.frame = glm::mat3(l[0] / sx, l[1] / sy, l[2] / sz);
  } else if (type == "plane") {
    o.type = ShapeType::Plane;
    glm::vec2 size(100.0f);
    if (r.has("size")) {
      if (r.raw("size").is_number()) size = glm::vec2(float(r.positive("size")));
      else {
        const auto& s = r.raw("size");
        if (!s.is_array() || s.size() != 2 || !s[0].is_number() || !s[1].is_number() || s[0].get<float>() <= 0 ||
            s[1].get<float>() <= 0)
          r.fail("size", "expected a positive number or [width, depth], got " + describeJson(s));
        size = {s[0].get<float>(), s[1].get<float>()};
      }
    }
    o.mesh = makePlane(size.x, size.y);
    transformMesh(o.mesh, xf);
  } else if (type == "box") {
    o.type = ShapeType::Box;
    glm::vec3 size = r.has("size") && r.raw("size").is_number() ? glm::vec3(float(r.positive("size")))
                                                                 : r.vec3("size", glm::vec3(1.0f));
    if (!(size.x > 0 && size.y > 0 && size.z > 0)) r.fail("size", "expected positive sizes");
    const glm::vec3 c = r.point("center", glm::vec3(0.0f));
    o.mesh = makeBox(size);
    transformMesh(o.mesh, xf * glm::translate(c));
  } else {
    o.type = ShapeType::Mesh;
    o.mesh = loadObj(r, resolvePath(sceneFile, r.string("file")));
    o.file = resolvePath(sceneFile, r.string("file"));
    transformMesh(o.mesh, xf);
  }
  r.finish();
  return o;
}

}  // namespace

Scene parseScene(const nlohmann::json& json, const std::string& file) {
  JsonReader root(json, file, "$");
  const int version = root.integer("prism_scene", std::nullopt, 1, 1000);
  if (version != kSceneVersion)
    root.fail("prism_scene", "unsupported scene version " + std::to_string(version) + ", this prism reads 1");
  Scene scene;
  scene.file = file;
  scene.camera = parseCamera(root.object("camera"));
  scene.background = root.colour("background", glm::vec3(0.0f));
  if (root.has("comment")) root.string("comment");  // for the reader of the file
  if (root.has("settings")) {
    JsonReader s = root.object("settings");
    scene.settings.spp = s.integer("spp", 1, 1, 1 << 16);
    scene.settings.reflectionDepth = s.integer("reflection_depth", 2, 0, 64);
    scene.settings.indirectSamples = s.integer("indirect_samples", 0, 0, 1 << 16);
    scene.settings.indirectDepth = s.integer("indirect_depth", 1, 0, 64);
    s.finish();
  }

  std::map<std::string, int> materialIndex;
  for (auto& [name, reader] : root.members("materials")) {
    materialIndex[name] = int(scene.materials.size());
    scene.materials.push_back(parseMaterial(reader, name, file));
    nlohmann::json& authored = scene.materials.back().json;
    authored = root.raw("materials")[name];
    authored["name"] = name;
    if (!scene.materials.back().texture.empty()) authored["texture"] = scene.materials.back().texture;
  }
  int lightIndex = 0;
  for (auto& reader : root.objects("lights")) {
    scene.lights.push_back(parseLight(reader, lightIndex++));
    nlohmann::json authored = json["lights"][lightIndex - 1];
    authored["name"] = scene.lights.back().name;
    scene.lightsJson.push_back(authored);
    for (size_t i = 0; i + 1 < scene.lights.size(); ++i)
      if (scene.lights[i].name == scene.lights.back().name)
        reader.fail("name", "two lights are named \"" + scene.lights.back().name + "\"; names label passes");
  }
  for (auto& reader : root.objects("objects")) scene.objects.push_back(parseObject(reader, materialIndex, file));
  if (scene.objects.empty()) root.fail("objects", "expected at least one object");
  for (const auto& m : scene.materials)
    if (!m.texture.empty()) scene.files.push_back(m.texture);
  for (const auto& o : scene.objects)
    if (!o.file.empty()) scene.files.push_back(o.file);
  root.finish();
  return scene;
}

Scene loadScene(const std::string& file) { return parseScene(readJsonFile(file), file); }

}  // namespace prism
