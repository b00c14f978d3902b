// Parsing, validation and canonical serialisation of the scene document (DESIGN.md 2a).
//
// The reader records the first error it meets and turns every later read into a no-op, so the
// section readers below read as a plain list of fields and check for failure once.
#include "penumbra/protocol/scene.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <span>

namespace penumbra::protocol {
namespace {

using nlohmann::json;

// ---- Names ----------------------------------------------------------------------------------

template <class E>
struct EnumName {
  std::string_view name;
  E value;
  bool alias = false;  // accepted on input, never written or listed
};

constexpr EnumName<Projection> kProjections[] = {{"perspective", Projection::perspective},
                                                 {"orthographic", Projection::orthographic}};
constexpr EnumName<PhaseModel> kPhaseModels[] = {
    {"isotropic", PhaseModel::isotropic}, {"hg", PhaseModel::hg}, {"mie", PhaseModel::mie}};
constexpr EnumName<Normalization> kNormalizations[] = {
    {"renormalized", Normalization::renormalized}, {"normalized", Normalization::normalized}};
constexpr EnumName<GSource> kGSources[] = {{"constant", GSource::constant},
                                           {"transfer_function", GSource::transfer_function},
                                           {"one_minus_alpha", GSource::one_minus_alpha}};
constexpr EnumName<ImageFormat> kImageFormats[] = {{"png", ImageFormat::png},
                                                   {"exr", ImageFormat::exr},
                                                   {"jpeg", ImageFormat::jpeg},
                                                   {"jpg", ImageFormat::jpeg, true}};
constexpr EnumName<Precision> kPrecisions[] = {{"float32", Precision::float32},
                                               {"float16", Precision::float16}};
constexpr std::string_view kBuiltins[] = {"cloud", "box", "sphere", "shell"};

template <class E>
std::string_view name_of(std::span<const EnumName<E>> names, E value) {
  for (const EnumName<E>& entry : names) {
    if (entry.value == value && !entry.alias) return entry.name;
  }
  return "unknown";  // unreachable for a valid enum value
}

constexpr std::string_view kSceneFields[] = {"volume", "camera", "light",  "transfer_function",
                                             "phase",  "image",  "quality"};
constexpr std::string_view kVolumeFields[] = {"id", "builtin", "size", "path"};
constexpr std::string_view kCameraFields[] = {"projection", "position",  "target",
                                              "up",         "fov_y_deg", "height"};
constexpr std::string_view kLightFields[] = {"type", "direction", "color", "intensity", "ambient"};
constexpr std::string_view kTransferFunctionFields[] = {"points", "opacity_unit_distance"};
constexpr std::string_view kPointFields[] = {"value", "color", "opacity", "g"};
constexpr std::string_view kPhaseFields[] = {"model", "g", "normalization", "g_source"};
constexpr std::string_view kImageFields[] = {"width", "height", "format", "background", "exposure"};
constexpr std::string_view kQualityFields[] = {"slices", "light_resolution", "precision",
                                               "max_error"};

// ---- Limits that are not in Limits because they are physics, not policy ----------------------

constexpr double kMaxRadiance = 1e6;         // light colour, intensity, ambient, background
constexpr double kMaxG = 0.9999;             // |g|: Henyey-Greenstein degenerates at |g| = 1
constexpr double kMinCameraDistance = 1e-9;  // world units between position and target
constexpr double kMinParallelSine = 1e-6;    // |sin| between up and the view direction
constexpr double kMinDirectionLength = 1e-12;
// A direction this close to unit length is kept bit for bit: renormalising a normalised vector
// can move its last bit, which would break parse_scene(to_json(s)) == s.
constexpr double kUnitTolerance = 1e-14;
constexpr std::size_t kMaxIdLength = 128;
constexpr std::size_t kMaxPathLength = 4096;
constexpr const char* kGNote =
    " (Henyey-Greenstein degenerates at |g| = 1, so the limit is 0.9999)";

// ---- Messages -------------------------------------------------------------------------------

std::string format_number(double value) {
  if (std::isnan(value)) return "NaN";
  if (std::isinf(value)) return value > 0 ? "Infinity" : "-Infinity";
  if (value == std::trunc(value) && std::abs(value) < 1e15) {
    return std::to_string(static_cast<long long>(value));
  }
  char text[32];
  const auto [end, ec] = std::to_chars(text, text + sizeof text, value);
  return std::string(text, end);
}

// The offending value as a user would recognise it in their document.
std::string describe(const json& value) {
  switch (value.type()) {
    case json::value_t::string: {
      std::string text = value.get_ref<const std::string&>();
      const bool long_text = text.size() > 40;
      if (long_text) text.resize(40);
      return json(text).dump(-1, ' ', false, json::error_handler_t::replace) +
             (long_text ? "..." : "");
    }
    case json::value_t::boolean:
      return value.get<bool>() ? "true" : "false";
    case json::value_t::null:
      return "null";
    case json::value_t::object:
      return "an object";
    case json::value_t::array:
      return "an array of " + std::to_string(value.size()) + " entries";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
      return value.dump();
    case json::value_t::number_float:
      return format_number(value.get<double>());
    default:
      return "an unsupported value";
  }
}

std::string child(std::string_view parent, std::string_view key) {
  return parent.empty() ? std::string(key) : std::string(parent) + "." + std::string(key);
}

std::string element(std::string_view parent, std::size_t index) {
  return std::string(parent) + "[" + std::to_string(index) + "]";
}

template <class Items>
std::string join(const Items& items, std::string_view quote) {
  std::string text;
  for (const auto& item : items) {
    if (!text.empty()) text += ", ";
    text += std::string(quote) + std::string(item) + std::string(quote);
  }
  return text;
}

// An interval of allowed numbers, printed the way the messages show it: "(0, 170)", "[0, 1]".
struct Range {
  double low;
  double high;
  bool low_open = false;
  bool high_open = false;

  bool contains(double v) const {
    return (low_open ? v > low : v >= low) && (high_open ? v < high : v <= high);
  }
  bool unbounded() const {
    return low == std::numeric_limits<double>::lowest() &&
           high == std::numeric_limits<double>::max();
  }
  // "a number in [0, 1]", "an integer in [1, 4096]" or, without bounds, "a finite number".
  std::string allowed(std::string_view what) const {
    if (unbounded()) return "a finite number";
    return std::string(what) + " in " + (low_open ? "(" : "[") + format_number(low) + ", " +
           format_number(high) + (high_open ? ")" : "]");
  }
};

constexpr Range closed(double low, double high) { return {low, high, false, false}; }
constexpr Range open(double low, double high) { return {low, high, true, true}; }
constexpr Range open_closed(double low, double high) { return {low, high, true, false}; }
constexpr Range kAnyFinite =
    closed(std::numeric_limits<double>::lowest(), std::numeric_limits<double>::max());
constexpr Range kUnit = closed(0.0, 1.0);
constexpr Range kRadiance = closed(0.0, kMaxRadiance);
constexpr Range kG = closed(-kMaxG, kMaxG);

Vec3 operator-(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double length(const Vec3& v) { return std::hypot(v[0], v[1], v[2]); }
Vec3 scaled(const Vec3& v, double s) { return {v[0] * s, v[1] * s, v[2] * s}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// ---- The reader -----------------------------------------------------------------------------

// A value in the document and its dotted path; value is null when the key is absent.
struct Field {
  const json* value;
  std::string name;
};

Field at(const Field& object, std::string_view key) {
  const auto it = object.value->find(key);
  return {it == object.value->end() ? nullptr : &*it, child(object.name, key)};
}

class SceneReader {
 public:
  explicit SceneReader(const Limits& limits) : limits_(limits) {}

  Result<Scene> read(const json& document) {
    Scene scene;
    const Field root{&document, ""};
    if (object(root, kSceneFields)) {
      volume(at(root, "volume"), scene.volume);
      camera(at(root, "camera"), scene.camera);
      light(at(root, "light"), scene.light);
      transfer_function(at(root, "transfer_function"), scene.transfer_function);
      phase(at(root, "phase"), scene.phase);
      image(at(root, "image"), scene.image);
      quality(at(root, "quality"), scene.quality);
    }
    if (error_) return *error_;
    return scene;
  }

 private:
  void fail(std::string code, std::string field, std::string message) {
    if (!error_) error_ = Error{std::move(code), std::move(message), std::move(field)};
  }

  // True when the field is present, is an object and holds only the allowed keys.
  bool object(const Field& field, std::span<const std::string_view> allowed) {
    if (error_ || !field.value) return false;
    const std::string label = field.name.empty() ? "the scene document" : field.name;
    if (!field.value->is_object()) {
      fail("invalid_type", field.name,
           label + " must be a JSON object, got " + describe(*field.value));
      return false;
    }
    for (const auto& [key, value] : field.value->items()) {
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
        fail("unknown_field", child(field.name, key),
             child(field.name, key) + " is not a known field; " + label + " allows " +
                 join(allowed, "") + " (unknown fields are errors, not ignored)");
        return false;
      }
    }
    return true;
  }

  // Reads a JSON number in `range`; `note` explains the range where it is not obvious.
  bool number(const Field& field, Range range, double& out, std::string_view note = {}) {
    if (error_ || !field.value) return false;
    const json& value = *field.value;
    const auto complain = [&](const char* code) {
      fail(code, field.name,
           field.name + " must be " + range.allowed("a number") + ", got " + describe(value) +
               std::string(note));
    };
    if (!value.is_number()) {
      complain("invalid_type");
      return false;
    }
    const double parsed = value.get<double>();
    if (!std::isfinite(parsed) || !range.contains(parsed)) {
      complain("out_of_range");
      return false;
    }
    out = parsed;
    return true;
  }

  void number(const Field& field, Range range, std::optional<double>& out) {
    double parsed = 0.0;
    if (number(field, range, parsed)) out = parsed;
  }

  // Reads a count. A float with an integral value (64.0) is accepted: JSON does not tell the
  // two apart and some encoders write every number with a decimal point.
  bool integer(const Field& field, int low, int high, int& out) {
    if (error_ || !field.value) return false;
    const json& value = *field.value;
    const auto complain = [&](const char* code) {
      fail(code, field.name,
           field.name + " must be " + closed(low, high).allowed("an integer") + ", got " +
               describe(value));
    };
    const double parsed = value.is_number() ? value.get<double>() : 0.0;
    if (!value.is_number() || (std::isfinite(parsed) && parsed != std::trunc(parsed))) {
      complain("invalid_type");
      return false;
    }
    if (!std::isfinite(parsed) || parsed < low || parsed > high) {
      complain("out_of_range");
      return false;
    }
    out = static_cast<int>(parsed);
    return true;
  }

  void integer(const Field& field, int low, int high, std::optional<int>& out) {
    int parsed = 0;
    if (integer(field, low, high, parsed)) out = parsed;
  }

  template <std::size_t N>
  bool vector(const Field& field, const std::array<Range, N>& ranges, std::array<double, N>& out) {
    if (error_ || !field.value) return false;
    const json& value = *field.value;
    const std::string shape = "an array of " + std::to_string(N) + " numbers";
    if (!value.is_array()) {
      fail("invalid_type", field.name,
           field.name + " must be " + shape + ", got " + describe(value));
      return false;
    }
    if (value.size() != N) {
      fail("invalid_value", field.name,
           field.name + " must be " + shape + ", got " + describe(value));
      return false;
    }
    for (std::size_t i = 0; i < N; ++i) {
      if (!number({&value[i], element(field.name, i)}, ranges[i], out[i])) return false;
    }
    return true;
  }

  template <std::size_t N>
  bool vector(const Field& field, Range range, std::array<double, N>& out) {
    std::array<Range, N> ranges;
    ranges.fill(range);
    return vector(field, ranges, out);
  }

  bool string(const Field& field, std::string& out) {
    if (error_ || !field.value) return false;
    if (!field.value->is_string()) {
      fail("invalid_type", field.name,
           field.name + " must be a string, got " + describe(*field.value));
      return false;
    }
    out = field.value->get<std::string>();
    return true;
  }

  template <class E, std::size_t N>
  void enumeration(const Field& field, const EnumName<E> (&names)[N], E& out) {
    std::string text;
    if (!string(field, text)) return;
    for (const EnumName<E>& entry : names) {
      if (entry.name == text) {
        out = entry.value;
        return;
      }
    }
    std::vector<std::string_view> listed;
    for (const EnumName<E>& entry : names) {
      if (!entry.alias) listed.push_back(entry.name);
    }
    fail("invalid_value", field.name,
         field.name + " must be one of " + join(listed, "\"") + ", got " + describe(*field.value));
  }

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
    const int kinds =
        int(object.contains("id")) + int(object.contains("builtin")) + int(object.contains("path"));
    if (kinds != 1) {
      return fail("invalid_value", field.name,
                  "volume must name exactly one of id, builtin or path, got " +
                      (kinds == 0 ? std::string("none") : std::to_string(kinds) + " of them"));
    }
    if (object.contains("size") && !object.contains("builtin")) {
      return fail("invalid_value", child(field.name, "size"),
                  "volume.size is only allowed with volume.builtin (the size of a stored or "
                  "file volume comes from its data)");
    }
    if (const Field id = at(field, "id"); id.value) {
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

  void light(const Field& field, Light& light) {
    if (object(field, kLightFields)) {
      const Field type = at(field, "type");
      if (string(type, light.type) && light.type != "directional") {
        fail("unsupported", type.name,
             "light.type " + describe(*type.value) +
                 " is not supported; the only supported type is \"directional\"");
      }
      vector(at(field, "direction"), kAnyFinite, light.direction);
      vector(at(field, "color"), kRadiance, light.color);
      number(at(field, "intensity"), kRadiance, light.intensity);
      number(at(field, "ambient"), kRadiance, light.ambient);
    }
    if (error_) return;
    // The default direction is normalised here too, so code downstream never has to.
    const double direction_length = length(light.direction);
    if (!(direction_length > kMinDirectionLength)) {
      return fail("invalid_value", child(field.name, "direction"),
                  "light.direction must be a non-zero vector (it points from the scene toward "
                  "the light)");
    }
    if (std::abs(direction_length - 1.0) > kUnitTolerance) {
      light.direction = scaled(light.direction, 1.0 / direction_length);
    }
  }

  void transfer_function(const Field& field, TransferFunction& tf) {
    if (!object(field, kTransferFunctionFields)) return;
    points(at(field, "points"), tf.points);
    number(at(field, "opacity_unit_distance"), open_closed(0.0, 1e3), tf.opacity_unit_distance);
  }

  void points(const Field& field, std::vector<TfPoint>& out) {
    if (error_ || !field.value) return;
    const json& array = *field.value;
    const std::string allowed =
        "an array of 1 to " + std::to_string(limits_.max_tf_points) + " points";
    if (!array.is_array()) {
      return fail("invalid_type", field.name,
                  field.name + " must be " + allowed + ", got " + describe(array));
    }
    if (array.empty() || array.size() > std::size_t(std::max(limits_.max_tf_points, 0))) {
      return fail("out_of_range", field.name,
                  field.name + " must be " + allowed + " (omit it for the default ramp), got " +
                      std::to_string(array.size()));
    }
    std::vector<TfPoint> points(array.size());
    for (std::size_t i = 0; i < array.size(); ++i) {
      point({&array[i], element(field.name, i)}, points[i]);
    }
    if (error_) return;

    // A stable sort keeps equal values in document order, so the later one is named.
    std::vector<std::size_t> order(points.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return points[a].value < points[b].value;
    });
    for (std::size_t k = 1; k < order.size(); ++k) {
      if (points[order[k]].value == points[order[k - 1]].value) {
        const std::string first = element(field.name, order[k - 1]);
        const std::string second = element(field.name, order[k]);
        return fail("invalid_value", second + ".value",
                    second + ".value " + format_number(points[order[k]].value) +
                        " repeats the value of " + first + "; each point needs a distinct value");
      }
    }
    out.clear();
    for (std::size_t index : order) out.push_back(points[index]);
  }

  void point(const Field& field, TfPoint& point) {
    if (error_) return;
    if (!field.value->is_object()) {
      return fail("invalid_type", field.name,
                  field.name +
                      " must be a JSON object {\"value\": v, \"color\": [r, g, b], "
                      "\"opacity\": a, \"g\": g}, got " +
                      describe(*field.value));
    }
    if (!object(field, kPointFields)) return;
    const Field value = at(field, "value");
    if (!value.value) {
      return fail("missing_field", value.name,
                  value.name + " is required: the scalar, in the volume's units, this point maps");
    }
    number(value, kAnyFinite, point.value);
    vector(at(field, "color"), kUnit, point.color);
    number(at(field, "opacity"), kUnit, point.opacity);
    number(at(field, "g"), kG, point.g, kGNote);
  }

  void phase(const Field& field, Phase& phase) {
    if (!object(field, kPhaseFields)) return;
    enumeration(at(field, "model"), kPhaseModels, phase.model);
    number(at(field, "g"), kG, phase.g, kGNote);
    enumeration(at(field, "normalization"), kNormalizations, phase.normalization);
    enumeration(at(field, "g_source"), kGSources, phase.g_source);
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
  }

  const Limits& limits_;
  std::optional<Error> error_;
};

// nlohmann keeps the last of two equal keys without a word; this pass finds them (and syntax
// errors, with their byte offset) before the document is built.
class TextChecker final : public nlohmann::json_sax<json> {
 public:
  std::optional<Error> error;

  bool null() override { return count_element(); }
  bool boolean(bool) override { return count_element(); }
  bool number_integer(number_integer_t) override { return count_element(); }
  bool number_unsigned(number_unsigned_t) override { return count_element(); }
  bool number_float(number_float_t, const string_t&) override { return count_element(); }
  bool string(string_t&) override { return count_element(); }
  bool binary(binary_t&) override { return count_element(); }
  bool start_object(std::size_t) override {
    count_element();
    frames_.push_back({true});
    return true;
  }
  bool key(string_t& key) override {
    Frame& frame = frames_.back();
    if (!frame.keys.insert(key).second) {
      const std::string field = child(path(frames_.size() - 1), key);
      error =
          Error{"malformed_json", field + " appears more than once; give each field once", field};
      return false;
    }
    frame.key = key;
    return true;
  }
  bool end_object() override { return pop(); }
  bool start_array(std::size_t) override {
    count_element();
    frames_.push_back({false});
    return true;
  }
  bool end_array() override { return pop(); }
  bool parse_error(std::size_t byte, const std::string&, const json::exception& e) override {
    std::string detail = e.what();
    // Drop nlohmann's "[json.exception.parse_error.101] " prefix; the rest is for people.
    if (const auto end = detail.find("] "); detail.starts_with("[") && end != std::string::npos) {
      detail.erase(0, end + 2);
    }
    // nlohmann quotes the bytes it read, which may be broken UTF-8; the message must stay
    // printable and encodable as JSON.
    for (char& c : detail) {
      if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
    }
    error =
        Error{"malformed_json",
              "the scene is not valid JSON (at byte " + std::to_string(byte) + "): " + detail, ""};
    return false;
  }

 private:
  struct Frame {
    bool is_object;
    std::set<std::string> keys;  // objects: keys seen so far
    std::string key;             // objects: the current key
    std::size_t count = 0;       // arrays: elements seen so far
  };

  bool count_element() {
    if (!frames_.empty() && !frames_.back().is_object) ++frames_.back().count;
    return true;
  }
  bool pop() {
    frames_.pop_back();
    return true;
  }
  // The dotted path of the value being read in frames_[0, depth).
  std::string path(std::size_t depth) const {
    std::string text;
    for (std::size_t i = 0; i < depth; ++i) {
      const Frame& frame = frames_[i];
      text = frame.is_object ? child(text, frame.key) : element(text, frame.count - 1);
    }
    return text;
  }

  std::vector<Frame> frames_;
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
  try {
    TextChecker checker;
    if (!json::sax_parse(text, &checker) || checker.error) {
      if (checker.error) return *checker.error;
      return Error{"malformed_json", "the scene is not valid JSON", ""};
    }
    return parse_scene(json::parse(text), limits);
  } catch (const json::exception& e) {
    return Error{"malformed_json", std::string("the scene is not valid JSON: ") + e.what(), ""};
  }
}

json to_json(const Scene& scene) {
  json volume = json::object();
  switch (scene.volume.kind) {
    case VolumeRef::Kind::id:
      volume["id"] = scene.volume.id;
      break;
    case VolumeRef::Kind::builtin:
      volume["builtin"] = scene.volume.builtin;
      volume["size"] = scene.volume.size;
      break;
    case VolumeRef::Kind::path:
      volume["path"] = scene.volume.path;
      break;
  }

  const Camera& c = scene.camera;
  const json camera = {{"projection", to_string(c.projection)},
                       {"position", c.position},
                       {"target", c.target},
                       {"up", c.up},
                       {"fov_y_deg", c.fov_y_deg},
                       {"height", c.height}};

  const Light& l = scene.light;
  const json light = {{"type", l.type},
                      {"direction", l.direction},
                      {"color", l.color},
                      {"intensity", l.intensity},
                      {"ambient", l.ambient}};

  json transfer_function = json::object();
  if (!scene.transfer_function.points.empty()) {
    json points = json::array();
    for (const TfPoint& p : scene.transfer_function.points) {
      points.push_back(
          json{{"value", p.value}, {"color", p.color}, {"opacity", p.opacity}, {"g", p.g}});
    }
    transfer_function["points"] = std::move(points);
  }
  if (scene.transfer_function.opacity_unit_distance) {
    transfer_function["opacity_unit_distance"] = *scene.transfer_function.opacity_unit_distance;
  }

  const Phase& ph = scene.phase;
  const json phase = {{"model", to_string(ph.model)},
                      {"g", ph.g},
                      {"normalization", to_string(ph.normalization)},
                      {"g_source", to_string(ph.g_source)}};

  const Image& im = scene.image;
  const json image = {{"width", im.width},
                      {"height", im.height},
                      {"format", to_string(im.format)},
                      {"background", im.background},
                      {"exposure", im.exposure}};

  const Quality& q = scene.quality;
  json quality = {{"precision", to_string(q.precision)}, {"max_error", q.max_error}};
  if (q.slices) quality["slices"] = *q.slices;
  if (q.light_resolution) quality["light_resolution"] = *q.light_resolution;

  return {{"volume", std::move(volume)},
          {"camera", camera},
          {"light", light},
          {"transfer_function", std::move(transfer_function)},
          {"phase", phase},
          {"image", image},
          {"quality", std::move(quality)}};
}

std::string_view to_string(ImageFormat format) {
  return name_of<ImageFormat>(kImageFormats, format);
}
std::string_view to_string(PhaseModel model) { return name_of<PhaseModel>(kPhaseModels, model); }
std::string_view to_string(Precision precision) {
  return name_of<Precision>(kPrecisions, precision);
}
std::string_view to_string(Projection projection) {
  return name_of<Projection>(kProjections, projection);
}
std::string_view to_string(Normalization normalization) {
  return name_of<Normalization>(kNormalizations, normalization);
}
std::string_view to_string(GSource g_source) { return name_of<GSource>(kGSources, g_source); }

std::optional<ImageFormat> parse_image_format(std::string_view name) {
  for (const EnumName<ImageFormat>& entry : kImageFormats) {
    if (entry.name == name) return entry.value;
  }
  return std::nullopt;
}

}  // namespace penumbra::protocol
