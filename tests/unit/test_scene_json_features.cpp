// The scene document's features as a user writes them (issue 16 and the Mie phase): clipping,
// chromatic extinction, the surface term, several lights and Mie droplets, each read, refused
// with the field named, and written back canonically.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "penumbra/protocol/json_parse.h"
#include "penumbra/protocol/scene.h"
#include "scene_test_helpers.h"

namespace penumbra::protocol {
namespace {

using nlohmann::json;
using namespace scene_test;

// ---- volume.downsample (issue 17) -------------------------------------------------------------

TEST(SceneDownsample, FactorsAreReadAndWrittenOnlyWhereNotOne) {
  const Scene n = parse_ok(R"({"volume": {"builtin": "cloud", "downsample": 3}})");
  EXPECT_EQ(n.volume.downsample, (std::array<int, 3>{3, 3, 3}));
  const Scene axes = parse_ok(R"({"volume": {"id": "abc", "downsample": [1, 2, 64]}})");
  EXPECT_EQ(axes.volume.downsample, (std::array<int, 3>{1, 2, 64}));
  auto again = parse_scene(to_json(axes));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, axes);
  EXPECT_EQ(to_json(axes)["volume"]["downsample"], json({1, 2, 64}));
  // 1 (or [1, 1, 1]) is the volume itself: nothing is written, the scene's hash is unchanged.
  const Scene one = parse_ok(R"({"volume": {"builtin": "cloud", "downsample": [1, 1, 1]}})");
  EXPECT_FALSE(one.volume.downsampled());
  EXPECT_FALSE(to_json(one)["volume"].contains("downsample"));
  EXPECT_EQ(canonical_hash(one), canonical_hash(parse_ok(std::string(kMinimal))));
}

TEST(SceneDownsample, BadFactorsNameTheField) {
  const auto bad = [](const char* value) {
    return parse_scene_text(std::string(R"({"volume": {"builtin": "cloud", "downsample": )") +
                            value + "}}");
  };
  EXPECT_TRUE(fails_with(bad("0"), "out_of_range", "volume.downsample", ""));
  EXPECT_TRUE(fails_with(bad("65"), "out_of_range", "volume.downsample", ""));
  EXPECT_TRUE(fails_with(bad("1.5"), "invalid_type", "volume.downsample", ""));
  EXPECT_TRUE(fails_with(bad("[2, 2]"), "invalid_value", "volume.downsample", "3 integers"));
  EXPECT_TRUE(fails_with(bad("[2, 0, 2]"), "out_of_range", "volume.downsample[1]", ""));
  EXPECT_TRUE(fails_with(bad(R"("2")"), "invalid_type", "volume.downsample", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"volume": {"builtin": "cloud", "downsample": 2,
                                      "labels": {"table": [{"label": 1}]}}})"),
                         "unsupported", "volume.downsample", "label map"));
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
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": [{"type": "area"}])")),
                         "unsupported", "lights[0].type", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("lights": [{"colour": [1, 1, 1]}])")),
                         "unknown_field", "lights[0].colour", ""));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("light": {}, "lights": [{}])")),
                         "invalid_value", "lights", "both given"));
}

// ---- Mie droplets ---------------------------------------------------------------------------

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

// Point and spot lights (issue 16): read, written back with only their own fields, their
// direction set toward them from the box centre (what the slicer is oriented by).
TEST(SceneLights, PointAndSpotLightsRoundTrip) {
  const Scene s = parse_ok(
      R"("lights": [{"type": "point", "position": [0, 2, 0], "intensity": 3},)"
      R"( {"type": "spot", "position": [1, 0, 0], "target": [0, 0.5, 0], "cone_angle_deg": 40,)"
      R"(  "cone_softness": 0.5, "falloff": "none"}])");
  EXPECT_EQ(s.light.type, "point");
  EXPECT_EQ(s.light.position, (Vec3{0, 2, 0}));
  EXPECT_EQ(s.light.direction, (Vec3{0, 1, 0}));
  EXPECT_EQ(s.light.falloff, Falloff::inverse_square);
  ASSERT_EQ(s.more_lights.size(), 1u);
  const Light& spot = s.more_lights[0];
  EXPECT_EQ(spot.type, "spot");
  EXPECT_EQ(spot.target, (Vec3{0, 0.5, 0}));
  EXPECT_EQ(spot.cone_angle_deg, 40.0);
  EXPECT_EQ(spot.cone_softness, 0.5);
  EXPECT_EQ(spot.falloff, Falloff::none);
  const json doc = to_json(s);
  const json& point = doc["lights"][0];
  EXPECT_EQ(point["falloff"], "inverse_square");
  EXPECT_FALSE(point.contains("direction"));
  EXPECT_FALSE(point.contains("cone_angle_deg"));
  EXPECT_EQ(doc["lights"][1]["cone_angle_deg"], 40.0);
  // The canonical document reads back as the same scene.
  auto again = parse_scene(doc);
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ(*again, s);
  // A directional light's document keeps its fields only.
  const json sun = to_json(parse_ok(R"("light": {"direction": [0, 1, 0]})"))["light"];
  EXPECT_FALSE(sun.contains("position"));
  EXPECT_FALSE(sun.contains("falloff"));
}

}  // namespace
}  // namespace penumbra::protocol
