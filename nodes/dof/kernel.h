#pragma once
// The bokeh's shape (a disc or a regular polygon) and the kernel a circle of confusion of one
// radius makes of it, as exact per-row areas (docs/dof.md, layered step 4).
#include <vector>

namespace prism::nodes::dof {

// The bokeh as a gauge: shape(o) <= radius is inside. A disc's gauge is |o|; a regular polygon
// inscribed in the circle has max_k (o . n_k) / cos(pi / blades) over its edge normals n_k.
// Offsets are in image pixels (y down); the polygon is oriented on screen (y up).
struct Bokeh {
  int blades = 0;
  std::vector<float> nx, ny;  // edge normals, screen orientation
  float apothem = 1;          // cos(pi / blades)
  Bokeh(int blades, float rotationDeg);
  bool isDisc() const { return blades < 3; }
  float gauge(float dx, float dy) const;
  // The chord of the shape of radius r at image row offset oy: [lo, hi] in x; false if empty.
  bool chord(float r, float oy, float& lo, float& hi) const;
};

// One row of a kernel of constant radius: the source row at `oy` rows above the output row
// contributes the integral of that row over [x + offL, x + offR] (pixel i spans [i, i+1)).
// The span's length is the shape's exact area within the row's strip, so the kernel integrates
// to the shape's area and its rim is antialiased.
struct SpanRow {
  int oy;
  int il, ir;    // floor of the offsets
  float fl, fr;  // their fractions
};

struct Kernel {
  std::vector<SpanRow> rows;
  int reach = 0;  // max |offset| in x or y, in pixels
  double area = 0;
};

Kernel makeKernel(const Bokeh& bokeh, float r);

}  // namespace prism::nodes::dof
