// The scene features of issue 16 over HTTP, against a real penumbrad (tests/support/
// daemon_process.h): clipping, chromatic attenuation, the surface term, several lights, and the
// OpenAPI document that describes them. Each feature's frame headers and provenance, the part
// PUT replaces, and bad values as a 422 naming the field with the stored scene unchanged.
#include <gtest/gtest.h>
#include <httplib.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../support/daemon_process.h"
#include "penumbra/image/frame.h"

namespace penumbra {
namespace {

using json = nlohmann::json;
using testing::decode_body;
using testing::provenance_of;
using testing::small_scene;

class Daemon : public testing::DaemonProcess {};

// Clipping over HTTP (issue 16): a plane removes half of the volume from the frame, a scene
// keeps and changes its clip (PUT of the part, PATCH), and bad clipping is a 422 or 400
// naming the field, leaving the stored scene as it was.
TEST_F(Daemon, ClipsOverHttpAndNamesBadClipping) {
  start();
  auto c = client();
  // The cloud, as the other HTTP tests render: under the sanitizers, a daemon that rendered
  // the builtin box (clipped or not) exits with lavapipe JIT blocks that LeakSanitizer reports
  // as indirect leaks (no frame of ours; the validation layer's object tracker finds every
  // Vulkan object destroyed). The GPU tests cover clipping on the box (test_clipping.cpp).
  json scene = small_scene("cloud", 32);
  scene["camera"] = {{"projection", "orthographic"}, {"position", {0, 0, 3}}, {"height", 1.2}};
  auto plain = render(scene);
  ASSERT_TRUE(plain);
  ASSERT_EQ(plain->status, 200) << plain->body;
  scene["clip"] = {{"planes", {{{"point", {0, 0, 0}}, {"normal", {-1, 0, 0}}}}}};
  auto cut = render(scene);
  ASSERT_TRUE(cut);
  ASSERT_EQ(cut->status, 200) << cut->body;
  const image::Frame before = decode_body(plain->body), after = decode_body(cut->body);
  // Right of the plane (x > 0: columns past the middle, a pixel of margin) nothing is left;
  // left of it the volume is as it was, up to each frame's own plan (the cut frame is
  // estimated on its own: its plan may differ).
  int kept = 0;
  for (int y = 0; y < after.height; ++y)
    for (int x = 0; x < after.width; ++x) {
      if (x > after.width / 2 + 1) {
        EXPECT_EQ(after.pixel(x, y)[3], 0.0f) << x << "," << y;
      }
      if (x < after.width / 2 - 1 && before.pixel(x, y)[3] > 0.1f) {
        EXPECT_GT(after.pixel(x, y)[3], 0.8f * before.pixel(x, y)[3]) << x << "," << y;
        ++kept;
      }
    }
  EXPECT_GT(kept, 100);
  EXPECT_NE(plain->get_header_value("ETag"), cut->get_header_value("ETag"));

  auto created = c.Post("/v1/scenes", scene.dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const json stored = json::parse(created->body);
  const std::string base = "/v1/scenes/" + stored.at("id").get<std::string>();
  EXPECT_EQ(stored["scene"]["clip"]["planes"][0]["normal"], json({-1.0, 0.0, 0.0}));
  EXPECT_EQ(stored["scene"]["clip"]["shadows"], "remove");
  auto put = c.Put(base + "/clip",
                   R"({"box": {"min": [0, 0, 0], "max": [15.5, 31.5, 31.5], "space": "voxel"},
                       "shadows": "keep"})",
                   "application/json");
  ASSERT_TRUE(put);
  ASSERT_EQ(put->status, 200) << put->body;
  const json box = json::parse(put->body)["scene"]["clip"];
  EXPECT_EQ(box["box"]["space"], "voxel");
  EXPECT_FALSE(box.contains("planes"));
  EXPECT_EQ(box["shadows"], "keep");

  struct Bad {
    json clip;
    int status;
    std::string code, field;
  };
  const Bad bad[] = {
      {{{"planes", {{{"point", {0, 0, 0}}, {"normal", {0, 0, 0}}}}}},
       422,
       "invalid_value",
       "clip.planes[0].normal"},
      {{{"planes", json::array({{{"point", {0, 0, 0}}, {"normal", {1, 0, 0}}},
                                {{"point", {0, 0, 0}}, {"normal", {1, 0, 0}}},
                                {{"point", {0, 0, 0}}, {"normal", {1, 0, 0}}},
                                {{"point", {0, 0, 0}}, {"normal", {1, 0, 0}}},
                                {{"point", {0, 0, 0}}, {"normal", {1, 0, 0}}},
                                {{"point", {0, 0, 0}}, {"normal", {1, 0, 0}}},
                                {{"point", {0, 0, 0}}, {"normal", {1, 0, 0}}}})}},
       422,
       "out_of_range",
       "clip.planes"},
      {{{"box", {{"min", {0, 0, 0}}, {"max", {0, 1, 1}}}}}, 422, "invalid_value", "clip.box.max"},
      {{{"box", {{"max", {1, 1, 1}}}}}, 400, "missing_field", "clip.box.min"},
      {{{"shadows", "cast"}}, 422, "invalid_value", "clip.shadows"},
  };
  for (const Bad& b : bad) {
    SCOPED_TRACE(b.clip.dump());
    json s = scene;
    s["clip"] = b.clip;
    EXPECT_API_ERROR(render(s), b.status, b.code, b.field);
    // A merge patch fills in what the stored clip has (its box's min): only a missing field
    // the patch cannot borrow is an error there.
    if (b.code == "missing_field") continue;
    EXPECT_API_ERROR(c.Patch(base, json{{"clip", b.clip}}.dump(), "application/json"), b.status,
                     b.code, b.field);
  }
  auto after_bad = c.Get(base);
  ASSERT_TRUE(after_bad);
  EXPECT_EQ(json::parse(after_bad->body)["scene"]["clip"], box);
  // A merge patch removing the clip section leaves the scene uncut.
  auto removed = c.Patch(base, R"({"clip": null})", "application/json");
  ASSERT_TRUE(removed);
  ASSERT_EQ(removed->status, 200) << removed->body;
  EXPECT_FALSE(json::parse(removed->body)["scene"].contains("clip"));
  expect_serving();
}

// Chromatic attenuation over HTTP: transfer_function.extinction_color and phase.mie.extinction
// "spectral" render chromatic frames (X-Penumbra-Chromatic, the provenance's plan), a stored
// scene takes the colour through PUT, and bad values are 422 naming the field, the stored
// scene unchanged.
TEST_F(Daemon, RendersChromaticMediaAndNamesBadExtinction) {
  start();
  auto c = client();
  json scene = small_scene("cloud", 32);
  scene["image"]["background"] = {1.0, 1.0, 1.0, 1.0};
  scene["light"] = {{"intensity", 0.0}, {"ambient", 0.0}};  // the background's transmission only
  auto grey = render(scene);
  ASSERT_TRUE(grey);
  ASSERT_EQ(grey->status, 200) << grey->body;
  EXPECT_EQ(grey->get_header_value("X-Penumbra-Chromatic"), "off");
  EXPECT_FALSE(json::parse(provenance_of(grey->body)["plan"]).contains("chromatic"));
  scene["transfer_function"]["extinction_color"] = {1, 2, 4};
  auto coloured = render(scene);
  ASSERT_TRUE(coloured);
  ASSERT_EQ(coloured->status, 200) << coloured->body;
  EXPECT_EQ(coloured->get_header_value("X-Penumbra-Chromatic"), "on");
  EXPECT_EQ(json::parse(provenance_of(coloured->body)["plan"])["chromatic"], true);
  EXPECT_NE(grey->get_header_value("ETag"), coloured->get_header_value("ETag"));
  // The white background seen through the cloud turns red: more blue is taken out than red.
  const image::Frame frame = decode_body(coloured->body);
  double red = 0.0, blue = 0.0;
  for (int y = 0; y < frame.height; ++y)
    for (int x = 0; x < frame.width; ++x) {
      red += frame.pixel(x, y)[0];
      blue += frame.pixel(x, y)[2];
    }
  EXPECT_GT(red, 1.02 * blue);

  json droplets = small_scene("cloud", 32);
  droplets["phase"] = {
      {"model", "mie"},
      {"mie",
       {{"radius_um", 0.1}, {"wavelengths", 41}, {"table_size", 128}, {"extinction", "spectral"}}}};
  auto haze = render(droplets);
  ASSERT_TRUE(haze);
  ASSERT_EQ(haze->status, 200) << haze->body;
  EXPECT_EQ(haze->get_header_value("X-Penumbra-Chromatic"), "on");

  auto created = c.Post("/v1/scenes", small_scene("cloud", 32).dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const std::string base = "/v1/scenes/" + json::parse(created->body).at("id").get<std::string>();
  auto put = c.Put(base + "/transfer_function",
                   R"({"points": [{"value": 0, "opacity": 0}, {"value": 1, "opacity": 0.3}],
                       "extinction_color": [0.5, 1, 1.5]})",
                   "application/json");
  ASSERT_TRUE(put);
  ASSERT_EQ(put->status, 200) << put->body;
  const json stored = json::parse(put->body)["scene"];
  EXPECT_EQ(stored["transfer_function"]["extinction_color"], json({0.5, 1.0, 1.5}));

  struct Bad {
    json patch;
    std::string code, field;
  };
  const Bad bad[] = {
      {{{"transfer_function", {{"extinction_color", {0, 1, 1}}}}},
       "out_of_range",
       "transfer_function.extinction_color[0]"},
      {{{"transfer_function", {{"extinction_color", {1, 1, 100}}}}},
       "out_of_range",
       "transfer_function.extinction_color"},
      {{{"phase", {{"model", "mie"}, {"mie", {{"preset", "fog"}, {"extinction", "spectral"}}}}}},
       "invalid_value",
       "phase.mie.extinction"},
      {{{"transfer_function", {{"extinction_color", nullptr}}},
        {"phase",
         {{"model", "mie"},
          {"mie", {{"table", std::string(64, 'a')}, {"extinction", "spectral"}}}}}},
       "invalid_value",
       "phase.mie.extinction"},
  };
  for (const Bad& b : bad) {
    SCOPED_TRACE(b.patch.dump());
    EXPECT_API_ERROR(c.Patch(base, b.patch.dump(), "application/json"), 422, b.code, b.field);
    json s = small_scene("cloud", 32);
    s.merge_patch(stored);
    s.merge_patch(b.patch);
    EXPECT_API_ERROR(render(s), 422, b.code, b.field);
  }
  auto after_bad = c.Get(base);
  ASSERT_TRUE(after_bad);
  EXPECT_EQ(json::parse(after_bad->body)["scene"], stored);
  expect_serving();
}

// Multiple scattering over HTTP (issue 18): quality.multiple_scattering "on" renders the
// diffuse light (X-Penumbra-Multiple-Scattering, its reason, the provenance's plan), "auto"
// leaves a thin medium single-scattering and says why, and what it cannot model or a bad value
// is a 422 naming the field, the stored scene unchanged.
TEST_F(Daemon, RendersMultipleScatteringAndNamesWhatItCannotModel) {
  start();
  auto c = client();
  json scene = small_scene("cloud", 32);
  scene["phase"] = {{"model", "hg"}, {"g", 0.8}, {"normalization", "normalized"}};
  auto plain = render(scene);
  ASSERT_TRUE(plain);
  ASSERT_EQ(plain->status, 200) << plain->body;
  EXPECT_EQ(plain->get_header_value("X-Penumbra-Multiple-Scattering"), "off");
  EXPECT_FALSE(plain->has_header("X-Penumbra-Multiple-Scattering-Reason"));
  scene["quality"] = {{"multiple_scattering", "on"}};
  auto diffuse = render(scene);
  ASSERT_TRUE(diffuse);
  ASSERT_EQ(diffuse->status, 200) << diffuse->body;
  EXPECT_EQ(diffuse->get_header_value("X-Penumbra-Multiple-Scattering"), "on");
  EXPECT_NE(
      diffuse->get_header_value("X-Penumbra-Multiple-Scattering-Reason").find("of the radiance"),
      std::string::npos);
  EXPECT_GT(std::stod(diffuse->get_header_value("X-Penumbra-Multiple-Ms")), 0.0);
  // The approximation's error against the path tracer: a share of what it models.
  EXPECT_EQ(plain->get_header_value("X-Penumbra-Model-Error"), "not_estimated");
  const double model_error = std::stod(diffuse->get_header_value("X-Penumbra-Model-Error"));
  EXPECT_GT(model_error, 0.0);
  EXPECT_LT(model_error, 0.3);
  EXPECT_EQ(json::parse(provenance_of(diffuse->body)["plan"])["multiple_scattering"], true);
  EXPECT_NE(plain->get_header_value("ETag"), diffuse->get_header_value("ETag"));
  EXPECT_NE(plain->body, diffuse->body);
  scene["transfer_function"]["points"][1]["opacity"] = 0.0002;
  scene["quality"] = {{"multiple_scattering", "auto"}};
  auto thin = render(scene);
  ASSERT_TRUE(thin);
  ASSERT_EQ(thin->status, 200) << thin->body;
  EXPECT_EQ(thin->get_header_value("X-Penumbra-Multiple-Scattering"), "off")
      << thin->get_header_value("X-Penumbra-Multiple-Scattering-Reason");
  EXPECT_NE(
      thin->get_header_value("X-Penumbra-Multiple-Scattering-Reason").find("within max_error"),
      std::string::npos);

  auto created = c.Post("/v1/scenes", small_scene("cloud", 32).dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const std::string base = "/v1/scenes/" + json::parse(created->body).at("id").get<std::string>();
  auto before = c.Get(base);
  ASSERT_TRUE(before);
  // The stored scene's phase is the renormalized default: "on" cannot model it.
  EXPECT_API_ERROR(
      c.Patch(base, R"({"quality": {"multiple_scattering": "on"}})", "application/json"), 422,
      "unsupported", "quality.multiple_scattering");
  EXPECT_API_ERROR(
      c.Patch(base, R"({"quality": {"multiple_scattering": "always"}})", "application/json"), 422,
      "invalid_value", "quality.multiple_scattering");
  auto after = c.Get(base);
  ASSERT_TRUE(after);
  EXPECT_EQ(json::parse(after->body)["scene"], json::parse(before->body)["scene"]);
}

// The gradient surface term over HTTP: a scene with a surface section renders with it
// (X-Penumbra-Surface-Term, the provenance's plan), PUT /v1/scenes/{id}/surface sets it, a
// merge patch removes it, and bad values are 422 naming the field, the stored scene unchanged.
TEST_F(Daemon, RendersTheSurfaceTermAndNamesBadValues) {
  start();
  auto c = client();
  json scene = small_scene("cloud", 32);
  auto plain = render(scene);
  ASSERT_TRUE(plain);
  ASSERT_EQ(plain->status, 200) << plain->body;
  EXPECT_EQ(plain->get_header_value("X-Penumbra-Surface-Term"), "off");
  scene["surface"] = {{"weight", 0.8}, {"specular", 0.3}};
  auto shaded = render(scene);
  ASSERT_TRUE(shaded);
  ASSERT_EQ(shaded->status, 200) << shaded->body;
  EXPECT_EQ(shaded->get_header_value("X-Penumbra-Surface-Term"), "on");
  EXPECT_EQ(json::parse(provenance_of(shaded->body)["plan"])["surface_term"], true);
  EXPECT_NE(plain->get_header_value("ETag"), shaded->get_header_value("ETag"));
  EXPECT_NE(plain->body, shaded->body);

  auto created = c.Post("/v1/scenes", small_scene("cloud", 32).dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const std::string base = "/v1/scenes/" + json::parse(created->body).at("id").get<std::string>();
  auto put = c.Put(base + "/surface", R"({"weight": 0.5, "shininess": 64})", "application/json");
  ASSERT_TRUE(put);
  ASSERT_EQ(put->status, 200) << put->body;
  const json stored = json::parse(put->body)["scene"];
  EXPECT_EQ(stored["surface"]["weight"], 0.5);
  EXPECT_EQ(stored["surface"]["shininess"], 64.0);
  for (const auto& [surface, field] : {std::pair{json{{"weight", 2}}, "surface.weight"},
                                       std::pair{json{{"gradient", -1}}, "surface.gradient"},
                                       std::pair{json{{"shininess", 1e5}}, "surface.shininess"}}) {
    SCOPED_TRACE(surface.dump());
    EXPECT_API_ERROR(c.Put(base + "/surface", surface.dump(), "application/json"), 422,
                     "out_of_range", field);
    json s = small_scene("cloud", 32);
    s["surface"] = surface;
    EXPECT_API_ERROR(render(s), 422, "out_of_range", field);
  }
  auto after_bad = c.Get(base);
  ASSERT_TRUE(after_bad);
  EXPECT_EQ(json::parse(after_bad->body)["scene"], stored);
  auto removed = c.Patch(base, R"({"surface": null})", "application/json");
  ASSERT_TRUE(removed);
  ASSERT_EQ(removed->status, 200) << removed->body;
  EXPECT_FALSE(json::parse(removed->body)["scene"].contains("surface"));
  expect_serving();
}

// The OpenAPI document is JSON (it was not: a brace short since clipping joined the scene)
// and describes every section of the scene document and every part PUT replaces.
TEST_F(Daemon, OpenApiIsJsonAndDescribesEverySceneSection) {
  start();
  auto r = client().Get("/v1/openapi.json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  const json doc = json::parse(r->body, nullptr, false);
  ASSERT_FALSE(doc.is_discarded()) << "not JSON";
  const json& scene = doc["components"]["schemas"]["Scene"]["properties"];
  for (const char* section : {"volume", "camera", "light", "lights", "transfer_function", "phase",
                              "image", "quality", "clip", "surface"})
    EXPECT_TRUE(scene.contains(section)) << section;
  EXPECT_TRUE(scene["transfer_function"]["properties"].contains("extinction_color"));
  const json parts = doc["paths"]["/v1/scenes/{id}/{part}"]["parameters"][1]["schema"]["enum"];
  EXPECT_EQ(parts, json({"camera", "light", "lights", "transfer_function", "phase", "image",
                         "quality", "clip", "surface"}));
}

// Several lights over HTTP: `lights` renders the sum of each light's frame (the EXR's radiance
// of two lights is the sum of the two one-light frames' at the target each light got), the
// frame says how many and each one's slices, PUT of `lights` or `light` replaces the other,
// and bad lights are a 422 naming the field with the stored scene unchanged.
TEST_F(Daemon, RendersSeveralLightsAndNamesBadLights) {
  start();
  auto c = client();
  const json first = {{"direction", {-0.5, 0.5, -0.7}}, {"intensity", 3.0}, {"ambient", 0.1}};
  const json second = {{"direction", {0.6, 0.2, 0.77}}, {"color", {0.3, 0.5, 1.0}}};
  json scene = small_scene("cloud", 32, "exr");
  scene["quality"] = {{"slices", 24}, {"light_resolution", 32}};
  scene.erase("light");
  scene["lights"] = {first, second};
  auto both = render(scene);
  ASSERT_TRUE(both);
  ASSERT_EQ(both->status, 200) << both->body;
  EXPECT_EQ(both->get_header_value("X-Penumbra-Lights"), "2");
  EXPECT_EQ(both->get_header_value("X-Penumbra-Light-Slices"), "24,24");
  const json plan = json::parse(provenance_of(both->body)["plan"]);
  ASSERT_EQ(plan["lights"].size(), 2u);
  EXPECT_EQ(plan["lights"][1]["slices"], 24);

  // Each light alone, at the share of the target it was given (the provenance says which).
  json one = scene;
  one.erase("lights");
  one["quality"]["max_error"] = plan["lights"][0]["max_error"];
  one["light"] = first;
  auto a = render(one);
  one["quality"]["max_error"] = plan["lights"][1]["max_error"];
  one["light"] = second;
  auto b = render(one);
  ASSERT_TRUE(a && b);
  ASSERT_EQ(a->status, 200) << a->body;
  ASSERT_EQ(b->status, 200) << b->body;
  EXPECT_EQ(a->get_header_value("X-Penumbra-Lights"), "1");
  EXPECT_FALSE(a->has_header("X-Penumbra-Light-Slices"));
  const image::Frame sum = decode_body(both->body), fa = decode_body(a->body),
                     fb = decode_body(b->body);
  ASSERT_EQ(sum.rgba.size(), fa.rgba.size());
  ASSERT_EQ(sum.rgba.size(), fb.rgba.size());
  double worst = 0.0, second_part = 0.0;
  for (std::size_t k = 0; k < sum.rgba.size(); ++k) {
    const double want = k % 4 == 3 ? fa.rgba[k] : double(fa.rgba[k]) + fb.rgba[k];
    worst = std::max(worst, std::abs(double(sum.rgba[k]) - want));
    second_part = std::max(second_part, double(fb.rgba[k]));
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_GT(second_part, 0.05);  // the second light adds something to see

  // A scene keeps its lights: PUT lights replaces light, PUT light replaces lights.
  auto created = c.Post("/v1/scenes", small_scene("cloud", 32).dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const std::string base = "/v1/scenes/" + json::parse(created->body).at("id").get<std::string>();
  json unshadowed = second;
  unshadowed["shadows"] = false;  // a fill light: no light pass
  auto put = c.Put(base + "/lights", json({first, second, unshadowed}).dump(), "application/json");
  ASSERT_TRUE(put);
  ASSERT_EQ(put->status, 200) << put->body;
  const json stored = json::parse(put->body)["scene"];
  EXPECT_FALSE(stored.contains("light"));
  ASSERT_EQ(stored["lights"].size(), 3u);
  EXPECT_FALSE(stored["lights"][1].contains("shadows"));
  EXPECT_EQ(stored["lights"][2]["shadows"], false);
  auto frame = c.Get(base + "/frame");
  ASSERT_TRUE(frame);
  ASSERT_EQ(frame->status, 200) << frame->body;
  EXPECT_EQ(frame->get_header_value("X-Penumbra-Lights"), "3");
  const json stored_plan = json::parse(provenance_of(frame->body)["plan"]);
  EXPECT_EQ(stored_plan["lights"][1]["light_pass"], true);
  EXPECT_EQ(stored_plan["lights"][2]["light_pass"], false);

  const json five = json::array({first, first, first, first, first});
  for (const auto& [lights, code, field] :
       {std::tuple{five, "out_of_range", "lights"},
        std::tuple{json::array(), "out_of_range", "lights"},
        std::tuple{json({first, {{"direction", {0, 0, 0}}}}), "invalid_value",
                   "lights[1].direction"},
        std::tuple{json({first, {{"intensity", -2}}}), "out_of_range", "lights[1].intensity"},
        std::tuple{json({{{"type", "area"}}}), "unsupported", "lights[0].type"},
        std::tuple{
            json({first, {{"type", "spot"}, {"position", {1, 1, 1}}, {"cone_angle_deg", 0}}}),
            "out_of_range", "lights[1].cone_angle_deg"},
        std::tuple{json({{{"type", "spot"}, {"position", {1, 1, 1}}, {"cone_angle_deg", 180.5}}}),
                   "out_of_range", "lights[0].cone_angle_deg"},
        std::tuple{json({{{"type", "point"}, {"position", {1, 1, 1}}, {"direction", {0, 1, 0}}}}),
                   "invalid_value", "lights[0].direction"}}) {
    SCOPED_TRACE(lights.dump());
    EXPECT_API_ERROR(c.Put(base + "/lights", lights.dump(), "application/json"), 422, code, field);
    json s = small_scene("cloud", 32);
    s.erase("light");
    s["lights"] = lights;
    EXPECT_API_ERROR(render(s), 422, code, field);
  }
  // A wrong type is a 400, as every type error is.
  EXPECT_API_ERROR(
      c.Put(base + "/lights", json({first, {{"shadows", "off"}}}).dump(), "application/json"), 400,
      "invalid_type", "lights[1].shadows");
  json with_both = small_scene("cloud", 32);
  with_both["lights"] = {first};
  EXPECT_API_ERROR(render(with_both), 422, "invalid_value", "lights");
  auto after_bad = c.Get(base);
  ASSERT_TRUE(after_bad);
  EXPECT_EQ(json::parse(after_bad->body)["scene"], stored);

  auto single = c.Put(base + "/light", first.dump(), "application/json");
  ASSERT_TRUE(single);
  ASSERT_EQ(single->status, 200) << single->body;
  EXPECT_FALSE(json::parse(single->body)["scene"].contains("lights"));
  auto patched = c.Patch(base, json({{"lights", {second, first}}}).dump(), "application/json");
  ASSERT_TRUE(patched);
  ASSERT_EQ(patched->status, 200) << patched->body;
  EXPECT_EQ(json::parse(patched->body)["scene"]["lights"].size(), 2u);
  expect_serving();
}

// Point and spot lights over HTTP (issue 16): a point light's frame is lit from its position
// through its grid of shadows (X-Penumbra-Light-Grid), a spot lights only what its cone holds,
// the stored scene keeps each light's own fields, and a light without its position is a 400
// naming the field, the stored scene unchanged.
TEST_F(Daemon, RendersPointAndSpotLights) {
  start();
  auto c = client();
  json scene = small_scene("cloud", 32, "exr");
  scene["light"] = {{"type", "point"}, {"position", {0.2, 0.9, 0.6}}, {"intensity", 2.0}};
  auto point = render(scene);
  ASSERT_TRUE(point);
  ASSERT_EQ(point->status, 200) << point->body;
  const std::string grid = point->get_header_value("X-Penumbra-Light-Grid");
  EXPECT_NE(grid, "off");
  EXPECT_EQ(std::count(grid.begin(), grid.end(), 'x'), 2) << grid;
  EXPECT_EQ(point->get_header_value("X-Penumbra-Light-Pass"), "on");
  EXPECT_NE(point->get_header_value("X-Penumbra-Predicted-Error"), "not_estimated");

  // A narrow spot from the same place, aimed a little off the centre: less light than the
  // point light's, and some.
  json spot = scene;
  spot["light"] = {{"type", "spot"},         {"position", {0.2, 0.9, 0.6}},
                   {"intensity", 2.0},       {"target", {0.1, 0.0, 0.1}},
                   {"cone_angle_deg", 20.0}, {"cone_softness", 0.0}};
  auto narrow = render(spot);
  ASSERT_TRUE(narrow);
  ASSERT_EQ(narrow->status, 200) << narrow->body;
  const image::Frame fp = decode_body(point->body), fs = decode_body(narrow->body);
  ASSERT_EQ(fp.rgba.size(), fs.rgba.size());
  double sum_point = 0.0, sum_spot = 0.0;
  for (std::size_t k = 0; k < fp.rgba.size(); ++k)
    if (k % 4 != 3) sum_point += fp.rgba[k], sum_spot += fs.rgba[k];
  EXPECT_GT(sum_spot, 0.0);
  EXPECT_LT(sum_spot, 0.8 * sum_point);
  // A directional frame has no grid.
  auto sun = render(small_scene("cloud", 32, "exr"));
  ASSERT_TRUE(sun);
  EXPECT_EQ(sun->get_header_value("X-Penumbra-Light-Grid"), "off");

  auto created = c.Post("/v1/scenes", spot.dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const std::string base = "/v1/scenes/" + json::parse(created->body).at("id").get<std::string>();
  const json stored = json::parse(created->body)["scene"];
  EXPECT_EQ(stored["light"]["type"], "spot");
  EXPECT_EQ(stored["light"]["cone_angle_deg"], 20.0);
  EXPECT_EQ(stored["light"]["falloff"], "inverse_square");
  EXPECT_FALSE(stored["light"].contains("direction"));
  EXPECT_API_ERROR(c.Put(base + "/light", json({{"type", "point"}}).dump(), "application/json"),
                   400, "missing_field", "light.position");
  EXPECT_API_ERROR(
      c.Patch(base, json({{"light", {{"cone_angle_deg", 0}}}}).dump(), "application/json"), 422,
      "out_of_range", "light.cone_angle_deg");
  auto after_bad = c.Get(base);
  ASSERT_TRUE(after_bad);
  EXPECT_EQ(json::parse(after_bad->body)["scene"], stored);
  expect_serving();
}

}  // namespace
}  // namespace penumbra
