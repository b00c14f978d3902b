// Label maps over HTTP (issue 17, volume.labels), against a real penumbrad: a label map uploaded
// beside its intensity volume lists its labels (GET /v1/volumes/{id} "values"), a scene renders
// each label in its own colour and hides the ones it hides, and what is no label map (another
// size, float values, an unknown id) is a 422 or 404 naming volume.labels.id.
#include <gtest/gtest.h>
#include <httplib.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "../support/daemon_process.h"
#include "penumbra/image/frame.h"

namespace penumbra {
namespace {

using json = nlohmann::json;
using testing::decode_body;
using testing::expect_error;
using testing::is_hex64;

class Daemon : public testing::DaemonProcess {};

constexpr int kN = 32;

// kN^3 bytes: label 1 where x < 16, 2 elsewhere, 0 (background) in the slab z < 4.
std::string halves() {
  std::string out;
  for (int z = 0; z < kN; ++z)
    for (int y = 0; y < kN; ++y)
      for (int x = 0; x < kN; ++x) out.push_back(char(z < 4 ? 0 : (x < kN / 2 ? 1 : 2)));
  return out;
}

json label_scene(const std::string& volume, const std::string& labels, bool show_two = true) {
  return {{"volume",
           {{"id", volume},
            {"labels",
             {{"id", labels},
              {"unlisted", "hidden"},
              {"table",
               {{{"label", 1}, {"name", "left"}, {"color", {1, 0, 0}}, {"opacity", 0.2}},
                {{"label", 2}, {"color", {0, 1, 0}}, {"opacity", 0.2}, {"visible", show_two}}}}}}}},
          {"camera", {{"projection", "orthographic"}, {"position", {0, 0, 3}}, {"height", 1.2}}},
          {"light", {{"direction", {0.6, 0.5, 0.62}}, {"intensity", 2.0}, {"ambient", 0.2}}},
          {"phase", {{"model", "isotropic"}}},
          {"image", {{"width", 48}, {"height", 48}, {"format", "exr"}}},
          {"quality", {{"slices", 96}, {"light_resolution", 96}}}};
}

TEST_F(Daemon, LabelMapsShowEachLabelInItsColourAndHideWhatTheSceneHides) {
  start();
  const std::string intensity =
      upload_raw(std::string(kN * kN * kN, char(200)), "32,32,32", "uint8");
  const std::string labels = upload_raw(halves(), "32,32,32", "uint8");
  ASSERT_TRUE(is_hex64(intensity));
  ASSERT_TRUE(is_hex64(labels));

  // The label map's labels and their voxels, for clients to list.
  auto c = client();
  auto info = c.Get("/v1/volumes/" + labels);
  ASSERT_TRUE(info);
  ASSERT_EQ(info->status, 200) << info->body;
  EXPECT_EQ(json::parse(info->body)["values"],
            json::parse(R"([{"value": 0, "voxels": 4096}, {"value": 1, "voxels": 14336},
                            {"value": 2, "voxels": 14336}])"));
  // A volume of many values lists none (its histogram cannot tell them apart).
  const std::string ramp_bytes = [] {
    std::string s;
    for (int i = 0; i < kN * kN * kN; ++i) s.push_back(char(i % 251));
    for (int i = 0; i < kN * kN * kN; ++i) s.push_back(char(i % 7));  // uint16: up to 1799
    return s;
  }();
  const std::string wide = upload_raw(ramp_bytes, "32,32,32", "uint16");
  auto wide_info = c.Get("/v1/volumes/" + wide);
  ASSERT_TRUE(wide_info);
  EXPECT_FALSE(json::parse(wide_info->body).contains("values"));

  auto shown = render(label_scene(intensity, labels));
  ASSERT_TRUE(shown);
  ASSERT_EQ(shown->status, 200) << shown->body;
  EXPECT_EQ(shown->get_header_value("X-Penumbra-Label-Slots"), "3");
  const image::Frame f = decode_body(shown->body);
  int red = 0, green = 0;
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x) {
      const float* p = f.pixel(x, y);
      if (p[3] < 1e-3f) continue;
      EXPECT_EQ(p[2], 0.0f);
      if (x < f.width / 2) {
        EXPECT_EQ(p[1], 0.0f) << "green left of the boundary at " << x << "," << y;
        red += p[0] > 0.0f;
      } else {
        EXPECT_EQ(p[0], 0.0f) << "red right of the boundary at " << x << "," << y;
        green += p[1] > 0.0f;
      }
    }
  EXPECT_GT(red, 300);
  EXPECT_EQ(red, green);

  // Label 2 hidden: nothing right of the boundary, and a new frame (ETag).
  auto hidden = render(label_scene(intensity, labels, false));
  ASSERT_TRUE(hidden);
  ASSERT_EQ(hidden->status, 200) << hidden->body;
  EXPECT_NE(hidden->get_header_value("ETag"), shown->get_header_value("ETag"));
  const image::Frame h = decode_body(hidden->body);
  for (int y = 0; y < h.height; ++y)
    for (int x = h.width / 2; x < h.width; ++x) EXPECT_EQ(h.pixel(x, y)[3], 0.0f);

  // The label map as its own volume: no id.
  json own = label_scene(labels, labels);
  own["volume"]["labels"].erase("id");
  auto self = render(own);
  ASSERT_TRUE(self);
  EXPECT_EQ(self->status, 200) << self->body;

  // What is no label map.
  const std::string thin = upload_raw(std::string(kN * kN * 16, char(1)), "32,32,16", "uint8");
  expect_error(render(label_scene(intensity, thin)), 422, "invalid_value", "volume.labels.id");
  std::string floats;
  for (int i = 0; i < kN * kN * kN; ++i) {
    const float one = 1.0f;
    floats.append(reinterpret_cast<const char*>(&one), 4);
  }
  const std::string float_map = upload_raw(floats, "32,32,32", "float32");
  expect_error(render(label_scene(intensity, float_map)), 422, "invalid_value", "volume.labels.id");
  expect_error(render(label_scene(intensity, std::string(64, 'e'))), 404, "not_found",
               "volume.labels.id");
  json duplicate = label_scene(intensity, labels);
  duplicate["volume"]["labels"]["table"][1]["label"] = 1;
  expect_error(render(duplicate), 422, "invalid_value", "volume.labels.table[1].label");
}

std::string file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// A DICOM SEG (written by pydicom on the fixture CT series: tests/data/make_format_fixtures.py)
// uploaded with ?grid=<the CT's id> becomes a label map of the CT's dims, lists its segments'
// names and colours, and renders with the CT; a grid that cannot hold it, or a body that is no
// SEG, is a 422 naming grid and stores nothing.
TEST_F(Daemon, ADicomSegIsALabelMapOnTheGridOfItsCt) {
  start();
  auto c = client();
  const std::string fixtures = path("fixtures").string();
  ASSERT_TRUE(testing::write_format_fixtures(fixtures));
  auto ct =
      c.Post("/v1/volumes", file_bytes(fixtures + "/ct_series.zip"), "application/octet-stream");
  ASSERT_TRUE(ct);
  ASSERT_EQ(ct->status, 201) << ct->body;
  const json ct_answer = json::parse(ct->body);
  ASSERT_TRUE(ct_answer.contains("patient")) << ct->body;
  const std::string ct_id = ct_answer["id"];
  const std::string seg_bytes = file_bytes(fixtures + "/ct_series_seg.dcm");

  auto seg = c.Post("/v1/volumes?grid=" + ct_id, seg_bytes, "application/octet-stream");
  ASSERT_TRUE(seg);
  ASSERT_EQ(seg->status, 201) << seg->body;
  const json answer = json::parse(seg->body);
  EXPECT_EQ(answer["format"], "dicom-seg");
  EXPECT_EQ(answer["dims"], ct_answer["dims"]);
  EXPECT_EQ(answer["patient"], ct_answer["patient"]);
  ASSERT_EQ(answer["segments"].size(), 2u) << seg->body;
  EXPECT_EQ(answer["segments"][0]["name"], "Tumour");
  EXPECT_EQ(answer["segments"][1]["label"], 3);
  EXPECT_GT(answer["segments"][0]["hidden_voxels"].get<int>(), 0);
  const std::string seg_id = answer["id"];
  auto info = c.Get("/v1/volumes/" + seg_id);
  ASSERT_TRUE(info);
  const json described = json::parse(info->body);
  EXPECT_EQ(described["segments"], answer["segments"]);
  ASSERT_EQ(described["values"].size(), 3u) << info->body;  // 0, 1, 3
  EXPECT_EQ(described["values"][2]["value"], 3);

  // The CT with its segments, in their own colours; all hidden, nothing shows.
  json table = json::array();
  for (const json& s : answer["segments"])
    table.push_back(
        {{"label", s["label"]}, {"name", s["name"]}, {"color", s["color"]}, {"opacity", 0.5}});
  json scene = label_scene(ct_id, seg_id);
  scene["volume"]["labels"]["table"] = table;
  auto shown = render(scene);
  ASSERT_TRUE(shown);
  ASSERT_EQ(shown->status, 200) << shown->body;
  const image::Frame f = decode_body(shown->body);
  int seen = 0;
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x) seen += f.pixel(x, y)[3] > 1e-3f;
  EXPECT_GT(seen, 50);
  // Opaque segments at the default quality: label boundaries are steps the midpoint rule
  // resolves at first order, so the plan stops at four slices and four light texels per voxel
  // and the frame says its error is not estimated (it asked for 640 slices and a light buffer
  // of ~1000 texels before, and was a 503 after the daemon's 30 s deadline).
  json opaque = scene;
  opaque.erase("quality");
  for (json& entry : opaque["volume"]["labels"]["table"]) entry["opacity"] = 1.0;
  auto dense = render(opaque);
  ASSERT_TRUE(dense);
  ASSERT_EQ(dense->status, 200) << dense->body;
  EXPECT_EQ(dense->get_header_value("X-Penumbra-Predicted-Error"), "not_estimated");
  EXPECT_LE(std::stoi(dense->get_header_value("X-Penumbra-Slices")), 4 * 2 * 128);
  EXPECT_LE(std::stoi(dense->get_header_value("X-Penumbra-Light-Resolution")), 4 * 2 * 128);
  for (json& entry : scene["volume"]["labels"]["table"]) entry["visible"] = false;
  auto none = render(scene);
  ASSERT_TRUE(none);
  ASSERT_EQ(none->status, 200) << none->body;
  const image::Frame n = decode_body(none->body);
  for (int y = 0; y < n.height; ++y)
    for (int x = 0; x < n.width; ++x) EXPECT_EQ(n.pixel(x, y)[3], 0.0f);

  // What cannot be placed: nothing is stored.
  const std::size_t stored = volume_list().size();
  const std::string raw = upload_raw(std::string(kN * kN * kN, char(1)), "32,32,32", "uint8");
  const std::size_t with_raw = volume_list().size();
  EXPECT_EQ(with_raw, stored + 1);
  const auto post = [&](const std::string& query, const std::string& body) {
    return c.Post("/v1/volumes" + query, body, "application/octet-stream");
  };
  expect_error(post("?grid=" + raw, seg_bytes), 422, "invalid_value", "grid");
  expect_error(post("?grid=" + std::string(64, 'b'), seg_bytes), 404, "not_found", "grid");
  expect_error(post("?grid=nope", seg_bytes), 404, "not_found", "grid");
  const std::string one_slice =
      file_bytes("/usr/lib/python3/dist-packages/pydicom/data/test_files/CT_small.dcm");
  expect_error(post("?grid=" + ct_id, one_slice), 422, "invalid_value", "grid");
  auto small = post("", one_slice);
  ASSERT_TRUE(small);
  ASSERT_EQ(small->status, 201) << small->body;
  // CT_small is slice 0 of the series: the SEG's frames on slices 1 to 4 lie beyond it.
  expect_error(post("?grid=" + json::parse(small->body)["id"].get<std::string>(), seg_bytes), 422,
               "invalid_value", "grid");
  EXPECT_EQ(volume_list().size(), with_raw + 1);
}

}  // namespace
}  // namespace penumbra
