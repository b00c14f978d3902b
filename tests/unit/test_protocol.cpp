// The scene document as a user meets it: JSON text in, a Scene or an Error naming the field out.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "penumbra/protocol/json_parse.h"
#include "penumbra/protocol/scene.h"

namespace penumbra::protocol {
namespace {

using nlohmann::json;

constexpr std::string_view kMinimal = R"({"volume": {"builtin": "cloud"}})";

// A document: `members` as written when it is a whole document ('{...'), else the top-level
// members to add beside a builtin cloud volume.
std::string document(std::string_view members) {
  if (members.starts_with('{')) return std::string(members);
  return R"({"volume": {"builtin": "cloud"}, )" + std::string(members) + "}";
}

Scene parse_ok(std::string_view members, const Limits& limits = {}) {
  Result<Scene> scene = parse_scene_text(document(members), limits);
  EXPECT_TRUE(scene.ok()) << document(members) << "\n-> " << scene.error().code << " "
                          << scene.error().field << ": " << scene.error().message;
  return scene.ok() ? scene.value() : Scene{};
}

// Passes when parsing fails with `code` on `field` and the message contains `message_part`.
template <class T>
testing::AssertionResult fails_with(const Result<T>& scene, std::string_view code,
                                    std::string_view field, std::string_view message_part = {}) {
  if (scene.ok()) return testing::AssertionFailure() << "parsed, expected " << code;
  const Error& e = scene.error();
  if (e.code != code || e.field != field || e.message.find(message_part) == std::string::npos) {
    return testing::AssertionFailure()
           << "got " << e.code << " on '" << e.field << "': " << e.message << "\nwant " << code
           << " on '" << field << "' with \"" << message_part << "\"";
  }
  return testing::AssertionSuccess();
}

double norm(const Vec3& v) { return std::hypot(v[0], v[1], v[2]); }

// ---- Defaults and fields --------------------------------------------------------------------

TEST(SceneDefaults, MinimalDocumentGivesHeaderDefaults) {
  const Scene scene = parse_ok(kMinimal);
  const Scene defaults;
  EXPECT_EQ(scene.volume.kind, VolumeRef::Kind::builtin);
  EXPECT_EQ(scene.volume.builtin, "cloud");
  EXPECT_EQ(scene.volume.size, 64);
  EXPECT_EQ(scene.camera, defaults.camera);
  EXPECT_EQ(scene.light.type, "directional");
  EXPECT_EQ(scene.light.color, defaults.light.color);
  EXPECT_EQ(scene.light.intensity, 1.0);
  EXPECT_EQ(scene.light.ambient, 0.0);
  EXPECT_TRUE(scene.transfer_function.points.empty());
  EXPECT_FALSE(scene.transfer_function.opacity_unit_distance.has_value());
  EXPECT_EQ(scene.phase, defaults.phase);
  EXPECT_EQ(scene.phase.model, PhaseModel::hg);
  EXPECT_EQ(scene.phase.g, 0.6);
  EXPECT_EQ(scene.image, defaults.image);
  EXPECT_EQ(scene.image.width, 512);
  EXPECT_EQ(scene.image.format, ImageFormat::png);
  EXPECT_EQ(scene.quality, defaults.quality);
  EXPECT_FALSE(scene.quality.slices.has_value());
  EXPECT_FALSE(scene.quality.light_resolution.has_value());
}

TEST(SceneDefaults, DefaultLightDirectionIsNormalized) {
  // Code downstream trusts the direction is unit length; the default is, and a parsed
  // minimal scene equals a default-constructed one.
  const Scene scene = parse_ok(kMinimal);
  EXPECT_NEAR(norm(scene.light.direction), 1.0, 1e-15);
  EXPECT_EQ(scene.light, Light{});
}

TEST(SceneDefaults, EmptyAndPartialObjectsKeepDefaults) {
  const Scene scene = parse_ok(R"("camera": {}, "light": {}, "transfer_function": {},
      "phase": {"g": 0.2}, "image": {"width": 64}, "quality": {})");
  const Scene defaults = parse_ok(kMinimal);
  EXPECT_EQ(scene.camera, defaults.camera);
  EXPECT_EQ(scene.light, defaults.light);
  EXPECT_EQ(scene.phase.g, 0.2);
  EXPECT_EQ(scene.phase.model, defaults.phase.model);
  EXPECT_EQ(scene.image.width, 64);
  EXPECT_EQ(scene.image.height, 512);
}

constexpr std::string_view kFullScene = R"({
  "volume": {"builtin": "shell", "size": 32},
  "camera": {"projection": "orthographic", "position": [0, 0, 4], "target": [0.5, 0, 0],
             "up": [0, 0.5, 0], "fov_y_deg": 45, "height": 2.5},
  "light": {"type": "directional", "direction": [0, 0, 2], "color": [1, 0.5, 0.25],
            "intensity": 3, "ambient": 0.1},
  "transfer_function": {"points": [
      {"value": 0.8, "color": [1, 0, 0], "opacity": 0.9, "g": -0.3},
      {"value": 0.1}],
    "opacity_unit_distance": 0.02},
  "phase": {"model": "mie", "g": -0.5, "normalization": "normalized",
            "g_source": "one_minus_alpha"},
  "image": {"width": 320, "height": 200, "format": "exr", "background": [0.1, 0.2, 0.3, 0.5],
            "exposure": 2},
  "quality": {"slices": 128, "light_resolution": 512, "precision": "float16",
              "max_error": 0.05}
})";

TEST(SceneFields, EveryFieldIsParsed) {
  const Scene s = parse_ok(kFullScene);
  EXPECT_EQ(s.volume.kind, VolumeRef::Kind::builtin);
  EXPECT_EQ(s.volume.builtin, "shell");
  EXPECT_EQ(s.volume.size, 32);

  EXPECT_EQ(s.camera.projection, Projection::orthographic);
  EXPECT_EQ(s.camera.position, (Vec3{0, 0, 4}));
  EXPECT_EQ(s.camera.target, (Vec3{0.5, 0, 0}));
  EXPECT_EQ(s.camera.up, (Vec3{0, 0.5, 0}));  // up is not normalised, only checked
  EXPECT_EQ(s.camera.fov_y_deg, 45);
  EXPECT_EQ(s.camera.height, 2.5);

  EXPECT_EQ(s.light.direction, (Vec3{0, 0, 1}));
  EXPECT_EQ(s.light.color, (Vec3{1, 0.5, 0.25}));
  EXPECT_EQ(s.light.intensity, 3);
  EXPECT_EQ(s.light.ambient, 0.1);

  ASSERT_EQ(s.transfer_function.points.size(), 2u);
  const TfPoint& low = s.transfer_function.points[0];  // sorted: 0.1 before 0.8
  EXPECT_EQ(low.value, 0.1);
  EXPECT_EQ(low.color, (Vec3{1, 1, 1}));
  EXPECT_EQ(low.opacity, 0.0);
  EXPECT_EQ(low.g, 0.0);
  const TfPoint& high = s.transfer_function.points[1];
  EXPECT_EQ(high.value, 0.8);
  EXPECT_EQ(high.color, (Vec3{1, 0, 0}));
  EXPECT_EQ(high.opacity, 0.9);
  EXPECT_EQ(high.g, -0.3);
  EXPECT_EQ(s.transfer_function.opacity_unit_distance, 0.02);

  EXPECT_EQ(s.phase.model, PhaseModel::mie);
  EXPECT_EQ(s.phase.g, -0.5);
  EXPECT_EQ(s.phase.normalization, Normalization::normalized);
  EXPECT_EQ(s.phase.g_source, GSource::one_minus_alpha);

  EXPECT_EQ(s.image.width, 320);
  EXPECT_EQ(s.image.height, 200);
  EXPECT_EQ(s.image.format, ImageFormat::exr);
  EXPECT_EQ(s.image.background, (Vec4{0.1, 0.2, 0.3, 0.5}));
  EXPECT_EQ(s.image.exposure, 2);

  EXPECT_EQ(s.quality.slices, 128);
  EXPECT_EQ(s.quality.light_resolution, 512);
  EXPECT_EQ(s.quality.precision, Precision::float16);
  EXPECT_EQ(s.quality.max_error, 0.05);
}

TEST(SceneFields, VolumeKinds) {
  const Scene by_id = parse_ok(R"({"volume": {"id": "sha256:0a1B_c-D"}})");
  EXPECT_EQ(by_id.volume.kind, VolumeRef::Kind::id);
  EXPECT_EQ(by_id.volume.id, "sha256:0a1B_c-D");

  const Scene by_path = parse_ok(R"({"volume": {"path": "data/head scan.nrrd"}})");
  EXPECT_EQ(by_path.volume.kind, VolumeRef::Kind::path);
  EXPECT_EQ(by_path.volume.path, "data/head scan.nrrd");

  for (const char* name : {"cloud", "box", "sphere", "shell"}) {
    const Scene builtin =
        parse_ok(document(R"({"volume": {"builtin": ")" + std::string(name) + R"("}})"));
    EXPECT_EQ(builtin.volume.builtin, name);
  }
}

TEST(SceneFields, EnumSpellings) {
  EXPECT_EQ(parse_ok(R"("camera": {"projection": "perspective"})").camera.projection,
            Projection::perspective);
  EXPECT_EQ(parse_ok(R"("phase": {"model": "isotropic"})").phase.model, PhaseModel::isotropic);
  EXPECT_EQ(parse_ok(R"("phase": {"model": "hg"})").phase.model, PhaseModel::hg);
  EXPECT_EQ(parse_ok(R"("phase": {"normalization": "renormalized"})").phase.normalization,
            Normalization::renormalized);
  EXPECT_EQ(parse_ok(R"("phase": {"g_source": "constant"})").phase.g_source, GSource::constant);
  EXPECT_EQ(parse_ok(R"("phase": {"g_source": "transfer_function"})").phase.g_source,
            GSource::transfer_function);
  EXPECT_EQ(parse_ok(R"("image": {"format": "png"})").image.format, ImageFormat::png);
  EXPECT_EQ(parse_ok(R"("image": {"format": "jpeg"})").image.format, ImageFormat::jpeg);
  EXPECT_EQ(parse_ok(R"("image": {"format": "jpg"})").image.format, ImageFormat::jpeg);
  EXPECT_EQ(parse_ok(R"("quality": {"precision": "float32"})").quality.precision,
            Precision::float32);
}

TEST(SceneFields, BoundaryValuesAreAccepted) {
  const Scene s = parse_ok(R"(
    "camera": {"fov_y_deg": 169.999, "height": 1e6, "position": [1e6, -1e6, 1e6]},
    "light": {"color": [0, 1e6, 0], "intensity": 0, "ambient": 1e6},
    "transfer_function": {"points": [{"value": -1e300, "opacity": 0, "g": -0.9999},
                                     {"value": 1e300, "opacity": 1, "g": 0.9999,
                                      "color": [0, 1, 0]}],
                          "opacity_unit_distance": 1000},
    "phase": {"g": 0.9999},
    "image": {"width": 1, "height": 4096, "background": [1e6, 0, 0, 1], "exposure": 1e6},
    "quality": {"slices": 1, "light_resolution": 8, "max_error": 1})");
  EXPECT_EQ(s.camera.fov_y_deg, 169.999);
  EXPECT_EQ(s.phase.g, 0.9999);
  EXPECT_EQ(s.image.height, 4096);
  EXPECT_EQ(s.quality.light_resolution, 8);
  EXPECT_EQ(s.transfer_function.points.front().value, -1e300);

  EXPECT_EQ(parse_ok(R"({"volume": {"builtin": "box", "size": 512}})").volume.size, 512);
  EXPECT_EQ(parse_ok(R"({"volume": {"builtin": "box", "size": 1}})").volume.size, 1);
  EXPECT_EQ(parse_ok(R"("phase": {"g": -0.9999})").phase.g, -0.9999);
  EXPECT_EQ(parse_ok(R"("quality": {"slices": 4096, "light_resolution": 2048})").quality.slices,
            4096);
}

// ---- Integers -------------------------------------------------------------------------------

TEST(SceneIntegers, IntegralFloatIsACount) {
  // JSON has one number type; 64.0 is the integer 64 as some encoders write it.
  EXPECT_EQ(parse_ok(R"({"volume": {"builtin": "box", "size": 64.0}})").volume.size, 64);
  EXPECT_EQ(parse_ok(R"("image": {"width": 2.56e2})").image.width, 256);
}

TEST(SceneIntegers, FractionsAndBooleansAreNotCounts) {
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("image": {"width": 1.5})")), "invalid_type",
                         "image.width", "must be an integer in [1, 4096], got 1.5"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("image": {"height": true})")), "invalid_type",
                         "image.height", "got true"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("quality": {"slices": "64"})")),
                         "invalid_type", "quality.slices", "got \"64\""));
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"volume": {"builtin": "box", "size": 63.5}})"),
                         "invalid_type", "volume.size"));
  // Booleans are not numbers either where a real number is expected.
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("light": {"intensity": false})")),
                         "invalid_type", "light.intensity"));
}

TEST(SceneIntegers, HugeIntegersAreOutOfRangeNotWrapped) {
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("image": {"width": 4294967808})")),
                         "out_of_range", "image.width", "got 4294967808"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("image": {"width": -4294967295})")),
                         "out_of_range", "image.width"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("image": {"width": 18446744073709551615})")),
                         "out_of_range", "image.width"));
}

// ---- Light direction ------------------------------------------------------------------------

TEST(SceneLight, DirectionIsNormalized) {
  const Scene s = parse_ok(R"("light": {"direction": [1, 2, 2]})");
  EXPECT_NEAR(s.light.direction[0], 1.0 / 3.0, 1e-15);
  EXPECT_NEAR(s.light.direction[1], 2.0 / 3.0, 1e-15);
  EXPECT_NEAR(s.light.direction[2], 2.0 / 3.0, 1e-15);

  const Scene tiny = parse_ok(R"("light": {"direction": [0, -3e-10, 0]})");
  EXPECT_EQ(tiny.light.direction, (Vec3{0, -1, 0}));

  const Scene huge = parse_ok(R"("light": {"direction": [1e300, 1e300, 0]})");  // no overflow
  EXPECT_NEAR(huge.light.direction[0], std::sqrt(0.5), 1e-15);
}

TEST(SceneLight, NormalizingTwiceChangesNothing) {
  // Dividing a unit vector by its computed length moves the last bit of about a third of them;
  // the parser must not, or parse_scene(to_json(s)) != s.
  const Scene unit = parse_ok(
      R"("light": {"direction": [0.70667658827974633, -0.67914250985236624, -0.19842794885984746]})");
  EXPECT_EQ(unit.light.direction,
            (Vec3{0.70667658827974633, -0.67914250985236624, -0.19842794885984746}));

  for (int i = -4; i <= 4; ++i) {
    for (int j = -4; j <= 4; ++j) {
      for (int k = 1; k <= 5; ++k) {
        json doc = {{"volume", {{"builtin", "cloud"}}},
                    {"light", {{"direction", {0.1 * i + 0.01, 0.3 * j, 0.07 * k}}}}};
        const Result<Scene> once = parse_scene(doc);
        ASSERT_TRUE(once.ok());
        ASSERT_NEAR(norm(once->light.direction), 1.0, 1e-15);
        const Result<Scene> twice = parse_scene(to_json(*once));
        ASSERT_TRUE(twice.ok());
        EXPECT_EQ(twice->light.direction, once->light.direction) << doc.dump();  // bit for bit
      }
    }
  }
}

// ---- Transfer function ----------------------------------------------------------------------

TEST(SceneTransferFunction, PointsAreSortedByValue) {
  const Scene s = parse_ok(R"("transfer_function": {"points": [
      {"value": 3, "opacity": 0.3}, {"value": -1, "opacity": 0.1}, {"value": 2.5, "opacity": 0.2},
      {"value": 0, "opacity": 0.15}]})");
  ASSERT_EQ(s.transfer_function.points.size(), 4u);
  const double values[] = {-1, 0, 2.5, 3};
  const double opacities[] = {0.1, 0.15, 0.2, 0.3};  // each point moved with its value
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(s.transfer_function.points[i].value, values[i]) << i;
    EXPECT_EQ(s.transfer_function.points[i].opacity, opacities[i]) << i;
  }
}

TEST(SceneTransferFunction, DuplicateValueNamesTheLaterPoint) {
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("transfer_function": {"points": [
      {"value": 1}, {"value": 0}, {"value": 1}]})")),
                         "invalid_value", "transfer_function.points[2].value",
                         "repeats the value of transfer_function.points[0]"));
  // Also when the later point sorts first among other values.
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("transfer_function": {"points": [
      {"value": 5}, {"value": 9}, {"value": 2}, {"value": 5}]})")),
                         "invalid_value", "transfer_function.points[3].value"));
}

TEST(SceneTransferFunction, SinglePointIsEnough) {
  EXPECT_EQ(parse_ok(R"("transfer_function": {"points": [{"value": 0.5}]})")
                .transfer_function.points.size(),
            1u);
}

// ---- Errors, one or more per rule -----------------------------------------------------------

struct ErrorCase {
  const char* name;
  const char* members;  // see document()
  const char* code;
  const char* field;
  const char* message_part;
};

std::ostream& operator<<(std::ostream& os, const ErrorCase& c) { return os << c.name; }

class SceneErrors : public testing::TestWithParam<ErrorCase> {};

TEST_P(SceneErrors, NamesCodeAndField) {
  const ErrorCase& c = GetParam();
  EXPECT_TRUE(fails_with(parse_scene_text(document(c.members)), c.code, c.field, c.message_part))
      << document(c.members);
}

const ErrorCase kDocumentErrors[] = {
    {"UnknownTopLevel", R"("colour": 1)", "unknown_field", "colour", "is not a known field"},
    {"UnknownTopLevelListsAllowed", R"("lighting": {})", "unknown_field", "lighting",
     "allows volume, camera, light, lights, transfer_function, phase, image, quality"},
    {"MissingVolume", R"({"camera": {}})", "missing_field", "volume", "needs a volume"},
    {"EmptyDocument", R"({})", "missing_field", "volume", ""},
    {"NullSection", R"("camera": null)", "invalid_type", "camera", "must be a JSON object"},
};

const ErrorCase kVolumeErrors[] = {
    {"NotObject", R"({"volume": "cloud"})", "invalid_type", "volume", "got \"cloud\""},
    {"NoKind", R"({"volume": {}})", "invalid_value", "volume",
     "exactly one of id, builtin or path"},
    {"OnlySize", R"({"volume": {"size": 8}})", "invalid_value", "volume", "exactly one"},
    {"TwoKinds", R"({"volume": {"builtin": "cloud", "id": "abc"}})", "invalid_value", "volume",
     "got 2"},
    {"ThreeKinds", R"({"volume": {"builtin": "box", "id": "a", "path": "b"}})", "invalid_value",
     "volume", "got 3"},
    {"Unknown", R"({"volume": {"builtin": "cloud", "dims": [8, 8, 8]}})", "unknown_field",
     "volume.dims", "volume allows id, builtin, size, path"},
    {"SizeWithId", R"({"volume": {"id": "abc", "size": 8}})", "invalid_value", "volume.size",
     "only allowed with volume.builtin"},
    {"SizeWithPath", R"({"volume": {"path": "a.nrrd", "size": 8}})", "invalid_value", "volume.size",
     ""},
    {"IdWithSlash", R"({"volume": {"id": "../etc/passwd"}})", "invalid_value", "volume.id",
     "A-Z, a-z, 0-9"},
    {"IdWithDot", R"({"volume": {"id": "abc.nrrd"}})", "invalid_value", "volume.id", ""},
    {"IdWithSpace", R"({"volume": {"id": "ab c"}})", "invalid_value", "volume.id", ""},
    {"IdWithBackslash", R"({"volume": {"id": "a\\b"}})", "invalid_value", "volume.id", ""},
    {"IdNonAscii", R"({"volume": {"id": "caf\u00e9"}})", "invalid_value", "volume.id", ""},
    {"IdEmpty", R"({"volume": {"id": ""}})", "invalid_value", "volume.id", ""},
    {"IdNumber", R"({"volume": {"id": 42}})", "invalid_type", "volume.id", "must be a string"},
    {"BuiltinUnknown", R"({"volume": {"builtin": "torus"}})", "invalid_value", "volume.builtin",
     R"(one of "cloud", "box", "sphere", "shell", got "torus")"},
    {"BuiltinCase", R"({"volume": {"builtin": "Cloud"}})", "invalid_value", "volume.builtin", ""},
    {"BuiltinNotString", R"({"volume": {"builtin": ["cloud"]}})", "invalid_type", "volume.builtin",
     ""},
    {"SizeZero", R"({"volume": {"builtin": "box", "size": 0}})", "out_of_range", "volume.size",
     "[1, 512]"},
    {"SizeTooBig", R"({"volume": {"builtin": "box", "size": 513}})", "out_of_range", "volume.size",
     "got 513"},
    {"SizeNegative", R"({"volume": {"builtin": "box", "size": -4}})", "out_of_range", "volume.size",
     ""},
    {"SizeFraction", R"({"volume": {"builtin": "box", "size": 1.5}})", "invalid_type",
     "volume.size", ""},
    {"SizeBoolean", R"({"volume": {"builtin": "box", "size": true}})", "invalid_type",
     "volume.size", ""},
    {"PathEmpty", R"({"volume": {"path": ""}})", "invalid_value", "volume.path", "non-empty"},
    {"PathNul", R"({"volume": {"path": "a\u0000b"}})", "invalid_value", "volume.path", "NUL"},
    {"PathNotString", R"({"volume": {"path": {}}})", "invalid_type", "volume.path", ""},
};

const ErrorCase kCameraErrors[] = {
    {"NotObject", R"("camera": [1])", "invalid_type", "camera", "must be a JSON object"},
    {"Unknown", R"("camera": {"fov": 30})", "unknown_field", "camera.fov",
     "camera allows projection, position, target, up, fov_y_deg, height"},
    {"ProjectionBad", R"("camera": {"projection": "fisheye"})", "invalid_value",
     "camera.projection", R"(one of "perspective", "orthographic", got "fisheye")"},
    {"ProjectionType", R"("camera": {"projection": 1})", "invalid_type", "camera.projection", ""},
    {"PositionNotArray", R"("camera": {"position": 1})", "invalid_type", "camera.position",
     "an array of 3 numbers"},
    {"PositionTwo", R"("camera": {"position": [1, 2]})", "invalid_value", "camera.position",
     "an array of 3 numbers, got an array of 2 entries"},
    {"PositionFour", R"("camera": {"position": [1, 2, 3, 4]})", "invalid_value", "camera.position",
     ""},
    {"PositionElementType", R"("camera": {"position": [1, "2", 3]})", "invalid_type",
     "camera.position[1]", ""},
    {"PositionElementNull", R"("camera": {"position": [1, 2, null]})", "invalid_type",
     "camera.position[2]", "got null"},
    {"PositionTooFar", R"("camera": {"position": [2e6, 0, 0]})", "out_of_range",
     "camera.position[0]", "[-1000000, 1000000], got 2000000"},
    {"TargetTooFar", R"("camera": {"target": [0, -1.5e6, 0]})", "out_of_range", "camera.target[1]",
     ""},
    {"UpTooLong", R"("camera": {"up": [0, 1e7, 0]})", "out_of_range", "camera.up[1]", ""},
    {"PositionIsTarget", R"("camera": {"position": [1, 2, 3], "target": [1, 2, 3]})",
     "invalid_value", "camera.target", "must differ from camera.position"},
    {"PositionNearlyTarget", R"("camera": {"position": [0, 0, 1e-10], "target": [0, 0, 0]})",
     "invalid_value", "camera.target", ""},
    {"UpZero", R"("camera": {"up": [0, 0, 0]})", "invalid_value", "camera.up", "non-zero"},
    {"UpParallel", R"("camera": {"position": [0, 5, 0]})", "invalid_value", "camera.up",
     "must not be parallel"},
    {"UpAntiParallel", R"("camera": {"position": [0, 0, 3], "up": [0, 0, -2]})", "invalid_value",
     "camera.up", "parallel"},
    {"UpNearlyParallel", R"("camera": {"position": [0, 0, 3], "up": [1e-8, 0, 1]})",
     "invalid_value", "camera.up", ""},
    {"FovTooWide", R"("camera": {"fov_y_deg": 180})", "out_of_range", "camera.fov_y_deg",
     "camera.fov_y_deg must be a number in (0, 170), got 180"},
    {"FovOpenUpper", R"("camera": {"fov_y_deg": 170})", "out_of_range", "camera.fov_y_deg", ""},
    {"FovZero", R"("camera": {"fov_y_deg": 0})", "out_of_range", "camera.fov_y_deg", ""},
    {"FovNegative", R"("camera": {"fov_y_deg": -10})", "out_of_range", "camera.fov_y_deg", ""},
    {"FovString", R"("camera": {"fov_y_deg": "30"})", "invalid_type", "camera.fov_y_deg",
     "got \"30\""},
    {"FovBoolean", R"("camera": {"fov_y_deg": true})", "invalid_type", "camera.fov_y_deg", ""},
    {"HeightZero", R"("camera": {"height": 0})", "out_of_range", "camera.height", "(0, 1000000]"},
    {"HeightTooBig", R"("camera": {"height": 1.5e6})", "out_of_range", "camera.height", ""},
};

const ErrorCase kLightErrors[] = {
    {"NotObject", R"("light": "sun")", "invalid_type", "light", ""},
    {"Unknown", R"("light": {"position": [0, 0, 1]})", "unknown_field", "light.position",
     "light allows type, direction, color, intensity, ambient"},
    {"PointLight", R"("light": {"type": "point"})", "unsupported", "light.type",
     R"(only supported type is "directional")"},
    {"TypeNotString", R"("light": {"type": 0})", "invalid_type", "light.type", ""},
    {"DirectionZero", R"("light": {"direction": [0, 0, 0]})", "invalid_value", "light.direction",
     "non-zero"},
    {"DirectionTiny", R"("light": {"direction": [1e-13, 0, 0]})", "invalid_value",
     "light.direction", ""},
    {"DirectionLength", R"("light": {"direction": [0, 1]})", "invalid_value", "light.direction",
     ""},
    {"DirectionElement", R"("light": {"direction": [0, 1, "z"]})", "invalid_type",
     "light.direction[2]", "finite number"},
    {"ColorNegative", R"("light": {"color": [-0.1, 1, 1]})", "out_of_range", "light.color[0]",
     "[0, 1000000]"},
    {"ColorTooBright", R"("light": {"color": [1, 2e6, 1]})", "out_of_range", "light.color[1]", ""},
    {"IntensityNegative", R"("light": {"intensity": -1})", "out_of_range", "light.intensity", ""},
    {"IntensityTooBig", R"("light": {"intensity": 1e7})", "out_of_range", "light.intensity", ""},
    {"AmbientNegative", R"("light": {"ambient": -0.5})", "out_of_range", "light.ambient", ""},
    {"AmbientString", R"("light": {"ambient": "none"})", "invalid_type", "light.ambient", ""},
};

const ErrorCase kTransferFunctionErrors[] = {
    {"NotObject", R"("transfer_function": [])", "invalid_type", "transfer_function", ""},
    {"Unknown", R"("transfer_function": {"ramp": true})", "unknown_field", "transfer_function.ramp",
     "points, opacity_unit_distance"},
    {"PointsNotArray", R"("transfer_function": {"points": {"value": 0}})", "invalid_type",
     "transfer_function.points", "an array of 1 to 256 points"},
    {"PointsEmpty", R"("transfer_function": {"points": []})", "out_of_range",
     "transfer_function.points", "got 0"},
    {"PointNotObject", R"("transfer_function": {"points": [{"value": 0}, 0.5]})", "invalid_type",
     "transfer_function.points[1]", "must be a JSON object"},
    {"PointUnknown", R"("transfer_function": {"points": [{"value": 0}, {"value": 1, "alpha": 1}]})",
     "unknown_field", "transfer_function.points[1].alpha", "value, color, opacity, g"},
    {"PointMissingValue", R"("transfer_function": {"points": [{"opacity": 1}]})", "missing_field",
     "transfer_function.points[0].value", "is required"},
    {"PointValueString", R"("transfer_function": {"points": [{"value": "0.5"}]})", "invalid_type",
     "transfer_function.points[0].value", "finite number"},
    {"PointValueNull", R"("transfer_function": {"points": [{"value": null}]})", "invalid_type",
     "transfer_function.points[0].value", ""},
    {"PointColor", R"("transfer_function": {"points": [{"value": 0, "color": [1, 1.5, 0]}]})",
     "out_of_range", "transfer_function.points[0].color[1]", "[0, 1]"},
    {"PointColorShape", R"("transfer_function": {"points": [{"value": 0, "color": [1, 1]}]})",
     "invalid_value", "transfer_function.points[0].color", ""},
    {"PointOpacityHigh", R"("transfer_function": {"points": [{"value": 0, "opacity": 1.5}]})",
     "out_of_range", "transfer_function.points[0].opacity", "[0, 1], got 1.5"},
    {"PointOpacityNegative", R"("transfer_function": {"points": [{"value": 0, "opacity": -0.1}]})",
     "out_of_range", "transfer_function.points[0].opacity", ""},
    {"PointGOne", R"("transfer_function": {"points": [{"value": 0}, {"value": 1, "g": 1}]})",
     "out_of_range", "transfer_function.points[1].g",
     "degenerates at |g| = 1, so the limit is 0.9999"},
    {"PointGMinusOne", R"("transfer_function": {"points": [{"value": 0, "g": -1}]})",
     "out_of_range", "transfer_function.points[0].g", "[-0.9999, 0.9999]"},
    {"DuplicateValues", R"("transfer_function": {"points": [{"value": 0.5}, {"value": 0.5}]})",
     "invalid_value", "transfer_function.points[1].value", "distinct"},
    {"UnitDistanceZero", R"("transfer_function": {"opacity_unit_distance": 0})", "out_of_range",
     "transfer_function.opacity_unit_distance", "(0, 1000]"},
    {"UnitDistanceNegative", R"("transfer_function": {"opacity_unit_distance": -0.01})",
     "out_of_range", "transfer_function.opacity_unit_distance", ""},
    {"UnitDistanceTooBig", R"("transfer_function": {"opacity_unit_distance": 1001})",
     "out_of_range", "transfer_function.opacity_unit_distance", ""},
    {"UnitDistanceString", R"("transfer_function": {"opacity_unit_distance": "auto"})",
     "invalid_type", "transfer_function.opacity_unit_distance", ""},
};

const ErrorCase kPhaseErrors[] = {
    {"NotObject", R"("phase": "hg")", "invalid_type", "phase", ""},
    {"Unknown", R"("phase": {"albedo": 0.9})", "unknown_field", "phase.albedo",
     "model, g, normalization, g_source"},
    {"ModelBad", R"("phase": {"model": "rayleigh"})", "invalid_value", "phase.model",
     R"(one of "isotropic", "hg", "mie", got "rayleigh")"},
    {"ModelCase", R"("phase": {"model": "HG"})", "invalid_value", "phase.model", ""},
    {"GOne", R"("phase": {"g": 1})", "out_of_range", "phase.g",
     "phase.g must be a number in [-0.9999, 0.9999], got 1 (Henyey-Greenstein degenerates at "
     "|g| = 1, so the limit is 0.9999)"},
    {"GJustBeyond", R"("phase": {"g": -0.99995})", "out_of_range", "phase.g", "degenerates"},
    {"GString", R"("phase": {"g": "0.5"})", "invalid_type", "phase.g", ""},
    {"NormalizationBad", R"("phase": {"normalization": "none"})", "invalid_value",
     "phase.normalization", R"("renormalized", "normalized")"},
    {"GSourceBad", R"("phase": {"g_source": "random"})", "invalid_value", "phase.g_source",
     R"("constant", "transfer_function", "one_minus_alpha")"},
    {"GSourceType", R"("phase": {"g_source": null})", "invalid_type", "phase.g_source", ""},
};

// phase.mie and phase.hg_weight (model mie only). MIE(x): a mie phase whose "mie" is x.
#define MIE(members) R"("phase": {"model": "mie", "mie": )" members "}"
const ErrorCase kMieErrors[] = {
    {"MieWithHg", R"("phase": {"model": "hg", "mie": {"preset": "glory"}})", "invalid_value",
     "phase.mie", R"(only used with phase.model "mie", got "hg")"},
    {"MieWithDefaultModel", R"("phase": {"mie": {"preset": "glory"}})", "invalid_value",
     "phase.mie", R"("mie": null)"},
    {"HgWeightWithIsotropic", R"("phase": {"model": "isotropic", "hg_weight": 0.5})",
     "invalid_value", "phase.hg_weight", "only used with"},
    {"HgWeightHigh", R"("phase": {"model": "mie", "hg_weight": 1.5})", "out_of_range",
     "phase.hg_weight", "[0, 1], got 1.5"},
    {"HgWeightNegative", R"("phase": {"model": "mie", "hg_weight": -0.1})", "out_of_range",
     "phase.hg_weight", ""},
    {"NotObject", MIE(R"("glory")"), "invalid_type", "phase.mie", "must be a JSON object"},
    {"Unknown", MIE(R"({"preset": "glory", "albedo": 1})"), "unknown_field", "phase.mie.albedo",
     "preset, table, radius_um"},
    {"NoSource", MIE(R"({})"), "invalid_value", "phase.mie", "exactly one of preset"},
    {"NoSourceButParameters", MIE(R"({"wavelengths": 10})"), "invalid_value", "phase.mie",
     "got none"},
    {"TwoSources", MIE(R"({"preset": "glory", "radius_um": 5})"), "invalid_value", "phase.mie",
     "got 2 of them"},
    {"PresetUnknown", MIE(R"({"preset": "cumulus"})"), "invalid_value", "phase.mie.preset",
     R"(one of "glory", "fog", "rainbow", got "cumulus")"},
    {"PresetType", MIE(R"({"preset": 1})"), "invalid_type", "phase.mie.preset", ""},
    {"PresetWithParameter", MIE(R"({"preset": "glory", "wavelengths": 10})"), "invalid_value",
     "phase.mie.wavelengths", "only allowed with phase.mie.radius_um"},
    {"TableWithParameter",
     MIE(R"({"table": ")"
         "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef"
         R"(", "table_size": 64})"),
     "invalid_value", "phase.mie.table_size", "a table fixes its own parameters"},
    {"TableIdShort", MIE(R"({"table": "abc"})"), "invalid_value", "phase.mie.table",
     "64 lowercase hex digits"},
    {"TableIdUpper",
     MIE(R"({"table": ")"
         "0123456789ABCDEF0123456789ABCDEF0123456789ABCDEF0123456789ABCDEF"
         R"("})"),
     "invalid_value", "phase.mie.table", ""},
    {"RadiusZero", MIE(R"({"radius_um": 0})"), "out_of_range", "phase.mie.radius_um", "(0, 5000]"},
    {"RadiusHuge", MIE(R"({"radius_um": 5001})"), "out_of_range", "phase.mie.radius_um", ""},
    {"DistributionBad", MIE(R"({"radius_um": 5, "distribution": "weibull"})"), "invalid_value",
     "phase.mie.distribution", R"("mono", "lognormal", "gamma")"},
    {"SigmaWithMono", MIE(R"({"radius_um": 5, "sigma_ln": 0.2})"), "invalid_value",
     "phase.mie.sigma_ln", R"(only used with distribution "lognormal")"},
    {"VeffWithLognormal", MIE(R"({"radius_um": 5, "distribution": "lognormal", "v_eff": 0.1})"),
     "invalid_value", "phase.mie.v_eff", R"(distribution "gamma")"},
    {"NodesWithMono", MIE(R"({"radius_um": 5, "nodes": 8})"), "invalid_value", "phase.mie.nodes",
     "one radius needs no quadrature"},
    {"SigmaZero", MIE(R"({"radius_um": 5, "distribution": "lognormal", "sigma_ln": 0})"),
     "out_of_range", "phase.mie.sigma_ln", "(0, 1.5]"},
    {"VeffHalf", MIE(R"({"radius_um": 5, "distribution": "gamma", "v_eff": 0.5})"), "out_of_range",
     "phase.mie.v_eff", "(0, 0.5)"},
    {"NodesZero", MIE(R"({"radius_um": 5, "distribution": "gamma", "nodes": 0})"), "out_of_range",
     "phase.mie.nodes", "[1, 256]"},
    {"WavelengthsZero", MIE(R"({"radius_um": 5, "wavelengths": 0})"), "out_of_range",
     "phase.mie.wavelengths", "[1, 2000]"},
    {"WavelengthsFraction", MIE(R"({"radius_um": 5, "wavelengths": 2.5})"), "invalid_type",
     "phase.mie.wavelengths", ""},
    {"TableSizeSmall", MIE(R"({"radius_um": 5, "table_size": 8})"), "out_of_range",
     "phase.mie.table_size", "[16, 16384]"},
    {"BandReversed", MIE(R"({"radius_um": 5, "wavelength_nm": [700, 400]})"), "invalid_value",
     "phase.mie.wavelength_nm", "min <= max"},
    {"BandOutsideVisible", MIE(R"({"radius_um": 5, "wavelength_nm": [800, 1000]})"),
     "invalid_value", "phase.mie.wavelength_nm", "overlap 380-780 nm"},
    {"BandPointManyWavelengths", MIE(R"({"radius_um": 5, "wavelength_nm": [550, 550]})"),
     "invalid_value", "phase.mie.wavelength_nm", "min < max when wavelengths > 1"},
    {"BandBeyondWater", MIE(R"({"radius_um": 5, "wavelength_nm": [150, 780]})"), "out_of_range",
     "phase.mie.wavelength_nm[0]", "[200, 1100]"},
    {"BandShape", MIE(R"({"radius_um": 5, "wavelength_nm": [400]})"), "invalid_value",
     "phase.mie.wavelength_nm", "an array of 2 numbers"},
    {"IndexAbsorbingNegative", MIE(R"({"radius_um": 5, "index": [1.33, -0.1]})"), "out_of_range",
     "phase.mie.index[1]", "[0, 10]"},
    {"IndexRealZero", MIE(R"({"radius_um": 5, "index": [0, 0]})"), "out_of_range",
     "phase.mie.index[0]", "(0, 10]"},
    {"TemperatureWithIndex", MIE(R"({"radius_um": 5, "index": [1.5, 0], "temperature_c": 20})"),
     "invalid_value", "phase.mie.temperature_c", "without phase.mie.index"},
    {"TemperatureBoiling", MIE(R"({"radius_um": 5, "temperature_c": 120})"), "out_of_range",
     "phase.mie.temperature_c", "[0, 100], got 120 (liquid water at 1 atm)"},
};
#undef MIE

const ErrorCase kImageErrors[] = {
    {"NotObject", R"("image": 512)", "invalid_type", "image", ""},
    {"Unknown", R"("image": {"dpi": 72})", "unknown_field", "image.dpi", ""},
    {"WidthZero", R"("image": {"width": 0})", "out_of_range", "image.width", "[1, 4096], got 0"},
    {"WidthTooBig", R"("image": {"width": 4097})", "out_of_range", "image.width", ""},
    {"HeightNegative", R"("image": {"height": -1})", "out_of_range", "image.height", ""},
    {"HeightFraction", R"("image": {"height": 100.25})", "invalid_type", "image.height", ""},
    {"FormatBad", R"("image": {"format": "bmp"})", "invalid_value", "image.format",
     R"(one of "png", "exr", "jpeg", got "bmp")"},
    {"FormatCase", R"("image": {"format": "PNG"})", "invalid_value", "image.format", ""},
    {"BackgroundThree", R"("image": {"background": [0, 0, 0]})", "invalid_value",
     "image.background", "an array of 4 numbers"},
    {"BackgroundAlpha", R"("image": {"background": [0, 0, 0, 1.5]})", "out_of_range",
     "image.background[3]", "[0, 1]"},
    {"BackgroundRed", R"("image": {"background": [2e6, 0, 0, 1]})", "out_of_range",
     "image.background[0]", "[0, 1000000]"},
    {"BackgroundNegative", R"("image": {"background": [0, -1, 0, 1]})", "out_of_range",
     "image.background[1]", ""},
    {"ExposureZero", R"("image": {"exposure": 0})", "out_of_range", "image.exposure",
     "(0, 1000000]"},
    {"ExposureTooBig", R"("image": {"exposure": 1e7})", "out_of_range", "image.exposure", ""},
};

const ErrorCase kQualityErrors[] = {
    {"NotObject", R"("quality": "high")", "invalid_type", "quality", ""},
    {"Unknown", R"("quality": {"samples": 4})", "unknown_field", "quality.samples",
     "slices, light_resolution, precision, max_error"},
    {"SlicesZero", R"("quality": {"slices": 0})", "out_of_range", "quality.slices", "[1, 4096]"},
    {"SlicesTooMany", R"("quality": {"slices": 4097})", "out_of_range", "quality.slices", ""},
    {"SlicesFraction", R"("quality": {"slices": 2.5})", "invalid_type", "quality.slices", ""},
    {"LightResolutionSmall", R"("quality": {"light_resolution": 7})", "out_of_range",
     "quality.light_resolution", "[8, 2048]"},
    {"LightResolutionBig", R"("quality": {"light_resolution": 2049})", "out_of_range",
     "quality.light_resolution", ""},
    {"PrecisionBad", R"("quality": {"precision": "float64"})", "invalid_value", "quality.precision",
     R"("float32", "float16")"},
    {"MaxErrorZero", R"("quality": {"max_error": 0})", "out_of_range", "quality.max_error",
     "(0, 1]"},
    {"MaxErrorBig", R"("quality": {"max_error": 1.5})", "out_of_range", "quality.max_error", ""},
};

std::string case_name(const testing::TestParamInfo<ErrorCase>& info) { return info.param.name; }

INSTANTIATE_TEST_SUITE_P(Document, SceneErrors, testing::ValuesIn(kDocumentErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Volume, SceneErrors, testing::ValuesIn(kVolumeErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Camera, SceneErrors, testing::ValuesIn(kCameraErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Light, SceneErrors, testing::ValuesIn(kLightErrors), case_name);
INSTANTIATE_TEST_SUITE_P(TransferFunction, SceneErrors, testing::ValuesIn(kTransferFunctionErrors),
                         case_name);
INSTANTIATE_TEST_SUITE_P(Phase, SceneErrors, testing::ValuesIn(kPhaseErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Mie, SceneErrors, testing::ValuesIn(kMieErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Image, SceneErrors, testing::ValuesIn(kImageErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Quality, SceneErrors, testing::ValuesIn(kQualityErrors), case_name);

TEST(SceneErrorsMore, TopLevelMustBeAnObject) {
  for (const char* text : {"[]", R"("scene")", "42", "null", "true"}) {
    EXPECT_TRUE(fails_with(parse_scene_text(text), "invalid_type", "",
                           "the scene document must be a JSON object"))
        << text;
  }
}

TEST(SceneErrorsMore, IdLengthLimit) {
  const std::string longest(128, 'a');
  EXPECT_EQ(parse_ok(R"({"volume": {"id": ")" + longest + R"("}})").volume.id, longest);
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"volume": {"id": ")" + longest + R"(b"}})"),
                         "invalid_value", "volume.id", "1 to 128 characters"));
}

TEST(SceneErrorsMore, PathLengthLimit) {
  const std::string longest(4096, 'p');
  EXPECT_EQ(parse_ok(R"({"volume": {"path": ")" + longest + R"("}})").volume.path, longest);
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"volume": {"path": ")" + longest + R"(q"}})"),
                         "invalid_value", "volume.path", "at most 4096"));
}

TEST(SceneErrorsMore, TooManyPoints) {
  json points = json::array();
  for (int i = 0; i < 257; ++i) points.push_back({{"value", i}});
  json doc = {{"volume", {{"builtin", "cloud"}}}, {"transfer_function", {{"points", points}}}};
  EXPECT_TRUE(
      fails_with(parse_scene(doc), "out_of_range", "transfer_function.points", "1 to 256 points"));
  doc["transfer_function"]["points"].erase(256);
  EXPECT_TRUE(parse_scene(doc).ok());
}

TEST(SceneErrorsMore, NonFiniteNumbersAreRejected) {
  // JSON text cannot spell NaN or Infinity, but a json built in code can.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const json volume = {{"builtin", "cloud"}};
  EXPECT_TRUE(fails_with(parse_scene({{"volume", volume}, {"camera", {{"fov_y_deg", nan}}}}),
                         "out_of_range", "camera.fov_y_deg", "got NaN"));
  EXPECT_TRUE(
      fails_with(parse_scene({{"volume", volume}, {"camera", {{"position", {inf, 0.0, 0.0}}}}}),
                 "out_of_range", "camera.position[0]", "got Infinity"));
  EXPECT_TRUE(
      fails_with(parse_scene({{"volume", volume}, {"light", {{"direction", {0.0, nan, 1.0}}}}}),
                 "out_of_range", "light.direction[1]", "finite"));
  EXPECT_TRUE(fails_with(
      parse_scene({{"volume", volume}, {"transfer_function", {{"points", {{{"value", -inf}}}}}}}),
      "out_of_range", "transfer_function.points[0].value", ""));
  EXPECT_TRUE(fails_with(parse_scene({{"volume", volume}, {"image", {{"width", inf}}}}),
                         "out_of_range", "image.width", ""));
  EXPECT_TRUE(fails_with(parse_scene({{"volume", volume}, {"phase", {{"g", nan}}}}), "out_of_range",
                         "phase.g", ""));
}

TEST(SceneErrorsMore, FirstErrorInDocumentOrderOfSectionsWins) {
  // Volume is checked before camera, camera before image.
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"image": {"width": 0}, "camera": {"fov_y_deg": 0},
                                              "volume": {}})"),
                         "invalid_value", "volume"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("image": {"width": 0},
                                                      "camera": {"fov_y_deg": 0})")),
                         "out_of_range", "camera.fov_y_deg"));
}

// ---- Clipping (issue 16) ----------------------------------------------------------------------

TEST(SceneClip, BoxPlanesAndShadowsAreReadAndRoundTrip) {
  const Scene s = parse_ok(R"("clip": {"box": {"min": [-0.2, -1, -1], "max": [0.3, 1, 0.25],
                                                "space": "voxel"},
                                        "planes": [{"point": [0, 0.1, 0], "normal": [0, 3, 4]}],
                                        "shadows": "keep"})");
  ASSERT_TRUE(s.clip.box);
  EXPECT_EQ(s.clip.box->min, (Vec3{-0.2, -1, -1}));
  EXPECT_EQ(s.clip.box->max, (Vec3{0.3, 1, 0.25}));
  EXPECT_EQ(s.clip.box->space, ClipSpace::voxel);
  ASSERT_EQ(s.clip.planes.size(), 1u);
  EXPECT_NEAR(s.clip.planes[0].normal[1], 0.6, 1e-15);  // normalized
  EXPECT_NEAR(s.clip.planes[0].normal[2], 0.8, 1e-15);
  EXPECT_EQ(s.clip.shadows, ClipShadows::keep);
  auto again = parse_scene(to_json(s));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, s);
  // A scene without clipping has no clip in its canonical document (its hash is unchanged).
  const Scene plain = parse_ok(R"("camera": {"fov_y_deg": 30})");
  EXPECT_FALSE(plain.clip.cuts());
  EXPECT_FALSE(to_json(plain).contains("clip"));
  EXPECT_EQ(parse_ok(R"("clip": {})"), plain);
  EXPECT_TRUE(to_json(parse_ok(R"("clip": {"shadows": "keep"})")).contains("clip"));
}

TEST(SceneClip, BadClippingNamesTheField) {
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("clip": {"planes": [
      {"point": [0, 0, 0], "normal": [0, 0, 0]}]})")),
                         "invalid_value", "clip.planes[0].normal", "non-zero"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("clip": {"planes": [
      {"point": [0, 0, 0], "normal": [1, 0, 0]}, {"point": [0, 0, 0], "normal": [1e-13, 0, 0]}]})")),
                         "invalid_value", "clip.planes[1].normal", ""));
  std::string seven = R"("clip": {"planes": [)";
  for (int i = 0; i < 7; ++i)
    seven += std::string(i ? ", " : "") + R"({"point": [0, 0, 0], "normal": [1, 0, 0]})";
  EXPECT_TRUE(fails_with(parse_scene_text(document(seven + "]}")), "out_of_range", "clip.planes",
                         "at most 6"));
  EXPECT_TRUE(
      fails_with(parse_scene_text(document(R"("clip": {"planes": [{"normal": [1, 0, 0]}]})")),
                 "missing_field", "clip.planes[0].point", ""));
  EXPECT_TRUE(fails_with(
      parse_scene_text(document(R"("clip": {"box": {"min": [0, 0, 0], "max": [1, 0, 1]}})")),
      "invalid_value", "clip.box.max", "exceed"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("clip": {"box": {"max": [1, 1, 1]}})")),
                         "missing_field", "clip.box.min", ""));
  EXPECT_TRUE(fails_with(
      parse_scene_text(
          document(R"("clip": {"box": {"min": [0, 0, 0], "max": [1, 1, 1], "space": "ijk"}})")),
      "invalid_value", "clip.box.space", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("clip": {"shadows": "cast"})")),
                         "invalid_value", "clip.shadows", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("clip": {"planes": {"point": [0, 0, 0]}})")),
                         "invalid_type", "clip.planes", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("clip": {"sphere": 1})")), "unknown_field",
                         "clip.sphere", ""));
  EXPECT_TRUE(fails_with(
      parse_scene_text(document(R"("clip": {"box": {"min": [0, 0, 1e300], "max": [1, 1, 1]}})")),
      "out_of_range", "clip.box.min[2]", ""));
}

TEST(SceneChromatic, ExtinctionColourAndSpectralMieAreReadAndRoundTrip) {
  const Scene s = parse_ok(R"("transfer_function": {"extinction_color": [1, 2, 4]})");
  ASSERT_TRUE(s.transfer_function.extinction_color);
  EXPECT_EQ(*s.transfer_function.extinction_color, (Vec3{1, 2, 4}));
  auto again = parse_scene(to_json(s));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, s);
  const Scene mie =
      parse_ok(R"("phase": {"model": "mie", "mie": {"preset": "fog", "extinction": "spectral"}})");
  EXPECT_EQ(mie.phase.mie.extinction, MieExtinction::spectral);
  EXPECT_EQ(to_json(mie)["phase"]["mie"]["extinction"], "spectral");
  auto mie_again = parse_scene(to_json(mie));
  ASSERT_TRUE(mie_again.ok());
  EXPECT_EQ(*mie_again, mie);
  const Scene droplets =
      parse_ok(R"("phase": {"model": "mie", "mie": {"radius_um": 0.1, "extinction": "spectral"}})");
  EXPECT_EQ(droplets.phase.mie.extinction, MieExtinction::spectral);
  EXPECT_EQ(*parse_scene(to_json(droplets)), droplets);
  // Grey media keep the documents (and hashes) they had: neither field is written.
  const Scene plain = parse_ok(R"("phase": {"model": "mie", "mie": {"preset": "fog"}})");
  EXPECT_FALSE(to_json(plain)["transfer_function"].contains("extinction_color"));
  EXPECT_FALSE(to_json(plain)["phase"]["mie"].contains("extinction"));
  EXPECT_EQ(
      parse_ok(R"("phase": {"model": "mie", "mie": {"preset": "fog", "extinction": "grey"}})"),
      plain);
}

TEST(SceneChromatic, BadExtinctionNamesTheField) {
  const std::pair<const char*, const char*> bad[] = {{"[0, 1, 1]", "[0]"},
                                                     {"[1, 1, -2]", "[2]"},
                                                     {"[1, 1, 2000]", "[2]"},
                                                     {"[1, 1e-4, 1]", "[1]"}};
  for (const auto& [value, index] : bad)
    EXPECT_TRUE(fails_with(
        parse_scene_text(
            document(std::string(R"("transfer_function": {"extinction_color": )") + value + "}")),
        "out_of_range", std::string("transfer_function.extinction_color") + index, "[0.001, 1000]"))
        << value;
  EXPECT_TRUE(fails_with(
      parse_scene_text(document(R"("transfer_function": {"extinction_color": [1, 1, 65]})")),
      "out_of_range", "transfer_function.extinction_color", "64 times"));
  EXPECT_TRUE(
      fails_with(parse_scene_text(document(R"("transfer_function": {"extinction_color": [1, 1]})")),
                 "invalid_value", "transfer_function.extinction_color", "3 numbers"));
  EXPECT_TRUE(fails_with(
      parse_scene_text(document(R"("phase": {"model": "mie", "mie": {"table": ")" +
                                std::string(64, 'a') + R"(", "extinction": "spectral"}})")),
      "invalid_value", "phase.mie.extinction", "computed droplets"));
  EXPECT_TRUE(fails_with(
      parse_scene_text(
          document(R"("phase": {"model": "mie", "mie": {"preset": "fog", "extinction": "rgb"}})")),
      "invalid_value", "phase.mie.extinction", ""));
  EXPECT_TRUE(
      fails_with(parse_scene_text(document(R"("transfer_function": {"extinction_color": [1, 2, 3]},
                      "phase": {"model": "mie", "mie": {"preset": "fog", "extinction": "spectral"}})")),
                 "invalid_value", "phase.mie.extinction", "keep one"));
  EXPECT_TRUE(fails_with(
      parse_scene_text(document(R"("phase": {"model": "hg", "mie": {"extinction": "spectral"}})")),
      "invalid_value", "phase.mie", ""));
}

TEST(SceneSurface, TheSurfaceTermIsReadAndRoundTrips) {
  const Scene s = parse_ok(R"("surface": {"weight": 0.7, "specular": 0.25, "shininess": 40})");
  ASSERT_TRUE(s.surface);
  EXPECT_EQ(s.surface->weight, 0.7);
  EXPECT_EQ(s.surface->gradient, 0.1);  // the default
  EXPECT_EQ(s.surface->specular, 0.25);
  EXPECT_EQ(s.surface->shininess, 40.0);
  EXPECT_EQ(*parse_scene(to_json(s)), s);
  // An empty section turns it on with the defaults; none leaves the document as it was.
  EXPECT_EQ(parse_ok(R"("surface": {})").surface, Surface{});
  EXPECT_FALSE(to_json(parse_ok(R"("camera": {"fov_y_deg": 30})")).contains("surface"));
}

TEST(SceneSurface, BadSurfaceNamesTheField) {
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("surface": {"weight": 1.5})")),
                         "out_of_range", "surface.weight", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("surface": {"gradient": 0})")),
                         "out_of_range", "surface.gradient", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("surface": {"shininess": 0.5})")),
                         "out_of_range", "surface.shininess", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("surface": {"specular": -1})")),
                         "out_of_range", "surface.specular", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("surface": {"roughness": 1})")),
                         "unknown_field", "surface.roughness", ""));
  EXPECT_TRUE(
      fails_with(parse_scene_text(document(R"("surface": true)")), "invalid_type", "surface", ""));
}

TEST(SceneLights, SeveralLightsAreReadAndRoundTrip) {
  const Scene s = parse_ok(
      R"("lights": [{"direction": [0, 0, 2], "color": [1, 0.5, 0.25], "ambient": 0.1},
                    {"direction": [1, 0, 0], "intensity": 3}])");
  EXPECT_EQ(s.light.direction, (Vec3{0, 0, 1}));  // normalised, as light's
  EXPECT_EQ(s.light.color, (Vec3{1, 0.5, 0.25}));
  EXPECT_EQ(s.light.ambient, 0.1);
  ASSERT_EQ(s.more_lights.size(), 1u);
  EXPECT_EQ(s.more_lights[0].direction, (Vec3{1, 0, 0}));
  EXPECT_EQ(s.more_lights[0].intensity, 3.0);
  const nlohmann::json doc = to_json(s);
  EXPECT_TRUE(doc.contains("lights"));
  EXPECT_FALSE(doc.contains("light"));
  EXPECT_EQ(*parse_scene(doc), s);
  // One light in `lights` is the scene of one `light`: the same document and hash.
  const Scene one = parse_ok(R"("lights": [{"direction": [0, 1, 0]}])");
  const Scene same = parse_ok(R"("light": {"direction": [0, 1, 0]})");
  EXPECT_EQ(one, same);
  EXPECT_EQ(canonical_hash(one), canonical_hash(same));
  EXPECT_TRUE(to_json(one).contains("light"));
  EXPECT_FALSE(to_json(one).contains("lights"));
}

TEST(SceneLights, ALightWithoutShadowsRoundTripsAndOnlyThenIsWritten) {
  const Scene s = parse_ok(R"("lights": [{}, {"shadows": false}])");
  EXPECT_TRUE(s.light.shadows);
  ASSERT_EQ(s.more_lights.size(), 1u);
  EXPECT_FALSE(s.more_lights[0].shadows);
  const nlohmann::json doc = to_json(s);
  EXPECT_FALSE(doc["lights"][0].contains("shadows"));
  EXPECT_EQ(doc["lights"][1]["shadows"], false);
  EXPECT_EQ(*parse_scene(doc), s);
  // "shadows": true is the default: the document and hash of a light without the field.
  EXPECT_EQ(canonical_hash(parse_ok(R"("light": {"shadows": true})")),
            canonical_hash(parse_ok(R"("light": {})")));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("light": {"shadows": 1})")), "invalid_type",
                         "light.shadows", "true or false"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": [{}, {"shadows": "no"}])")),
                         "invalid_type", "lights[1].shadows", ""));
}

TEST(SceneLights, BadLightsNameTheField) {
  const std::string five = R"("lights": [{}, {}, {}, {}, {}])";
  EXPECT_TRUE(fails_with(parse_scene_text(document(five)), "out_of_range", "lights", "got 5"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": [])")), "out_of_range", "lights",
                         "1 to 4"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": {"direction": [0, 1, 0]})")),
                         "invalid_type", "lights", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": [{}, 3])")), "invalid_type",
                         "lights[1]", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": [{}, {"direction": [0, 0, 0]}])")),
                         "invalid_value", "lights[1].direction", "lights[1].direction must be"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": [{"intensity": -1}])")),
                         "out_of_range", "lights[0].intensity", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": [{"type": "point"}])")),
                         "unsupported", "lights[0].type", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": [{"colour": [1, 1, 1]}])")),
                         "unknown_field", "lights[0].colour", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("light": {}, "lights": [{}])")),
                         "invalid_value", "lights", "both given"));
}

// ---- Malformed text -------------------------------------------------------------------------

TEST(SceneText, MalformedJsonGivesByteOffset) {
  const Result<Scene> trailing_comma = parse_scene_text(R"({"volume": {"builtin": "cloud"},})");
  EXPECT_TRUE(fails_with(trailing_comma, "malformed_json", "", "not valid JSON (at byte 33)"));

  EXPECT_TRUE(fails_with(parse_scene_text(""), "malformed_json", "", "at byte"));
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"volume": )"), "malformed_json", "", "end of input"));
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"volume": {"builtin": "cloud"}} x)"),
                         "malformed_json", "", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(R"({'volume': 1})"), "malformed_json", "", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"light": {"intensity": 1e400}})"), "malformed_json",
                         "", "1e400"));
}

// The parse every JSON text from outside goes through (request bodies too): numbers beyond a
// double's range are what nlohmann's DOM parser throws on with out_of_range rather than
// parse_error, which the daemon's routes once let through as a 500.
TEST(JsonText, EveryFailureIsAnErrorWithItsPosition) {
  struct Case {
    std::string text, field, message;
  };
  const Case cases[] = {
      {"1e400", "", "the body is not valid JSON (at byte 5): number overflow parsing '1e400'"},
      {R"({"a": [1, -1.8e308]})", "", "(at byte 18): number overflow parsing '-1.8e308'"},
      {R"({"a": 1,})", "", "(at byte 9)"},
      {"", "", "(at byte 1)"},
      {R"({"a": {"b": 1, "b": 2}})", "a.b", "a.b appears more than once"},
      {"\"\xff\"", "", "UTF-8"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    std::optional<Result<json>> parsed;
    ASSERT_NO_THROW(parsed.emplace(parse_json_text(c.text, "the body")));
    EXPECT_TRUE(fails_with(*parsed, "malformed_json", c.field, c.message));
  }
  // Numbers at the edges of a double's range are numbers, not errors.
  auto edges = parse_json_text("[1.7976931348623157e308, 5e-324, 1e-400, -0]", "the body");
  ASSERT_TRUE(edges.ok());
  EXPECT_EQ((*edges)[0].get<double>(), std::numeric_limits<double>::max());
  EXPECT_EQ((*edges)[2].get<double>(), 0.0);
}

TEST(SceneText, MalformedMessageIsPrintable) {
  const Result<Scene> scene = parse_scene_text("{\"volume\": {\"id\": \"\xff\xfe\"}}");
  ASSERT_TRUE(fails_with(scene, "malformed_json", "", "UTF-8"));
  for (char c : scene.error().message) {
    EXPECT_TRUE(c >= 0x20 && c < 0x7f) << int(c);
  }
  // And it can be sent back to the user as JSON.
  EXPECT_NO_THROW((void)json({{"message", scene.error().message}}).dump());
}

TEST(SceneText, RepeatedKeyIsAnError) {
  // nlohmann would silently keep the last one.
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("camera": {"fov_y_deg": 20,
                                                                 "fov_y_deg": 30})")),
                         "malformed_json", "camera.fov_y_deg", "more than once"));
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"volume": {"builtin": "box"},
                                              "volume": {"builtin": "cloud"}})"),
                         "malformed_json", "volume", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("transfer_function": {"points": [
      {"value": 0}, {"value": 1, "opacity": 0.5, "opacity": 1}]})")),
                         "malformed_json", "transfer_function.points[1].opacity", ""));
  // The same key in different objects is fine.
  EXPECT_TRUE(parse_scene_text(document(R"("transfer_function": {"points": [
      {"value": 0, "g": 0.1}, {"value": 1, "g": 0.2}]}, "phase": {"g": 0.3})"))
                  .ok());
}

// ---- Limits ---------------------------------------------------------------------------------

TEST(SceneLimits, CustomLimitsAreHonoured) {
  Limits limits;
  limits.max_builtin_size = 16;
  limits.max_image_side = 100;
  limits.max_slices = 10;
  limits.max_light_resolution = 32;
  limits.max_tf_points = 2;
  limits.max_abs_coordinate = 10;

  // At each limit: accepted.
  const Scene at_limit = parse_ok(R"({"volume": {"builtin": "box", "size": 16},
      "camera": {"position": [10, 0, -10]}, "image": {"width": 100, "height": 100},
      "quality": {"slices": 10, "light_resolution": 32},
      "transfer_function": {"points": [{"value": 0}, {"value": 1}]}})",
                                  limits);
  EXPECT_EQ(at_limit.volume.size, 16);
  EXPECT_EQ(at_limit.image.width, 100);
  EXPECT_EQ(at_limit.quality.slices, 10);

  // One past each: rejected, and the message states the limit in force.
  const ErrorCase beyond[] = {
      {"size", R"({"volume": {"builtin": "box", "size": 17}})", "out_of_range", "volume.size",
       "[1, 16]"},
      {"coordinate", R"("camera": {"target": [0, 10.5, 0]})", "out_of_range", "camera.target[1]",
       "[-10, 10]"},
      {"width", R"("image": {"width": 101})", "out_of_range", "image.width", "[1, 100]"},
      {"height", R"("image": {"height": 101})", "out_of_range", "image.height", "[1, 100]"},
      {"slices", R"("quality": {"slices": 11})", "out_of_range", "quality.slices", "[1, 10]"},
      {"light_resolution", R"("quality": {"light_resolution": 33})", "out_of_range",
       "quality.light_resolution", "[8, 32]"},
      {"points", R"("transfer_function": {"points": [{"value": 0}, {"value": 1}, {"value": 2}]})",
       "out_of_range", "transfer_function.points", "1 to 2 points"},
  };
  for (const ErrorCase& c : beyond) {
    EXPECT_TRUE(
        fails_with(parse_scene_text(document(c.members), limits), c.code, c.field, c.message_part))
        << c.name;
    // The default limits accept every one of them.
    EXPECT_TRUE(parse_scene_text(document(c.members)).ok()) << c.name;
  }
}

// ---- Canonical document ---------------------------------------------------------------------

TEST(SceneJson, CanonicalDocumentHasEveryField) {
  const json doc = to_json(parse_ok(kMinimal));
  EXPECT_EQ(doc["volume"], json({{"builtin", "cloud"}, {"size", 64}}));
  for (const char* key : {"projection", "position", "target", "up", "fov_y_deg", "height"}) {
    EXPECT_TRUE(doc["camera"].contains(key)) << key;
  }
  EXPECT_EQ(doc["camera"]["projection"], "perspective");
  for (const char* key : {"type", "direction", "color", "intensity", "ambient"}) {
    EXPECT_TRUE(doc["light"].contains(key)) << key;
  }
  EXPECT_EQ(doc["transfer_function"], json::object());  // default ramp, unit distance unset
  EXPECT_EQ(doc["phase"], json({{"model", "hg"},
                                {"g", 0.6},
                                {"normalization", "renormalized"},
                                {"g_source", "constant"}}));
  EXPECT_EQ(doc["image"], json({{"width", 512},
                                {"height", 512},
                                {"format", "png"},
                                {"background", {0.0, 0.0, 0.0, 0.0}},
                                {"exposure", 1.0}}));
  EXPECT_EQ(doc["quality"], json({{"precision", "float32"}, {"max_error", 0.01}}));
  EXPECT_EQ(doc.size(), 7u);
}

TEST(SceneJson, VolumeAndPointsAsWritten) {
  EXPECT_EQ(to_json(parse_ok(R"({"volume": {"id": "abc"}})"))["volume"], json({{"id", "abc"}}));
  EXPECT_EQ(to_json(parse_ok(R"({"volume": {"path": "a.nii"}})"))["volume"],
            json({{"path", "a.nii"}}));
  const json tf =
      to_json(parse_ok(R"("transfer_function": {"points": [{"value": 2}]})"))["transfer_function"];
  EXPECT_EQ(tf,
            json({{"points",
                   {{{"value", 2.0}, {"color", {1.0, 1.0, 1.0}}, {"opacity", 0.0}, {"g", 0.0}}}}}));
  EXPECT_EQ(to_json(parse_ok(R"("image": {"format": "jpg"})"))["image"]["format"], "jpeg");
}

TEST(SceneMie, ModelMieDefaultsToTheFogPreset) {
  const Scene s = parse_ok(R"("phase": {"model": "mie"})");
  EXPECT_EQ(s.phase.mie, MieSpec{});
  EXPECT_EQ(s.phase.mie.source, MieSource::preset);
  EXPECT_EQ(s.phase.mie.preset, "fog");
  EXPECT_EQ(s.phase.hg_weight, 0.0);
  const json phase = to_json(s)["phase"];
  EXPECT_EQ(phase["mie"], json({{"preset", "fog"}}));
  EXPECT_EQ(phase["hg_weight"], 0.0);
}

TEST(SceneMie, OtherModelsWriteNoMieFields) {
  for (const char* model : {"hg", "isotropic"}) {
    const json phase =
        to_json(parse_ok(std::string(R"("phase": {"model": ")") + model + "\"}"))["phase"];
    EXPECT_FALSE(phase.contains("mie")) << model;
    EXPECT_FALSE(phase.contains("hg_weight")) << model;
  }
}

TEST(SceneMie, PresetAndTable) {
  Scene s = parse_ok(R"("phase": {"model": "mie", "mie": {"preset": "rainbow"}, "hg_weight": 0.25,
                                  "g": 0.8})");
  EXPECT_EQ(s.phase.mie.source, MieSource::preset);
  EXPECT_EQ(s.phase.mie.preset, "rainbow");
  EXPECT_EQ(s.phase.hg_weight, 0.25);
  EXPECT_EQ(s.phase.g, 0.8);
  const std::string id(64, 'a');
  s = parse_ok(R"("phase": {"model": "mie", "mie": {"table": ")" + id + "\"}}");
  EXPECT_EQ(s.phase.mie.source, MieSource::table);
  EXPECT_EQ(s.phase.mie.table, id);
  EXPECT_EQ(to_json(s)["phase"]["mie"], json({{"table", id}}));
}

TEST(SceneMie, ParametersAreParsed) {
  const Scene s = parse_ok(R"("phase": {"model": "mie", "normalization": "normalized", "mie": {
      "radius_um": 10, "distribution": "gamma", "v_eff": 0.2, "nodes": 32, "wavelengths": 40,
      "wavelength_nm": [400, 700], "temperature_c": 20, "table_size": 512}})");
  const MieSpec& m = s.phase.mie;
  EXPECT_EQ(m.source, MieSource::parameters);
  EXPECT_EQ(m.radius_um, 10);
  EXPECT_EQ(m.distribution, DropletDistribution::gamma);
  EXPECT_EQ(m.v_eff, 0.2);
  EXPECT_EQ(m.sigma_ln, MieSpec{}.sigma_ln);  // unused: left at its default
  EXPECT_EQ(m.nodes, 32);
  EXPECT_EQ(m.wavelengths, 40);
  EXPECT_EQ(m.wavelength_nm, (std::array<double, 2>{400, 700}));
  EXPECT_FALSE(m.index.has_value());
  EXPECT_EQ(m.temperature_c, 20);
  EXPECT_EQ(m.table_size, 512);

  const Scene fixed = parse_ok(R"("phase": {"model": "mie", "mie": {"radius_um": 0.5,
      "distribution": "lognormal", "sigma_ln": 0.3, "index": [1.5, 0.01],
      "wavelength_nm": [100, 2000], "wavelengths": 1}})");
  ASSERT_TRUE(fixed.phase.mie.index.has_value());
  EXPECT_EQ(*fixed.phase.mie.index, (std::array<double, 2>{1.5, 0.01}));
  EXPECT_EQ(fixed.phase.mie.sigma_ln, 0.3);
  EXPECT_EQ(fixed.phase.mie.wavelength_nm[0], 100);  // a fixed index is not bound to water's range
  const json doc = to_json(fixed)["phase"]["mie"];
  EXPECT_TRUE(doc.contains("index"));
  EXPECT_FALSE(doc.contains("temperature_c"));
  EXPECT_TRUE(doc.contains("sigma_ln"));
  EXPECT_FALSE(doc.contains("v_eff"));
}

TEST(SceneMie, CanonicalParametersHaveEveryUsedField) {
  const json mie =
      to_json(parse_ok(R"("phase": {"model": "mie", "mie": {"radius_um": 5}})"))["phase"]["mie"];
  EXPECT_EQ(mie, json({{"radius_um", 5.0},
                       {"distribution", "mono"},
                       {"wavelengths", 200},
                       {"wavelength_nm", {380.0, 780.0}},
                       {"table_size", 1024},
                       {"temperature_c", 5.0}}));
  EXPECT_EQ(to_string(DropletDistribution::mono), "mono");
  EXPECT_EQ(to_string(MieSource::parameters), "parameters");
  // "monodisperse" is read, "mono" written.
  EXPECT_EQ(parse_ok(R"("phase": {"model": "mie", "mie": {"radius_um": 5,
                         "distribution": "monodisperse"}})")
                .phase.mie.distribution,
            DropletDistribution::mono);
}

class SceneRoundTrip : public testing::TestWithParam<const char*> {};

TEST_P(SceneRoundTrip, ParseOfCanonicalDocumentIsTheSameScene) {
  const Scene scene = parse_ok(GetParam());
  const Result<Scene> from_json = parse_scene(to_json(scene));
  ASSERT_TRUE(from_json.ok()) << from_json.error().message;
  EXPECT_EQ(*from_json, scene);
  // Through text too: nlohmann writes doubles with enough digits to read back exactly.
  const Result<Scene> from_text = parse_scene_text(to_json(scene).dump());
  ASSERT_TRUE(from_text.ok()) << from_text.error().message;
  EXPECT_EQ(*from_text, scene);
  EXPECT_EQ(to_json(*from_text), to_json(scene));
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, SceneRoundTrip,
    testing::Values(kMinimal.data(), kFullScene.data(), R"({"volume": {"id": "sha256:ff00"}})",
                    R"({"volume": {"path": "/data/ct.nrrd"}, "quality": {"light_resolution": 64}})",
                    R"({"volume": {"builtin": "sphere", "size": 3},
            "camera": {"position": [0.1, 0.2, 0.3], "target": [-1e-3, 7e5, 1.0000000000000002],
                       "up": [0.7, 0.1, 1]},
            "light": {"direction": [0.123456789, -0.987654321, 1e-7], "color": [0.1, 0.2, 0.3]},
            "transfer_function": {"points": [{"value": 0.3}, {"value": -2.5, "g": 0.9999},
                                             {"value": 1e-300, "color": [0.1, 0.7, 0.333]}]},
            "phase": {"model": "isotropic", "g_source": "transfer_function"},
            "image": {"format": "jpg", "background": [1, 1, 1, 1], "exposure": 0.001},
            "quality": {"slices": 7}})",
                    R"("phase": {"model": "mie", "mie": {"preset": "glory"}, "hg_weight": 0.3})",
                    R"("phase": {"model": "mie", "g": -0.2, "mie": {"table": ")"
                    "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef"
                    R"("}})",
                    R"("phase": {"model": "mie", "mie": {"radius_um": 2.5, "distribution":
                       "lognormal", "sigma_ln": 0.35, "nodes": 7, "index": [1.31, 1e-9],
                       "wavelength_nm": [390.5, 710], "wavelengths": 3, "table_size": 17}})",
                    R"("phase": {"model": "mie", "mie": {"radius_um": 12, "distribution":
                       "gamma", "v_eff": 0.05, "temperature_c": 0.1}, "hg_weight": 1})",
                    R"("lights": [{"direction": [1, 2, 3]}, {"color": [0, 1, 0]}, {},
                                  {"intensity": 0, "ambient": 0.5}])"));

TEST(SceneJson, EnumNames) {
  EXPECT_EQ(to_string(ImageFormat::png), "png");
  EXPECT_EQ(to_string(ImageFormat::exr), "exr");
  EXPECT_EQ(to_string(ImageFormat::jpeg), "jpeg");
  EXPECT_EQ(to_string(PhaseModel::isotropic), "isotropic");
  EXPECT_EQ(to_string(PhaseModel::hg), "hg");
  EXPECT_EQ(to_string(PhaseModel::mie), "mie");
  EXPECT_EQ(to_string(Precision::float32), "float32");
  EXPECT_EQ(to_string(Precision::float16), "float16");
  EXPECT_EQ(to_string(Projection::orthographic), "orthographic");
  EXPECT_EQ(to_string(Normalization::normalized), "normalized");
  EXPECT_EQ(to_string(GSource::one_minus_alpha), "one_minus_alpha");
}

TEST(SceneJson, ParseImageFormat) {
  EXPECT_EQ(parse_image_format("png"), ImageFormat::png);
  EXPECT_EQ(parse_image_format("exr"), ImageFormat::exr);
  EXPECT_EQ(parse_image_format("jpeg"), ImageFormat::jpeg);
  EXPECT_EQ(parse_image_format("jpg"), ImageFormat::jpeg);
  EXPECT_EQ(parse_image_format("tiff"), std::nullopt);
  EXPECT_EQ(parse_image_format(""), std::nullopt);
}

}  // namespace
}  // namespace penumbra::protocol
