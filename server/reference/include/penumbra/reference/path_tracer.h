// The Monte Carlo ground truth for multiple scattering (issue 18): the radiative transfer
// equation of DESIGN.md's medium solved by path tracing, in double precision.
//
// The medium is the one both renderers see (reference.h): extinction sigma(x) from the
// opacity, per channel extinction[c] sigma(x), and the scattering albedo c(x) (the transfer
// function's colour times its albedo, protocol::TfPoint::albedo), with the scene's phase
// function p (HG, table, Mie, their blend; in the scene's normalization). Radiance toward the
// eye obeys
//
//   L(x, w) = integral T(t) sigma(x_t) [ c(x_t) ( sum_lights E T_light p(w, l)
//             + integral p(w, w') L(x_t, w') dw' ) + ambient c(x_t) [primary ray only] ] dt
//             + T(end) (background on the primary ray, PathOptions::environment after)
//
// whose first term alone (one bounce) is DESIGN.md's single-scattering integral: the same
// frame reference::render computes, which the tests hold it to within its noise. DESIGN.md's
// ambient term stands in for the light that multiple scattering brings; it is taken once, at
// the eye ray's scattering point, as in the single-scattering model. With phase normalization
// "renormalized" (maximum 1) each bounce is weighted by that phase function too: a solution of
// the same equation, not an energy-conserving one; "normalized" is the physical medium.
//
// Method: spectral tracking through a majorant grid (free-flight sampling with null collisions,
// Kutz et al. 2017, "Spectral and decomposition tracking", whose real-collision probability
// follows the path's channel weights: delta tracking for a grey medium), next-event estimation
// toward every light with ratio tracking for its transmittance (Novak et al. 2014), phase
// sampling (HG analytically, tables by their tabulated distribution, blends by a one-sample
// mixture), Russian roulette after a few bounces. Unbiased; deterministic for a seed (each
// pixel its own stream, whatever the thread count).
#pragma once

#include <cstdint>
#include <vector>

#include "penumbra/image/frame.h"
#include "penumbra/scene/frame_setup.h"

namespace penumbra::reference {

struct PathOptions {
  int samples = 256;  // paths per pixel
  // Scattering events that see the lights per path: 1 is single scattering; 0: no limit (paths
  // end by escaping, or by Russian roulette after roulette_after bounces).
  int max_bounces = 0;
  int roulette_after = 4;
  std::uint64_t seed = 1;
  int pixel_stride = 1;  // as reference::Options::pixel_stride
  int threads = 0;       // 0: hardware concurrency
  // Radiance arriving from outside the volume along a path that has scattered (DESIGN.md has
  // none: 0). The white-furnace test's source: with albedo 1, a normalized phase function and
  // a background of the same radiance every pixel is this radiance, whatever the medium.
  glm::dvec3 environment{0.0};
  // The majorant grid's cells, in voxels per side: the extinction's maximum over each bounds
  // the free-flight sampling there.
  int majorant_cell_voxels = 4;
  // A path is cut after this many tentative collisions (counted in PathStats::truncated): a
  // cell that holds both opaque and empty parts makes every step tiny.
  std::uint64_t max_collisions_per_path = std::uint64_t(1) << 22;
};

struct PathStats {
  std::uint64_t paths = 0;
  std::uint64_t scatterings = 0;  // real collisions
  std::uint64_t collisions = 0;   // tentative collisions (null ones included)
  std::uint64_t truncated = 0;    // paths cut at max_collisions_per_path
  // Tentative collisions where the extinction exceeded the majorant (a bias; 0 unless the
  // majorant grid is wrong: the tests hold it to 0).
  std::uint64_t over_majorant = 0;
  int longest_path = 0;  // the most scattering events of a path
};

// The estimate of one pixel: premultiplied RGBA (background included), and the variance of
// that mean per component (its square root is the estimate's standard error).
struct PixelEstimate {
  glm::dvec4 mean{0.0};
  glm::dvec4 variance{0.0};
};

struct PathFrame {
  image::Frame frame;           // the means
  std::vector<float> variance;  // 4 per pixel, as frame.rgba; 0 off the stride grid
  PathStats stats;
};

// Both throw std::invalid_argument where reference::render does, for the gradient surface
// term (a BRDF on the medium, not a phase function the path tracer can sample) and for
// options out of range (samples < 2, max_bounces < 0).
PixelEstimate path_trace_pixel(const scene::FrameSetup& setup, const formats::Volume& volume,
                               int px, int py, const PathOptions& options,
                               PathStats* stats = nullptr);

PathFrame path_trace(const scene::FrameSetup& setup, const formats::Volume& volume,
                     const PathOptions& options = {});

}  // namespace penumbra::reference
