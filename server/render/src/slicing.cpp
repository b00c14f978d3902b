#include "penumbra/render/slicing.h"

#include <algorithm>
#include <cmath>

namespace penumbra::render {
namespace {

// Slice density (slices per voxel of the finest axis) for a relative-RMSE target. Each slab is
// integrated in closed form for its extinction, the light's attenuation inside it included
// (shaders/common/slab.glsl), so a dense or opaque medium costs no more slices than a thin one:
// the error left is that of sampling the medium's variation, which is the volume's resolution.
// Measured on the demo cloud (bench_slicer --sweep 1) the error falls as ds^2.2, and 0.25 slices
// per voxel gives 0.3%; ds scales as sqrt(max_error). The error estimate corrects it per scene.
double slices_per_voxel_for(double max_error) {
  return std::clamp(0.25 * std::sqrt(0.01 / max_error), 0.1, 4.0);
}

// Structure larger than a voxel is what coarse slicing blurs; small volumes carry the same
// shapes in fewer voxels, so a floor on the slice count across the box keeps their error
// under the target too (a 40^3 cloud needs about 80 slices for 1%, tests/gpu/test_slicer).
double min_slices_for(double max_error) { return 80.0 * std::sqrt(0.01 / max_error); }

void corners(glm::dvec3 lo, glm::dvec3 hi, glm::dvec3 out[8]) {
  for (int i = 0; i < 8; ++i)
    out[i] = glm::dvec3(i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z);
}

void project(const glm::dvec3 c[8], glm::dvec3 axis, double& lo, double& hi) {
  lo = hi = glm::dot(c[0], axis);
  for (int i = 1; i < 8; ++i) {
    double p = glm::dot(c[i], axis);
    lo = std::min(lo, p);
    hi = std::max(hi, p);
  }
}

}  // namespace

SlicingPlan plan_slicing(const scene::FrameSetup& setup, glm::ivec3 dims, glm::dvec3 clip_min,
                         glm::dvec3 clip_max, const SlicingLimits& limits) {
  SlicingPlan plan;
  plan.clip_min = clip_min;
  plan.clip_max = clip_max;
  const glm::dvec3 view = setup.camera.forward;
  const glm::dvec3 l = setup.light.direction;
  const glm::dvec3 travel = -l;

  plan.light_on_viewer_side = glm::dot(view, travel) >= 0.0;
  plan.axis = glm::normalize(plan.light_on_viewer_side ? view + travel : travel - view);

  const glm::dvec3 voxel = 2.0 * setup.box_half / glm::dvec3(dims);
  const double voxel_size = std::min({voxel.x, voxel.y, voxel.z});
  plan.slices_per_voxel = slices_per_voxel_for(setup.quality.max_error);

  glm::dvec3 box[8], clip[8];
  corners(-setup.box_half, setup.box_half, box);
  corners(clip_min, clip_max, clip);
  double box_lo, box_hi, clip_lo, clip_hi;
  project(box, plan.axis, box_lo, box_hi);
  project(clip, plan.axis, clip_lo, clip_hi);

  // An explicit count spans the whole box; the planes outside the non-empty part are skipped.
  plan.spacing = setup.quality.slices
                     ? (box_hi - box_lo) / *setup.quality.slices
                     : std::min(voxel_size / plan.slices_per_voxel,
                                (box_hi - box_lo) / min_slices_for(setup.quality.max_error));
  const double model_spacing = plan.spacing;
  plan.spacing *= limits.spacing_scale;
  plan.slices_per_voxel = voxel_size / plan.spacing;
  plan.slices = std::max(1, int(std::ceil((clip_hi - clip_lo) / plan.spacing - 1e-9)));
  if (plan.slices > limits.max_slices) {  // fewer, wider slices still cover the whole extent
    plan.slices = limits.max_slices;
    plan.spacing = (clip_hi - clip_lo) / plan.slices;
    plan.slices_per_voxel = voxel_size / plan.spacing;
  }
  // Centre the planes on the clipped extent; slice k's slab is [plane - ds/2, plane + ds/2].
  const double covered = plan.slices * plan.spacing;
  plan.first_plane = 0.5 * (clip_lo + clip_hi) - 0.5 * covered + 0.5 * plan.spacing;
  plan.light_step = plan.spacing / glm::dot(plan.axis, travel);

  // Light-plane basis: any orthonormal pair perpendicular to l.
  glm::dvec3 helper = std::abs(l.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
  plan.light_u = glm::normalize(glm::cross(l, helper));
  plan.light_v = glm::cross(l, plan.light_u);
  project(clip, plan.light_u, plan.u_min, plan.u_max);
  project(clip, plan.light_v, plan.v_min, plan.v_max);
  // Half a texel of margin so bilinear lookups at the edge see the edge texel.
  const double light_extent = std::max(plan.u_max - plan.u_min, plan.v_max - plan.v_min);
  const double light_scale = limits.light_scale > 0.0 ? limits.light_scale : limits.spacing_scale;
  if (setup.quality.light_resolution) {
    plan.light_resolution =
        std::max(1, int(std::lround(*setup.quality.light_resolution / light_scale)));
  } else {
    // The model's light buffer has about as many texels across as there are slices (the sweep
    // in bench_slicer); the error estimate then sizes the two apart, each for what it costs.
    // With an explicit slice count the texel follows what the volume and the frame resolve
    // instead: half the larger of a voxel and a frame pixel at the volume (1024 slices of a
    // 32^3 box on a 65^2 frame asked for 1024^2 texels before, 64 chunks of light pass).
    double model_texel = model_spacing;
    if (setup.quality.slices) {
      const scene::CameraSetup& cam = setup.camera;
      const glm::dvec3 centre = 0.5 * (clip_min + clip_max);
      const double distance = cam.projection == protocol::Projection::perspective
                                  ? std::max(glm::dot(centre - cam.position, cam.forward), 0.0)
                                  : 1.0;
      const double pixel = 2.0 * cam.scale * distance / std::max(1, setup.image.height);
      model_texel = std::max(model_spacing, 0.5 * std::max(voxel_size, pixel));
    }
    const double texel = limits.light_scale > 0.0 ? model_texel * limits.light_scale
                                                  : model_texel * plan.spacing / model_spacing;
    plan.light_resolution = std::clamp(int(std::ceil(light_extent / texel)), 8, 1024);
  }
  plan.light_resolution = std::min(plan.light_resolution, limits.max_light_resolution);
  const double pad = 0.5 * light_extent / plan.light_resolution;
  plan.u_min -= pad;
  plan.u_max += pad;
  plan.v_min -= pad;
  plan.v_max += pad;

  const std::uint64_t layer_bytes =
      std::uint64_t(plan.light_resolution) * plan.light_resolution * limits.light_texel_bytes;
  plan.chunk_slices = int(std::clamp<std::uint64_t>(limits.light_buffer_bytes / layer_bytes, 1,
                                                    std::uint64_t(plan.slices)));
  plan.chunk_slices = std::min(plan.chunk_slices, limits.max_array_layers);
  plan.chunks = (plan.slices + plan.chunk_slices - 1) / plan.chunk_slices;
  // A ray stops once what lies behind it can add at most this share of its radiance (the
  // eye pass bounds the rest by its transmittance times the largest radiance a sample can
  // scatter), so the cut-off costs at most a tenth of the error target, relative, whatever the
  // light's intensity.
  plan.early_termination = 0.1 * setup.quality.max_error;
  plan.termination_transmittance = plan.early_termination;
  return plan;
}

}  // namespace penumbra::render
