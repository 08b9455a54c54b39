#pragma once
// The demand analysis: from the passes asked for, the layers to write and the least work that
// computes them (models? which lights? shadow rays? secondary rays? only primary rays?).
#include "renderer/integrator.h"
#include "renderer/passes.h"
#include "renderer/scene.h"

#include <string>
#include <vector>

namespace prism::renderer {

struct Plan {
  std::vector<Layer> layers;  // the layers to write, in file order
  bool shade = false;         // call the models at all
  bool albedo = false;        // look up the surface colour
  bool background = false;    // add the background colour of samples that miss
  bool lightGroups = false;   // keep the first hit's per-light sums
  bool motion = false;        // each first hit's motion to the next and previous frames
  HitDemand firstHit;         // what the camera rays' first hits evaluate
  // Bounces below the first hit follow the scene's settings whatever passes are asked for, so a
  // pass does not depend on which other passes a render computes.
  Budget firstHitBudget{0, 0};
};

// `requested`: layer names, empty for every layer. Throws prism::Error for an unknown name,
// listing the valid ones.
Plan makePlan(const Scene& scene, const std::vector<std::string>& requested);

}  // namespace prism::renderer
