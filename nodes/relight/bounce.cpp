#include "nodes/relight/bounce.h"

#include "nodes/relight/planes.h"

#include "core/shading/rules.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <glm/geometric.hpp>
#include <glm/vec2.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <vector>

namespace prism::relight {

namespace {

constexpr float kPi = 3.14159265358979f;

glm::vec3 at(const Planes3& p, size_t i) { return {p[0][i], p[1][i], p[2][i]}; }
bool usable(const glm::vec3& v) { return std::isfinite(v.x + v.y + v.z); }
// A finite position (P = 0 is the background's).
bool hasPosition(const glm::vec3& P) { return P != glm::vec3(0.0f) && usable(P); }

}  // namespace

std::optional<GroundPlane> fitGroundPlane(const Inputs& in, const glm::vec3& cameraPosition) {
  const std::vector<size_t> surface = surfacePixels(in);
  const std::optional<PlaneFit> fit = mostSharedPlane(in, surface, cameraPosition, double(surface.size()) / 10.0);
  if (!fit) return std::nullopt;
  GroundPlane g;
  g.point = fit->plane.point;
  g.normal = fit->plane.normal;
  g.pixels = fit->plane.pixels;
  // The median, not the mean: edge pixels' colour passes are coverage-weighted.
  std::array<std::vector<float>, 3> albedo;
  for (size_t i : fit->members) {
    const glm::vec3 a = at(in.albedo, i);
    if (usable(a))
      for (int c = 0; c < 3; ++c) albedo[size_t(c)].push_back(a[c]);
  }
  for (int c = 0; c < 3; ++c) {
    auto& v = albedo[size_t(c)];
    if (v.empty()) continue;
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
    g.albedo[c] = v[v.size() / 2];
  }
  return g;
}

namespace {

// The ground's patches that the frame does not show: where they are, not yet what they send.
void addGroundSites(const Setup& setup, const Inputs& in, const GroundPlane& ground, std::vector<EmitterSite>& sites) {
  constexpr int kAround = 128;            // patches per ring
  constexpr float kInner = 1.0f / 32.0f;  // the central patch's radius, in what stands on the plane's size
  constexpr float kOuter = 16.0f;         // how far the rings run, likewise
  const glm::vec3 n = ground.normal;
  const glm::vec3 u = glm::normalize(glm::cross(n, std::fabs(n.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0)));
  const glm::vec3 v = glm::cross(n, u);
  const CameraFrame f = setup.camera.frame();
  const glm::vec3 eye = f.position;
  // What stands on the plane, seen from above it: the patches are finest where light bounces
  // between the floor and the objects.
  const size_t count = size_t(in.width) * size_t(in.height);
  glm::vec2 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
  for (size_t i = 0; i < count; ++i) {
    const glm::vec3 P = at(in.P, i);
    if (!hasPosition(P) || onPlane(P, ground.point, n, eye)) continue;
    const glm::vec3 d = P - ground.point;
    const glm::vec2 q(glm::dot(d, u), glm::dot(d, v));
    lo = glm::min(lo, q);
    hi = glm::max(hi, q);
  }
  if (!(lo.x <= hi.x)) return;
  // Rings round the centre of what stands on the plane, each wider than the last by its patches'
  // width, so every patch is about square and subtends about the same angle from the objects: fine
  // under them, coarse far off, and far enough (16 times their size) that a glossy surface's
  // grazing reflection still finds floor. The larger side sets the size: a row of posts or one thin
  // pole still has floor all round.
  const glm::vec2 centre = 0.5f * (lo + hi);
  const float size = 0.5f * std::max(hi.x - lo.x, hi.y - lo.y);
  if (!(size > 0.0f)) return;
  const float growth = 1.0f + 2.0f * kPi / float(kAround);
  std::vector<std::pair<glm::vec2, float>> patches;  // centre in (u, v), area
  patches.push_back({centre, kPi * kInner * kInner * size * size});
  for (float r0 = kInner * size; r0 < kOuter * size; r0 *= growth) {
    const float r1 = r0 * growth, mid = 0.5f * (r0 + r1);
    const float area = kPi * (r1 * r1 - r0 * r0) / float(kAround);
    for (int k = 0; k < kAround; ++k) {
      const float phi = 2.0f * kPi * (float(k) + 0.5f) / float(kAround);
      patches.push_back({centre + mid * glm::vec2(std::cos(phi), std::sin(phi)), area});
    }
  }
  const float pixelAngle = 2.0f * setup.camera.tanHalfFov() / float(setup.camera.height);
  for (const auto& [q, area] : patches) {
    const glm::vec3 Q = ground.point + q.x * u + q.y * v;
    // Shown in the frame (the nearest surface at its pixel is the plane itself): the screen's
    // own emitters have it already.
    const glm::vec3 s = f.project(Q);
    const float px = s.x - float(in.x0), py = s.y - float(in.y0);
    if (s.z > setup.camera.near && px >= 0.0f && py >= 0.0f && px < float(in.width) && py < float(in.height)) {
      const size_t i = size_t(int(py)) * size_t(in.width) + size_t(int(px));
      const glm::vec3 P = at(in.P, i);
      const float depth = !hasPosition(P) ? std::numeric_limits<float>::infinity()
                          : in.depth    ? in.depth[i]
                                        : glm::dot(P - f.position, f.forward);
      if (!(depth < s.z - (0.01f * s.z + 2.0f * s.z * pixelAngle))) continue;
    }
    sites.push_back({Q, n, area, -1});
  }
}

// What a ground patch sends: a Lambert surface of the plane's albedo under the setup's lights.
glm::vec3 groundRadiance(const Setup& setup, const GroundPlane& ground, const EmitterSite& site) {
  glm::vec3 E(0.0f);
  for (const auto& l : setup.lights) {
    shading::LightSample sample;
    float distance = 0.0f;
    if (l.light.type != LightType::Ambient && l.light.illuminate(site.P, sample, distance))
      E += sample.Cl * std::max(0.0f, glm::dot(site.N, sample.L));
  }
  const glm::vec3 L = ground.albedo * E;
  return usable(L) ? L : glm::vec3(0.0f);
}

// Sites on one plane: normals within about 1 degree, offsets within a thousandth of the cluster's
// size (a floor's pixels and the ground's patches, to float rounding).
constexpr float kCoplanarCos = 0.99985f, kCoplanarOffset = 1e-3f;

// The tree over sites [begin, end) of `order`, depth first into `clusters`: each node split at the
// median of its longest axis, so the tree is balanced whatever the sites' spread (a floor's rings
// run from centimetres to tens of metres).
uint32_t buildClusters(const std::vector<EmitterSite>& sites, std::vector<uint32_t>& order, uint32_t begin,
                       uint32_t end, std::vector<EmitterCluster>& clusters) {
  const uint32_t index = uint32_t(clusters.size());
  clusters.emplace_back();
  glm::vec3 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
  for (uint32_t k = begin; k < end; ++k) {
    lo = glm::min(lo, sites[order[k]].P);
    hi = glm::max(hi, sites[order[k]].P);
  }
  EmitterCluster c;
  c.first = begin;
  c.count = end - begin;
  c.centre = 0.5f * (lo + hi);
  // A site stands for its patch: the sphere holds the patches, not only their centres.
  float reach = 0.0f;
  for (uint32_t k = begin; k < end; ++k) {
    const EmitterSite& s = sites[order[k]];
    reach = std::max(reach, glm::length(s.P - c.centre) + 0.5f * std::sqrt(s.area));
    c.areaNormal += s.area * s.N;
  }
  c.radius = reach;
  {
    const EmitterSite& s0 = sites[order[begin]];
    c.planar = true;
    for (uint32_t k = begin; k < end && c.planar; ++k) {
      const EmitterSite& s = sites[order[k]];
      c.planar = glm::dot(s.N, s0.N) > kCoplanarCos && std::fabs(glm::dot(s.P - s0.P, s0.N)) <= kCoplanarOffset * reach;
    }
    c.planeNormal = s0.N;
  }
  if (c.count > 1) {
    const glm::vec3 extent = hi - lo;
    const int axis = extent.x >= extent.y && extent.x >= extent.z ? 0 : (extent.y >= extent.z ? 1 : 2);
    const uint32_t mid = begin + c.count / 2;
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                     [&](uint32_t a, uint32_t b) { return sites[a].P[axis] < sites[b].P[axis]; });
    buildClusters(sites, order, begin, mid, clusters);
    c.second = buildClusters(sites, order, mid, end, clusters);
  }
  clusters[index] = c;
  return index;
}

// What pixel i's materials reflect of the emitters through their specular lobes, weighted as the
// kernel weights its direct light: by each material's coverage and, for a Fresnel-blended
// material, by what its reflection leaves of the local shading. The diffuse lobe is the albedo's.
glm::vec3 specularBounce(const Setup& setup, const Inputs& in, size_t i, const glm::vec3& P, const glm::vec3& n,
                         const glm::vec3& eye, const std::vector<shading::LightSample>& samples,
                         const std::vector<float>& solidAngles) {
  PixelShading shadings[kMaxRanks];
  bool unknown = false;
  float covered = 0.0f;
  const size_t count = pixelShadings(setup, in, i, shadings, unknown, covered);
  if (count == 0) return glm::vec3(0.0f);
  shading::SurfacePoint sp;
  sp.N = n;
  sp.V = glm::normalize(eye - P);
  sp.Cs = coveredColour(at(in.albedo, i), covered);
  if (!(glm::dot(sp.N, sp.V) > 0.0f)) return glm::vec3(0.0f);  // seen from behind: no lobe faces the eye
  glm::vec3 sum(0.0f);
  for (size_t e = 0; e < count; ++e) {
    const auto [k, coverage] = shadings[e];
    const auto& model = setup.materials[k];
    if (!model || !model->usesLights()) continue;
    sp.T = model->usesTangent() ? shading::fallbackTangent(sp.N) : glm::vec3(1, 0, 0);
    const float keep = k < setup.reflections.size() ? setup.reflections[k].keep(glm::dot(sp.N, sp.V)) : 1.0f;
    sum += keep * coverage * model->specularFromAreas(sp, samples.data(), solidAngles.data(), samples.size());
  }
  return sum;
}

}  // namespace

size_t BounceGeometry::bytes() const {
  return sites.size() * sizeof(EmitterSite) + treeOrder.size() * sizeof(uint32_t) +
         clusters.size() * sizeof(EmitterCluster);
}

BounceGeometry bounceGeometry(const Setup& setup, const Inputs& in, const GroundPlane* ground) {
  constexpr size_t kEmitters = 4096;
  const Camera& camera = setup.camera;
  const CameraFrame f = camera.frame();
  const size_t w = size_t(in.width), h = size_t(in.height);
  // A pixel's film square at unit distance along the axis; its solid angle falls as cos^3 off axis.
  const float pixel = 2.0f * f.halfHeight / float(camera.height);
  size_t surface = 0;
  for (size_t i = 0; i < w * h; ++i) surface += at(in.P, i) != glm::vec3(0.0f);
  const size_t stride = std::max<size_t>(1, size_t(std::ceil(std::sqrt(double(surface) / double(kEmitters)))));
  BounceGeometry g;
  if (ground) g.ground = *ground;
  for (size_t y = stride / 2; y < h; y += stride)
    for (size_t x = stride / 2; x < w; x += stride) {
      const size_t i = y * w + x;
      if (!isSurface(in, i)) continue;
      const glm::vec3 P = at(in.P, i), N = at(in.N, i);
      const glm::vec3 toEye = f.position - P;
      const float d = glm::length(toEye);
      if (!(d > 0.0f)) continue;
      const glm::vec3 n = glm::normalize(N);
      const float cosAxis = std::max(1e-3f, glm::dot(-toEye / d, f.forward));
      const float cosView = std::max(0.05f, std::fabs(glm::dot(n, toEye / d)));
      // The pixel's solid angle, pixel^2 cos^3(axis), at distance d on a surface seen at cosView;
      // times the cell it stands for.
      const float area = pixel * pixel * cosAxis * cosAxis * cosAxis * d * d / cosView * float(stride * stride);
      g.sites.push_back({P, n, area, int64_t(i)});
    }
  g.screenSites = g.sites.size();
  if (ground) addGroundSites(setup, in, *ground, g.sites);
  g.treeOrder.resize(g.sites.size());
  for (uint32_t k = 0; k < g.treeOrder.size(); ++k) g.treeOrder[k] = k;
  if (!g.sites.empty()) {
    g.clusters.reserve(2 * g.sites.size());
    buildClusters(g.sites, g.treeOrder, 0, uint32_t(g.sites.size()), g.clusters);
  }
  return g;
}

namespace {

// What a pixel gathers: the irradiance E its diffuse lobe takes, and light samples with the solid
// angles its specular lobes are widened by.
struct Gather {
  glm::vec3 E{0.0f};
  std::vector<shading::LightSample> samples;
  std::vector<float> solidAngles;
};
enum Terms : unsigned { kDiffuseTerm = 1, kSpecularTerm = 2 };

void gatherEmitter(const EmitterSite& e, const glm::vec3& L, const glm::vec3& P, const glm::vec3& n, unsigned terms,
                   Gather& g) {
  const glm::vec3 d = e.P - P;
  const float r2 = glm::dot(d, d);
  if (!(r2 > 0.0f)) return;
  const float cr = glm::dot(d, n), ce = -glm::dot(d, e.N);
  if (cr <= 0.0f || ce <= 0.0f) return;
  // The emitter's solid angle: its area seen at its cosine over r^2, with r^2 kept above
  // the area: a neighbour's form factor cannot exceed what its own area subtends.
  const float r = std::sqrt(r2);
  const float solidAngle = ce / r * e.area / std::max(r2, e.area);
  if (terms & kDiffuseTerm) g.E += L * (cr / r * solidAngle);
  if (terms & kSpecularTerm) {
    g.samples.push_back({d / r, L * (solidAngle / kPi)});
    g.solidAngles.push_back(solidAngle);
  }
}

// Per evaluation, what each cluster sends: its power-weighted centroid and, per channel, the sum
// of its emitters' L area N, whose dot with a direction is the sum of their cosines toward it.
struct ClusterLight {
  glm::vec3 centroid{0.0f};
  glm::vec3 V[3]{glm::vec3(0.0f), glm::vec3(0.0f), glm::vec3(0.0f)};
  float power = 0.0f;  // sum of (R + G + B) area: 0 for a dark cluster
};
// What the walk reads at every node it visits, two to a cache line: the sphere, whether the node
// sends anything, where its second child is, and a leaf's site. The walk is bound by memory
// latency (perf: the stack's pop after each node's loads), and the geometry and the light read
// from two arrays were two misses a node.
struct WalkNode {
  glm::vec3 centre{0.0f};
  float radius = 0.0f;
  float power = 0.0f;
  uint32_t second = 0;
  uint32_t site = kNoSite;  // a leaf's site; kNoSite for an inner node
  uint32_t planar = 0;      // EmitterCluster::planar
  static constexpr uint32_t kNoSite = 0xffffffffu;
};
static_assert(sizeof(WalkNode) == 32, "two walk nodes to a cache line");
struct TreeLights {
  std::vector<WalkNode> walk;
  std::vector<ClusterLight> light;
};

TreeLights clusterLights(const BounceGeometry& g, const std::vector<glm::vec3>& L) {
  TreeLights t;
  t.walk.resize(g.clusters.size());
  t.light.resize(g.clusters.size());
  // Children follow their parent, so from the last node back every child is done before its parent.
  for (size_t k = g.clusters.size(); k-- > 0;) {
    const EmitterCluster& c = g.clusters[k];
    ClusterLight& out = t.light[k];
    WalkNode& w = t.walk[k];
    w.centre = c.centre;
    w.radius = c.radius;
    w.second = c.second;
    w.planar = c.planar && c.count > 1;
    if (c.count == 1) {
      const uint32_t s = g.treeOrder[c.first];
      const EmitterSite& e = g.sites[s];
      out.power = (L[s].r + L[s].g + L[s].b) * e.area;
      out.centroid = e.P;
      for (int ch = 0; ch < 3; ++ch) out.V[ch] = L[s][ch] * e.area * e.N;
      w.site = s;
    } else {
      const ClusterLight& a = t.light[k + 1];
      const ClusterLight& b = t.light[c.second];
      out.power = a.power + b.power;
      out.centroid = out.power > 0.0f ? (a.power * a.centroid + b.power * b.centroid) / out.power : c.centre;
      for (int ch = 0; ch < 3; ++ch) out.V[ch] = a.V[ch] + b.V[ch];
    }
    w.power = out.power;
  }
  return t;
}

// Where a pixel's specular lobes point, for the tree to resolve the emitters near it: the mirror
// direction and the narrowest lobe's width (Model::specularLobeWidth).
struct Lobe {
  Lobe(const glm::vec3& mirror_, float width_, float narrowFraction, float tail_)
      : mirror(mirror_), width(width_), cosWidth(std::cos(width_)), sinWidth(std::sin(width_)),
        narrowest(narrowFraction * width_), tail(tail_), cosTail(std::cos(tail_)), sinTail(std::sin(tail_)) {}
  glm::vec3 mirror;
  float width, cosWidth, sinWidth;
  float narrowest;  // the sine of a cluster narrow enough to stand for its emitters in the lobe
  float tail, cosTail, sinTail;  // where the lobe's tail begins (kTailShare), off the mirror direction
};

// Walks the tree for one receiver. A cluster is taken as one emitter for the diffuse term where its
// sphere subtends less than `cut`; for the specular term also only where it is narrower than the
// lobe or lies wholly outside it (more than the lobe's width off the mirror direction), so the
// emitters a sharp lobe reflects are resolved down to each one and the rest are not.
// How much narrower than the lobe a cluster must be to stand for its emitters as one widened
// source: widening copies a source's light into the lobe well only where the source is a fraction
// of the lobe. Measured on a copper ball over a lit floor (RelightBounce.TheTreesCut...), the
// glossy bounce's error at a cut of 0.2: 0.22 of its RMS at a half, 0.069 at a quarter, 0.030 at
// an eighth (1.3 times the clusters of a half), 0.024 at a sixteenth (1.9 times).
constexpr float kNarrowFraction = 0.125f;
// That error goes as the square of the fraction, and it is an error in the specular light alone:
// a lobe that carries a share s of what the pixel sends (Model::specularShare) keeps the pixel's
// error of a metal's lobe at an eighth with a fraction of an eighth over sqrt(s), up to a half,
// where the widened source stops standing for the cluster (0.22 of the lobe's light).
float narrowFraction(float share) {
  return std::clamp(kNarrowFraction / std::sqrt(std::max(share, 1e-6f)), kNarrowFraction, 0.5f);
}
// The share of a lobe's light its tail may carry (Model::specularTailAngle): a cluster wholly in the
// tail is one point at its centroid for the specular term, however wide, where the cut would open
// it for the diffuse term's sake. A sharp lobe, which gathers for itself on a curved surface, then
// walks the tree near its mirror direction alone: roughness 0.08's tail starts 0.13 rad off it,
// 0.15's 0.44, 0.3's 1.5. The point may misplace that share, an error of at most about 1 % of what
// the lobe reflects, in the specular light alone.
constexpr float kTailShare = 0.01f;

void gatherTree(const BounceGeometry& g, const TreeLights& tree, const std::vector<glm::vec3>& L,
                const glm::vec3& P, const glm::vec3& n, unsigned terms, const Lobe& lobe, float cut,
                std::vector<std::pair<uint32_t, unsigned>>& stack, Gather& out, size_t& taken) {
  stack.clear();
  stack.push_back({0, terms});
  while (!stack.empty()) {
    auto [k, want] = stack.back();
    stack.pop_back();
    const WalkNode& c = tree.walk[k];
    if (!(c.power > 0.0f)) continue;  // dark: sends nothing
    const glm::vec3 toCentre = c.centre - P;
    // Wholly below the receiver's horizon: none of it reaches the surface.
    if (glm::dot(toCentre, n) < -c.radius) continue;
    // On the plane of a planar cluster, facing as it does: every emitter of it is edge on.
    if (c.planar) {
      const glm::vec3& pn = g.clusters[k].planeNormal;
      if (glm::dot(pn, n) > kCoplanarCos && std::fabs(glm::dot(toCentre, pn)) <= kCoplanarOffset * 2.0f * c.radius)
        continue;
    }
    ++taken;
    if (c.site != WalkNode::kNoSite) {
      gatherEmitter(g.sites[c.site], L[c.site], P, n, want, out);
      continue;
    }
    const float distance = glm::length(toCentre);
    const float sine = c.radius / distance;  // of the sphere's angular radius
    unsigned take = 0;
    bool narrow = false;  // narrower than the lobe: a source the lobe is widened by
    if (sine < cut) {
      take = want & kDiffuseTerm;
      if (want & kSpecularTerm) {
        narrow = sine < lobe.narrowest;
        // Off the mirror direction by more than the sphere's radius and the lobe's width: in the
        // lobe's tail, where it is a point at its centroid (a source widens a lobe only where the
        // peak falls inside it; a wide cluster in the tail would widen the tail onto itself).
        // As cosines: cos(off) < cos(asin(sine) + width), without a trigonometric call per node.
        const float cosOff = glm::dot(toCentre, lobe.mirror) / distance;
        const float cosReach = std::sqrt(std::max(0.0f, 1.0f - sine * sine)) * lobe.cosWidth - sine * lobe.sinWidth;
        if (narrow || (sine < 1.0f && cosOff < cosReach)) take |= kSpecularTerm;
      }
    } else if ((want & kSpecularTerm) && sine < lobe.narrowest) {
      narrow = true;
      take = kSpecularTerm;
    } else if ((want & kSpecularTerm) && sine < 1.0f && lobe.tail < kPi) {
      // Wholly in the tail: off by more than the sphere's radius and the tail's start, as cosines,
      // where the two angles sum to under pi (past a right angle, asin(sine) < pi - tail).
      const float cosRadius = std::sqrt(std::max(0.0f, 1.0f - sine * sine));
      const float cosOff = glm::dot(toCentre, lobe.mirror) / distance;
      if ((lobe.tail <= 0.5f * kPi || sine < lobe.sinTail) && cosOff < cosRadius * lobe.cosTail - sine * lobe.sinTail)
        take = kSpecularTerm;
    }
    if (take) {
      const ClusterLight& cl = tree.light[k];
      const glm::vec3 d = cl.centroid - P;
      const float r2 = glm::dot(d, d);
      if (r2 > 0.0f) {
        const float r = std::sqrt(r2);
        const glm::vec3 dir = d / r;
        const float cr = glm::dot(dir, n);
        if (cr > 0.0f) {
          // Sum of L area cos(emitter) / r^2 per channel, each emitter's cosine toward the centroid's
          // direction, clamped as a single emitter's is.
          const glm::vec3 sent(std::max(0.0f, -glm::dot(dir, cl.V[0])), std::max(0.0f, -glm::dot(dir, cl.V[1])),
                               std::max(0.0f, -glm::dot(dir, cl.V[2])));
          const glm::vec3 radiantSolidAngle = sent / r2;  // L times solid angle, per channel
          if (take & kDiffuseTerm) out.E += radiantSolidAngle * cr;
          if (take & kSpecularTerm) {
            // The cluster's emitters' solid angle, each seen at its cosine: the lobe is widened by it,
            // as by one source that size.
            const float solidAngle = narrow ? std::max(0.0f, -glm::dot(dir, g.clusters[k].areaNormal)) / r2 : 0.0f;
            out.samples.push_back({dir, radiantSolidAngle / kPi});
            out.solidAngles.push_back(std::min(solidAngle, 2.0f * kPi));
          }
        }
      }
    }
    want &= ~take;
    if (want) {
      stack.push_back({c.second, want});
      stack.push_back({k + 1, want});
    }
  }
}

// A pixel's materials as the bounce shares them: the one material covering all of it (-1 for an
// edge or a blend) and its narrowest specular lobe.
struct PixelMaterial {
  int sole = -1;
  float lobeWidth = 1.5707963f;
  float share = 0.0f;  // the largest specularShare of its materials, seen from the eye
  float tail = kPi;    // the widest of its lobes' tails (Model::specularTailAngle of kTailShare)
};
// Each material's lobe's tail (Model::specularTailAngle of kTailShare), once an evaluation rather
// than once a pixel: it is the material's alone.
std::vector<float> materialTails(const Setup& setup) {
  std::vector<float> tails;
  for (const auto& model : setup.materials) tails.push_back(model ? model->specularTailAngle(kTailShare) : kPi);
  return tails;
}
PixelMaterial pixelMaterial(const Setup& setup, const std::vector<float>& tails, const Inputs& in, size_t i,
                            const glm::vec3& eye) {
  PixelShading shadings[kMaxRanks];
  bool unknown = false;
  float covered = 0.0f;
  const size_t count = pixelShadings(setup, in, i, shadings, unknown, covered);
  PixelMaterial m;
  m.tail = 0.0f;
  shading::SurfacePoint sp;
  sp.N = glm::normalize(at(in.N, i));
  sp.V = glm::normalize(eye - at(in.P, i));
  sp.Cs = coveredColour(at(in.albedo, i), covered);
  for (size_t e = 0; e < count; ++e)
    if (const auto& model = setup.materials[shadings[e].material]; model && model->usesLights()) {
      m.lobeWidth = std::min(m.lobeWidth, model->specularLobeWidth());
      m.share = std::max(m.share, model->specularShare(sp));
      m.tail = std::max(m.tail, tails[shadings[e].material]);
    }
  if (count == 0) {
    m.share = 1.0f;
    m.tail = kPi;
  }
  if (count == 1 && !unknown && shadings[0].coverage > 0.999f) m.sole = int(shadings[0].material);
  return m;
}
// The cosine within which two pixels' normals must lie for one to take the other's specular
// gather: a quarter of the lobe's width, further for a dim lobe (narrowFraction), at most the
// diffuse's 25 degrees.
float specularSharingCos(const PixelMaterial& m) {
  return std::cos(std::min(0.436f, 2.0f * narrowFraction(m.share) * m.lobeWidth));
}

}  // namespace

BounceCounts addScreenSpaceBounce(const Setup& setup, const Inputs& in, const BounceGeometry& geometry,
                                  const Planes3& radiance, const OutPlanes3& out, bool specular, float cut,
                                  int threads, int factor, float agreement) {
  const CameraFrame frame = setup.camera.frame();
  const glm::vec3 eye = frame.position;
  const size_t w = size_t(in.width), h = size_t(in.height);
  // What each site sends under these lights: the pixel's radiance, or the lit ground.
  std::vector<glm::vec3> L(geometry.sites.size(), glm::vec3(0.0f));
  BounceCounts counts;
  for (size_t s = 0; s < geometry.sites.size(); ++s) {
    const EmitterSite& site = geometry.sites[s];
    if (site.pixel >= 0) {
      const glm::vec3 l = at(radiance, size_t(site.pixel));
      L[s] = usable(l) ? l : glm::vec3(0.0f);
      counts.emitters += L[s] != glm::vec3(0.0f);
    } else {
      L[s] = groundRadiance(setup, *geometry.ground, site);
      counts.groundEmitters += L[s] != glm::vec3(0.0f);
    }
  }
  if (counts.emitters + counts.groundEmitters == 0) return counts;
  // Every emitter for every pixel: the sites in their own order, dark ones left out, as before the tree.
  std::vector<uint32_t> lit;
  for (uint32_t s = 0; s < L.size(); ++s)
    if (L[s] != glm::vec3(0.0f)) lit.push_back(s);
  const TreeLights lights = cut > 0.0f ? clusterLights(geometry, L) : TreeLights();
  const std::vector<float> tails = materialTails(setup);
  std::atomic<size_t> taken{0}, receivers{0}, alone{0};

  struct Scratch {
    Gather g;
    std::vector<std::pair<uint32_t, unsigned>> stack;
    size_t taken = 0, receivers = 0, alone = 0;
  };
  // The terms a pixel gathers: the diffuse where it has an albedo, the specular where asked.
  auto termsOf = [&](size_t i) -> unsigned {
    const glm::vec3 albedo = at(in.albedo, i);
    if (!isSurface(in, i) || !usable(albedo)) return 0;
    return (albedo != glm::vec3(0.0f) ? kDiffuseTerm : 0u) | (specular ? kSpecularTerm : 0u);
  };
  // One pixel's gather of `terms`: E (times albedo / pi: its diffuse light) and S, what its
  // specular lobes reflect.
  auto gatherPixel = [&](size_t i, unsigned terms, const PixelMaterial& material, Scratch& t, glm::vec3& E,
                         glm::vec3& S) {
    const glm::vec3 P = at(in.P, i);
    const glm::vec3 n = glm::normalize(at(in.N, i));
    Gather& g = t.g;
    g.E = glm::vec3(0.0f);
    g.samples.clear();
    g.solidAngles.clear();
    ++t.receivers;
    if (cut > 0.0f) {
      const glm::vec3 V = glm::normalize(eye - P);
      const Lobe lobe{glm::reflect(-V, n), material.lobeWidth, narrowFraction(material.share), material.tail};
      gatherTree(geometry, lights, L, P, n, terms, lobe, cut, t.stack, g, t.taken);
    } else {
      for (uint32_t s : lit) gatherEmitter(geometry.sites[s], L[s], P, n, terms, g);
      t.taken += lit.size();
    }
    if (terms & kDiffuseTerm) E = g.E;
    if (terms & kSpecularTerm)
      S = g.samples.empty() ? glm::vec3(0.0f) : specularBounce(setup, in, i, P, n, eye, g.samples, g.solidAngles);
  };
  auto finish = [&](Scratch& t) {
    taken += t.taken;
    receivers += t.receivers;
    alone += t.alone;
  };
  auto add = [&](size_t i, const glm::vec3& E, const glm::vec3& S) {
    const glm::vec3 sum = at(in.albedo, i) / kPi * E + S;
    for (int c = 0; c < 3; ++c) out[c][i] += sum[c];
  };
  tbb::task_arena arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency());

  if (factor <= 1) {
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, h, 2), [&](const tbb::blocked_range<size_t>& rows) {
        Scratch t;
        if (specular && cut == 0.0f) {
          t.g.samples.reserve(lit.size());
          t.g.solidAngles.reserve(lit.size());
        }
        for (size_t y = rows.begin(); y < rows.end(); ++y)
          for (size_t x = 0; x < w; ++x) {
            const size_t i = y * w + x;
            const unsigned terms = termsOf(i);
            if (!terms) continue;
            glm::vec3 E(0.0f), S(0.0f);
            gatherPixel(i, terms, cut > 0.0f && specular ? pixelMaterial(setup, tails, in, i, eye) : PixelMaterial{}, t,
                        E, S);
            add(i, E, S);
          }
        finish(t);
      });
    });
  } else {
    // Gathered at one pixel of every factor x factor block (its centre); each pixel then takes the
    // gathers of the four blocks round it, bilinearly, from those on its own surface: a normal
    // within 25 degrees and its position within 2 % of its distance of the sample's tangent plane.
    // The irradiance is shared, not the light: each pixel multiplies it by its own albedo. The
    // specular light is shared only between pixels of one material whose normals differ by under a
    // quarter of the lobe's width, so the reflection moves by less than half of it: a sharp lobe on
    // a curved surface gathers for itself. A dim lobe (a dielectric's) is shared as much further as
    // the tree resolves it less finely (narrowFraction), for the same error in the pixel. A pixel
    // no neighbour shares a term with (a thin object, an edge, a blend of materials) gathers that
    // term for itself.
    const size_t cw = (w + size_t(factor) - 1) / size_t(factor), ch = (h + size_t(factor) - 1) / size_t(factor);
    struct Sample {
      glm::vec3 E{0.0f}, S{0.0f}, P{0.0f}, n{0.0f};
      PixelMaterial material;
      unsigned terms = 0;
    };
    std::vector<Sample> coarse(cw * ch);
    const size_t half = size_t(factor) / 2;
    // The blocks' gathers in two rounds: first every other block in both directions, then the
    // blocks between, each of whose terms is taken from the gathers round it, two blocks apart,
    // where those are on its surface (as a pixel takes a block's, below) and the light the term
    // sends from them differs by no more than `agreement` of the whole bounce they send (its
    // diffuse light by this block's albedo, and its specular), and gathered where not. A floor's or
    // a wall's bounce, which varies slowly, is then gathered at a quarter of its blocks, and an
    // object's edge, a contact or a highlight at all of them (docs/relight.md, "The bounce at a
    // reduced resolution").
    std::atomic<size_t> interpolated{0};
    auto block = [&](size_t bx, size_t by, Scratch& t, bool fromRound) {
      const size_t x = std::min(bx * size_t(factor) + half, w - 1), y = std::min(by * size_t(factor) + half, h - 1);
      const size_t i = y * w + x;
      Sample& q = coarse[by * cw + bx];
      q.terms = termsOf(i);
      if (!q.terms) return;
      if (specular) q.material = pixelMaterial(setup, tails, in, i, eye);
      q.P = at(in.P, i);
      q.n = glm::normalize(at(in.N, i));
      unsigned own = q.terms;
      if (fromRound) {
        const size_t bx0 = bx & ~size_t(1), by0 = by & ~size_t(1);
        const float tolerance = sameSurfaceTolerance(q.P, eye);
        const float cosSpecular = specularSharingCos(q.material);
        const glm::vec3 albedo = at(in.albedo, i) / kPi;
        glm::vec3 E(0.0f), S(0.0f);
        float lowE = std::numeric_limits<float>::infinity(), highE = 0.0f, lowS = lowE, highS = 0.0f, total = 0.0f;
        unsigned shared = q.terms & (q.material.sole < 0 ? unsigned(kDiffuseTerm) : ~0u);
        int around = 0;
        for (size_t cy = by0; cy <= (by == by0 ? by0 : by0 + 2); cy += 2)
          for (size_t cx = bx0; cx <= (bx == bx0 ? bx0 : bx0 + 2); cx += 2) {
            if (cx >= cw || cy >= ch) {
              shared = 0;  // at the frame's edge: nothing to take from beyond it
              continue;
            }
            const Sample& r = coarse[cy * cw + cx];
            const bool onSurface = r.terms && onSameSurface(q.P, q.n, r.P, r.n, tolerance);
            if (!onSurface || !(r.terms & kDiffuseTerm)) shared &= ~unsigned(kDiffuseTerm);
            if (!onSurface || !(r.terms & kSpecularTerm) || r.material.sole != q.material.sole ||
                glm::dot(r.n, q.n) < cosSpecular)
              shared &= ~unsigned(kSpecularTerm);
            const float e = glm::dot(albedo, r.E), s = r.S.x + r.S.y + r.S.z;
            total += e + s;
            lowE = std::min(lowE, e), highE = std::max(highE, e), lowS = std::min(lowS, s), highS = std::max(highS, s);
            E += r.E;
            S += r.S;
            ++around;
          }
        if (around > 0) {
          E /= float(around);
          S /= float(around);
          total /= float(around);
          const auto agree = [&](float low, float high) { return high - low <= agreement * total; };
          if ((shared & kDiffuseTerm) && agree(lowE, highE)) {
            q.E = E;
            own &= ~unsigned(kDiffuseTerm);
          }
          if ((shared & kSpecularTerm) && agree(lowS, highS)) {
            q.S = S;
            own &= ~unsigned(kSpecularTerm);
          }
          if (own != q.terms) interpolated.fetch_add(1, std::memory_order_relaxed);
        }
      }
      if (own) {
        glm::vec3 E(0.0f), S(0.0f);
        gatherPixel(i, own, q.material, t, E, S);
        if (own & kDiffuseTerm) q.E = E;
        if (own & kSpecularTerm) q.S = S;
      }
      if (q.material.sole < 0) q.terms &= ~unsigned(kSpecularTerm);  // its light is a blend's
    };
    for (const bool between : {false, true})
      arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, ch), [&](const tbb::blocked_range<size_t>& rows) {
          Scratch t;
          for (size_t by = rows.begin(); by < rows.end(); ++by)
            for (size_t bx = 0; bx < cw; ++bx)
              if (((bx | by) & 1) == size_t(between)) block(bx, by, t, between);
          finish(t);
        });
      });
    counts.interpolated = interpolated.load();
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, h, 2), [&](const tbb::blocked_range<size_t>& rows) {
        Scratch t;
        for (size_t y = rows.begin(); y < rows.end(); ++y)
          for (size_t x = 0; x < w; ++x) {
            const size_t i = y * w + x;
            const unsigned terms = termsOf(i);
            if (!terms) continue;
            const glm::vec3 P = at(in.P, i);
            const glm::vec3 n = glm::normalize(at(in.N, i));
            const float tolerance = sameSurfaceTolerance(P, eye);
            const PixelMaterial material = specular ? pixelMaterial(setup, tails, in, i, eye) : PixelMaterial{};
            const float cosSpecular = specularSharingCos(material);
            // The blocks round the pixel: its position in block centres' coordinates.
            const float fx = (float(x) - float(half)) / float(factor), fy = (float(y) - float(half)) / float(factor);
            const float x0f = std::floor(fx), y0f = std::floor(fy);
            const float tx = fx - x0f, ty = fy - y0f;
            glm::vec3 E(0.0f), S(0.0f);
            float weightE = 0.0f, weightS = 0.0f;
            for (int dy = 0; dy < 2; ++dy)
              for (int dx = 0; dx < 2; ++dx) {
                const long bx = long(x0f) + dx, by = long(y0f) + dy;
                if (bx < 0 || by < 0 || bx >= long(cw) || by >= long(ch)) continue;
                const Sample& q = coarse[size_t(by) * cw + size_t(bx)];
                if (!q.terms || !onSameSurface(P, n, q.P, q.n, tolerance)) continue;
                const float cosine = glm::dot(q.n, n);
                // A little weight for the far side too, so a sample exactly between counts.
                const float wgt = (dx ? tx : 1.0f - tx) * (dy ? ty : 1.0f - ty) + 1e-4f;
                if (terms & q.terms & kDiffuseTerm) {
                  E += wgt * q.E;
                  weightE += wgt;
                }
                if ((terms & q.terms & kSpecularTerm) && material.sole == q.material.sole && cosine >= cosSpecular) {
                  S += wgt * q.S;
                  weightS += wgt;
                }
              }
            unsigned own = terms;
            if (weightE > 0.0f) {
              E /= weightE;
              own &= ~unsigned(kDiffuseTerm);
            }
            if (weightS > 0.0f) {
              S /= weightS;
              own &= ~unsigned(kSpecularTerm);
            }
            if (own) {
              gatherPixel(i, own, material, t, E, S);
              ++t.alone;
            }
            add(i, E, S);
          }
        finish(t);
      });
    });
  }
  counts.clusters = double(taken.load());
  counts.receivers = receivers.load();
  counts.gatheredAlone = alone.load();
  return counts;
}

BounceCounts addScreenSpaceBounce(const Setup& setup, const Inputs& in, const Planes3& radiance, const OutPlanes3& out,
                                  const GroundPlane* ground, bool specular, int threads) {
  return addScreenSpaceBounce(setup, in, bounceGeometry(setup, in, ground), radiance, out, specular, 0.0f, threads, 1);
}

}  // namespace prism::relight
