// What both CPU ground truths (the single-scattering marcher, reference.cpp, and the path
// tracer, path_tracer.cpp) see of a frame: the medium's classification and extinction, the
// eye's and the light's regions, the camera rays, the phase function and the lights at a
// point, all in double precision from the GLSL/C++ shared headers, so that neither can disagree
// with the shaders on the model.
#pragma once

#include <functional>
#include <glm/glm.hpp>

#include "penumbra/scene/frame_setup.h"
#include "shared_math.h"

namespace penumbra::reference::detail {

namespace sm = shared::f64;

// Opacity 1 is infinite extinction; both take 1e6 bits per opacity_unit_distance, as the GPU
// does (slab.glsl's PEN_SIGMA_OD_CAP): no light crosses even a millionth of a voxel.
inline const double kOpaqueDepthPerUnit = sm::PEN_SIGMA_OD_CAP * 0.69314718055994531;

// A light as it reaches one point x: the unit direction toward it, how far it is (infinite for
// a directional light), and its radiance there before attenuation (a point or spot light's
// falloff and cone at x itself; point_light.glsl).
struct LightAt {
  glm::dvec3 l{0.0, 1.0, 0.0};
  double reach = 0.0;
  glm::dvec3 radiance{0.0};
};

struct Medium {
  const scene::FrameSetup& setup;
  const formats::Volume& volume;
  double inv_unit;  // 1 / opacity_unit_distance, per world unit
  // Chromatic attenuation (FrameSetup::tf): channel c's optical depth is extinction[c] times
  // the densest channel's, which sigma() gives.
  glm::dvec3 extinction{1.0};

  Medium(const scene::FrameSetup& s, const formats::Volume& v);

  scene::TfSample classify(glm::dvec3 x) const;
  // The most opacity any value in [lo, hi] has (under any label's classification, with a
  // label map): a bound for majorants.
  double max_opacity(double lo, double hi) const;
  // Extinction of the densest channel in nepers per world unit (DESIGN.md: sigma = -ln(1 - a) / u).
  double sigma(double opacity) const;

  // The scene's clipping (FrameSetup::clip): the eye's region is the crop box cut by the
  // planes; the light's is the same, or with clip.shadows "keep" the whole box.
  glm::dvec3 light_lo() const { return setup.clip.light_clipped ? setup.clip.lo : -setup.box_half; }
  glm::dvec3 light_hi() const { return setup.clip.light_clipped ? setup.clip.hi : setup.box_half; }
  // [t_near, t_far] of the ray origin + t d through the eye's region (empty: x >= y).
  glm::dvec2 eye_span(glm::dvec3 origin, glm::dvec3 d) const;
  // Distance from x (in the light's region or on it) along the unit l to where l leaves that
  // region, at most `reach`.
  double light_exit(glm::dvec3 x, glm::dvec3 l, double reach) const;

  // The eye ray through the centre of pixel (px, py) (camera.glsl).
  void camera_ray(int px, int py, glm::dvec3& origin, glm::dvec3& d) const;

  // The tabulated part of a mie phase function (phase model mie only): the table at u(theta),
  // read as a linearly filtered texture with clamp-to-edge reads it, per channel, in the
  // frame's normalization. omc/opc = 1 -/+ cos theta, from vectors (phase.glsl).
  glm::dvec3 table_phase(double omc, double opc) const;
  // p(cos theta, g) per channel for one sample; `table` its table_phase() (model mie only).
  glm::dvec3 phase(double omc, double opc, const scene::TfSample& s, const glm::dvec3& table) const;
  // Both at once, for a pair of unit directions (d the way light travels on toward the eye,
  // reversed: from the eye into the scene; l toward where it comes from).
  glm::dvec3 phase_between(const glm::dvec3& d, const glm::dvec3& l,
                           const scene::TfSample& s) const;

  LightAt light_at(const scene::LightSetup& light, glm::dvec3 x) const;
};

// std::invalid_argument for model mie without a table and for a volume whose values do not
// match its dims (reference.h).
void check_supported(const scene::FrameSetup& setup, const formats::Volume& volume);

// The worker threads for `rows` rows: `threads`, or the hardware's with 0, at most one a row.
int worker_count(int threads, int rows);
// Runs work(worker, row) for rows 0 .. rows - 1 on worker_count(threads, rows) threads, rows
// dealt out round-robin so that dense and empty parts of the image spread evenly. work must
// not throw.
void parallel_rows(int rows, int threads, const std::function<void(int, int)>& work);

// 1 - cos and 1 + cos of the angle between unit vectors, without cancellation (phase.glsl).
inline void cosines(const glm::dvec3& d, const glm::dvec3& l, double& omc, double& opc) {
  const glm::dvec3 dm = d - l, dp = d + l;
  omc = 0.5 * glm::dot(dm, dm);
  opc = 0.5 * glm::dot(dp, dp);
}

}  // namespace penumbra::reference::detail
