// Half-angle slicing geometry (RTVG 6.1), planned on the CPU for one frame: which axis the
// slices are perpendicular to, how many there are and how far apart, the light buffer's
// projection and size, and how the slices are split into chunks whose light buffers fit the
// memory bound. Pure math, no Vulkan: unit-testable.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>

#include "penumbra/scene/frame_setup.h"

namespace penumbra::render {

struct SlicingPlan {
  // Slice normal s, unit. Light order is ascending s (dot(s, -light.direction) > 0).
  glm::dvec3 axis{0, 0, 1};
  // True when the light is on the viewer's side (dot(view, light.direction) <= 0): s is the
  // half-angle vector of the view direction and the light's travel direction, and both passes
  // run front to back. False when the light is behind the volume: s is the half-angle of the
  // inverted view and the light's travel, and the eye composites back to front.
  bool light_on_viewer_side = true;
  double first_plane = 0.0;  // s of slice 0's plane
  double spacing = 0.0;      // ds, world units along s
  int slices = 0;            // slice planes across the non-empty part of the box
  double light_step = 0.0;   // distance along the light ray between planes: ds / dot(s, -l)
  glm::dvec3 light_u{1, 0, 0}, light_v{0, 1, 0};      // light-plane axes, perpendicular to l
  double u_min = 0, u_max = 1, v_min = 0, v_max = 1;  // light buffer extent on that plane
  int light_resolution = 0;                           // light buffer side, texels
  // A point or spot light's grid (light_grid.comp) over the light's box: nodes per axis, at
  // about the light buffer's texel (0: a directional light's buffer instead).
  glm::ivec3 grid_nodes{0};
  int chunk_slices = 0;                               // slices per light-buffer array (<= slices)
  int chunks = 0;
  double slices_per_voxel = 1.0;   // the density chosen
  // Early termination (eye_pass.comp): a ray stops once its transmittance is at most
  // termination_transmittance (a tenth of max_error, never loosened: what alpha may lose) and
  // what lies behind it can add at most early_termination times the larger of its own radiance
  // and radiance_floor, bounded as if all of it were opaque and fully lit. plan_slicing sets a
  // tenth of max_error, where that bound keeps the cut-off within a tenth of the target; the
  // estimate may loosen it where it measures the error it then makes
  // (Estimator::choose_termination).
  double early_termination = 0.0;
  double radiance_floor = 0.0;  // the frame's RMS volume radiance; 0 in the estimate's previews
  double termination_transmittance = 0.0;
  glm::dvec3 clip_min{-0.5}, clip_max{0.5};
};

struct SlicingLimits {
  int max_slices = 4096;
  int max_light_resolution = 2048;
  std::uint64_t light_buffer_bytes = 64ull << 20;  // bound on one chunk's light-buffer array
  int light_texel_bytes = 4;                        // 4 (float32) or 2 (float16)
  int max_array_layers = 2048;                      // the device's maxImageArrayLayers
  // Multiplies the slice spacing the model (or quality.slices) gives: the error estimate's
  // coarse previews and its correction.
  double spacing_scale = 1.0;
  // Multiplies the light buffer's texel size (divides quality.light_resolution): the model's
  // texel is the model's slice spacing. 0: follow spacing_scale (the texel tracks the slices).
  double light_scale = 0.0;
};

// dims: the volume's voxel counts; clip_min/clip_max: the non-empty part of the box under the
// transfer function (world units; the whole box if unknown). Explicit quality.slices /
// light_resolution are honoured; otherwise both follow from the volume's resolution along s
// and max_error, not from the medium's density (each slab is integrated in closed form).
SlicingPlan plan_slicing(const scene::FrameSetup& setup, glm::ivec3 dims, glm::dvec3 clip_min,
                         glm::dvec3 clip_max, const SlicingLimits& limits);

}  // namespace penumbra::render
