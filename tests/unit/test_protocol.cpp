// The scene document as a user meets it: JSON text in, a Scene or an Error naming the field out.
// The scene features (clipping, chromatic extinction, the surface term, several lights, Mie) are
// in test_scene_json_features.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "penumbra/protocol/json_parse.h"
#include "penumbra/protocol/scene.h"
#include "scene_test_helpers.h"

namespace penumbra::protocol {
namespace {

using nlohmann::json;

using namespace scene_test;  // document, parse_ok, fails_with, kMinimal, norm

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

// The single-scattering albedo (issue 18): 1 unless given, in [0, 1], written only when not 1.
TEST(SceneTransferFunction, AlbedoPerPoint) {
  const Scene s = parse_ok(R"("transfer_function": {"points": [
      {"value": 0}, {"value": 1, "opacity": 0.2, "albedo": 0.99}, {"value": 2, "albedo": 0}]})");
  ASSERT_EQ(s.transfer_function.points.size(), 3u);
  EXPECT_EQ(s.transfer_function.points[0].albedo, 1.0);
  EXPECT_EQ(s.transfer_function.points[1].albedo, 0.99);
  EXPECT_EQ(s.transfer_function.points[2].albedo, 0.0);
  const json points = to_json(s)["transfer_function"]["points"];
  EXPECT_FALSE(points[0].contains("albedo"));
  EXPECT_EQ(points[1]["albedo"], 0.99);
  EXPECT_EQ(points[2]["albedo"], 0.0);
  for (const char* bad : {"1.01", "-0.5", "1e400"}) {
    SCOPED_TRACE(bad);
    const Result<Scene> r = parse_scene_text(document(
        std::string(R"("transfer_function": {"points": [{"value": 0, "albedo": )") + bad + "}]}"));
    ASSERT_FALSE(r.ok());
    if (std::string(bad) != "1e400") {
      EXPECT_EQ(r.error().code, "out_of_range");
      EXPECT_EQ(r.error().field, "transfer_function.points[0].albedo");
    }
  }
  EXPECT_TRUE(fails_with(parse_scene_text(document(
                             R"("transfer_function": {"points": [{"value": 0, "albedo": "x"}]})")),
                         "invalid_type", "transfer_function.points[0].albedo"));
}

TEST(SceneQuality, MultipleScatteringModes) {
  EXPECT_EQ(parse_ok(kMinimal).quality.multiple_scattering, MultipleScattering::off);
  EXPECT_FALSE(to_json(parse_ok(kMinimal))["quality"].contains("multiple_scattering"));
  const std::string normalized =
      R"("phase": {"model": "hg", "g": 0.8, "normalization": "normalized"},)";
  for (const auto& [name, mode] : {std::pair{"off", MultipleScattering::off},
                                   {"on", MultipleScattering::on},
                                   {"auto", MultipleScattering::automatic}}) {
    SCOPED_TRACE(name);
    const Scene s =
        parse_ok(normalized + R"("quality": {"multiple_scattering": ")" + name + R"("})");
    EXPECT_EQ(s.quality.multiple_scattering, mode);
    const json q = to_json(s)["quality"];
    EXPECT_EQ(q.contains("multiple_scattering"), mode != MultipleScattering::off);
    if (mode != MultipleScattering::off) {
      EXPECT_EQ(q["multiple_scattering"], name);
    }
  }
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("quality": {"multiple_scattering": "yes"})")),
                         "invalid_value", "quality.multiple_scattering"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("quality": {"multiple_scattering": true})")),
                         "invalid_type", "quality.multiple_scattering"));
  // "on" only where the approximation models the scene: the renormalized default, a point
  // light, mie or a varying g are refused with the reason; "auto" accepts them (and stays off).
  const std::pair<const char*, const char*> refused[] = {
      {R"("phase": {"model": "hg", "g": 0.8},)", "renormalized"},
      {R"("phase": {"model": "hg", "g": 0.8, "normalization": "normalized",
           "g_source": "transfer_function"},)",
       "varies per sample"},
      {R"("phase": {"model": "isotropic", "normalization": "normalized"},
          "light": {"type": "point", "position": [0, 2, 0]},)",
       "a point light"},
      {R"("phase": {"model": "isotropic", "normalization": "normalized"},
          "light": {"direction": [0, 1, 0], "shadows": false},)",
       "shadows false"}};
  for (const auto& [scene, why] : refused) {
    SCOPED_TRACE(why);
    EXPECT_TRUE(fails_with(parse_scene_text(document(
                               std::string(scene) + R"("quality": {"multiple_scattering": "on"})")),
                           "unsupported", "quality.multiple_scattering", why));
    EXPECT_EQ(parse_ok(std::string(scene) + R"("quality": {"multiple_scattering": "auto"})")
                  .quality.multiple_scattering,
              MultipleScattering::automatic);
  }
  EXPECT_EQ(parse_ok(R"("phase": {"model": "isotropic", "normalization": "normalized"},
                        "quality": {"multiple_scattering": "on"})")
                .quality.multiple_scattering,
            MultipleScattering::on);
}

TEST(SceneTransferFunction, SinglePointIsEnough) {
  EXPECT_EQ(parse_ok(R"("transfer_function": {"points": [{"value": 0.5}]})")
                .transfer_function.points.size(),
            1u);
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
                                  {"intensity": 0, "ambient": 0.5}])",
                    R"("transfer_function": {"points": [{"value": 0, "albedo": 0.25},
                                                       {"value": 1, "albedo": 1}]})"));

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
