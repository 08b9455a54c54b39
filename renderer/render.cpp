#include "renderer/render.h"

#include <pmmintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <xmmintrin.h>

#include <algorithm>
#include <chrono>
#include <glm/geometric.hpp>
#include <numeric>
#include <optional>

#include "core/error.h"
#include "core/header_keys.h"
#include "core/memory.h"
#include "core/progress.h"
#include "renderer/embree_scene.h"
#include "renderer/integrator.h"
#include "renderer/motion.h"
#include "renderer/passes.h"
#include "renderer/photon_map.h"
#include "renderer/plan.h"
#include "renderer/shutter.h"
#include "renderer/textures.h"

namespace prism {

namespace {

using namespace renderer;

constexpr int kTileSize = 32;
constexpr int kPacketSize = 8;  // a pixel's samples are traced together, eight to an Embree packet

Camera renderCamera(const Scene& scene, const RenderOptions& options) {
  Camera cam = scene.camera;
  if (options.width > 0 || options.height > 0) {
    if (options.width <= 0 || options.height <= 0 || options.width > kMaxResolution || options.height > kMaxResolution)
      throw Error("render size must be WxH with both positive and at most " + std::to_string(kMaxResolution) +
                  ", got " + std::to_string(options.width) + "x" + std::to_string(options.height));
    cam.width = options.width;
    cam.height = options.height;
  }
  return cam;
}

int overscanOf(const Scene& scene, const RenderOptions& options) {
  const int o = options.overscan >= 0 ? options.overscan : scene.settings.overscan;
  if (o > kMaxOverscan)
    throw Error("overscan must be at most " + std::to_string(kMaxOverscan) + " pixels, got " + std::to_string(o));
  return o;
}

Box dataWindowOf(const Camera& cam, int overscan) {
  return {-overscan, -overscan, cam.width + overscan, cam.height + overscan};
}

glm::vec3 ambientIntensity(const Scene& scene) {
  glm::vec3 Ia(0.0f);
  for (const auto& l : scene.lights) Ia += l.ambient();
  return Ia;
}

// The output: one plane per channel of the layers asked for, in file order.
struct Planes {
  std::vector<std::vector<float>> data;
  std::vector<std::string> names;
  std::vector<size_t> firstOfLayer;  // per plan layer, its first plane
};

Planes allocatePlanes(const std::vector<Layer>& layers, size_t pixelCount) {
  Planes planes;
  for (const Layer& layer : layers) {
    planes.firstOfLayer.push_back(planes.data.size());
    for (const auto& c : *layer.channels) {
      planes.data.emplace_back(pixelCount, 0.0f);
      planes.names.push_back(channelName(layer, c));
    }
  }
  return planes;
}

// Where the shading's dimensions of a camera sample start: 0-1 are the film position, 2-3 the
// lens, drawn or not, so a pinhole and a thin-lens render of a scene shade with the same numbers.
constexpr uint32_t kFirstShadingDimension = 4;
// A sample's shutter time is a dimension of its own, far past any a path draws, so that a render
// with a shutter shades with the numbers of one without it (and a still one is the same bits).
constexpr uint32_t kTimeDimension = 1u << 30;

// What a tile reuses from pixel to pixel.
struct TileScratch {
  PixelSum sum;
  HitDemand demand;                // the plan's first-hit demand, its light groups summed into `sum`
  std::vector<LayerWrite> writes;  // the plan's layers, from `sum` into the planes
  TileScratch(const Plan& plan, Planes& planes, size_t lightCount) : sum(lightCount), demand(plan.firstHit) {
    if (plan.lightGroups) demand.lightGroups = &sum.lightGroups;
    for (size_t l = 0; l < plan.layers.size(); ++l) {
      float* layerPlanes[4];
      for (size_t c = 0; c < plan.layers[l].channels->size(); ++c)
        layerPlanes[c] = planes.data[planes.firstOfLayer[l] + c].data();
      writes.push_back(layerWrite(plan.layers[l], sum, layerPlanes));
    }
  }
  // `demand` and `writes` point into `sum`.
  TileScratch(const TileScratch&) = delete;
  TileScratch& operator=(const TileScratch&) = delete;
};

// One frame's tracing: its tiles, each pixel's packets of camera samples, and each pixel's
// write into the output planes.
class FrameTracer {
 public:
  FrameTracer(const Scene& scene, const Camera& cam, const Box& full, const Box& data, int spp, uint32_t seed,
              const Plan& plan, const EmbreeScene& geometry, const Integrator& integrator, const MotionField* motion,
              const Shutter* shutter, Planes& planes)
      : scene_(scene),
        cam_(cam),
        full_(full),
        data_(data),
        frame_(cam.frame()),
        spp_(spp),
        invSpp_(1.0f / float(spp)),
        seed_(seed),
        plan_(plan),
        geometry_(geometry),
        integrator_(integrator),
        motion_(motion),
        shutter_(shutter),
        planes_(planes),
        tilesX_((data.width() + kTileSize - 1) / kTileSize),
        tilesY_((data.height() + kTileSize - 1) / kTileSize) {}

  int tileCount() const { return tilesX_ * tilesY_; }
  void traceTile(int tile, Counters& count) const;

 private:
  bool thinLens() const { return frame_.apertureRadius > 0.0f; }
  void tracePixel(int x, int y, TileScratch& scratch, Counters& count) const;
  void tracePacket(int x, int y, int firstSample, int n, TileScratch& scratch, Counters& count) const;
  Ray cameraRay(const CameraFrame& frame, int x, int y, Sampler& sampler) const;
  void addSample(const Hit* hit, const glm::vec3& origin, const glm::vec3& dir, float time, const glm::vec3& eye,
                 const glm::vec3& forward, TileScratch& scratch, Sampler& sampler, Counters& count) const;

  // The plane index of display pixel (x, y), and the key its random generator is seeded from:
  // a frame pixel's key is its index in the frame, as without overscan, so the frame renders the
  // same bits with or without a border; border pixels take keys above every frame index, from
  // their index in the whole data window, so a band of it (--tile) seeds them as the whole does.
  size_t planeIndex(int x, int y) const { return size_t(y - data_.y0) * size_t(data_.width()) + size_t(x - data_.x0); }
  uint64_t rngKey(int x, int y) const {
    if (x >= 0 && y >= 0 && x < cam_.width && y < cam_.height) return uint64_t(y) * uint64_t(cam_.width) + uint64_t(x);
    return (uint64_t(1) << 39) | (uint64_t(y - full_.y0) * uint64_t(full_.width()) + uint64_t(x - full_.x0));
  }

  const Scene& scene_;
  const Camera& cam_;
  const Box full_;  // the whole data window, display coordinates; the frame is [0, width) x [0, height)
  const Box data_;  // what this render traces and holds: full_, or a band of it
  const CameraFrame frame_;
  const int spp_;
  const float invSpp_;
  const uint32_t seed_;
  const Plan& plan_;
  const EmbreeScene& geometry_;
  const Integrator& integrator_;
  const MotionField* motion_;  // null where the plan has no motion or nothing moves: its planes stay 0
  const Shutter* shutter_;     // null without a shutter or where nothing moves within it
  Planes& planes_;             // each pixel written by the one tile that holds it
  const int tilesX_, tilesY_;
};

void FrameTracer::traceTile(int tile, Counters& count) const {
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
  const int x0 = data_.x0 + (tile % tilesX_) * kTileSize, y0 = data_.y0 + (tile / tilesX_) * kTileSize;
  const int x1 = std::min(data_.x1, x0 + kTileSize), y1 = std::min(data_.y1, y0 + kTileSize);
  TileScratch scratch(plan_, planes_, integrator_.lightCount());
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) tracePixel(x, y, scratch, count);
}

void FrameTracer::tracePixel(int x, int y, TileScratch& scratch, Counters& count) const {
  const size_t pixel = planeIndex(x, y);
  scratch.sum.clear();
  for (int s0 = 0; s0 < spp_; s0 += kPacketSize)
    tracePacket(x, y, s0, std::min(kPacketSize, spp_ - s0), scratch, count);
  writePixel(scratch.writes, scratch.sum, {invSpp_, cam_.near, cam_.far}, pixel);
}

// Samples n camera rays of the pixel, traces them as one packet and shades what they hit.
void FrameTracer::tracePacket(int x, int y, int firstSample, int n, TileScratch& scratch, Counters& count) const {
  glm::vec3 origins[kPacketSize], dirs[kPacketSize], eyes[kPacketSize], forwards[kPacketSize];
  float tnear[kPacketSize], tfar[kPacketSize], times[kPacketSize];
  Hit hits[kPacketSize];
  bool found[kPacketSize];
  const uint64_t key = rngKey(x, y) ^ (uint64_t(seed_) << 40);
  Sampler samplers[kPacketSize];
  for (int k = 0; k < n; ++k) {
    const uint32_t index = uint32_t(firstSample + k);
    samplers[k] = Sampler(key, index);
    times[k] = shutter_ ? Sampler(key, index, kTimeDimension).uniform() : 0.0f;
    // A moving camera's frame at the sample's time; a still one's is the frame's.
    const std::optional<CameraFrame> moved =
        shutter_ && shutter_->cameraMoves() ? std::optional(shutter_->cameraAt(times[k])) : std::nullopt;
    const CameraFrame& frame = moved ? *moved : frame_;
    const Ray ray = cameraRay(frame, x, y, samplers[k]);
    samplers[k].skipTo(kFirstShadingDimension);
    // near and far clip along the camera axis, not along the ray.
    const float cosAxis = glm::dot(ray.direction, frame.forward);
    origins[k] = ray.origin;
    dirs[k] = ray.direction;
    eyes[k] = frame.position;
    forwards[k] = frame.forward;
    tnear[k] = cam_.near / cosAxis;
    tfar[k] = cam_.far / cosAxis;
  }
  count.primary += uint64_t(n);
  if (n == 1)
    found[0] = geometry_.intersect(origins[0], dirs[0], tnear[0], tfar[0], times[0], hits[0]);
  else
    geometry_.intersect8(origins, dirs, tnear, tfar, times, n, hits, found);
  for (int k = 0; k < n; ++k)
    addSample(found[k] ? &hits[k] : nullptr, origins[k], dirs[k], times[k], eyes[k], forwards[k], scratch, samplers[k],
              count);
}

// One sample of the pixel at spp 1 is its centre.
Ray FrameTracer::cameraRay(const CameraFrame& frame, int x, int y, Sampler& sampler) const {
  float fx = 0.5f, fy = 0.5f;
  if (spp_ > 1) {
    fx = sampler.uniform();
    fy = sampler.uniform();
  }
  if (!thinLens()) return frame.ray(float(x) + fx, float(y) + fy);
  float lu = 0.5f, lv = 0.5f;
  if (spp_ > 1) {
    lu = sampler.uniform();
    lv = sampler.uniform();
  }
  return frame.lensRay(float(x) + fx, float(y) + fy, lu, lv);
}

// Adds one camera sample to the pixel's sums; `hit` is null for a sample that sees nothing.
// `eye` and `forward`: the camera's position and axis at the sample's time, which its depth is
// measured from and along.
void FrameTracer::addSample(const Hit* hit, const glm::vec3& origin, const glm::vec3& dir, float time,
                            const glm::vec3& eye, const glm::vec3& forward, TileScratch& scratch, Sampler& rng,
                            Counters& count) const {
  PixelSum& sum = scratch.sum;
  if (!hit) {
    if (plan_.background) sum.addMiss(scene_.background);
    return;
  }
  const Object& obj = scene_.objects[hit->object];
  const Material& mat = scene_.materials[obj.material];
  const std::optional<glm::mat4> moved = shutter_ ? shutter_->moveAt(hit->object, time) : std::nullopt;
  const Surface surf = surfaceAt(obj, *hit, origin, dir, !mat.texture.empty(), time, moved);
  sum.addSurface(surf, obj.material, glm::dot(surf.P - eye, forward));
  if (motion_) {
    // The motion of the point at the frame: a hit at another time of the shutter is taken back
    // to where its object held it then.
    const glm::vec3 P = moved ? glm::vec3(glm::inverse(*moved) * glm::vec4(surf.P, 1.0f)) : surf.P;
    glm::vec2 uv;
    if (motion_->motionOf(hit->object, P, uv)) sum.addMotion(uv);
    if (motion_->backwardOf(hit->object, P, uv)) sum.addBackward(uv);
  }
  if (!plan_.albedo) return;
  const shading::SurfacePoint sp = integrator_.surfacePoint(surf, obj, mat, dir);
  sum.addAlbedo(sp.Cs);
  if (!plan_.shade) return;
  sum.addShading(integrator_.shade(surf, sp, mat, plan_.firstHitBudget, scratch.demand, rng, count));
}

// Traces every tile on `threads` workers (0: all cores); the counters summed over the tiles.
Counters traceTiles(const FrameTracer& tracer, int threads, bool progressLine) {
  const int tiles = tracer.tileCount();
  std::vector<Counters> perTile(static_cast<size_t>(tiles));
  Progress progress("render", size_t(tiles), progressLine);
  tbb::task_arena arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency());
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, tiles, 1), [&](const tbb::blocked_range<int>& r) {
      for (int t = r.begin(); t < r.end(); ++t) {
        tracer.traceTile(t, perTile[size_t(t)]);
        progress.advance();
      }
    });
  });
  progress.finish();
  Counters total;
  for (const Counters& c : perTile) {
    total.primary += c.primary;
    total.shadow += c.shadow;
    total.shader += c.shader;
    total.reflection += c.reflection;
    total.indirect += c.indirect;
  }
  return total;
}

// The planes as an image, with the camera and the scene's materials and lights in its header.
Image imageWithHeader(const Scene& scene, const Camera& cam, const Box& data, Planes planes) {
  Image image(data, Box{0, 0, cam.width, cam.height});
  for (size_t i = 0; i < planes.data.size(); ++i) image.addChannel(planes.names[i], std::move(planes.data[i]));
  image.camera = cam;
  nlohmann::json materials = nlohmann::json::array();
  for (const auto& m : scene.materials) materials.push_back(m.json);
  image.attributes[header::kMaterials] = materials.dump();
  if (scene.animated) image.attributes[header::kFrame] = std::to_string(scene.frame);
  // A blurred render says so: the same frame with and without motion blur are different pictures.
  if (scene.settings.shutter)
    image.attributes[header::kShutter] =
        nlohmann::json::array({scene.settings.shutter->first, scene.settings.shutter->second}).dump();
  image.attributes[header::kLights] = scene.lightsJson.is_null() ? "[]" : scene.lightsJson.dump();
  return image;
}

double secondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

size_t planeCount(const Plan& plan) {
  size_t n = 0;
  for (const Layer& layer : plan.layers) n += layer.channels->size();
  return n;
}

std::string planesText(size_t planes, const Box& data) {
  return "rendering " + std::to_string(planes) + " planes of " + std::to_string(data.width()) + "x" +
         std::to_string(data.height());
}

}  // namespace

Box renderDataWindow(const Scene& scene, const RenderOptions& options) {
  return dataWindowOf(renderCamera(scene, options), overscanOf(scene, options));
}

Box tileWindow(const Box& data, int tile, int tiles) {
  const int h = data.height();
  if (tiles < 1 || tiles > h)
    throw Error("--tile: the tile count N must be 1 to " + std::to_string(h) + " (the data window's rows), got " +
                std::to_string(tiles));
  if (tile < 0 || tile >= tiles)
    throw Error("--tile: the tile index I must be 0 to " + std::to_string(tiles - 1) + " for " + std::to_string(tiles) +
                " tiles, got " + std::to_string(tile));
  const auto row = [&](int i) { return data.y0 + int(int64_t(i) * h / tiles); };
  return {data.x0, row(tile), data.x1, row(tile + 1)};
}

Box renderTileWindow(const Scene& scene, const RenderOptions& options) {
  return tileWindow(renderDataWindow(scene, options), options.tile, options.tiles);
}

uint64_t renderPlaneBytes(const Scene& scene, const RenderOptions& options) {
  const Box data = renderTileWindow(scene, options);
  return planeBytes(planeCount(makePlan(scene, options.passes)), uint64_t(data.width()), uint64_t(data.height()));
}

RenderResult render(const Scene& scene, const RenderOptions& options) {
  const Camera cam = renderCamera(scene, options);
  const Box full = dataWindowOf(cam, overscanOf(scene, options));
  const Box data = tileWindow(full, options.tile, options.tiles);
  const int spp = options.spp > 0 ? options.spp : scene.settings.spp;
  const Plan plan = makePlan(scene, options.passes);
  // Before the tracing: the next frame's curves may take a value their field refuses, and so may
  // the shutter's; a shutter within which nothing moves is none.
  std::optional<MotionField> motion;
  if (plan.motion) motion.emplace(scene, cam);
  std::optional<Shutter> shutter;
  if (scene.settings.shutter) shutter.emplace(scene, cam);
  const Shutter* moving = shutter && shutter->moves() ? &*shutter : nullptr;
  // Before the geometry is built and the tiles traced: the planes are the render's one large
  // allocation, and finding out they do not fit after the tracing wastes all of it. A moving
  // object's motion-blur geometry is counted too: Embree's time-step vertex buffers and its
  // motion BVH, measured at ~110 bytes a triangle and step (a 240k-triangle mesh at 64 steps
  // took 1.7 GB), so 128.
  uint64_t needed = planeBytes(planeCount(plan), uint64_t(data.width()), uint64_t(data.height()));
  std::string what = planesText(planeCount(plan), data);
  if (moving) {
    uint64_t motionBytes = 0;
    for (size_t i = 0; i < scene.objects.size(); ++i)
      if (moving->steps(int(i)))
        motionBytes += std::max<uint64_t>(1, scene.objects[i].mesh.indices.size() / 3) * uint64_t(moving->steps()) * 128;
    needed += motionBytes;
    what += " and " + std::to_string(moving->steps()) + " shutter steps of the moving geometry (" +
            std::to_string(motionBytes >> 20) + " MiB)";
  }
  checkMemory(needed, options.sceneFile.empty() ? std::string("render") : options.sceneFile, what);
  const auto lights = directLights(scene);

  RenderResult result;
  RenderStats& stats = result.stats;
  stats.width = cam.width;
  stats.height = cam.height;
  stats.spp = spp;

  const auto buildStart = std::chrono::steady_clock::now();
  const EmbreeScene geometry(scene, moving);
  const Textures textures(textureFiles(scene));
  stats.buildSeconds = secondsSince(buildStart);

  const auto renderStart = std::chrono::steady_clock::now();
  Integrator integrator(scene, geometry, textures, lights, ambientIntensity(scene), moving);
  std::unique_ptr<PhotonMap> photons;
  if (plan.shade && plan.firstHitBudget.indirect > 0 && scene.settings.indirectMethod == IndirectMethod::Photon) {
    PhotonSettings ps;
    ps.count = scene.settings.photonCount;
    // Below a final gather the map stands for one bounce less: the gather's ray is the first.
    ps.maxLevel = scene.settings.indirectDepth - (scene.settings.photonFinalGather ? 1 : 0);
    ps.radius = scene.settings.photonRadius;
    ps.nearest = scene.settings.photonNearest;
    ps.seed = options.seed;
    ps.precompute = scene.settings.photonFinalGather;
    tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::this_task_arena::max_concurrency());
    arena.execute([&] { photons = std::make_unique<PhotonMap>(scene, geometry, integrator, lights, ps); });
    integrator.setPhotonMap(photons.get());
    stats.photons = photons->size();
  }
  Planes planes = allocatePlanes(plan.layers, size_t(data.width()) * size_t(data.height()));
  const FrameTracer tracer(scene, cam, full, data, spp, options.seed, plan, geometry, integrator,
                           motion && !motion->still() ? &*motion : nullptr, moving, planes);
  const Counters count = traceTiles(tracer, options.threads, options.progress);
  stats.renderSeconds = secondsSince(renderStart);
  stats.primaryRays = count.primary;
  stats.shadowRays = count.shadow;
  stats.shaderCalls = count.shader;
  stats.reflectionRays = count.reflection;
  stats.indirectRays = count.indirect;

  result.image = imageWithHeader(scene, cam, data, std::move(planes));
  return result;
}

}  // namespace prism
