// Parsing and validation of the scene document (DESIGN.md 2a). The typed field reads are in
// field_reader.h, the text pre-pass and the messages' spelling of JSON in json_text.h, the
// canonical writer in scene_json.cpp.
//
// The reader records the first error it meets and turns every later read into a no-op, so the
// section readers below read as a plain list of fields and check for failure once.
#include "penumbra/protocol/scene.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>
#include <span>
#include <vector>

#include "field_reader.h"
#include "json_text.h"
#include "label_reader.h"
#include "penumbra/protocol/json_parse.h"
#include "point_reader.h"
#include "scene_names.h"

namespace penumbra::protocol {
namespace {

using nlohmann::json;

using detail::at;
using detail::child;
using detail::closed;
using detail::describe;
using detail::element;
using detail::EnumName;
using detail::Field;
using detail::format_number;
using detail::join;
using detail::kAnyFinite;
using detail::kClipShadows;
using detail::kClipSpaces;
using detail::kFalloffs;
using detail::kG;
using detail::kGNote;
using detail::kGSources;
using detail::kImageFormats;
using detail::kMultipleScattering;
using detail::kNormalizations;
using detail::kPhaseModels;
using detail::kPrecisions;
using detail::kProjections;
using detail::kUnit;
using detail::open;
using detail::open_closed;
using detail::Range;

// ---- Names ----------------------------------------------------------------------------------

constexpr std::string_view kBuiltins[] = {"cloud", "box", "sphere", "shell"};

constexpr std::string_view kSceneFields[] = {
    "volume", "camera", "light",   "lights", "transfer_function",
    "phase",  "image",  "quality", "clip",   "surface"};
constexpr std::string_view kVolumeFields[] = {"id",     "builtin", "size",   "path",
                                              "series", "index",   "labels", "downsample"};
constexpr std::string_view kCameraFields[] = {"projection", "position",  "target",
                                              "up",         "fov_y_deg", "height"};
constexpr std::string_view kLightFields[] = {
    "type",     "direction", "color",  "intensity",      "ambient",      "shadows",
    "position", "falloff",   "target", "cone_angle_deg", "cone_softness"};
// The fields of each type besides type, color, intensity, ambient and shadows.
constexpr std::string_view kDirectionalOnly[] = {"direction"};
constexpr std::string_view kPositionalOnly[] = {"position", "falloff"};
constexpr std::string_view kSpotOnly[] = {"target", "cone_angle_deg", "cone_softness"};
constexpr std::string_view kTransferFunctionFields[] = {"points", "opacity_unit_distance",
                                                        "extinction_color"};
constexpr std::string_view kPhaseFields[] = {"model",    "g",   "normalization",
                                             "g_source", "mie", "hg_weight"};
constexpr std::string_view kMieFields[] = {
    "preset",        "table",      "radius_um",   "distribution",  "sigma_ln",
    "v_eff",         "nodes",      "wavelengths", "wavelength_nm", "index",
    "temperature_c", "table_size", "extinction"};
constexpr std::string_view kImageFields[] = {"width", "height", "format", "background", "exposure"};
constexpr std::string_view kClipFields[] = {"box", "planes", "shadows"};
constexpr std::string_view kSurfaceFields[] = {"weight", "gradient", "specular", "shininess"};
constexpr std::string_view kClipBoxFields[] = {"min", "max", "space"};
constexpr std::string_view kClipPlaneFields[] = {"point", "normal"};
constexpr std::string_view kQualityFields[] = {"slices",    "light_resolution",    "precision",
                                               "max_error", "multiple_scattering", "preview"};

// ---- Limits that are not in Limits because they are physics, not policy ----------------------

constexpr double kMaxRadiance = 1e6;         // light colour, intensity, ambient, background
constexpr double kMinCameraDistance = 1e-9;  // world units between position and target
constexpr double kMinParallelSine = 1e-6;    // |sin| between up and the view direction
constexpr double kMinDirectionLength = 1e-12;
// A direction this close to unit length is kept bit for bit: renormalising a normalised vector
// can move its last bit, which would break parse_scene(to_json(s)) == s.
constexpr double kUnitTolerance = 1e-14;
constexpr std::size_t kMaxIdLength = 128;
constexpr std::size_t kMaxPathLength = 4096;

constexpr Range kRadiance = closed(0.0, kMaxRadiance);

Vec3 operator-(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double length(const Vec3& v) { return std::hypot(v[0], v[1], v[2]); }
Vec3 scaled(const Vec3& v, double s) { return {v[0] * s, v[1] * s, v[2] * s}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// ---- The reader -----------------------------------------------------------------------------

class SceneReader : detail::PointReader {
 public:
  explicit SceneReader(const Limits& limits) : PointReader(limits) {}

  Result<Scene> read(const json& document) {
    Scene scene;
    const Field root{&document, ""};
    if (object(root, kSceneFields)) {
      volume(at(root, "volume"), scene.volume);
      camera(at(root, "camera"), scene.camera);
      lights(root, scene);
      transfer_function(at(root, "transfer_function"), scene.transfer_function);
      phase(at(root, "phase"), scene.phase);
      image(at(root, "image"), scene.image);
      quality(at(root, "quality"), scene.quality);
      clip(at(root, "clip"), scene.clip);
      surface(at(root, "surface"), scene.surface);
      if (!error_ && scene.transfer_function.extinction_color &&
          scene.phase.mie.extinction == MieExtinction::spectral) {
        fail("invalid_value", "phase.mie.extinction",
             "phase.mie.extinction \"spectral\" and transfer_function.extinction_color both set "
             "the medium's extinction per channel; keep one (the droplets' own, or the colour)");
      }
      if (!error_ && scene.quality.multiple_scattering == MultipleScattering::on)
        if (auto why = multiple_scattering_unsupported(scene))
          fail("unsupported", "quality.multiple_scattering",
               "quality.multiple_scattering \"on\" models directional lights with shadows and "
               "phase hg or isotropic \"normalized\" with a constant g; this scene has " +
                   *why + " (\"auto\" leaves such a scene single-scattering)");
    }
    if (error_) return *error_;
    return scene;
  }

 private:
  // ---- Sections ----

  void volume(const Field& field, VolumeRef& volume) {
    if (error_) return;
    if (!field.value) {
      return fail("missing_field", field.name,
                  "the scene needs a volume: {\"builtin\": \"cloud\"}, {\"id\": \"<id from POST "
                  "/v1/volumes>\"} or {\"path\": \"file.nrrd\"}");
    }
    if (!object(field, kVolumeFields)) return;
    const json& object = *field.value;
    const int kinds = int(object.contains("id")) + int(object.contains("builtin")) +
                      int(object.contains("path")) + int(object.contains("series"));
    if (kinds != 1) {
      return fail("invalid_value", field.name,
                  "volume must name exactly one of id, builtin, path or series, got " +
                      (kinds == 0 ? std::string("none") : std::to_string(kinds) + " of them"));
    }
    if (object.contains("size") && !object.contains("builtin")) {
      return fail("invalid_value", child(field.name, "size"),
                  "volume.size is only allowed with volume.builtin (the size of a stored or "
                  "file volume comes from its data)");
    }
    if (object.contains("index") && !object.contains("series")) {
      return fail("invalid_value", child(field.name, "index"),
                  "volume.index is only allowed with volume.series (the frame of a series)");
    }
    if (const Field series = at(field, "series"); series.value) {
      volume.kind = VolumeRef::Kind::series;
      read_series(series, at(field, "index"), volume);
    } else if (const Field id = at(field, "id"); id.value) {
      volume.kind = VolumeRef::Kind::id;
      if (string(id, volume.id) && !valid_id(volume.id)) {
        fail("invalid_value", id.name,
             "volume.id must be 1 to 128 characters from A-Z, a-z, 0-9, ':', '_' and '-', got " +
                 describe(*id.value));
      }
    } else if (const Field builtin = at(field, "builtin"); builtin.value) {
      volume.kind = VolumeRef::Kind::builtin;
      if (string(builtin, volume.builtin) && std::find(std::begin(kBuiltins), std::end(kBuiltins),
                                                       volume.builtin) == std::end(kBuiltins)) {
        fail("invalid_value", builtin.name,
             "volume.builtin must be one of " + join(kBuiltins, "\"") + ", got " +
                 describe(*builtin.value));
      }
      integer(at(field, "size"), 1, limits_.max_builtin_size, volume.size);
    } else {
      const Field path = at(field, "path");
      volume.kind = VolumeRef::Kind::path;
      if (string(path, volume.path) &&
          (volume.path.empty() || volume.path.size() > kMaxPathLength ||
           volume.path.find('\0') != std::string::npos)) {
        fail("invalid_value", path.name,
             "volume.path must be a non-empty file path of at most 4096 bytes without NUL, got " +
                 describe(*path.value));
      }
    }
    if (const Field labels = at(field, "labels"); labels.value && !error_) {
      volume.labels.emplace();
      if (auto e = detail::read_label_map(labels, limits_, *volume.labels)) error_ = std::move(e);
    }
    if (const Field factors = at(field, "downsample"); factors.value && !error_) {
      read_downsample(factors, volume.downsample);
      if (!error_ && volume.downsampled() && volume.labels)
        fail("unsupported", factors.name,
             "volume.downsample cannot be combined with volume.labels: a label map has the "
             "volume's own dims and is never box-averaged");
    }
  }

  // volume.downsample: n, or [nx, ny, nz], each 1 .. kMaxDownsample.
  void read_downsample(const Field& field, std::array<int, 3>& out) {
    const json& value = *field.value;
    if (value.is_array()) {
      if (value.size() != 3)
        return fail("invalid_value", field.name,
                    "volume.downsample must be an integer or an array of 3 integers (voxels "
                    "averaged per axis), got " +
                        describe(value));
      for (std::size_t i = 0; i < 3 && !error_; ++i)
        integer(Field{&value[i], element(field.name, i)}, 1, kMaxDownsample, out[i]);
      return;
    }
    int n = 1;
    if (integer(field, 1, kMaxDownsample, n)) out = {n, n, n};
  }

  // volume.series: the frames' ids in order, and the one shown.
  void read_series(const Field& field, const Field& index, VolumeRef& volume) {
    const json& array = *field.value;
    const std::string allowed = "an array of 1 to " + std::to_string(kMaxSeriesFrames) +
                                " volume ids (the frames, in order)";
    if (!array.is_array())
      return fail("invalid_type", field.name,
                  field.name + " must be " + allowed + ", got " + describe(array));
    if (array.empty() || array.size() > std::size_t(kMaxSeriesFrames))
      return fail("out_of_range", field.name,
                  field.name + " must be " + allowed + ", got " + std::to_string(array.size()));
    volume.series.resize(array.size());
    for (std::size_t i = 0; i < array.size(); ++i) {
      const Field id{&array[i], element(field.name, i)};
      if (string(id, volume.series[i]) && !valid_id(volume.series[i]))
        fail("invalid_value", id.name,
             id.name +
                 " must be a volume id (1 to 128 characters from A-Z, a-z, 0-9, ':', '_' "
                 "and '-'), got " +
                 describe(*id.value));
    }
    integer(index, 0, int(array.size()) - 1, volume.index);
  }

  // Phase-table ids are SHA-256 content hashes chosen by the server.
  static bool valid_table_id(std::string_view id) {
    return id.size() == 64 && std::all_of(id.begin(), id.end(), [](char c) {
             return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
           });
  }

  // Ids are content hashes or names chosen by the server; the alphabet keeps them from ever
  // being read as paths ('/', '.') or needing escaping in URLs.
  static bool valid_id(std::string_view id) {
    if (id.empty() || id.size() > kMaxIdLength) return false;
    return std::all_of(id.begin(), id.end(), [](char c) {
      return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
             c == ':' || c == '_' || c == '-';
    });
  }

  void camera(const Field& field, Camera& camera) {
    if (!object(field, kCameraFields)) return;
    const Range coordinate = closed(-limits_.max_abs_coordinate, limits_.max_abs_coordinate);
    enumeration(at(field, "projection"), kProjections, camera.projection);
    vector(at(field, "position"), coordinate, camera.position);
    vector(at(field, "target"), coordinate, camera.target);
    vector(at(field, "up"), coordinate, camera.up);
    number(at(field, "fov_y_deg"), open(0.0, 170.0), camera.fov_y_deg);
    number(at(field, "height"), open_closed(0.0, 1e6), camera.height);
    if (error_) return;

    const Vec3 view = camera.target - camera.position;
    const double distance = length(view);
    if (!(distance > kMinCameraDistance)) {
      return fail("invalid_value", child(field.name, "target"),
                  "camera.target must differ from camera.position (more than 1e-9 apart), so "
                  "that the camera has a view direction");
    }
    const double up_length = length(camera.up);
    if (!(up_length > kMinDirectionLength)) {
      return fail("invalid_value", child(field.name, "up"),
                  "camera.up must be a non-zero vector across the view direction");
    }
    const Vec3 side = cross(scaled(view, 1.0 / distance), scaled(camera.up, 1.0 / up_length));
    if (!(length(side) > kMinParallelSine)) {
      fail("invalid_value", child(field.name, "up"),
           "camera.up must not be parallel to the view direction (camera.target - "
           "camera.position); pick an up vector across the view, e.g. [0, 1, 0] for a level view");
    }
  }

  // `light` (one light) or `lights` (an array of 1 to kMaxLights of the same objects).
  void lights(const Field& root, Scene& scene) {
    const Field one = at(root, "light"), several = at(root, "lights");
    if (!several.value) return light(one, scene.light);
    if (one.value) {
      return fail("invalid_value", several.name,
                  "light and lights both given: a scene has either one light (light) or an "
                  "array of up to " +
                      std::to_string(kMaxLights) + " (lights)");
    }
    const json& array = *several.value;
    const std::string allowed = "an array of 1 to " + std::to_string(kMaxLights) +
                                " lights {\"direction\": [x, y, z], \"color\": [r, g, b], ...}";
    if (!array.is_array())
      return fail("invalid_type", several.name,
                  "lights must be " + allowed + ", got " + describe(array));
    if (array.empty() || array.size() > std::size_t(kMaxLights))
      return fail("out_of_range", several.name,
                  "lights must be " + allowed + ", got " + std::to_string(array.size()));
    for (std::size_t i = 0; i < array.size() && !error_; ++i) {
      const Field element_field{&array[i], element(several.name, i)};
      if (!array[i].is_object()) {
        return fail("invalid_type", element_field.name,
                    element_field.name + " must be a light object, got " + describe(array[i]));
      }
      Light& l = i == 0 ? scene.light : scene.more_lights.emplace_back();
      light(element_field, l);
    }
  }

  void light(const Field& field, Light& light) {
    if (object(field, kLightFields)) {
      const Field type = at(field, "type");
      if (string(type, light.type) && light.type != "directional" && light.type != "point" &&
          light.type != "spot") {
        fail("unsupported", type.name,
             type.name + " " + describe(*type.value) +
                 " is not supported; the supported types are \"directional\", \"point\" and "
                 "\"spot\"");
      }
      if (error_) return;
      const bool positional = light.type != "directional", spot = light.type == "spot";
      // A field of another type's is an error, not ignored: a user who sets a point light's
      // direction expects it to do something.
      const auto not_for = [&](std::span<const std::string_view> names, const char* which) {
        for (std::string_view name : names) {
          const Field f = at(field, std::string(name));
          if (f.value && !error_)
            fail("invalid_value", f.name,
                 f.name + " is for " + which + " lights; this light is \"" + light.type + "\"" +
                     (name == "direction" ? " (it lights each point from its position)" : ""));
        }
      };
      if (positional) not_for(kDirectionalOnly, "directional");
      if (!positional) not_for(kPositionalOnly, "point and spot");
      if (!spot) not_for(kSpotOnly, "spot");
      if (error_) return;
      const Range coordinate = closed(-limits_.max_abs_coordinate, limits_.max_abs_coordinate);
      if (positional) {
        const Field position = at(field, "position");
        if (!position.value)
          return fail("missing_field", position.name,
                      position.name + " is required for a " + light.type +
                          " light: where the light is, [x, y, z] in world units");
        vector(position, coordinate, light.position);
        enumeration(at(field, "falloff"), kFalloffs, light.falloff);
      } else {
        vector(at(field, "direction"), kAnyFinite, light.direction);
      }
      if (spot) {
        vector(at(field, "target"), coordinate, light.target);
        number(at(field, "cone_angle_deg"), open_closed(0.0, 180.0), light.cone_angle_deg);
        number(at(field, "cone_softness"), kUnit, light.cone_softness);
      }
      vector(at(field, "color"), kRadiance, light.color);
      number(at(field, "intensity"), kRadiance, light.intensity);
      number(at(field, "ambient"), kRadiance, light.ambient);
      boolean(at(field, "shadows"), light.shadows);
    }
    if (error_) return;
    if (light.type == "spot" && !(length(light.target - light.position) > kMinCameraDistance)) {
      return fail("invalid_value", child(field.name, "target"),
                  child(field.name, "target") + " must differ from " +
                      child(field.name, "position") + " (the spot is aimed from one at the other)");
    }
    if (light.type != "directional") {
      // Toward the light from the box centre, or from the light's aim where it sits at the centre.
      const Vec3 from_centre = light.position, from_aim = light.position - light.target;
      const Vec3 toward = length(from_centre) > kMinDirectionLength ? from_centre
                          : length(from_aim) > kMinDirectionLength  ? from_aim
                                                                    : Vec3{0.0, 1.0, 0.0};
      light.direction = scaled(toward, 1.0 / length(toward));
      return;
    }
    // The default direction is normalised here too, so code downstream never has to.
    const double direction_length = length(light.direction);
    if (!(direction_length > kMinDirectionLength)) {
      return fail("invalid_value", child(field.name, "direction"),
                  child(field.name, "direction") +
                      " must be a non-zero vector (it points from the scene toward the light)");
    }
    if (std::abs(direction_length - 1.0) > kUnitTolerance) {
      light.direction = scaled(light.direction, 1.0 / direction_length);
    }
  }

  void transfer_function(const Field& field, TransferFunction& tf) {
    if (!object(field, kTransferFunctionFields)) return;
    points(at(field, "points"), tf.points);
    number(at(field, "opacity_unit_distance"), open_closed(0.0, 1e3), tf.opacity_unit_distance);
    extinction_color(at(field, "extinction_color"), tf.extinction_color);
  }

  void extinction_color(const Field& field, std::optional<Vec3>& out) {
    if (error_ || !field.value) return;
    Vec3 k{};
    if (!vector(field, closed(kMinExtinctionColor, kMaxExtinctionColor), k)) return;
    const double most = std::max({k[0], k[1], k[2]}), least = std::min({k[0], k[1], k[2]});
    if (most > kMaxExtinctionRatio * least) {
      return fail("out_of_range", field.name,
                  field.name + " must have its largest channel at most " +
                      format_number(kMaxExtinctionRatio) + " times its smallest, got " +
                      format_number(most) + " / " + format_number(least) +
                      " (the light is carried at the densest channel's extinction)");
    }
    out = k;
  }

  void phase(const Field& field, Phase& phase) {
    if (!object(field, kPhaseFields)) return;
    enumeration(at(field, "model"), kPhaseModels, phase.model);
    number(at(field, "g"), kG, phase.g, kGNote);
    enumeration(at(field, "normalization"), kNormalizations, phase.normalization);
    enumeration(at(field, "g_source"), kGSources, phase.g_source);
    if (error_) return;
    if (phase.model != PhaseModel::mie) {
      for (const char* key : {"mie", "hg_weight"}) {
        if (const Field extra = at(field, key); extra.value) {
          return fail("invalid_value", extra.name,
                      extra.name + " is only used with phase.model \"mie\", got \"" +
                          std::string(to_string(phase.model)) +
                          "\"; remove it (in a merge patch: \"" + key + "\": null)");
        }
      }
      return;
    }
    mie(at(field, "mie"), phase.mie);
    number(at(field, "hg_weight"), kUnit, phase.hg_weight,
           " (the phase function is (1 - hg_weight) * table + hg_weight * HG(g))");
  }

  // phase.mie: exactly one source; each parameter only where the chosen source and
  // distribution use it, so a document never carries a value that changes nothing.
  void mie(const Field& field, MieSpec& mie) {
    if (!object(field, kMieFields)) return;
    const json& object = *field.value;
    const int sources = int(object.contains("preset")) + int(object.contains("table")) +
                        int(object.contains("radius_um"));
    if (sources != 1) {
      return fail("invalid_value", field.name,
                  "phase.mie must name exactly one of preset (" + join(kMiePresets, "\"") +
                      "), table (an id from POST /v1/phase-tables) or radius_um (droplet "
                      "parameters), got " +
                      (sources == 0 ? std::string("none") : std::to_string(sources) + " of them"));
    }
    enumeration(at(field, "extinction"), detail::kMieExtinctions, mie.extinction);
    if (error_) return;
    if (object.contains("table") && mie.extinction == MieExtinction::spectral) {
      return fail("invalid_value", child(field.name, "extinction"),
                  child(field.name, "extinction") +
                      " \"spectral\" needs computed droplets (preset or radius_um): an uploaded "
                      "table holds a phase function, not the droplets' extinction");
    }
    if (!object.contains("radius_um")) {
      const std::string_view source = object.contains("preset") ? "preset" : "table";
      for (const auto& [key, value] : object.items()) {
        if (key != source && key != "extinction") {
          return fail("invalid_value", child(field.name, key),
                      child(field.name, key) + " is only allowed with phase.mie.radius_um (a " +
                          std::string(source) + " fixes its own parameters)");
        }
      }
    }
    if (const Field preset = at(field, "preset"); preset.value) {
      mie.source = MieSource::preset;
      if (string(preset, mie.preset) && std::find(std::begin(kMiePresets), std::end(kMiePresets),
                                                  mie.preset) == std::end(kMiePresets)) {
        fail("invalid_value", preset.name,
             preset.name + " must be one of " + join(kMiePresets, "\"") + ", got " +
                 describe(*preset.value));
      }
      return;
    }
    if (const Field table = at(field, "table"); table.value) {
      mie.source = MieSource::table;
      if (string(table, mie.table) && !valid_table_id(mie.table)) {
        fail("invalid_value", table.name,
             table.name +
                 " must be a phase-table id from POST /v1/phase-tables (64 lowercase hex "
                 "digits), got " +
                 describe(*table.value));
      }
      return;
    }
    mie.source = MieSource::parameters;
    mie_parameters(field, mie);
  }

  void mie_parameters(const Field& field, MieSpec& mie) {
    const json& object = *field.value;
    number(at(field, "radius_um"), open_closed(0.0, 5000.0), mie.radius_um);
    enumeration(at(field, "distribution"), detail::kDistributions, mie.distribution);
    if (error_) return;
    const auto only_with = [&](const char* key, bool used, const char* where) {
      if (!error_ && !used && object.contains(key)) {
        fail("invalid_value", child(field.name, key),
             child(field.name, key) + " is only used " + where);
      }
    };
    using D = DropletDistribution;
    only_with("sigma_ln", mie.distribution == D::lognormal, "with distribution \"lognormal\"");
    only_with("v_eff", mie.distribution == D::gamma, "with distribution \"gamma\"");
    only_with("nodes", mie.distribution != D::mono,
              "with distribution \"lognormal\" or \"gamma\" (one radius needs no quadrature)");
    only_with("temperature_c", !object.contains("index"),
              "for water drops (without phase.mie.index)");
    number(at(field, "sigma_ln"), open_closed(0.0, 1.5), mie.sigma_ln);
    number(at(field, "v_eff"), open(0.0, 0.5), mie.v_eff);
    integer(at(field, "nodes"), 1, 256, mie.nodes);
    integer(at(field, "wavelengths"), 1, 2000, mie.wavelengths);
    number(at(field, "temperature_c"), closed(0.0, 100.0), mie.temperature_c,
           " (liquid water at 1 atm)");
    integer(at(field, "table_size"), 16, 16384, mie.table_size);
    if (const Field index = at(field, "index"); index.value) {
      std::array<double, 2> nk{};
      if (vector(index, std::array{open_closed(0.0, 10.0), closed(0.0, 10.0)}, nk)) mie.index = nk;
    }
    // Water's index (IAPWS R9-97) holds from 200 to 1100 nm; a fixed index anywhere.
    const Field band = at(field, "wavelength_nm");
    const Range allowed = mie.index ? closed(1.0, 1e6) : closed(200.0, 1100.0);
    if (!vector(band, allowed, mie.wavelength_nm) || error_) return;
    const double low = mie.wavelength_nm[0], high = mie.wavelength_nm[1];
    const std::string shown = "[" + format_number(low) + ", " + format_number(high) + "]";
    if (low > high) {
      return fail("invalid_value", band.name,
                  band.name + " must be [min, max] with min <= max, got " + shown);
    }
    // The CIE 1931 colour-matching functions are zero outside 380-780 nm: a band there gives
    // no colour at all (one wavelength is grey and needs no colour).
    if (mie.wavelengths > 1 && !(high > low && low < 780.0 && high > 380.0)) {
      fail("invalid_value", band.name,
           band.name +
               " must overlap 380-780 nm with min < max when wavelengths > 1 (the "
               "colour-matching functions are zero outside), got " +
               shown);
    }
  }

  void image(const Field& field, Image& image) {
    if (!object(field, kImageFields)) return;
    integer(at(field, "width"), 1, limits_.max_image_side, image.width);
    integer(at(field, "height"), 1, limits_.max_image_side, image.height);
    enumeration(at(field, "format"), kImageFormats, image.format);
    vector(at(field, "background"), std::array{kRadiance, kRadiance, kRadiance, kUnit},
           image.background);
    number(at(field, "exposure"), open_closed(0.0, kMaxRadiance), image.exposure);
  }

  void quality(const Field& field, Quality& quality) {
    if (!object(field, kQualityFields)) return;
    integer(at(field, "slices"), 1, limits_.max_slices, quality.slices);
    integer(at(field, "light_resolution"), 8, limits_.max_light_resolution,
            quality.light_resolution);
    enumeration(at(field, "precision"), kPrecisions, quality.precision);
    number(at(field, "max_error"), open_closed(0.0, 1.0), quality.max_error);
    enumeration(at(field, "multiple_scattering"), kMultipleScattering, quality.multiple_scattering);
    boolean(at(field, "preview"), quality.preview);
  }

  void surface(const Field& field, std::optional<Surface>& out) {
    if (error_ || !field.value) return;
    if (!object(field, kSurfaceFields)) return;
    Surface s;
    number(at(field, "weight"), kUnit, s.weight, " (the surface's largest share of scattering)");
    number(at(field, "gradient"), open_closed(0.0, 100.0), s.gradient,
           " (value range per voxel where the surface takes 63% of weight)");
    number(at(field, "specular"), kUnit, s.specular);
    number(at(field, "shininess"), closed(1.0, 1e4), s.shininess);
    if (!error_) out = s;
  }

  void clip(const Field& field, Clip& clip) {
    if (!object(field, kClipFields)) return;
    enumeration(at(field, "shadows"), kClipShadows, clip.shadows);
    if (const Field box = at(field, "box"); box.value && !error_) {
      if (!box.value->is_object()) {
        return fail("invalid_type", box.name,
                    "clip.box must be an object {\"min\": [x, y, z], \"max\": [x, y, z], "
                    "\"space\": \"world\" | \"voxel\"}, got " +
                        describe(*box.value));
      }
      if (!object(box, kClipBoxFields)) return;
      ClipBox b;
      const Range coordinate = closed(-limits_.max_abs_coordinate, limits_.max_abs_coordinate);
      for (const char* key : {"min", "max"}) {
        if (const Field corner = at(box, key); !corner.value)
          return fail("missing_field", corner.name,
                      corner.name + " is required: the box's corner, [x, y, z]");
      }
      vector(at(box, "min"), coordinate, b.min);
      vector(at(box, "max"), coordinate, b.max);
      enumeration(at(box, "space"), kClipSpaces, b.space);
      if (error_) return;
      for (int a = 0; a < 3; ++a) {
        if (!(b.max[a] > b.min[a])) {
          return fail("invalid_value", child(box.name, "max"),
                      "clip.box.max must exceed clip.box.min on every axis, got " +
                          format_number(b.max[a]) + " <= " + format_number(b.min[a]) + " on axis " +
                          std::to_string(a));
        }
      }
      clip.box = b;
    }
    if (const Field planes = at(field, "planes"); planes.value && !error_) {
      const json& array = *planes.value;
      const std::string allowed = "an array of at most " + std::to_string(kMaxClipPlanes) +
                                  " planes {\"point\": [x, y, z], \"normal\": [x, y, z]}";
      if (!array.is_array())
        return fail("invalid_type", planes.name,
                    "clip.planes must be " + allowed + ", got " + describe(array));
      if (array.size() > std::size_t(kMaxClipPlanes))
        return fail("out_of_range", planes.name,
                    "clip.planes must be " + allowed + ", got " + std::to_string(array.size()));
      clip.planes.clear();
      for (std::size_t i = 0; i < array.size() && !error_; ++i) {
        clip.planes.push_back(plane({&array[i], element(planes.name, i)}));
      }
    }
  }

  ClipPlane plane(const Field& field) {
    ClipPlane plane;
    if (!field.value->is_object()) {
      fail("invalid_type", field.name,
           field.name + " must be an object {\"point\": [x, y, z], \"normal\": [x, y, z]}, got " +
               describe(*field.value));
      return plane;
    }
    if (!object(field, kClipPlaneFields)) return plane;
    for (const char* key : {"point", "normal"}) {
      if (const Field part = at(field, key); !part.value) {
        fail("missing_field", part.name,
             part.name + " is required: the plane keeps the side its normal points into");
        return plane;
      }
    }
    const Range coordinate = closed(-limits_.max_abs_coordinate, limits_.max_abs_coordinate);
    vector(at(field, "point"), coordinate, plane.point);
    vector(at(field, "normal"), kAnyFinite, plane.normal);
    if (error_) return plane;
    const double n = length(plane.normal);
    if (!(n > kMinDirectionLength) || !std::isfinite(n)) {
      fail("invalid_value", child(field.name, "normal"),
           child(field.name, "normal") +
               " must be a non-zero vector (it points into the part the plane keeps)");
      return plane;
    }
    if (std::abs(n - 1.0) > kUnitTolerance) plane.normal = scaled(plane.normal, 1.0 / n);
    return plane;
  }
};

}  // namespace

Result<Scene> parse_scene(const json& document, const Limits& limits) {
  try {
    return SceneReader(limits).read(document);
  } catch (const json::exception& e) {
    // The reader checks every type before reading it; this is a bug, reported as bad input
    // rather than thrown across the module boundary.
    return Error{"invalid_value", std::string("the scene could not be read: ") + e.what(), ""};
  }
}

Result<Scene> parse_scene_text(std::string_view text, const Limits& limits) {
  auto document = parse_json_text(text, "the scene");
  if (!document) return document.error();
  return parse_scene(*document, limits);
}

std::optional<ImageFormat> parse_image_format(std::string_view name) {
  for (const EnumName<ImageFormat>& entry : kImageFormats) {
    if (entry.name == name) return entry.value;
  }
  return std::nullopt;
}

}  // namespace penumbra::protocol
