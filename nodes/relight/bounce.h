#pragma once
// One bounce of the new lights, gathered in screen space: every visible surface lit by them is an
// emitter for every other (docs/relight.md, "Indirect light"). An approximation of
// what a light group holds beyond its direct light: it sees only what the camera sees, and
// nothing occludes a bounce; a ground plane can stand in for the floor beyond the frame.
#include "nodes/relight.h"

#include <glm/vec3.hpp>

#include <cstdint>
#include <optional>
#include <vector>

namespace prism::relight {

// The floor the frame does not show, standing in as emitters: a plane fitted to the visible
// pixels, where most of them lie, continued beyond the frame's edges and behind the objects on it.
struct GroundPlane {
  glm::vec3 point{0.0f}, normal{0.0f};  // normal toward the camera's side
  glm::vec3 albedo{0.0f};               // the median albedo of the pixels on it
  size_t pixels = 0;                    // visible pixels on the plane
};

// The plane most surface pixels lie on (normals within 5 degrees, offsets within 1 % of each
// pixel's distance from the camera), if at least a tenth of them do; else nothing.
std::optional<GroundPlane> fitGroundPlane(const Inputs& in, const glm::vec3& cameraPosition);

struct BounceCounts {
  size_t emitters = 0;        // visible pixels, each standing for its cell, lit by the new lights
  size_t groundEmitters = 0;  // patches of the ground plane that the frame does not show, lit
  double clusters = 0;        // clusters and emitters a receiver took, summed over receivers (cut > 0)
  size_t receivers = 0;       // pixels that gathered
  size_t gatheredAlone = 0;   // with a factor above 1, pixels no block's gather was shared with
  size_t interpolated = 0;    // with a factor above 1, blocks' terms taken from the gathers two blocks apart
};

// Where the bounce's emitters are and how they cluster: everything of the bounce that its lights
// do not change, so an op keeps it across evaluations (graph::KeptState) while lights are dragged.
struct EmitterSite {
  glm::vec3 P{0.0f}, N{0.0f};
  float area = 0.0f;
  int64_t pixel = -1;  // the screen pixel whose radiance it sends; -1: a ground patch
};
// A node of the emitters' tree, over sites [first, first + count) in tree order: its bounding
// sphere, and its second child (the first is the next node; a leaf holds one site).
struct EmitterCluster {
  glm::vec3 centre{0.0f};
  float radius = 0.0f;
  glm::vec3 areaNormal{0.0f};  // sum of its sites' area times normal: its solid angle seen from afar
  // Every site on one plane facing one way (a floor's, a wall's): a receiver on that plane facing
  // the same way sees all of them edge on, and takes nothing from the cluster.
  bool planar = false;
  glm::vec3 planeNormal{0.0f};
  uint32_t first = 0, count = 0, second = 0;
};
struct BounceGeometry {
  std::optional<GroundPlane> ground;     // whose albedo the ground's patches send
  std::vector<EmitterSite> sites;        // the screen's in scan order, then the ground's patches
  std::vector<uint32_t> treeOrder;       // the sites' indices as the tree's leaves hold them
  std::vector<EmitterCluster> clusters;  // depth first: a node's descendants follow it
  size_t screenSites = 0;
  size_t bytes() const;
};

// The bounce's emitters over `in`: surface pixels on a grid of at most about 4096 of them, each
// standing for its cell, and, with `ground`, patches of that plane on rings of 128 round what stands
// on it, each ring wider than the last by its patches' width, out to 16 times that's size, where the
// frame does not show them (outside it or behind a nearer surface); and the tree over them all.
BounceGeometry bounceGeometry(const Setup& setup, const Inputs& in, const GroundPlane* ground);

// Adds to `out` (R G B planes over the inputs' grid) the light that `radiance` (the new lights'
// diffuse pass: each pixel's outgoing radiance, coverage-weighted) sends to each pixel's surface
// and that surface reflects diffusely: albedo / pi * sum over emitters of
// L cos(receiver) cos(emitter) area / max(r^2, area). Ground patches are each lit by the setup's
// lights as a Lambert surface of the plane's albedo, unshadowed, since nothing on screen says what
// shadows it. With `specular`, each pixel's materials also reflect the emitters through their
// specular lobes (Model::specularFromAreas, each emitter a small area light): the glossy indirect
// light, a metal's only one.
//
// `cut` 0 sums every emitter for every pixel. Above 0 a pixel takes a cluster of the tree as one
// emitter wherever the cluster's bounding sphere subtends less than `cut` (its radius over its
// distance, in radians): its power at its power-weighted centroid, its emitters' cosines summed as
// one vector per channel, and, for the specular lobe, a source as wide as the sphere. The cost per
// pixel then grows with the logarithm of the emitters; the error with the cut (docs/relight.md,
// "The emitters' tree").
//
// `factor` above 1 gathers at one pixel of every factor x factor block and shares it with the
// pixels round it on the same surface, edge-aware (docs/relight.md, "The bounce at a reduced
// resolution"); pixels it cannot share with gather for themselves. Every other block gathers; a
// block between takes a term from those round it where their light differs by at most `agreement`
// of the bounce they send (0: only where it is the same), and gathers it where not.
constexpr float kBounceAgreement = 0.1f;
BounceCounts addScreenSpaceBounce(const Setup& setup, const Inputs& in, const BounceGeometry& geometry,
                                  const Planes3& radiance, const OutPlanes3& out, bool specular, float cut,
                                  int threads, int factor, float agreement = kBounceAgreement);
// The same, every emitter for every pixel, its geometry made here.
BounceCounts addScreenSpaceBounce(const Setup& setup, const Inputs& in, const Planes3& radiance, const OutPlanes3& out,
                                  const GroundPlane* ground, bool specular, int threads);

}  // namespace prism::relight
