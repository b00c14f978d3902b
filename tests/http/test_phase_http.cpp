// Phase tables and Mie phase functions over HTTP: a real penumbrad (tests/support/
// daemon_process.h) storing uploaded tables whole or not at all, rendering Mie scenes from
// presets and tables, answering phase curves per channel, and keeping its cache of computed
// tables within --mie-cache-mib.
#include <gtest/gtest.h>
#include <httplib.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "../support/daemon_process.h"
#include "penumbra/image/frame.h"

namespace penumbra {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using testing::decode_body;
using testing::is_hex64;
using testing::small_scene;

class Daemon : public testing::DaemonProcess {};

// r, g, b columns over 0..180 degrees: forward-peaked red, backward-peaked blue.
std::string rgb_table_csv() {
  std::string csv = "angle, r, g, b\n";
  for (int a = 0; a <= 180; a += 5) {
    const double c = std::cos(a * M_PI / 180.0);
    csv += std::to_string(a) + ", " + std::to_string(1.5 + c) + ", 1, " + std::to_string(1.5 - c) +
           "\n";
  }
  return csv;
}

json mie_scene(const json& mie, double hg_weight = 0.0) {
  json scene = small_scene();
  scene["phase"] = {{"model", "mie"}, {"mie", mie}, {"hg_weight", hg_weight}};
  return scene;
}

TEST_F(Daemon, PhaseTablesUploadListAndRejectBadTablesStoringNothing) {
  start();
  auto c = client();
  const auto table_ids = [&] {
    std::set<std::string> ids;
    auto r = client().Get("/v1/phase-tables");  // a restart changes the port
    EXPECT_TRUE(r && r->status == 200);
    if (r && r->status == 200)
      for (const auto& t : json::parse(r->body)) ids.insert(t.at("id").get<std::string>());
    return ids;
  };
  // Bad tables first: each answers with the parser's message and stores nothing.
  struct Bad {
    std::string body;
    int status;
    std::string code, message_part;
  };
  const Bad bad[] = {
      {"0, 1\n90, 1\n60, 1\n180, 1\n", 400, "invalid_table", "angles must strictly increase"},
      {"0, 1\n90, NaN\n180, 1\n", 400, "invalid_table", "is NaN"},
      {"0, 1\n90, -2\n180, 1\n", 400, "invalid_table", "negative"},
      {"{\"rows\": [[0, 1], [180]]}", 400, "invalid_table", ""},
      {"{\"rows\": [[0, 1], [180, 1]", 400, "malformed_json", ""},
      {std::string((8u << 20) + 1, '1'), 413, "too_large", ""},
  };
  for (const Bad& b : bad) {
    auto r = c.Post("/v1/phase-tables", b.body, "text/csv");
    EXPECT_API_ERROR(r, b.status, b.code);
    if (r && !b.message_part.empty()) {
      EXPECT_NE(json::parse(r->body)["error"]["message"].get<std::string>().find(b.message_part),
                std::string::npos)
          << r->body;
    }
  }
  EXPECT_TRUE(table_ids().empty());
  EXPECT_FALSE(fs::exists(data_dir() / "phase-tables") &&
               !fs::is_empty(data_dir() / "phase-tables"));

  auto created = c.Post("/v1/phase-tables", rgb_table_csv(), "text/csv");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const json info = json::parse(created->body);
  const std::string id = info.at("id");
  EXPECT_TRUE(is_hex64(id));
  EXPECT_EQ(created->get_header_value("Location"), "/v1/phase-tables/" + id);
  EXPECT_EQ(info.at("kind"), "rgb");
  EXPECT_EQ(info.at("channels"), 3);
  EXPECT_EQ(info.at("angles"), 37);
  const json& resampling = info.at("resampling");
  EXPECT_LT(resampling.at("max_rel_error").get<double>(), 1e-2);
  EXPECT_LT(resampling.at("energy_error").get<double>(), 1e-3);
  EXPECT_EQ(resampling.at("per_channel").at("energy_error").size(), 3u);
  // The same table again (as JSON this time) is the same id: 200.
  std::string as_json = R"({"header": ["angle", "r", "g", "b"], "rows": [)";
  for (int a = 0; a <= 180; a += 5) {
    const double cs = std::cos(a * M_PI / 180.0);
    if (a > 0) as_json += ",";
    // The CSV's decimal digits, so that both texts hold the same doubles.
    as_json += json::array(
                   {a, std::stod(std::to_string(1.5 + cs)), 1, std::stod(std::to_string(1.5 - cs))})
                   .dump();
  }
  auto again = c.Post("/v1/phase-tables", as_json + "]}", "application/json");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200) << again->body;
  EXPECT_EQ(json::parse(again->body).at("id"), id);

  EXPECT_EQ(table_ids(), std::set<std::string>{id});
  auto one = c.Get("/v1/phase-tables/" + id);
  ASSERT_TRUE(one);
  EXPECT_EQ(one->status, 200);
  EXPECT_EQ(json::parse(one->body), info);
  EXPECT_API_ERROR(c.Get("/v1/phase-tables/" + std::string(64, '0')), 404, "not_found", "id");
  EXPECT_API_ERROR(c.Put("/v1/phase-tables/" + id, "", "text/plain"), 405, "method_not_allowed");

  restart();  // kept on disk
  EXPECT_EQ(table_ids(), std::set<std::string>{id});
  auto c2 = client();
  auto deleted = c2.Delete("/v1/phase-tables/" + id);
  ASSERT_TRUE(deleted);
  EXPECT_EQ(deleted->status, 204);
  EXPECT_TRUE(table_ids().empty());
  expect_serving();
}

// The GPU renderer does not read the table yet: these check the request path (status, a
// decodable frame), not the pixels.
TEST_F(Daemon, RendersMieScenesFromPresetsAndUploadedTables) {
  start();
  auto c = client();
  auto glory = render(mie_scene({{"preset", "glory"}}));
  ASSERT_TRUE(glory) << httplib::to_string(glory.error());
  ASSERT_EQ(glory->status, 200) << glory->body;
  EXPECT_EQ(glory->get_header_value("Content-Type"), "image/png");
  const image::Frame frame = decode_body(glory->body);
  EXPECT_EQ(frame.width, 64);
  EXPECT_EQ(frame.height, 64);

  auto uploaded = c.Post("/v1/phase-tables", rgb_table_csv(), "text/csv");
  ASSERT_TRUE(uploaded && uploaded->status == 201);
  const std::string id = json::parse(uploaded->body).at("id");
  auto from_table = render(mie_scene({{"table", id}}, 0.5));
  ASSERT_TRUE(from_table);
  EXPECT_EQ(from_table->status, 200) << from_table->body;
  EXPECT_NE(from_table->get_header_value("ETag"), glory->get_header_value("ETag"));

  EXPECT_API_ERROR(render(mie_scene({{"table", std::string(64, 'e')}})), 404, "not_found",
                   "phase.mie.table");
  EXPECT_API_ERROR(render(mie_scene({{"preset", "cumulus"}})), 422, "invalid_value",
                   "phase.mie.preset");
  EXPECT_API_ERROR(
      render(mie_scene({{"radius_um", 5000}, {"wavelengths", 2000}, {"table_size", 16384}})), 422,
      "too_expensive", "phase.mie.wavelengths");

  // The glory was computed once; /metrics says so.
  auto metrics = c.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("penumbra_mie_tables_computed_total 1\n"), std::string::npos)
      << metrics->body;
  EXPECT_NE(metrics->body.find("penumbra_phase_tables 1\n"), std::string::npos);
  // What each frame modelled is counted by its labels.
  EXPECT_NE(metrics->body.find("penumbra_frames_total{phase_path=\"rgb_table_per_ray\""),
            std::string::npos)
      << metrics->body;
}

TEST_F(Daemon, PhaseCurvesOfMieHaveAValuePerChannel) {
  start();
  auto c = client();
  auto uploaded = c.Post("/v1/phase-tables", rgb_table_csv(), "text/csv");
  ASSERT_TRUE(uploaded && uploaded->status == 201);
  const std::string id = json::parse(uploaded->body).at("id");
  const json phase = {{"model", "mie"}, {"mie", {{"table", id}}}};
  auto r = c.Post("/v1/phase", json{{"phase", phase}, {"samples", 19}}.dump(), "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json curve = json::parse(r->body);
  ASSERT_EQ(curve.at("values_rgb").size(), 19u);
  ASSERT_EQ(curve.at("values").size(), 19u);
  const json& rgb = curve["values_rgb"];
  // Renormalized: red peaks (1) forward, blue backward; green is flat (1 everywhere).
  EXPECT_NEAR(rgb[0][0].get<double>(), 1.0, 1e-6);
  EXPECT_NEAR(rgb[18][2].get<double>(), 1.0, 1e-6);
  EXPECT_NEAR(rgb[0][2].get<double>(), 0.5 / 2.5, 1e-3);
  EXPECT_NEAR(rgb[9][1].get<double>(), 1.0, 1e-6);
  EXPECT_EQ(curve.at("table").at("key"), "table:" + id);

  // hg_weight 1 is HG exactly, in every channel.
  const json hg_phase = {{"model", "hg"}, {"g", 0.7}};
  json blended = phase;
  blended["hg_weight"] = 1.0;
  blended["g"] = 0.7;
  auto h =
      c.Post("/v1/phase", json{{"phase", hg_phase}, {"samples", 19}}.dump(), "application/json");
  auto b =
      c.Post("/v1/phase", json{{"phase", blended}, {"samples", 19}}.dump(), "application/json");
  ASSERT_TRUE(h && b && h->status == 200 && b->status == 200) << b->body;
  const json hv = json::parse(h->body).at("values"), bv = json::parse(b->body).at("values_rgb");
  for (int i = 0; i < 19; ++i)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(bv[i][k].get<double>(), hv[i].get<double>(), 1e-12 * hv[i].get<double>());

  // A scene's phase curve resolves the same way.
  json scene = small_scene();
  scene["phase"] = phase;
  auto created = c.Post("/v1/scenes", scene.dump(), "application/json");
  ASSERT_TRUE(created && created->status == 201);
  const std::string scene_id = json::parse(created->body).at("id");
  auto from_scene = c.Get("/v1/scenes/" + scene_id + "/phase?samples=19");
  ASSERT_TRUE(from_scene);
  ASSERT_EQ(from_scene->status, 200) << from_scene->body;
  EXPECT_EQ(json::parse(from_scene->body).at("values_rgb"), rgb);
  json missing = phase;
  missing["mie"]["table"] = std::string(64, 'd');
  EXPECT_API_ERROR(c.Post("/v1/phase", json{{"phase", missing}}.dump(), "application/json"), 404,
                   "not_found", "phase.mie.table");
}

// Each new droplet size is a table computed and written to data-dir/mie-cache; the files stay
// within --mie-cache-mib, the least recently used going first. At 0 only the newest stays.
TEST_F(Daemon, KeepsComputedMieTablesWithinTheirDiskBudget) {
  start({"--mie-cache-mib", "0"});
  const fs::path cache = data_dir() / "mie-cache";
  const auto tables = [&] {
    std::vector<fs::path> out;
    if (fs::exists(cache))
      for (const auto& entry : fs::directory_iterator(cache))
        if (entry.path().extension() == ".json") out.push_back(entry.path());
    return out;
  };
  std::set<std::string> etags;
  for (double radius : {0.5, 0.6, 0.7}) {
    auto r = render(mie_scene({{"radius_um", radius}, {"wavelengths", 8}}));
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    ASSERT_EQ(r->status, 200) << r->body;
    etags.insert(r->get_header_value("ETag"));
    EXPECT_EQ(tables().size(), 1u) << radius;
  }
  EXPECT_EQ(etags.size(), 3u);  // three droplet sizes, three frames
  auto metrics = client().Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("penumbra_mie_tables_computed_total 3\n"), std::string::npos)
      << metrics->body;
}

}  // namespace
}  // namespace penumbra
