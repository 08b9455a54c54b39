#include "renderer/scene.h"

#include "core/animation.h"
#include "core/error.h"
#include "core/files.h"
#include "core/frames.h"
#include "core/oiio.h"

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtx/transform.hpp>
#include <tiny_obj_loader.h>

#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace fs = std::filesystem;

namespace prism {

namespace {

constexpr int kSceneVersion = 1;

// Every point of the scene, geometry and lens included, stays within the range points are read in.
constexpr float kMaxWorldCoordinate = kMaxCoordinate;

float largestCoordinate(const glm::vec3& p) {
  // NaN compares false everywhere: make it the largest, so that it fails every range check.
  const float m = std::max({std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
  return std::isnan(p.x) || std::isnan(p.y) || std::isnan(p.z) ? INFINITY : m;
}

std::string show(double d) {
  std::ostringstream s;
  s << d;
  return s.str();
}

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
    if (!m.is_array() || m.size() != 16) r.fail("matrix", "expected 16 numbers (row-major), got " + describeJson(m));
    glm::mat4 out;
    for (int row = 0; row < 4; ++row)
      for (int col = 0; col < 4; ++col) {
        const auto& x = m[row * 4 + col];
        if (!x.is_number() || !(std::fabs(x.get<double>()) <= FLT_MAX))
          r.fail("matrix", "expected 16 numbers that fit a float, got " + describeJson(m));
        out[col][row] = x.get<float>();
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

// A transform whose 3x3 part is singular flattens the object (its normals come out NaN), and one
// with a non-finite entry sends it to Inf; either way Embree dropped it and the render said nothing.
glm::mat4 parseCheckedTransform(JsonReader& object) {
  JsonReader t = object.object("transform");
  const glm::mat4 m = parseTransform(t);
  for (int c = 0; c < 4; ++c)
    for (int row = 0; row < 4; ++row)
      if (!std::isfinite(m[c][row]))
        object.fail("transform", "expected a transform with finite entries, got Inf or NaN");
  const float det = glm::determinant(glm::mat3(m));
  if (det == 0.0f)
    object.fail("transform", "expected an invertible transform, got one whose 3x3 part has determinant 0");
  if (!std::isfinite(det))
    object.fail("transform",
                "expected a transform float math can invert, got one whose 3x3 part has determinant " + show(det));
  return m;
}

// Refuses an object reaching beyond the ray tracer's range, which Embree would drop silently.
void checkExtent(JsonReader& object, float extent) {
  if (!(extent <= kMaxWorldCoordinate))
    object.fail("",
                "expected an object within +-1e18 of the origin in world space (the ray tracer's range), got "
                "one reaching " +
                    show(extent));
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

// tinyobjloader does not check face indices against what it read: 1000000000 read far out of
// bounds (after an int overflow in idx*3), and -100 or 4 in a file of 3 vertices read garbage. Its
// faces carry no line numbers, so the file is scanned here first, line by line as
// tinyobjloader reads it (tiny_obj_loader.h: safeGetline, LoadObj, parseTriple): a positive index
// counts from the start of the file, a negative one back from the last record read so far.
void checkObjIndices(JsonReader& r, const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) r.fail("file", "cannot read OBJ " + file);
  enum Kind { kVertex, kTexcoord, kNormal };
  static const char* const kIndexName[] = {"vertex index", "texture coordinate index", "normal index"};
  static const char* const kRecords[] = {"vertices (v)", "texture coordinates (vt)", "normals (vn)"};
  long long count[3] = {0, 0, 0};
  // The largest positive index of each kind and where it is: checked once the whole file is read.
  long long largest[3] = {0, 0, 0};
  size_t largestLine[3] = {0, 0, 0};
  std::string largestText[3];
  auto fail = [&](size_t line, int kind, const std::string& text, const std::string& why) {
    r.fail("file", "OBJ " + file + ", line " + std::to_string(line) + ": index out of range: " + kIndexName[kind] +
                       " " + clipInput(text) + ", " + why);
  };
  size_t lineNumber = 0;
  std::string line;
  std::streambuf* sb = in.rdbuf();
  for (int c = sb->sgetc(); c != EOF; c = sb->sgetc()) {
    line.clear();
    for (c = sb->sbumpc(); c != EOF && c != '\n'; c = sb->sbumpc()) {
      if (c == '\r') {
        if (sb->sgetc() == '\n') sb->sbumpc();
        break;
      }
      line += char(c);
    }
    ++lineNumber;
    const char* t = line.c_str();
    t += std::strspn(t, " \t");
    const auto space = [](char ch) { return ch == ' ' || ch == '\t'; };
    if (t[0] == 'v' && space(t[1]))
      ++count[kVertex];
    else if (t[0] == 'v' && t[1] == 't' && space(t[2]))
      ++count[kTexcoord];
    else if (t[0] == 'v' && t[1] == 'n' && space(t[2]))
      ++count[kNormal];
    if (!(t[0] == 'f' && space(t[1]))) continue;
    t += 2;
    t += std::strspn(t, " \t");
    auto index = [&](int kind) {
      const char* end = t + std::strcspn(t, "/ \t\r");
      const std::string text(t, end);
      const long long i = std::strtoll(text.c_str(), nullptr, 10);  // saturates where atoi would wrap
      t = end;
      if (i < 0 && count[kind] + i < 0)
        fail(lineNumber, kind, text,
             "but only " + std::to_string(count[kind]) + " " + kRecords[kind] + " come before that line");
      if (i > largest[kind]) {
        largest[kind] = i;
        largestLine[kind] = lineNumber;
        largestText[kind] = text;
      }
      // 0 is left to tinyobjloader, which refuses it.
    };
    while (*t != '\0' && *t != '\r' && *t != '\n') {
      index(kVertex);
      if (*t == '/') {
        ++t;
        if (*t == '/') {
          ++t;
          index(kNormal);
        } else {
          index(kTexcoord);
          if (*t == '/') {
            ++t;
            index(kNormal);
          }
        }
      }
      t += std::strspn(t, " \t\r");
    }
  }
  for (int kind = 0; kind < 3; ++kind)
    if (largest[kind] > count[kind])
      fail(largestLine[kind], kind, largestText[kind],
           "but the file has " + std::to_string(count[kind]) + " " + kRecords[kind]);
}

TriangleMesh loadObj(JsonReader& r, const std::string& file) {
  // A name that is not a file can be any length; one that is a file is as long as the system allows.
  if (const std::string problem = inputFileProblem(file); !problem.empty())
    r.fail("file", "OBJ " + clipPath(file) + ": " + problem);
  checkObjIndices(r, file);
  tinyobj::ObjReader reader;
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  if (!reader.ParseFromFile(file, config)) r.fail("file", "cannot read OBJ " + file + ": " + clipInput(reader.Error()));
  const auto& attrib = reader.GetAttrib();
  // checkObjIndices has refused every index out of range; this guards against the two parsers
  // ever disagreeing, since a miss here reads out of bounds.
  auto inRange = [](int i, size_t values, size_t per) { return i >= 0 && size_t(i) < values / per; };
  TriangleMesh mesh;
  bool allNormals = true;
  for (const auto& shape : reader.GetShapes())
    for (const auto& idx : shape.mesh.indices) allNormals = allNormals && idx.normal_index >= 0;
  for (const auto& shape : reader.GetShapes()) {
    for (const auto& idx : shape.mesh.indices) {
      if (!inRange(idx.vertex_index, attrib.vertices.size(), 3) ||
          (allNormals && !inRange(idx.normal_index, attrib.normals.size(), 3)) ||
          (idx.texcoord_index >= 0 && !inRange(idx.texcoord_index, attrib.texcoords.size(), 2)))
        r.fail("file", "OBJ " + file + ": index out of range in a face");
      const size_t v = 3 * size_t(idx.vertex_index), n = 3 * size_t(idx.normal_index),
                   uv = 2 * size_t(idx.texcoord_index);
      mesh.indices.push_back(uint32_t(mesh.positions.size()));
      mesh.positions.emplace_back(attrib.vertices[v], attrib.vertices[v + 1], attrib.vertices[v + 2]);
      if (allNormals) mesh.normals.emplace_back(attrib.normals[n], attrib.normals[n + 1], attrib.normals[n + 2]);
      if (idx.texcoord_index >= 0)
        mesh.uvs.emplace_back(attrib.texcoords[uv], attrib.texcoords[uv + 1]);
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
    if (const std::string problem = inputFileProblem(m.texture); !problem.empty())
      r.fail("texture", "texture " + clipPath(m.texture) + ": " + problem);
    oiio::PlanarPixels header;
    std::string error;
    if (!oiio::api().readHeader(m.texture, header, error))
      r.fail("texture", "cannot read texture " + m.texture + ": " + clipInput(error));
  }
  if (r.has("reflection")) m.reflection = parseReflection(r.object("reflection"));
  m.model = shading::createModel(r);
  r.finish();
  return m;
}

// An object's shape parameters and where they put it: what the geometry is built from, and all
// that the motion pass reads of another frame, so both read the same fields with the same checks.
struct ObjectPlacement {
  glm::mat4 transform{1.0f};
  glm::vec3 center{0.0f};  // sphere, box
  float radius = 1.0f;     // sphere
  glm::vec2 planeSize{100.0f};
  glm::vec3 boxSize{1.0f};
  glm::mat4 placement{1.0f};  // Object::placement
};

ObjectPlacement readPlacement(JsonReader& r, const std::string& type) {
  ObjectPlacement p;
  if (r.has("transform")) p.transform = parseCheckedTransform(r);
  const glm::mat4& xf = p.transform;
  if (type == "sphere") {
    p.center = r.point("center", glm::vec3(0.0f));
    p.radius = float(r.positive("radius", 1.0));
    const glm::mat3 l(xf);
    const float sx = glm::length(l[0]), sy = glm::length(l[1]), sz = glm::length(l[2]);
    if (std::fabs(sx - sy) > 1e-4f * sx || std::fabs(sx - sz) > 1e-4f * sx)
      r.fail("transform", "a sphere's transform must scale uniformly (it is an analytic sphere)");
    p.placement = xf * glm::translate(p.center) * glm::scale(glm::vec3(p.radius));
  } else if (type == "plane") {
    if (r.has("size")) {
      if (r.raw("size").is_number())
        p.planeSize = glm::vec2(float(r.positive("size")));
      else {
        const auto& s = r.raw("size");
        // Positive once a float: 1e39 is Inf and 1e-300 is 0.
        auto length = [](const nlohmann::json& x) {
          return x.is_number() && x.get<double>() >= FLT_MIN && x.get<double>() <= FLT_MAX;
        };
        if (!s.is_array() || s.size() != 2 || !length(s[0]) || !length(s[1]))
          r.fail("size", "expected a positive number or [width, depth] that fit a float, got " + describeJson(s));
        p.planeSize = {s[0].get<float>(), s[1].get<float>()};
      }
    }
    p.placement = xf * glm::scale(glm::vec3(p.planeSize.x, 1.0f, p.planeSize.y));
  } else if (type == "box") {
    p.boxSize = r.has("size") && r.raw("size").is_number() ? glm::vec3(float(r.positive("size")))
                                                           : r.vec3("size", glm::vec3(1.0f));
    if (!(p.boxSize.x > 0 && p.boxSize.y > 0 && p.boxSize.z > 0)) r.fail("size", "expected positive sizes");
    p.center = r.point("center", glm::vec3(0.0f));
    p.placement = xf * glm::translate(p.center) * glm::scale(p.boxSize);
  } else {
    p.placement = xf;
  }
  return p;
}

Object parseObject(JsonReader r, const std::map<std::string, int>& materialIndex, const std::string& sceneFile) {
  Object o;
  const std::string type = r.choice("type", {"sphere", "plane", "box", "mesh"});
  o.name = r.string("name", type);
  const std::string material = r.string("material");
  auto it = materialIndex.find(material);
  if (it == materialIndex.end()) r.fail("material", "no material named \"" + clipInput(material) + "\" in $.materials");
  o.material = it->second;
  const ObjectPlacement p = readPlacement(r, type);
  const glm::mat4& xf = p.transform;
  o.placement = p.placement;

  if (type == "sphere") {
    o.type = ShapeType::Sphere;
    const glm::mat3 l(xf);
    const float sx = glm::length(l[0]), sy = glm::length(l[1]), sz = glm::length(l[2]);
    o.center = glm::vec3(xf * glm::vec4(p.center, 1.0f));
    o.radius = p.radius * sx;
    o.frame = glm::mat3(l[0] / sx, l[1] / sy, l[2] / sz);
    checkExtent(r, largestCoordinate(glm::abs(o.center) + o.radius));
  } else if (type == "plane") {
    o.type = ShapeType::Plane;
    o.mesh = makePlane(p.planeSize.x, p.planeSize.y);
    transformMesh(o.mesh, xf);
  } else if (type == "box") {
    o.type = ShapeType::Box;
    o.mesh = makeBox(p.boxSize);
    transformMesh(o.mesh, xf * glm::translate(p.center));
  } else {
    o.type = ShapeType::Mesh;
    o.mesh = loadObj(r, resolvePath(sceneFile, r.string("file")));
    o.file = resolvePath(sceneFile, r.string("file"));
    transformMesh(o.mesh, xf);
  }
  if (o.type != ShapeType::Sphere) {
    float extent = 0.0f;
    for (const auto& p : o.mesh.positions) extent = std::max(extent, largestCoordinate(p));
    checkExtent(r, extent);
  }
  r.finish();
  return o;
}

// The camera's rays start at its position plus at most the lens radius: Embree aborts on an
// origin beyond its range. The radius is derived from fstop and fov where fstop is given.
void checkCameraRange(JsonReader& r, const Camera& c) {
  if (!(c.apertureRadius <= kMaxWorldCoordinate - largestCoordinate(c.position))) {
    if (r.has("fstop"))
      r.fail("fstop",
             "expected an f-number whose lens radius keeps the camera's rays within +-1e18 (the ray "
             "tracer's range), got " +
                 describeJson(r.raw("fstop")) + " (a radius of " + show(c.apertureRadius) + ")");
    r.fail("aperture",
           "expected a lens radius that keeps the camera's rays within +-1e18 (the ray tracer's "
           "range), got " +
               describeJson(r.raw("aperture")));
  }
  if (!(c.focusDistance <= kMaxWorldCoordinate))
    r.fail("focus_distance", "expected a distance of at most 1e18 (the ray tracer's range), got " +
                                 describeJson(r.raw("focus_distance")));
}

// A disc light's shadow rays aim at points up to its radius from its centre.
void checkLightRange(JsonReader& r, const Light& l) {
  if (!(l.radius <= kMaxWorldCoordinate))
    r.fail("radius",
           "expected a radius of at most 1e18 (the ray tracer's range), got " + describeJson(r.raw("radius")));
}

// settings.shutter: [open, close] in frames about the frame, close after open, within one frame
// either side (the motion pass's previous and next frames bound what a frame's blur may reach).
std::pair<float, float> readShutter(JsonReader& s) {
  const nlohmann::json& v = s.raw("shutter");
  const auto within = [](const nlohmann::json& x) { return x.is_number() && std::fabs(x.get<double>()) <= 1.0; };
  if (!v.is_array() || v.size() != 2 || !within(v[0]) || !within(v[1]))
    s.fail("shutter",
           "expected [open, close] in frames relative to the frame, each within [-1, 1], got " + describeJson(v));
  // As floats, which is what the renderer spans: [0.1, 0.1000000001] is no interval either.
  if (!(v[1].get<float>() > v[0].get<float>())) s.fail("shutter", "expected close after open, got " + describeJson(v));
  return {v[0].get<float>(), v[1].get<float>()};
}

// settings.frames, checked, where the scene gives it: needed before the curves are evaluated.
std::optional<std::pair<int, int>> frameRange(const nlohmann::json& json, const std::string& file) {
  if (!json.is_object() || !json.contains("settings") || !json["settings"].is_object() ||
      !json["settings"].contains("frames"))
    return std::nullopt;
  const nlohmann::json& f = json["settings"]["frames"];
  if (!f.is_array() || f.size() != 2 || !isIntegerIn(f[0], -kMaxFrame, kMaxFrame) ||
      !isIntegerIn(f[1], -kMaxFrame, kMaxFrame) || f[1].get<long long>() < f[0].get<long long>())
    throw Error(file + ": $.settings.frames: expected [first, last], integers within +-" + std::to_string(kMaxFrame) +
                " with first <= last, got " + describeJson(f));
  return std::make_pair(f[0].get<int>(), f[1].get<int>());
}

Scene parseSceneAt(const nlohmann::json& json, const std::string& file, int frame,
                   std::optional<std::pair<int, int>> frames, bool animated) {
  JsonReader root(json, file, "$");
  const int version = root.integer("prism_scene", std::nullopt, 1, 1000);
  if (version != kSceneVersion)
    root.fail("prism_scene", "unsupported scene version " + std::to_string(version) + ", this prism reads 1");
  Scene scene;
  scene.file = file;
  scene.frame = frame;
  scene.frames = frames;
  scene.animated = animated;
  JsonReader camera = root.object("camera");
  scene.camera = parseCamera(camera);
  checkCameraRange(camera, scene.camera);
  scene.background = root.colour("background", glm::vec3(0.0f));
  if (root.has("comment")) root.string("comment");  // for the reader of the file
  if (root.has("settings")) {
    JsonReader s = root.object("settings");
    scene.settings.spp = s.integer("spp", 1, 1, 1 << 16);
    scene.settings.reflectionDepth = s.integer("reflection_depth", 2, 0, 64);
    scene.settings.indirectSamples = s.integer("indirect_samples", 0, 0, 1 << 16);
    scene.settings.indirectDepth = s.integer("indirect_depth", 1, 0, 64);
    scene.settings.overscan = s.integer("overscan", 0, 0, kMaxOverscan);
    const std::string method = s.choice("indirect_method", {"gather", "path", "photon"}, "gather");
    scene.settings.indirectMethod = method == "path"     ? IndirectMethod::Path
                                    : method == "photon" ? IndirectMethod::Photon
                                                         : IndirectMethod::Gather;
    scene.settings.rouletteDepth = s.integer("roulette_depth", 3, 0, 64);
    scene.settings.photonCount = s.integer("photon_count", 200000, 1, 1 << 26);
    scene.settings.photonRadius = float(s.nonNegative("photon_radius", 0.0));
    scene.settings.photonNearest = s.integer("photon_nearest", 50, 2, 4096);
    scene.settings.photonFinalGather = s.boolean("photon_final_gather", true);
    if (s.has("shutter")) scene.settings.shutter = readShutter(s);
    scene.settings.shutterSteps = s.integer("shutter_steps", 9, 2, 64);
    if (s.has("frames")) s.raw("frames");  // checked by frameRange before the curves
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
    // The relight samples a Blender AREA light's surface; the ray tracer has no such emitter.
    if (scene.lights.back().area)
      reader.fail(reader.has("blender") ? "blender" : "type",
                  "an AREA light: prism's ray tracer renders point, spot, distant and ambient lights (the relight "
                  "and light_mix take AREA lights)");
    checkLightRange(reader, scene.lights.back());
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

}  // namespace

Scene parseScene(const nlohmann::json& source, const std::string& file, std::optional<int> frame) {
  const std::optional<std::pair<int, int>> frames = frameRange(source, file);
  const int at = frame ? *frame : frames ? frames->first : 1;
  const bool animated = hasCurves(source);
  const nlohmann::json json = animated ? evaluateCurves(source, at, file) : nlohmann::json();
  Scene scene = parseSceneAt(animated ? json : source, file, at, frames, animated);
  if (animated) scene.source = std::make_shared<const nlohmann::json>(source);
  return scene;
}

Placements placementsAt(const Scene& scene, double frame, const std::string& reader) {
  if (!scene.source) {
    Placements still{scene.camera, {}};
    for (const auto& o : scene.objects) still.objects.push_back(o.placement);
    return still;
  }
  try {
    const nlohmann::json json = evaluateCurves(*scene.source, frame, scene.file);
    JsonReader root(json, scene.file, "$");
    Placements out;
    JsonReader camera = root.object("camera");
    out.camera = parseCamera(camera);
    for (auto& reader : root.objects("objects"))
      out.objects.push_back(readPlacement(reader, reader.choice("type", {"sphere", "plane", "box", "mesh"})).placement);
    return out;
  } catch (const Error& e) {
    // The frame being rendered read these fields without complaint: say which frame did not.
    std::ostringstream at;
    at << frame;
    throw Error(std::string(e.what()) + " (at frame " + at.str() + ", which " + reader + " reads)");
  }
}

std::vector<std::string> textureFiles(const Scene& scene) {
  std::vector<std::string> files;
  for (const auto& m : scene.materials) files.push_back(m.texture);
  return files;
}

Scene loadScene(const std::string& file, std::optional<int> frame) {
  return parseScene(readJsonFile(file), file, frame);
}

}  // namespace prism
