// The scene document of DESIGN.md section 2a: the same JSON for the CLI and the daemon.
// parse_scene validates everything at the edge (types, ranges, sizes, unknown fields);
// code that receives a Scene may trust it.
#pragma once

#include <array>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/protocol/result.h"

namespace penumbra::protocol {

using Vec3 = std::array<double, 3>;
using Vec4 = std::array<double, 4>;

// Limits on every size and range a scene may ask for.
struct Limits {
  int max_builtin_size = 512;  // voxels per axis of a builtin volume
  int max_image_side = 4096;   // pixels
  int max_slices = 4096;
  int max_light_resolution = 2048;
  int max_tf_points = 256;
  double max_abs_coordinate = 1e6;  // camera and target positions, world units

  friend bool operator==(const Limits&, const Limits&) = default;
};

struct TfPoint {
  double value = 0.0;
  Vec3 color{1.0, 1.0, 1.0};  // [0, 1]
  double opacity = 0.0;       // [0, 1]
  double g = 0.0;             // (-1, 1)
  // The single-scattering albedo (issue 18), [0, 1]: of the light the medium removes here it
  // scatters albedo * color per channel and absorbs the rest. 1 (the default) is DESIGN.md's
  // model, where the colour is the albedo; written in the canonical document only when not 1.
  double albedo = 1.0;

  friend bool operator==(const TfPoint&, const TfPoint&) = default;
};

// volume.labels (issue 17): a label map, an integer segmentation (uint8 or uint16 values,
// or integers of another type within [0, kMaxLabelValue]) of the volume's dims, whose label at
// each sample selects how the sample is classified there. Each entry of `table` gives its
// label a constant colour, opacity, g and albedo, or (`points`) a transfer function of its
// own over the volume's values; labels the table does not list take the scene's
// transfer_function (unlisted "transfer_function") or are transparent ("hidden"). A hidden
// entry (visible false) is transparent: it is neither seen nor casts a shadow. Labels are
// never interpolated: each sample takes the label whose voxels around it weigh most under
// trilinear weights (shaders/common/labels.glsl), so boundaries are smooth surfaces between
// voxels and a colour is only ever one label's.
inline constexpr int kMaxLabelEntries = 255;
inline constexpr int kMaxLabelValue = 65535;
inline constexpr std::size_t kMaxLabelNameLength = 128;

enum class UnlistedLabels { transfer_function, hidden };

struct LabelEntry {
  int label = 1;     // [0, kMaxLabelValue], unique in the table
  std::string name;  // for clients (at most kMaxLabelNameLength bytes); "" if not given
  bool visible = true;
  // Without points: the label's constant classification (as a transfer-function point).
  Vec3 color{1.0, 1.0, 1.0};  // [0, 1]
  double opacity = 1.0;       // [0, 1], per opacity_unit_distance
  double g = 0.0;             // (-1, 1), read with phase.g_source "transfer_function"
  double albedo = 1.0;        // [0, 1]
  // Non-empty: the label's own transfer function over the volume's values (sorted, as
  // transfer_function.points); color, opacity, g and albedo are then not given.
  std::vector<TfPoint> points;

  friend bool operator==(const LabelEntry&, const LabelEntry&) = default;
};

struct LabelMap {
  std::string id;                 // the label map's volume id; "": the volume itself
  std::vector<LabelEntry> table;  // at most kMaxLabelEntries, sorted by label
  UnlistedLabels unlisted = UnlistedLabels::transfer_function;

  friend bool operator==(const LabelMap&, const LabelMap&) = default;
};

// volume.series (issue 17): a time series, the list of its frames' volume ids in order (a 4-D
// NIfTI uploaded with ?volume=all answers one), and `index`, the frame this scene shows. The
// whole list is in the scene, as every volume is named by its content: any replica renders any
// frame, and the daemon prefetches the frames after `index` while it is idle.
inline constexpr int kMaxSeriesFrames = 1024;

constexpr int kMaxDownsample = 64;

struct VolumeRef {
  enum class Kind { id, builtin, path, series };
  Kind kind = Kind::builtin;
  std::string id;                 // kind == id: content hash
  std::string builtin = "cloud";  // kind == builtin: cloud | box | sphere | shell
  int size = 64;                  // kind == builtin: voxels per axis
  std::string path;               // kind == path
  std::vector<std::string> series;  // kind == series: 1 .. kMaxSeriesFrames volume ids
  int index = 0;                    // kind == series: the frame shown, [0, series.size())
  std::optional<LabelMap> labels;  // unset: no label map
  // volume.downsample (issue 17): the volume box-averaged by these factors per axis, each 1 to
  // kMaxDownsample, before it is rendered; an integer n is [n, n, n]. The scene's voxel
  // conventions stay the volume's (a frame of the same scene at a lower resolution). Not with
  // a label map.
  std::array<int, 3> downsample{1, 1, 1};
  bool downsampled() const { return downsample != std::array<int, 3>{1, 1, 1}; }

  friend bool operator==(const VolumeRef&, const VolumeRef&) = default;
};

enum class Projection { perspective, orthographic };

struct Camera {
  Projection projection = Projection::perspective;
  Vec3 position{2.0, 1.5, 2.5};
  Vec3 target{0.0, 0.0, 0.0};
  Vec3 up{0.0, 1.0, 0.0};
  double fov_y_deg = 30.0;  // (0, 170)
  double height = 1.5;      // orthographic view height, world units, > 0

  friend bool operator==(const Camera&, const Camera&) = default;
};

// A light (DESIGN.md section 1): directional, point or spot. A scene has one (`light`) or up to
// kMaxLights (`lights`, an array of the same objects): each adds its own in-scattering, lit
// through its own shadows, and its own ambient term, so a frame of several lights is the sum of
// its lights' frames (over one background).
inline constexpr int kMaxLights = 4;

// Light.falloff of a point or spot light.
enum class Falloff { inverse_square, none };

struct Light {
  std::string type = "directional";  // "directional", "point" or "spot"
  // Directional: toward the light, unit (the parser normalizes input). A point or spot light
  // takes no direction: the parser sets it toward the light from the box centre (what the
  // slicer is oriented by).
  Vec3 direction{0.48, 0.8, 0.36};
  // Point and spot lights: where the light is (world units), inside the volume or outside it.
  Vec3 position{0.0, 0.0, 0.0};
  // Radiance color * intensity / r^2 at distance r (world units), or color * intensity.
  Falloff falloff = Falloff::inverse_square;
  // Spot lights: the point the spot is aimed at (world), the cone's full apex angle in degrees,
  // (0, 180], and the share of its half-angle over which it fades to 0 at the rim, [0, 1].
  Vec3 target{0.0, 0.0, 0.0};
  double cone_angle_deg = 60.0;
  double cone_softness = 0.2;
  Vec3 color{1.0, 1.0, 1.0};        // each >= 0
  double intensity = 1.0;           // >= 0
  double ambient = 0.0;             // >= 0
  // false: the light casts no shadow (T_light = 1 everywhere: a fill light), and its frame
  // needs no light pass. Written in the canonical document only when false.
  bool shadows = true;

  friend bool operator==(const Light&, const Light&) = default;
};

inline constexpr double kMinExtinctionColor = 1e-3;
inline constexpr double kMaxExtinctionColor = 1e3;
// The largest over the smallest channel's extinction: the light buffer holds the densest
// channel's, at float16's range (slab.glsl PEN_SIGMA_BAR_MAX), and the others in proportion.
inline constexpr double kMaxExtinctionRatio = 64.0;

struct TransferFunction {
  // Sorted by value (the parser sorts; equal values are an error). Empty: the default ramp
  // over the volume's value range, resolved where the volume is known (scene module).
  std::vector<TfPoint> points;
  std::optional<double> opacity_unit_distance;  // world units, > 0; default 1 / max(dims)
  // Chromatic attenuation (issue 16; Kniss et al. 2003): channel c's extinction is
  // extinction_color[c] * sigma(s), sigma from the opacity as DESIGN.md defines it, so light
  // through the medium takes its colour and so do its shadows. Each in [kMinExtinctionColor,
  // kMaxExtinctionColor], their ratio at most kMaxExtinctionRatio; unset: grey, (1, 1, 1).
  std::optional<Vec3> extinction_color;

  friend bool operator==(const TransferFunction&, const TransferFunction&) = default;
};

enum class PhaseModel { isotropic, hg, mie };
enum class Normalization { renormalized = 0, normalized = 1 };  // values match shaders
enum class GSource { constant = 0, transfer_function = 1, one_minus_alpha = 2 };

// Where phase.model "mie" takes its tabulated phase function from (phase.mie). The document
// names exactly one of: "preset", "table" (an uploaded table's id), or "radius_um" with the
// other droplet parameters. Only the members of the chosen source are read; the others stay
// at their defaults (so that to_json round-trips). The protocol only holds the parameters:
// server/scene turns them into a table (server/mie computes it).
enum class MieSource { preset, table, parameters };
enum class DropletDistribution { mono, lognormal, gamma };
// phase.mie.extinction: "grey" (the default) takes the medium's extinction as the transfer
// function gives it, the same in every channel; "spectral" makes it the droplets' own, channel
// c's extinction k_c * sigma with k_c = <Q_ext>_c / <Q_ext>_Y: the extinction efficiency over
// the channel's colour-matching weights (the table's) over its luminance-weighted mean, so that
// the opacity keeps meaning the medium's (luminance) opacity. Computed droplets only (a preset
// or radius_um); not with transfer_function.extinction_color.
enum class MieExtinction { grey, spectral };

struct MieSpec {
  MieSource source = MieSource::preset;
  // source == preset: one of kMiePresets (glory, fog, rainbow; see server/mie spectral_phase.h).
  std::string preset = "fog";
  // source == table: the id POST /v1/phase-tables answered (64 lowercase hex digits).
  std::string table;

  // source == parameters: water drops (or spheres of a fixed relative index) in air.
  double radius_um = 5.0;  // (0, 5000] um; mono: radius, lognormal: median, gamma: r_eff
  DropletDistribution distribution = DropletDistribution::mono;
  double sigma_ln = 0.1;  // lognormal only: std. deviation of ln r, (0, 1.5]
  double v_eff = 0.1;     // gamma only: effective variance, (0, 0.5)
  int nodes = 48;         // lognormal and gamma only: radii per wavelength, [1, 256]
  int wavelengths = 200;  // spectral samples over wavelength_nm, [1, 2000]
  std::array<double, 2> wavelength_nm{380.0, 780.0};  // nm; [200, 1100] for water
  std::optional<std::array<double, 2>> index;  // n + i k relative to the medium; unset: water
  double temperature_c = 5.0;                  // water only, [0, 100] deg C
  int table_size = 1024;                       // table entries over u, [16, 16384]
  MieExtinction extinction = MieExtinction::grey;  // any source but table

  friend bool operator==(const MieSpec&, const MieSpec&) = default;
};

// Names the preset source accepts (kept equal to server/mie's preset_names(); a unit test in
// test_frame_setup checks that every one resolves).
inline constexpr std::string_view kMiePresets[] = {"glory", "fog", "rainbow"};

struct Phase {
  PhaseModel model = PhaseModel::hg;
  double g = 0.6;  // (-1, 1); model mie: the g of the HG part of the blend
  Normalization normalization = Normalization::renormalized;
  GSource g_source = GSource::constant;
  // model mie only (the document rejects them with other models):
  MieSpec mie;
  // The phase function is (1 - hg_weight) * table + hg_weight * HG(g), both in
  // `normalization` (RTVG fig. 6.6: a Mie cloud with an HG part), [0, 1].
  double hg_weight = 0.0;

  friend bool operator==(const Phase&, const Phase&) = default;
};

enum class ImageFormat { png, exr, jpeg };

struct Image {
  int width = 512;
  int height = 512;
  ImageFormat format = ImageFormat::png;
  Vec4 background{0.0, 0.0, 0.0, 0.0};  // premultiplied RGBA, linear
  double exposure = 1.0;                // > 0, PNG/JPEG only

  friend bool operator==(const Image&, const Image&) = default;
};

enum class Precision { float32, float16 };

// Multiple scattering (issue 18; server/diffusion/diffusion.h): "off", DESIGN.md's
// single-scattering integral (the default); "on", the slicer adds the diffuse light of
// flux-limited diffusion in place of the ambient term; "auto", on where the estimate finds that
// single scattering misses the frame's max_error, off where it does not. "on" needs what the
// approximation models: directional lights with shadows, phase hg or isotropic "normalized",
// a constant g (multiple_scattering_unsupported); "auto" is off for any other scene.
enum class MultipleScattering { off, on, automatic };

struct Quality {
  std::optional<int> slices;            // explicit slice count; default chosen per scene
  std::optional<int> light_resolution;  // explicit light-buffer side; default chosen per scene
  Precision precision = Precision::float32;
  double max_error = 0.01;  // target relative RMSE, (0, 1]
  MultipleScattering multiple_scattering = MultipleScattering::off;
  // A preview frame (issue 17, multi-resolution): while a stored volume's full resolution is
  // not on the device, the frame is rendered from its low-resolution copy (store::PreviewPolicy:
  // volumes over 32 Mi voxels, at most 256 per axis) and the full volume is loaded and uploaded
  // behind it, so that a preview never waits on a large upload. Frames say which copy they show.
  bool preview = false;

  friend bool operator==(const Quality&, const Quality&) = default;
};

// Clipping (issue 16): the parts of the volume a scene removes. A crop box (axis-aligned, in
// world units or in voxel indices: voxel i's centre at i, the volume spanning [-0.5, n - 0.5]
// per axis) and up to kMaxClipPlanes planes, each keeping the half-space its normal points
// into: normal . (x - point) >= 0. shadows "remove" (the default) takes the clipped part away
// for the light too, as if the material were gone, so light falls through the cut; "keep"
// removes it from view only, so it still casts its shadow (the convention of renderers that
// clip the eye rays alone, e.g. VTK's cropping, and useful to show a cut without relighting).
enum class ClipSpace { world, voxel };
enum class ClipShadows { remove, keep };
constexpr int kMaxClipPlanes = 6;

struct ClipBox {
  Vec3 min{-0.5, -0.5, -0.5};
  Vec3 max{0.5, 0.5, 0.5};  // > min on every axis
  ClipSpace space = ClipSpace::world;

  friend bool operator==(const ClipBox&, const ClipBox&) = default;
};

struct ClipPlane {
  Vec3 point{0.0, 0.0, 0.0};
  Vec3 normal{0.0, 0.0, 1.0};  // unit (the parser normalizes input), into the kept part

  friend bool operator==(const ClipPlane&, const ClipPlane&) = default;
};

struct Clip {
  std::optional<ClipBox> box;
  std::vector<ClipPlane> planes;  // at most kMaxClipPlanes
  ClipShadows shadows = ClipShadows::remove;
  bool cuts() const { return box.has_value() || !planes.empty(); }

  friend bool operator==(const Clip&, const Clip&) = default;
};

// The gradient surface term (issue 16; Kroes et al. 2012's hybrid scattering, in its
// deterministic form): where the volume's gradient is steep, a share of each sample's
// scattering follows a surface's reflectance instead of the phase function,
//   p = (1 - P) p_phase + P p_surface,  P = weight (1 - exp(-(|grad s| / gradient_ref)^3)),
// |grad s| in the volume's value range per voxel (of the finest axis), gradient_ref =
// `gradient`. p_surface is the reflectance R = ((1 - specular) + specular (n.h)^shininess) mu0
// (Lambert and a Blinn-Phong lobe, mu0 = n.l, n the normal facing the eye) over the
// Lommel-Seeliger factor mu0 / (mu0 + mu) of a plane skin: an opaque body with a sharp
// boundary returns R exactly (shaders/common/surface.glsl). Off unless the scene has it.
struct Surface {
  double weight = 1.0;      // [0, 1]: the surface's largest share
  double gradient = 0.1;    // (0, 100]: value range per voxel at which P = (1 - 1/e) weight
  double specular = 0.0;    // [0, 1]: the Blinn-Phong lobe's share of the reflectance
  double shininess = 32.0;  // [1, 10000]: the lobe's exponent

  friend bool operator==(const Surface&, const Surface&) = default;
};

struct Scene {
  VolumeRef volume;
  Camera camera;
  Light light;                     // the first light (the only one of a `light` document)
  std::vector<Light> more_lights;  // `lights` beyond the first: at most kMaxLights - 1
  TransferFunction transfer_function;
  Phase phase;
  Image image;
  Quality quality;
  Clip clip;
  std::optional<Surface> surface;  // unset: no surface term

  friend bool operator==(const Scene&, const Scene&) = default;
};

// Parses and validates a scene document. Every field but "volume" is optional. Unknown
// fields, wrong types and out-of-range numbers are errors naming the field ("camera.fov_y_deg").
// Error codes: malformed_json (text only, with the byte offset; also a key repeated in one
// object), invalid_type, unknown_field, missing_field, out_of_range, invalid_value,
// unsupported. On success light.direction is a unit vector (the default one too) and
// transfer_function.points is sorted by strictly increasing value.
Result<Scene> parse_scene(const nlohmann::json& document, const Limits& limits = {});
Result<Scene> parse_scene_text(std::string_view text, const Limits& limits = {});

// The canonical document of a scene: every field present, defaults filled in, stable key
// order. parse_scene(to_json(s)) == s for every scene parse_scene returns (a hand-built Scene
// must have a unit light.direction, and the VolumeRef members its kind does not use, the
// MieSpec members its source and distribution do not use, and phase.mie and phase.hg_weight
// of a model other than mie, left at their defaults). phase.mie and phase.hg_weight are
// written for model mie only; clip only where it differs from the default (no clipping), so
// that a scene without clipping keeps the document, hash and ETag it had before clipping.
// One light is written as `light`, several as `lights` (then without `light`).
nlohmann::json to_json(const Scene& scene);

// FNV-1a 64 of `text`, as 16 lower-case hex digits: stable across runs, machines and replicas.
std::string fnv1a_hex(std::string_view text);
// The scene's identity: fnv1a_hex of its canonical document (to_json(s).dump()). Two frames
// with the same hash were asked for by the same scene.
std::string canonical_hash(const Scene& scene);

// The document's spelling of each enum value ("png", "hg", "float16", ...).
std::string_view to_string(ImageFormat format);
std::string_view to_string(PhaseModel model);
std::string_view to_string(Precision precision);
std::string_view to_string(MultipleScattering mode);

struct Scene;
// Why a scene's multiple scattering cannot be modelled (Quality::multiple_scattering), or
// nothing where it can: every light directional with its shadows on, phase model hg or
// isotropic with normalization "normalized", g constant.
std::optional<std::string> multiple_scattering_unsupported(const Scene& scene);
std::string_view to_string(Projection projection);
std::string_view to_string(ClipSpace space);
std::string_view to_string(ClipShadows shadows);
std::string_view to_string(Normalization normalization);
std::string_view to_string(GSource g_source);
std::string_view to_string(MieSource source);
std::string_view to_string(DropletDistribution distribution);
std::string_view to_string(MieExtinction extinction);
std::string_view to_string(UnlistedLabels unlisted);

// "png", "exr", "jpeg" or its alias "jpg" (e.g. from an output file's extension); nullopt for
// anything else.
std::optional<ImageFormat> parse_image_format(std::string_view name);

}  // namespace penumbra::protocol
