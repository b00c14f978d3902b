// Resolves a scene against its volume (DESIGN.md section 1): the box, camera basis, light,
// transfer function and defaults both renderers share. Double precision throughout.
#include "penumbra/scene/frame_setup.h"

#include <algorithm>
#include <cmath>

#include "label_setup.h"
#include "penumbra/scene/phase_tables.h"
#include "shared_math.h"

namespace penumbra::scene {
namespace {

glm::dvec3 to_glm(const protocol::Vec3& v) { return {v[0], v[1], v[2]}; }

// Below this length a direction is treated as zero: the scene cannot define a basis from it.
constexpr double kMinDirectionLength = 1e-12;

Result<CameraSetup> make_camera(const protocol::Camera& camera, const protocol::Image& image) {
  CameraSetup setup;
  setup.projection = camera.projection;
  setup.position = to_glm(camera.position);
  const glm::dvec3 view = to_glm(camera.target) - setup.position;
  if (glm::length(view) < kMinDirectionLength) {
    return Error{"invalid_value", "camera.target must differ from camera.position",
                 "camera.target"};
  }
  setup.forward = glm::normalize(view);
  const glm::dvec3 side = glm::cross(setup.forward, to_glm(camera.up));
  // up parallel to the view direction leaves the image's roll undefined.
  if (glm::length(side) < 1e-9 * std::max(1.0, glm::length(to_glm(camera.up)))) {
    return Error{"invalid_value",
                 "camera.up must not be parallel to the view direction (target - position)",
                 "camera.up"};
  }
  setup.right = glm::normalize(side);
  setup.up = glm::cross(setup.right, setup.forward);  // unit: right and forward are orthonormal
  if (camera.projection == protocol::Projection::perspective) {
    setup.scale = std::tan(glm::radians(camera.fov_y_deg) / 2.0);
  } else {
    setup.scale = camera.height / 2.0;
  }
  setup.aspect = double(image.width) / double(image.height);
  return setup;
}

// min_distance: r_min of a point light's falloff (point_light.glsl), half the smallest voxel.
Result<LightSetup> make_light(const protocol::Light& light, double min_distance) {
  LightSetup setup;
  const glm::dvec3 direction = to_glm(light.direction);
  if (glm::length(direction) < kMinDirectionLength) {
    return Error{"invalid_value", "light.direction must be a non-zero vector", "light.direction"};
  }
  setup.direction = glm::normalize(direction);
  setup.radiance = to_glm(light.color) * light.intensity;
  setup.ambient = light.ambient;
  setup.shadows = light.shadows;
  if (light.type != "directional") {
    setup.positional = true;
    setup.position = to_glm(light.position);
    setup.falloff = light.falloff == protocol::Falloff::inverse_square
                        ? shared::f64::PEN_POINT_INVERSE_SQUARE
                        : 0;
    setup.min_distance = min_distance;
  }
  if (light.type == "spot") {
    const glm::dvec3 aim = to_glm(light.target) - setup.position;
    if (!(glm::length(aim) > 0.0))
      return Error{"invalid_value", "light.target must differ from light.position", "light.target"};
    setup.spot_axis = glm::normalize(aim);
    const double half = 0.5 * light.cone_angle_deg * 3.14159265358979323846 / 180.0;
    setup.cos_outer = std::cos(half);
    setup.cos_inner = std::cos(half * (1.0 - light.cone_softness));
  }
  return setup;
}

// The colour a point scatters with: its colour times its single-scattering albedo (DESIGN.md's
// c(x) is the albedo; protocol::TfPoint::albedo scales it).
glm::dvec3 scattering_color(const protocol::TfPoint& p) { return p.albedo * to_glm(p.color); }

glm::dvec3 lerp(const protocol::TfPoint& a, const protocol::TfPoint& b, double t) {
  // (1 - t) a + t b: exact at t = 0 and t = 1, so the TF is exact at its control points.
  return (1.0 - t) * scattering_color(a) + t * scattering_color(b);
}

}  // namespace

TfSample TransferFunctionSetup::evaluate(double value) const {
  const auto sample_at = [](const protocol::TfPoint& p) {
    return TfSample{scattering_color(p), p.opacity, p.g};
  };
  // Constant beyond the ends; NaN takes the first point rather than poisoning the frame.
  if (!(value > points.front().value)) return sample_at(points.front());
  if (value >= points.back().value) return sample_at(points.back());
  // First point with value > value: the segment is [upper - 1, upper].
  const auto upper =
      std::upper_bound(points.begin(), points.end(), value,
                       [](double v, const protocol::TfPoint& p) { return v < p.value; });
  const protocol::TfPoint& a = *(upper - 1);
  const protocol::TfPoint& b = *upper;
  const double t = (value - a.value) / (b.value - a.value);
  return TfSample{lerp(a, b, t), (1.0 - t) * a.opacity + t * b.opacity, (1.0 - t) * a.g + t * b.g};
}

double TransferFunctionSetup::max_opacity(double lo, double hi) const {
  if (lo > hi) std::swap(lo, hi);
  // A piecewise-linear function takes its maximum at an end of the interval or at a control
  // point inside it.
  double result = std::max(evaluate(lo).opacity, evaluate(hi).opacity);
  for (const protocol::TfPoint& p : points) {
    if (p.value > lo && p.value < hi) result = std::max(result, p.opacity);
  }
  return result;
}

std::vector<protocol::TfPoint> default_transfer_function(const formats::Volume& volume) {
  return default_transfer_function(volume.range);
}

std::vector<protocol::TfPoint> default_transfer_function(const std::array<float, 2>& range) {
  // 0.05 per voxel along the longest axis (the default opacity_unit_distance).
  constexpr double kMaxOpacity = 0.05;
  const double lo = range[0], hi = range[1];
  protocol::TfPoint first{lo, {1.0, 1.0, 1.0}, 0.0, 0.0};
  if (!(hi > lo)) {
    first.opacity = kMaxOpacity;  // a constant volume: one point, the ramp's top
    return {first};
  }
  return {first, protocol::TfPoint{hi, {1.0, 1.0, 1.0}, kMaxOpacity, 0.0}};
}

namespace {

// The scene's clipping in world units. Voxel coordinates: voxel i's centre at i, the box
// spanning [-0.5, n - 0.5] (DESIGN.md: the box spans the outer voxel faces).
ClipSetup make_clip(const protocol::Clip& clip, glm::dvec3 box_half, std::array<int, 3> dims) {
  ClipSetup out;
  out.lo = -box_half;
  out.hi = box_half;
  out.cuts = clip.cuts();
  out.light_clipped = clip.shadows == protocol::ClipShadows::remove;
  if (clip.box) {
    glm::dvec3 lo(clip.box->min[0], clip.box->min[1], clip.box->min[2]);
    glm::dvec3 hi(clip.box->max[0], clip.box->max[1], clip.box->max[2]);
    if (clip.box->space == protocol::ClipSpace::voxel) {
      const glm::dvec3 n(dims[0], dims[1], dims[2]);
      lo = -box_half + (lo + 0.5) / n * (2.0 * box_half);
      hi = -box_half + (hi + 0.5) / n * (2.0 * box_half);
    }
    out.lo = glm::max(out.lo, lo);
    out.hi = glm::min(out.hi, hi);
  }
  for (const protocol::ClipPlane& p : clip.planes) {
    const glm::dvec3 n(p.normal[0], p.normal[1], p.normal[2]);
    const glm::dvec3 point(p.point[0], p.point[1], p.point[2]);
    out.planes.emplace_back(n, -glm::dot(n, point));
  }
  return out;
}

}  // namespace

Result<FrameSetup> make_frame_setup(const protocol::Scene& scene, const formats::Volume& volume,
                                    store::PhaseTableStore* phase_tables,
                                    std::shared_ptr<const formats::Volume> labels,
                                    const FullVolume* full) {
  FrameSetup setup;
  // The voxel grid and value range the scene's conventions refer to (a copy's full volume's).
  const std::array<int, 3>& grid = full ? full->dims : volume.dims;
  const std::array<float, 2>& value_range = full ? full->range : volume.range;

  // The box is the physical extent scaled so that its longest side is 1 world unit.
  const glm::dvec3 extent = glm::dvec3(volume.dims[0], volume.dims[1], volume.dims[2]) *
                            glm::dvec3(volume.spacing[0], volume.spacing[1], volume.spacing[2]);
  const double longest = std::max({extent.x, extent.y, extent.z});
  if (!(longest > 0.0)) {
    return Error{"invalid_value", "the volume has no extent (dims and spacing must be positive)",
                 "volume"};
  }
  setup.box_half = extent / longest / 2.0;
  setup.clip = make_clip(scene.clip, setup.box_half, grid);

  auto camera = make_camera(scene.camera, scene.image);
  if (!camera) return camera.error();
  setup.camera = *camera;
  const glm::dvec3 voxel = 2.0 * setup.box_half / glm::dvec3(grid[0], grid[1], grid[2]);
  const double min_distance = 0.5 * std::min({voxel.x, voxel.y, voxel.z});
  auto light = make_light(scene.light, min_distance);
  if (!light) return light.error();
  setup.light = *light;
  for (const protocol::Light& more : scene.more_lights) {
    auto extra = make_light(more, min_distance);
    if (!extra) return extra.error();
    setup.more_lights.push_back(*extra);
  }

  setup.tf.points = scene.transfer_function.points;
  if (setup.tf.points.empty()) setup.tf.points = default_transfer_function(value_range);
  // The parser sorts; a Scene built in code may not have, and evaluate() relies on it.
  std::stable_sort(
      setup.tf.points.begin(), setup.tf.points.end(),
      [](const protocol::TfPoint& a, const protocol::TfPoint& b) { return a.value < b.value; });
  const int max_dim = std::max({grid[0], grid[1], grid[2]});
  setup.tf.opacity_unit_distance =
      scene.transfer_function.opacity_unit_distance.value_or(1.0 / double(max_dim));

  if (const auto& sf = scene.surface; sf && sf->weight > 0.0) {
    // The scene's gradient is in the value range per voxel of the finest axis; the eye pass
    // takes it over the samples' own voxels.
    const double finest = std::min({voxel.x, voxel.y, voxel.z});
    const glm::dvec3 sampled =
        2.0 * setup.box_half / glm::dvec3(volume.dims[0], volume.dims[1], volume.dims[2]);
    const double range = std::max(double(value_range[1]) - double(value_range[0]), 1e-30);
    setup.surface.on = true;
    setup.surface.weight = sf->weight;
    setup.surface.inv_gradient = finest / (sf->gradient * range);
    setup.surface.specular = sf->specular;
    setup.surface.shininess = sf->shininess;
    setup.surface.step = 0.5 * sampled;  // as the eye pass's surface term takes it (eye_pass.comp)
  }

  setup.phase = scene.phase;
  setup.image = scene.image;
  setup.quality = scene.quality;

  // Last: a new Mie table is the expensive part, and a scene that fails above needs none.
  auto table = resolve_phase_table(scene.phase, phase_tables);
  if (!table) return table.error();
  setup.phase_table = std::move(*table);
  if (setup.phase_table) setup.phase_table_weight = 1.0 - scene.phase.hg_weight;

  // The medium's extinction per channel: the scene's colour, or the droplets' own.
  glm::dvec3 k(1.0);
  if (const auto& colour = scene.transfer_function.extinction_color)
    k = glm::dvec3((*colour)[0], (*colour)[1], (*colour)[2]);
  if (scene.phase.model == protocol::PhaseModel::mie &&
      scene.phase.mie.extinction == protocol::MieExtinction::spectral) {
    if (!setup.phase_table || !setup.phase_table->has_extinction)
      return Error{"invalid_value",
                   "phase.mie.extinction \"spectral\" needs computed droplets: this phase table "
                   "holds no extinction",
                   "phase.mie.extinction"};
    const auto& e = setup.phase_table->extinction;
    k = glm::dvec3(e[0], e[1], e[2]);
    const double most = std::max({k.x, k.y, k.z}), least = std::min({k.x, k.y, k.z});
    if (!(least > 0.0) || most > protocol::kMaxExtinctionRatio * least)
      return Error{"invalid_value",
                   "phase.mie.extinction \"spectral\": these droplets' extinction differs more "
                   "than " +
                       std::to_string(int(protocol::kMaxExtinctionRatio)) +
                       " times between the channels",
                   "phase.mie.extinction"};
  }
  const double densest = std::max({k.x, k.y, k.z});
  setup.tf.opacity_unit_distance /= densest;
  setup.tf.extinction = k / densest;
  if (scene.volume.labels) {
    auto resolved = make_label_setup(*scene.volume.labels, setup.tf, volume, std::move(labels));
    if (!resolved) return resolved.error();
    setup.labels = std::move(*resolved);
  }
  return setup;
}

FrameSetup single_light_setup(const FrameSetup& setup, std::size_t i, double max_error) {
  FrameSetup one = setup;
  if (i > 0) {
    one.light = setup.more_lights.at(i - 1);
    one.image.background = {0.0, 0.0, 0.0, 0.0};
  }
  one.more_lights.clear();
  one.quality.max_error = max_error;
  return one;
}

}  // namespace penumbra::scene
