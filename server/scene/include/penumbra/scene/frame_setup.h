// A scene resolved against its volume: every derived quantity both renderers (GPU slicer and
// CPU reference) need, computed once, in double precision. DESIGN.md section 1 conventions.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <vector>

#include "penumbra/formats/volume.h"
#include "penumbra/mie/gpu_table.h"
#include "penumbra/protocol/scene.h"

namespace penumbra::scene {

struct CameraSetup {
  protocol::Projection projection = protocol::Projection::perspective;
  glm::dvec3 position{0.0}, forward{0, 0, -1}, right{1, 0, 0}, up{0, 1, 0};  // orthonormal
  double scale = 0.0;   // tan(fov_y/2) (perspective) or height/2 (orthographic)
  double aspect = 1.0;  // width / height
};

// A directional light, or a point or spot light at `position` (shaders/common/point_light.glsl:
// the direction, falloff and cone per point lit).
struct LightSetup {
  // Unit, from the scene toward the light; of a point or spot light, from the box centre (the
  // slicing's orientation and the phase angle's at the centre; each point has its own).
  glm::dvec3 direction{0, 1, 0};
  glm::dvec3 radiance{1.0};  // color * intensity (at 1 world unit with inverse-square falloff)
  double ambient = 0.0;
  bool shadows = true;  // false: T_light = 1 everywhere (no light pass; render_frame.cpp)
  bool positional = false;  // point or spot
  glm::dvec3 position{0.0};
  int falloff = 1;            // PEN_POINT_INVERSE_SQUARE or 0 (none)
  double min_distance = 0.0;  // r_min of the falloff: half the volume's smallest voxel
  // Spot: the unit axis the light shines along, and the cosines of the cone's half-angle and
  // of its inner, unfaded part; -2 for a point light (no cone).
  glm::dvec3 spot_axis{0.0, 0.0, -1.0};
  double cos_outer = -2.0, cos_inner = -2.0;
  bool enabled() const { return radiance.x > 0 || radiance.y > 0 || radiance.z > 0; }
};

struct TfSample {
  glm::dvec3 color{0.0};
  double opacity = 0.0;
  double g = 0.0;
};

// Piecewise-linear transfer function over control points sorted by value; constant beyond
// the first and last point.
// Chromatic attenuation (transfer_function.extinction_color, or phase.mie.extinction
// "spectral"): channel c's extinction is k_c sigma(s). Both renderers take the densest
// channel's as the medium's (opacity_unit_distance is the scene's over max_c k_c, so every
// plan, cut-off and skin test sees the densest channel) and channel c's as extinction[c] times
// it, extinction in (0, 1] with its largest component 1; (1, 1, 1) for a grey medium.
struct TransferFunctionSetup {
  std::vector<protocol::TfPoint> points;  // never empty
  double opacity_unit_distance = 1.0;     // world units, of the densest channel
  glm::dvec3 extinction{1.0};             // per channel, relative to the densest
  bool chromatic() const { return extinction != glm::dvec3(1.0); }
  TfSample evaluate(double value) const;
  double max_opacity(double lo, double hi) const;  // max of a(s) over [lo, hi]
};

// The scene's clipping in world units (protocol::Clip): what is left of the box for the eye
// (the box cut by the crop box, then by the planes) and for the light (the same with shadows
// "remove"; the whole box with "keep", the removed part still casting its shadow).
struct ClipSetup {
  glm::dvec3 lo{-0.5}, hi{0.5};  // the crop box within the volume box (the box without one)
  // Each plane keeps {x : dot(n, x) + w >= 0}; xyz: n (unit), w: -dot(n, point).
  std::vector<glm::dvec4> planes;
  bool light_clipped = true;  // shadows "remove": the light sees the crop box and the planes
  bool cuts = false;          // a crop box or a plane was given
  bool empty() const { return !(lo.x < hi.x && lo.y < hi.y && lo.z < hi.z); }
};

// The gradient surface term (protocol::Surface; shaders/common/surface.glsl) in world units:
// the share P = weight (1 - exp(-(|grad s| * inv_gradient)^3)), |grad s| in volume units per
// world unit from the tetrahedron stencil of half-size `step` (half a voxel per axis).
struct SurfaceSetup {
  bool on = false;
  double weight = 0.0;
  double inv_gradient = 0.0;  // 1 / (the scene's gradient, in volume units per world unit)
  double specular = 0.0, shininess = 32.0;
  glm::dvec3 step{0.0};
};

// volume.labels resolved (protocol::LabelMap): the label map and how each of its labels
// classifies the volume's values. Slot 0 takes the labels the table does not list (the scene's
// transfer function, or transparent with unlisted "hidden"); slot i > 0 the table's entry i - 1
// (transparent where it is hidden). Every slot's opacity_unit_distance and extinction are the
// scene's (FrameSetup::tf). Both renderers pick a sample's slot from the eight voxels around it
// (shaders/common/labels.glsl) and classify the volume's value there by that slot.
struct LabelSetup {
  std::shared_ptr<const formats::Volume> volume;  // null: no label map (the rest unused)
  std::vector<TransferFunctionSetup> slots;       // at most kMaxLabelSlots
  std::vector<std::uint8_t> slot_of;              // per label value 0 .. kMaxLabelValue
  // The values every slot's table spans on the GPU: the union of the slots' points (the
  // volume's range where every slot is constant).
  double lo = 0.0, hi = 1.0;
  bool on() const { return volume != nullptr; }
};
inline constexpr int kMaxLabelSlots = protocol::kMaxLabelEntries + 1;

struct FrameSetup {
  glm::dvec3 box_half{0.5};  // the volume box is [-box_half, box_half], longest side 1
  ClipSetup clip;
  CameraSetup camera;
  LightSetup light;
  // The scene's lights after the first (protocol::Scene::more_lights). A frame is the sum of
  // its lights' frames: each rendered with its own half-angle slicing (the slice axis halves
  // the angle between the view and that light), over the background once (both renderers).
  std::vector<LightSetup> more_lights;
  TransferFunctionSetup tf;
  LabelSetup labels;
  SurfaceSetup surface;
  protocol::Phase phase;
  protocol::Image image;
  protocol::Quality quality;

  // phase.model == mie: the RGB phase table (never null then); null for every other model.
  // phase_table->rgb holds size x (r, g, b) floats at u_i = i / (size - 1) on the warp of
  // shaders/common/phase_table.glsl (theta = pi sin^2(pi u / 2)), linear in u between
  // entries, RENORMALIZED: each channel's maximum is 1. For phase.normalization "normalized"
  // multiply channel c by phase_table->to_normalized[c] (1/sr). phase_table->key identifies
  // the content ("mie-v1 ..." cache key or "table:<id>"): equal keys, equal tables.
  std::shared_ptr<const mie::GpuPhaseTable> phase_table;
  // With a table: p_c = pen_phase_blend(table_c, hg, phase_table_weight)
  //                   = phase_table_weight * table_c + (1 - phase_table_weight) * HG(g),
  // both in phase.normalization, HG's g from phase.g / g_source as for model hg.
  // phase_table_weight = 1 - phase.hg_weight (1: table only, no HG evaluation needed).
  double phase_table_weight = 0.0;
};

// The frame setup of light i alone (0: the first light, with the background; the others over a
// transparent black one, to be added), planned at quality.max_error `max_error` (the renderer
// shares the frame's target between its lights: render/src/lights.cpp). i <= more_lights.size().
FrameSetup single_light_setup(const FrameSetup& setup, std::size_t i, double max_error);

}  // namespace penumbra::scene
namespace penumbra::store {
class PhaseTableStore;
}  // namespace penumbra::store
namespace penumbra::scene {

// The default transfer function for a volume: a grey ramp over its value range, opacity 0 at
// the minimum rising to 0.05 at the maximum (optical depth ~13 across a 256-voxel cube).
std::vector<protocol::TfPoint> default_transfer_function(const formats::Volume& volume);
std::vector<protocol::TfPoint> default_transfer_function(const std::array<float, 2>& range);

// phase_tables: where phase.mie.table ids are looked up and computed Mie tables cached
// (phase_tables.h); null: table ids are an error ("unsupported") and computed tables go
// through default_phase_table_cache(). A table not in the cache is computed here, on the
// calling thread (up to a few seconds; mie::validate bounds the cost).
// labels: the label map scene.volume.labels names (its id's volume, or `volume` itself where
// it names none); needed exactly when the scene has one. It must be an integer volume of the
// volume's dims with labels in [0, kMaxLabelValue], not box-averaged (invalid_value, field
// volume.labels.id, otherwise).
// The full volume that `volume` stands in for where it is a stored volume's low-resolution
// copy (quality.preview, Renderer::plan_on_copy) or the volume box-averaged: its dims and
// value range.
struct FullVolume {
  std::array<int, 3> dims{};
  std::array<float, 2> range{0.0f, 0.0f};
};
// full: where `volume` stands in for a full volume, that one. The scene's voxel and value
// conventions refer to it, so that the frame is the full volume's scene at a lower
// resolution: the default opacity unit distance, clip boxes in voxels, a point light's
// r_min, the surface gradient's unit (dims), and the default transfer function's ramp and
// the surface gradient's value unit (range: averaging narrows it). Null: `volume` itself.
Result<FrameSetup> make_frame_setup(const protocol::Scene& scene, const formats::Volume& volume,
                                    store::PhaseTableStore* phase_tables = nullptr,
                                    std::shared_ptr<const formats::Volume> labels = nullptr,
                                    const FullVolume* full = nullptr);

// The slot of the label map at a normalized texture coordinate: the label-aware pick of
// shaders/common/labels.glsl among the eight voxels around it (clamped to the edge).
int label_slot(const LabelSetup& labels, glm::dvec3 texture_coordinate);

// World position -> normalized texture coordinate in [0, 1]^3 of the box (outer voxel faces).
inline glm::dvec3 world_to_texture(const FrameSetup& f, glm::dvec3 x) {
  return (x + f.box_half) / (2.0 * f.box_half);
}

}  // namespace penumbra::scene
