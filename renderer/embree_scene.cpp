#include "renderer/embree_scene.h"

#include <cstring>
#include <glm/geometric.hpp>
#include <limits>

#include "core/error.h"
#include "renderer/shutter.h"

namespace prism {

namespace {
void embreeError(void* /*user*/, RTCError code, const char* message) {
  // Embree reports through a callback; the build functions check rtcGetDeviceError afterwards.
  (void)code;
  (void)message;
}
}  // namespace

EmbreeScene::EmbreeScene(const Scene& scene, const renderer::Shutter* shutter) {
  device_ = rtcNewDevice(nullptr);
  if (!device_)
    throw Error("Embree: cannot create a device (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  rtcSetDeviceErrorFunction(device_, embreeError, nullptr);
  scene_ = rtcNewScene(device_);
  rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
  for (size_t i = 0; i < scene.objects.size(); ++i) {
    const Object& o = scene.objects[i];
    // One placement (the frame's) for what holds still, one per time step for what moves.
    const std::vector<glm::mat4>* moves = shutter ? shutter->steps(int(i)) : nullptr;
    const unsigned steps = moves ? unsigned(moves->size()) : 1u;
    RTCGeometry g;
    if (o.type == ShapeType::Sphere) {
      g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_SPHERE_POINT);
      rtcSetGeometryTimeStepCount(g, steps);
      for (unsigned k = 0; k < steps; ++k) {
        auto* v = static_cast<float*>(
            rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, k, RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1));
        glm::vec3 c = o.center;
        float r = o.radius;
        if (moves) {
          const glm::mat4& m = (*moves)[k];
          c = glm::vec3(m * glm::vec4(o.center, 1.0f));
          r = o.radius * glm::length(glm::vec3(m[0]));  // a sphere's transform is a similarity
        }
        v[0] = c.x;
        v[1] = c.y;
        v[2] = c.z;
        v[3] = r;
      }
    } else {
      g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
      rtcSetGeometryTimeStepCount(g, steps);
      const size_t n = o.mesh.positions.size();
      for (unsigned k = 0; k < steps; ++k) {
        auto* v = static_cast<glm::vec3*>(
            rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, k, RTC_FORMAT_FLOAT3, 3 * sizeof(float), n));
        if (!moves) {
          std::memcpy(v, o.mesh.positions.data(), n * sizeof(glm::vec3));
          continue;
        }
        const glm::mat4& m = (*moves)[k];
        for (size_t j = 0; j < n; ++j) v[j] = glm::vec3(m * glm::vec4(o.mesh.positions[j], 1.0f));
      }
      auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                 3 * sizeof(uint32_t), o.mesh.indices.size() / 3));
      std::memcpy(idx, o.mesh.indices.data(), o.mesh.indices.size() * sizeof(uint32_t));
    }
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(scene_, g);
    rtcReleaseGeometry(g);
    if (objectOfGeometry_.size() <= id) objectOfGeometry_.resize(id + 1, -1);
    objectOfGeometry_[id] = int(i);
  }
  rtcCommitScene(scene_);
  if (RTCError e = rtcGetDeviceError(device_); e != RTC_ERROR_NONE)
    throw Error("Embree: scene build failed (error " + std::to_string(int(e)) + ")");
}

EmbreeScene::~EmbreeScene() {
  if (scene_) rtcReleaseScene(scene_);
  if (device_) rtcReleaseDevice(device_);
}

bool EmbreeScene::intersect(const glm::vec3& o, const glm::vec3& d, float tnear, float tfar, float time,
                            Hit& hit) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  rh.ray.org_x = o.x;
  rh.ray.org_y = o.y;
  rh.ray.org_z = o.z;
  rh.ray.dir_x = d.x;
  rh.ray.dir_y = d.y;
  rh.ray.dir_z = d.z;
  rh.ray.tnear = tnear;
  rh.ray.tfar = tfar;
  rh.ray.time = time;
  rh.ray.mask = ~0u;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene_, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  hit.t = rh.ray.tfar;
  hit.object = objectOfGeometry_[rh.hit.geomID];
  hit.primitive = rh.hit.primID;
  hit.u = rh.hit.u;
  hit.v = rh.hit.v;
  hit.Ng = {rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z};
  return true;
}

void EmbreeScene::intersect8(const glm::vec3* o, const glm::vec3* d, const float* tnear, const float* tfar,
                             const float* times, int count, Hit* hits, bool* found) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(32) int valid[8];
  alignas(32) RTCRayHit8 rh;
  for (int i = 0; i < 8; ++i) {
    const int k = i < count ? i : 0;
    valid[i] = i < count ? -1 : 0;
    rh.ray.org_x[i] = o[k].x;
    rh.ray.org_y[i] = o[k].y;
    rh.ray.org_z[i] = o[k].z;
    rh.ray.dir_x[i] = d[k].x;
    rh.ray.dir_y[i] = d[k].y;
    rh.ray.dir_z[i] = d[k].z;
    rh.ray.tnear[i] = tnear[k];
    rh.ray.tfar[i] = tfar[k];
    rh.ray.time[i] = times[k];
    rh.ray.mask[i] = ~0u;
    rh.ray.id[i] = unsigned(i);
    rh.ray.flags[i] = 0;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect8(valid, scene_, &ctx, &rh);
  for (int i = 0; i < count; ++i) {
    found[i] = rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
    if (!found[i]) continue;
    hits[i].t = rh.ray.tfar[i];
    hits[i].object = objectOfGeometry_[rh.hit.geomID[i]];
    hits[i].primitive = rh.hit.primID[i];
    hits[i].u = rh.hit.u[i];
    hits[i].v = rh.hit.v[i];
    hits[i].Ng = {rh.hit.Ng_x[i], rh.hit.Ng_y[i], rh.hit.Ng_z[i]};
  }
}

bool EmbreeScene::bounds(glm::vec3& lower, glm::vec3& upper) const {
  RTCBounds b;
  rtcGetSceneBounds(scene_, &b);
  lower = {b.lower_x, b.lower_y, b.lower_z};
  upper = {b.upper_x, b.upper_y, b.upper_z};
  return !objectOfGeometry_.empty() && lower.x <= upper.x && lower.y <= upper.y && lower.z <= upper.z;
}

bool EmbreeScene::occluded(const glm::vec3& o, const glm::vec3& d, float tnear, float tfar, float time) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay ray;
  ray.org_x = o.x;
  ray.org_y = o.y;
  ray.org_z = o.z;
  ray.dir_x = d.x;
  ray.dir_y = d.y;
  ray.dir_z = d.z;
  ray.tnear = tnear;
  ray.tfar = tfar;
  ray.time = time;
  ray.mask = ~0u;
  ray.id = 0;
  ray.flags = 0;
  rtcOccluded1(scene_, &ctx, &ray);
  return ray.tfar == -std::numeric_limits<float>::infinity();
}

}  // namespace prism
