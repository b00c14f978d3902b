// The CPU reference integrator: the DESIGN.md radiance integral computed directly in double
// precision, by eye-ray marching with a shadow ray toward the light at every step end. It is the
// ground truth the GPU slicer is tested and benchmarked against; it is slow on purpose.
#pragma once

#include <functional>

#include "penumbra/diffusion/diffusion.h"
#include "penumbra/image/frame.h"
#include "penumbra/scene/frame_setup.h"

namespace penumbra::reference {

struct Options {
  // Longest step along eye and shadow rays, as a fraction of the smallest voxel side; steps
  // also shrink to at most step_voxels nepers of optical depth each (0.25 at the default), and
  // each is integrated in closed form for its extinction (exact in constant media, the opaque
  // limit included), its optical depth and colour by Simpson's rule. The error
  // of sampling a varying medium falls as step^2; 0.25 converges to ~1e-4 relative on the
  // builtin volumes.
  double step_voxels = 0.25;
  // Render only pixels with (x % stride == 0 && y % stride == 0); others are left 0. Lets
  // benchmarks compare full-size frames on a sparse pixel grid at 1/stride^2 the cost.
  int pixel_stride = 1;
  // Worker threads; 0 = hardware concurrency.
  int threads = 0;
  // Multiple scattering (issue 18): each light's diffuse field (penumbra/diffusion) solved
  // with these options and its source added along the eye rays in place of the ambient term,
  // as the slicer adds it. std::invalid_argument where diffusion::unsupported says why not.
  bool multiple_scattering = false;
  diffusion::Options diffusion;
};

// Trilinear sample with clamp-to-edge at a normalized texture coordinate (DESIGN.md: the box
// spans the outer voxel faces).
double sample_trilinear(const formats::Volume& volume, glm::dvec3 texture_coordinate);

// Radiance and alpha of one eye ray (premultiplied RGBA, background included).
// Phase model mie reads setup.phase_table per channel (frame_setup.h: the same warp, linear
// interpolation and HG blend as the GPU, in double; the GPU's filter weights are quantised,
// typically to 8 bits, which this does not model). trace_pixel and render throw
// std::invalid_argument for model mie without a table and for a volume whose values do not
// match its dims; every other FrameSetup is rendered without NaN or Inf.
glm::dvec4 trace_pixel(const scene::FrameSetup& setup, const formats::Volume& volume, int px,
                       int py, const Options& options);

image::Frame render(const scene::FrameSetup& setup, const formats::Volume& volume,
                    const Options& options = {});

}  // namespace penumbra::reference
