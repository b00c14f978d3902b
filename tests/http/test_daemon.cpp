// penumbrad as a client sees it: a real daemon process on a loopback port with its own data
// directory, driven over HTTP (DESIGN.md 2a). Every error is checked for its status, its JSON
// body ({"error": {"code", "message", "field"}}) and that the daemon goes on serving. The
// daemon process and the HTTP helpers are tests/support/daemon_process.h.
#include <gtest/gtest.h>
#include <httplib.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../support/daemon_process.h"
#include "penumbra/image/frame.h"

namespace penumbra {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using testing::connect_loopback;
using testing::decode_body;
using testing::is_hex64;
using testing::provenance_of;
using testing::raw_exchange;
using testing::read_text;
using testing::send_all;
using testing::small_scene;

// One penumbrad per test (tests/support/daemon_process.h).
class Daemon : public testing::DaemonProcess {};

json id_scene(const std::string& id, const std::string& format = "png") {
  return {{"volume", {{"id", id}}}, {"image", {{"width", 64}, {"height", 64}, {"format", format}}}};
}

// 32^3 uint8 samples with structure in all three axes (x fastest).
std::string uint8_volume() {
  std::string bytes(32 * 32 * 32, '\0');
  for (int z = 0; z < 32; ++z)
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 32; ++x)
        bytes[(z * 32 + y) * 32 + x] = char(std::uint8_t((x * 8 + y * 3 + z * 5) % 256));
  return bytes;
}

// n^3 float32 little-endian samples: a soft ball of this radius (fraction of the box).
std::string float_ball(int n, double radius) {
  std::vector<float> values(std::size_t(n) * n * n);
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const double dx = (x + 0.5) / n - 0.5, dy = (y + 0.5) / n - 0.5, dz = (z + 0.5) / n - 0.5;
        const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
        values[(std::size_t(z) * n + y) * n + x] = float(std::clamp(1.0 - d / radius, 0.0, 1.0));
      }
  return std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float));
}

double max_abs_difference(const image::Frame& a, const image::Frame& b) {
  if (a.width != b.width || a.height != b.height || a.rgba.size() != b.rgba.size()) return INFINITY;
  double worst = 0;
  for (std::size_t i = 0; i < a.rgba.size(); ++i)
    worst = std::max(worst, std::abs(double(a.rgba[i]) - double(b.rgba[i])));
  return worst;
}

// ---- 1. Volumes -------------------------------------------------------------------------------

TEST_F(Daemon, UploadsRawAndNrrdToOneContentId) {
  start();
  auto c = client();
  const std::string samples = uint8_volume();

  auto first = c.Post("/v1/volumes?dims=32,32,32&dtype=uint8", samples, "application/octet-stream");
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 201) << first->body;
  const std::string id = json::parse(first->body).at("id");
  EXPECT_TRUE(is_hex64(id)) << id;
  EXPECT_EQ(first->get_header_value("Location"), "/v1/volumes/" + id);

  auto again = c.Post("/v1/volumes?dims=32,32,32&dtype=uint8", samples, "application/octet-stream");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200) << again->body;
  EXPECT_EQ(json::parse(again->body).at("id"), id);

  const std::string nrrd =
      "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 32 32 32\nencoding: raw\n\n" + samples;
  auto from_nrrd = c.Post("/v1/volumes", nrrd, "application/octet-stream");
  ASSERT_TRUE(from_nrrd);
  EXPECT_EQ(from_nrrd->status, 200) << from_nrrd->body;
  EXPECT_EQ(json::parse(from_nrrd->body).at("id"), id) << "NRRD and raw of the same data differ";

  // curl's default for --data-binary is application/x-www-form-urlencoded; the 32 KiB body
  // must still arrive as bytes (httplib alone would parse it as a form and refuse > 8 KiB).
  auto as_form =
      c.Post("/v1/volumes?dims=32,32,32&dtype=uint8", samples, "application/x-www-form-urlencoded");
  ASSERT_TRUE(as_form);
  EXPECT_EQ(as_form->status, 200) << as_form->body;
  EXPECT_EQ(json::parse(as_form->body).at("id"), id);

  auto list = c.Get("/v1/volumes");
  ASSERT_TRUE(list);
  ASSERT_EQ(list->status, 200);
  json volumes = json::parse(list->body);
  ASSERT_TRUE(volumes.is_array()) << list->body;
  ASSERT_EQ(volumes.size(), 1u) << list->body;
  EXPECT_EQ(volumes[0].at("id"), id);

  auto meta = c.Get("/v1/volumes/" + id);
  ASSERT_TRUE(meta);
  ASSERT_EQ(meta->status, 200);
  json info = json::parse(meta->body);
  EXPECT_EQ(info.at("dims"), json({32, 32, 32}));
  EXPECT_EQ(info.at("dtype"), "uint8");
  EXPECT_EQ(info.at("range"), json({0.0, 255.0}));
  ASSERT_EQ(info.at("histogram").size(), 256u);
  std::uint64_t total = 0;
  for (const auto& bin : info["histogram"]) total += bin.get<std::uint64_t>();
  EXPECT_EQ(total, 32u * 32 * 32);

  // The stored volume renders, and its frame names it (provenance).
  auto frame = render(id_scene(id));
  ASSERT_TRUE(frame);
  EXPECT_EQ(frame->status, 200) << frame->body;
  EXPECT_EQ(provenance_of(frame->body)["volume"], id);

  auto removed = c.Delete("/v1/volumes/" + id);
  ASSERT_TRUE(removed);
  EXPECT_EQ(removed->status, 204);
  EXPECT_TRUE(removed->body.empty());
  EXPECT_API_ERROR(c.Get("/v1/volumes/" + id), 404, "not_found");
  EXPECT_API_ERROR(c.Delete("/v1/volumes/" + id), 404, "not_found");
  EXPECT_TRUE(volume_list().empty());
  expect_serving();
}

// Real files no one here wrote (nibabel's and pydicom's test data, and a DICOM series zipped by
// tests/data/make_format_fixtures.py) uploaded as they are: the format is detected from the
// content, the 201 answer names it with the dims `penumbra info --json` prints for the same
// file, and each stored volume renders. A truncated NIfTI file is refused with a message and
// stores nothing.
TEST_F(Daemon, UploadsNiftiDicomAndSeriesFromContent) {
  start();
  auto c = client();
  const std::string fixtures = path("fixtures").string();
  ASSERT_TRUE(testing::write_format_fixtures(fixtures));
  struct Upload {
    std::string file, query, format;
  };
  const std::string nibabel = "/usr/lib/python3/dist-packages/nibabel/tests/data/";
  const std::string pydicom = "/usr/lib/python3/dist-packages/pydicom/data/test_files/";
  const Upload uploads[] = {{nibabel + "anatomical.nii", "", "nifti-1"},
                            {nibabel + "example4d.nii.gz", "?volume=1", "nifti-1"},
                            {nibabel + "example_nifti2.nii.gz", "", "nifti-2"},
                            {pydicom + "CT_small.dcm", "", "dicom"},
                            {fixtures + "/ct_series.zip", "", "dicom"}};
  for (const auto& u : uploads) {
    SCOPED_TRACE(u.file);
    std::ifstream in(u.file, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_FALSE(bytes.empty());
    auto r = c.Post("/v1/volumes" + u.query, bytes, "application/octet-stream");
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 201) << r->body;
    const json answer = json::parse(r->body);
    EXPECT_NE(answer.at("format").get<std::string>().find(u.format), std::string::npos)
        << answer.dump();
    const std::string info_path = path("info.json").string();
    const std::string volume_flag = u.query.empty() ? "" : " --volume 1";
    ASSERT_EQ(std::system((std::string(PENUMBRA_CLI) + " info " + u.file + volume_flag +
                           " --json > " + info_path)
                              .c_str()),
              0);
    const json info = json::parse(read_text(info_path));
    EXPECT_EQ(answer.at("dims"), info.at("dims"));
    EXPECT_EQ(answer.at("id"), info.at("id"));
    auto frame = render(id_scene(answer.at("id")));
    ASSERT_TRUE(frame);
    EXPECT_EQ(frame->status, 200) << frame->body;
  }
  const std::size_t stored = volume_list().size();
  std::ifstream in(nibabel + "anatomical.nii", std::ios::binary);
  std::string truncated((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  truncated.resize(truncated.size() / 2);
  auto bad = c.Post("/v1/volumes", truncated, "application/octet-stream");
  ASSERT_TRUE(bad);
  EXPECT_GE(bad->status, 400) << bad->body;
  EXPECT_LT(bad->status, 500) << bad->body;
  EXPECT_FALSE(json::parse(bad->body).at("error").at("message").get<std::string>().empty());
  EXPECT_EQ(volume_list().size(), stored);
  expect_serving();
}

// ---- 2. Stateless renders ---------------------------------------------------------------------

TEST_F(Daemon, RendersWhatTheCliRendersWithHeadersAndEtag) {
  start();
  for (const std::string format : {"exr", "png"}) {
    SCOPED_TRACE(format);
    const json scene = small_scene("cloud", 32, format);
    auto r = render(scene);
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    ASSERT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), format == "exr" ? "image/x-exr" : "image/png");
    for (const char* h : {"X-Penumbra-Slices",
                          "X-Penumbra-Light-Resolution",
                          "X-Penumbra-Phase-Path",
                          "X-Penumbra-Precision",
                          "X-Penumbra-Render-Ms",
                          "X-Penumbra-Encode-Ms",
                          "X-Penumbra-Preintegrated",
                          "X-Penumbra-Space-Skipping",
                          "X-Penumbra-Surfaces",
                          "X-Penumbra-Light-Events",
                          "X-Penumbra-Thin-Light",
                          "X-Penumbra-Chromatic",
                          "X-Penumbra-Surface-Term",
                          "X-Penumbra-Multiple-Scattering",
                          "X-Penumbra-Multiple-Ms",
                          "X-Penumbra-Predicted-Error",
                          "X-Penumbra-Predicted-Alpha-Error",
                          "X-Penumbra-Early-Termination",
                          "X-Penumbra-Estimate-Ms",
                          "ETag"})
      EXPECT_FALSE(r->get_header_value(h).empty()) << h << " missing";
    // The default quality (max_error 0.01) predicts an error under its target.
    const double predicted = std::stod(r->get_header_value("X-Penumbra-Predicted-Error"));
    EXPECT_GT(predicted, 0.0);
    EXPECT_LE(predicted, 0.01);
    EXPECT_GT(std::stoi(r->get_header_value("X-Penumbra-Slices")), 0);
    EXPECT_EQ(r->get_header_value("X-Penumbra-Precision"), "float32");
    const image::Frame daemon_frame = decode_body(r->body);
    ASSERT_EQ(daemon_frame.width, 64);
    ASSERT_EQ(daemon_frame.height, 64);

    // The CLI on the same document.
    std::ofstream(path("scene.json")) << scene.dump(2);
    const std::string out = path("cli." + format).string();
    const std::string command = std::string(PENUMBRA_CLI) + " render " +
                                path("scene.json").string() + " -o " + out + " >" +
                                path("cli.log").string() + " 2>&1";
    ASSERT_EQ(std::system(command.c_str()), 0) << read_text(path("cli.log"));
    const image::Frame cli_frame = decode_body(read_text(out));
    if (format == "exr")
      EXPECT_LT(max_abs_difference(daemon_frame, cli_frame), 1e-6);
    else
      EXPECT_EQ(daemon_frame.rgba, cli_frame.rgba) << "PNG pixels differ from the CLI's";
    // Both files say what produced them, the same (issue 16), and as the headers do.
    std::map<std::string, std::string> provenance = provenance_of(r->body);
    EXPECT_EQ(provenance, provenance_of(read_text(out)));
    auto canonical = protocol::parse_scene(scene);
    ASSERT_TRUE(canonical);
    EXPECT_EQ(provenance["scene_hash"], protocol::canonical_hash(*canonical));
    EXPECT_EQ(json::parse(provenance["scene"]), protocol::to_json(*canonical));
    EXPECT_EQ(provenance["volume"], "builtin:cloud:32");
    EXPECT_EQ(provenance["predicted_error"], r->get_header_value("X-Penumbra-Predicted-Error"));
    EXPECT_EQ(json::parse(provenance["plan"]).at("slices"),
              std::stoi(r->get_header_value("X-Penumbra-Slices")));
    EXPECT_EQ(json::parse(provenance["plan"]).at("light_resolution"),
              std::stoi(r->get_header_value("X-Penumbra-Light-Resolution")));

    // A client holding the frame gets 304 without a body.
    const std::string etag = r->get_header_value("ETag");
    auto unchanged = render(scene, {{"If-None-Match", etag}});
    ASSERT_TRUE(unchanged);
    EXPECT_EQ(unchanged->status, 304);
    EXPECT_TRUE(unchanged->body.empty());
    EXPECT_EQ(unchanged->get_header_value("ETag"), etag);
    // Another ETag is not a match.
    auto stale = render(scene, {{"If-None-Match", "\"0\""}});
    ASSERT_TRUE(stale);
    EXPECT_EQ(stale->status, 200);
    EXPECT_EQ(stale->body, r->body);
  }
  expect_serving();
}

// ---- 3. Scenes --------------------------------------------------------------------------------

TEST_F(Daemon, ScenesChangeByPutAndPatchAndKeepStateOnBadPatch) {
  start();
  auto c = client();
  auto created = c.Post("/v1/scenes", small_scene("sphere", 32).dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  json doc = json::parse(created->body);
  const std::string id = doc.at("id");
  ASSERT_FALSE(id.empty());
  ASSERT_TRUE(doc.contains("scene"));
  EXPECT_EQ(doc["scene"]["volume"]["builtin"], "sphere");
  const std::string base = "/v1/scenes/" + id;

  auto frame_etag = [&] {
    auto f = c.Get(base + "/frame");
    EXPECT_TRUE(f);
    if (!f) return std::string();
    EXPECT_EQ(f->status, 200) << f->body;
    EXPECT_EQ(f->get_header_value("Content-Type"), "image/png");
    EXPECT_EQ(decode_body(f->body).width, 64);
    return f->get_header_value("ETag");
  };
  auto current = [&] {
    auto g = c.Get(base);
    EXPECT_TRUE(g);
    if (!g || g->status != 200) return json();
    return json::parse(g->body).at("scene");
  };

  const std::string etag0 = frame_etag();
  ASSERT_FALSE(etag0.empty());

  auto put =
      c.Put(base + "/light", R"({"direction": [1, 1, 0], "intensity": 2.0})", "application/json");
  ASSERT_TRUE(put);
  ASSERT_EQ(put->status, 200) << put->body;
  json scene = current();
  EXPECT_DOUBLE_EQ(scene["light"]["intensity"].get<double>(), 2.0);
  EXPECT_NEAR(scene["light"]["direction"][0].get<double>(), std::sqrt(0.5), 1e-9);
  const std::string etag1 = frame_etag();
  EXPECT_NE(etag1, etag0);

  auto patch = c.Patch(base, R"({"phase": {"g": 0.2}})", "application/json");
  ASSERT_TRUE(patch);
  ASSERT_EQ(patch->status, 200) << patch->body;
  scene = current();
  EXPECT_DOUBLE_EQ(scene["phase"]["g"].get<double>(), 0.2);
  EXPECT_DOUBLE_EQ(scene["light"]["intensity"].get<double>(), 2.0) << "PATCH lost the PUT light";
  const std::string etag2 = frame_etag();
  EXPECT_NE(etag2, etag1);

  EXPECT_API_ERROR(c.Patch(base, R"({"phase": {"g": 2}})", "application/json"), 422, "out_of_range",
                   "phase.g");
  EXPECT_EQ(current(), scene) << "a rejected PATCH changed the scene";
  EXPECT_EQ(frame_etag(), etag2);

  auto phase = c.Get(base + "/phase?samples=19");
  ASSERT_TRUE(phase);
  ASSERT_EQ(phase->status, 200) << phase->body;
  json curve = json::parse(phase->body);
  ASSERT_EQ(curve.at("angles_deg").size(), 19u);
  ASSERT_EQ(curve.at("values").size(), 19u);
  double peak = 0;
  for (int i = 0; i < 19; ++i) {
    const double deg = curve["angles_deg"][i].get<double>(), v = curve["values"][i].get<double>();
    EXPECT_NEAR(deg, 10.0 * i, 1e-9);
    // Renormalized HG: G(theta, g) / G(0, g) = ((1 - g)^2 / (1 + g^2 - 2 g cos theta))^1.5.
    const double g = 0.2, ct = std::cos(deg * M_PI / 180);
    EXPECT_NEAR(v, std::pow((1 - g) * (1 - g) / (1 + g * g - 2 * g * ct), 1.5), 1e-9) << deg;
    peak = std::max(peak, v);
  }
  EXPECT_NEAR(peak, 1.0, 1e-12);
  EXPECT_API_ERROR(c.Get(base + "/phase?samples=1"), 422, "out_of_range", "samples");
  // /phase takes GET and PUT (two route patterns): other methods get both in Allow.
  auto wrong_method = c.Delete(base + "/phase");
  EXPECT_API_ERROR(wrong_method, 405, "method_not_allowed", "");
  ASSERT_TRUE(wrong_method);
  const std::string allow = wrong_method->get_header_value("Allow");
  EXPECT_NE(allow.find("GET"), std::string::npos) << allow;
  EXPECT_NE(allow.find("PUT"), std::string::npos) << allow;

  auto removed = c.Delete(base);
  ASSERT_TRUE(removed);
  EXPECT_EQ(removed->status, 204);
  EXPECT_API_ERROR(c.Get(base), 404, "not_found", "id");
  EXPECT_API_ERROR(c.Get(base + "/frame"), 404, "not_found", "id");
  expect_serving();
}

// ---- 4. Error classes -------------------------------------------------------------------------

TEST_F(Daemon, AnswersEachErrorClassAndKeepsServing) {
  start({"--max-body-mib", "1"});
  auto c = client();
  const json good = small_scene();

  EXPECT_API_ERROR(c.Post("/v1/render", "{\"volume\": ", "application/json"), 400,
                   "malformed_json");
  expect_serving();
  json unknown = good;
  unknown["colour"] = 1;
  EXPECT_API_ERROR(render(unknown), 400, "unknown_field", "colour");
  expect_serving();
  json wrong_type = good;
  wrong_type["image"]["width"] = "64";
  EXPECT_API_ERROR(render(wrong_type), 400, "invalid_type", "image.width");
  expect_serving();
  EXPECT_API_ERROR(render(id_scene(std::string(64, '0'))), 404, "not_found", "volume.id");
  expect_serving();
  EXPECT_API_ERROR(c.Get("/v1/nothing"), 404, "not_found", "");
  expect_serving();

  auto wrong_method = c.Put("/v1/render", good.dump(), "application/json");
  EXPECT_API_ERROR(wrong_method, 405, "method_not_allowed", "");
  ASSERT_TRUE(wrong_method);
  EXPECT_EQ(wrong_method->get_header_value("Allow"), "POST");
  expect_serving();

  const std::set<std::string> before = volume_ids();
  EXPECT_API_ERROR(c.Post("/v1/volumes?dims=128,128,32&dtype=float32", std::string(2 << 20, '\0'),
                          "application/octet-stream"),
                   413, "body_too_large", "body");
  expect_serving();
  EXPECT_API_ERROR(
      c.Post("/v1/volumes?dims=32,32,31&dtype=uint8", uint8_volume(), "application/octet-stream"),
      422, "size_mismatch", "body");
  expect_serving();
  EXPECT_API_ERROR(c.Post("/v1/volumes", uint8_volume(), "application/octet-stream"), 415,
                   "unsupported_media_type");
  expect_serving();
  json bad_g = good;
  bad_g["phase"] = {{"g", 1.5}};
  EXPECT_API_ERROR(render(bad_g), 422, "out_of_range", "phase.g");
  expect_serving();
  json huge_image = good;
  huge_image["image"]["width"] = 100000;
  EXPECT_API_ERROR(render(huge_image), 422, "out_of_range", "image.width");
  expect_serving();

  // 65536^3 float32 is 1 PiB: refused from the parameters alone, nothing stored.
  auto huge = c.Post("/v1/volumes?dims=65536,65536,65536&dtype=float32", std::string(4096, '\0'),
                     "application/octet-stream");
  ASSERT_TRUE(huge);
  EXPECT_GE(huge->status, 400);
  EXPECT_LT(huge->status, 500) << huge->body;
  EXPECT_API_ERROR(huge, huge->status, "out_of_range", "dims");
  EXPECT_EQ(volume_ids(), before);
  expect_serving();

  // Bytes that are not UTF-8 in a path (%FF decodes to 0xFF) are echoed in the message and
  // the access log: they must not turn into a 500 or an exception that ends the daemon.
  const std::string bad_path =
      raw_exchange(port(), "GET /%FF HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(bad_path.substr(0, 12), "HTTP/1.1 404") << bad_path;
  expect_serving();
  // curl's default Content-Type (form-urlencoded) on a binary upload is taken as the bytes
  // it is (no route takes form data).
  auto as_form = c.Post("/v1/volumes?dims=16,16,16&dtype=uint8", uint8_volume().substr(0, 4096),
                        "application/x-www-form-urlencoded");
  ASSERT_TRUE(as_form);
  EXPECT_EQ(as_form->status, 201) << as_form->body;
  expect_serving();

  // A normal render still works after all of the above.
  auto r = render(good);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
}

// A number beyond a double's range is valid JSON syntax that nlohmann's DOM parser throws on
// with another exception than its parse_error: every JSON route answered 500 "internal" for
// it. Each route's malformed bodies must be a 400 naming where, and leave what is stored as it
// was. (tests/fuzz/fuzz_http_body feeds this edge random bodies.)
TEST_F(Daemon, EveryJsonRouteAnswersMalformedBodiesWith400) {
  start();
  auto c = client();
  auto created = c.Post("/v1/scenes", small_scene().dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const std::string id = json::parse(created->body).at("id");
  const json stored = json::parse(created->body).at("scene");
  const std::string base = "/v1/scenes/" + id;

  struct Case {
    std::string route, body;
    std::string field;    // the field named, or "" for a syntax error
    std::string message;  // part of the message
  };
  const std::string overflow = R"({"camera": {"fov_y_deg": 1e400}})";
  const Case cases[] = {
      {"POST /v1/render", overflow, "", "1e400"},
      {"POST /v1/render", R"({"volume": {"builtin": "box"}, "image": {"width": -1.8e308}})", "",
       "-1.8e308"},
      {"POST /v1/render", "1e999", "", "at byte"},
      {"POST /v1/render", R"({"camera": {"fov_y_deg": 30, "fov_y_deg": 40}})", "camera.fov_y_deg",
       "more than once"},
      {"POST /v1/scenes", overflow, "", "1e400"},
      {"PATCH " + base, overflow, "", "1e400"},
      {"PATCH " + base, R"({"light": {"intensity": 1, "intensity": 2}})", "light.intensity",
       "more than once"},
      {"PUT " + base + "/camera", R"({"fov_y_deg": 1e400})", "", "1e400"},
      {"POST /v1/phase", R"({"phase": {"g": 1e400}})", "", "1e400"},
      {"POST /v1/phase-tables", R"({"rows": [[0, 1e400], [180, 1]]})", "", "1e400"},
  };
  for (const Case& k : cases) {
    SCOPED_TRACE(k.route + " " + k.body);
    const std::string method = k.route.substr(0, k.route.find(' '));
    const std::string path = k.route.substr(k.route.find(' ') + 1);
    httplib::Result r = method == "POST"    ? c.Post(path, k.body, "application/json")
                        : method == "PATCH" ? c.Patch(path, k.body, "application/json")
                                            : c.Put(path, k.body, "application/json");
    EXPECT_API_ERROR(r, 400, "malformed_json", k.field);
    if (r && r->status == 400) {
      const std::string message = json::parse(r->body)["error"]["message"];
      EXPECT_NE(message.find(k.message), std::string::npos) << message;
      if (k.field.empty()) {
        EXPECT_NE(message.find("at byte "), std::string::npos) << message;
      }
    }
    expect_serving();
  }
  // Nothing the bad bodies touched changed.
  auto after = c.Get(base);
  ASSERT_TRUE(after);
  ASSERT_EQ(after->status, 200);
  EXPECT_EQ(json::parse(after->body).at("scene"), stored);
  auto tables = c.Get("/v1/phase-tables");
  ASSERT_TRUE(tables);
  EXPECT_EQ(json::parse(tables->body), json::array());
}

TEST_F(Daemon, TokenAndCors) {
  start({"--token", "secret", "--cors-origins", "http://a.test"});
  auto c = client();
  EXPECT_API_ERROR(c.Get("/v1/volumes"), 401, "unauthorized");
  EXPECT_API_ERROR(c.Get("/v1/volumes", {{"Authorization", "Bearer wrong"}}), 401, "unauthorized");
  EXPECT_API_ERROR(c.Get("/v1/volumes", {{"Authorization", "Bearer secretX"}}), 401,
                   "unauthorized");
  EXPECT_API_ERROR(c.Post("/v1/render", {}, small_scene().dump(), "application/json"), 401,
                   "unauthorized");
  auto right = c.Get("/v1/volumes", {{"Authorization", "Bearer secret"}});
  ASSERT_TRUE(right);
  EXPECT_EQ(right->status, 200);
  auto frame = c.Post("/v1/render", {{"Authorization", "Bearer secret"}}, small_scene().dump(),
                      "application/json");
  ASSERT_TRUE(frame);
  EXPECT_EQ(frame->status, 200) << frame->body;
  auto health = c.Get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);

  auto allowed =
      c.Get("/v1/volumes", {{"Authorization", "Bearer secret"}, {"Origin", "http://a.test"}});
  ASSERT_TRUE(allowed);
  EXPECT_EQ(allowed->status, 200);
  EXPECT_EQ(allowed->get_header_value("Access-Control-Allow-Origin"), "http://a.test");
  auto other =
      c.Get("/v1/volumes", {{"Authorization", "Bearer secret"}, {"Origin", "http://b.test"}});
  ASSERT_TRUE(other);
  EXPECT_EQ(other->status, 200);
  EXPECT_FALSE(other->has_header("Access-Control-Allow-Origin"));
  auto none = c.Get("/v1/volumes", {{"Authorization", "Bearer secret"}});
  ASSERT_TRUE(none);
  EXPECT_FALSE(none->has_header("Access-Control-Allow-Origin"));
}

// ---- 5. Overload and superseding --------------------------------------------------------------

TEST_F(Daemon, RefusesWith503WhenTheQueueIsFullAndRecovers) {
  // A deadline far beyond a slow render (seconds here, tens of seconds under the sanitizers on a
  // busy machine): the accepted frames must finish, only the queue may refuse.
  start({"--queue-length", "1", "--threads", "32", "--deadline-ms", "100000"});
  json slow = small_scene("cloud", 96);
  slow["image"]["width"] = 256;
  slow["image"]["height"] = 256;
  slow["quality"] = {{"slices", 400}};
  {
    json warm = small_scene("cloud", 96);  // builds the builtin once, outside the burst
    auto r = render(warm);
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
  }

  constexpr int kClients = 24;
  std::vector<std::optional<httplib::Result>> results(kClients);
  std::vector<std::thread> threads;
  for (int i = 0; i < kClients; ++i)
    threads.emplace_back([&, i] {
      json scene = slow;
      scene["light"]["intensity"] = 1.0 + 0.01 * i;  // distinct frames: no cache hits
      results[i].emplace(render(scene));
    });
  for (auto& t : threads) t.join();
  int ok = 0, refused = 0;
  for (auto& result : results) {
    ASSERT_TRUE(result.has_value());
    const httplib::Result& r = *result;
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    if (r->status == 200) {
      ++ok;
    } else {
      EXPECT_API_ERROR(r, 503, "queue_full", "");
      EXPECT_FALSE(r->get_header_value("Retry-After").empty());
      ++refused;
    }
  }
  EXPECT_GT(ok, 0);
  EXPECT_GT(refused, 0) << "24 slow renders into a queue of 1 were all accepted";
  auto after = render(small_scene());
  ASSERT_TRUE(after);
  EXPECT_EQ(after->status, 200) << after->body;
  expect_serving();
}

TEST_F(Daemon, SupersedesQueuedFramesOfAChangingScene) {
  start({"--queue-length", "8"});
  auto c = client();
  json scene = small_scene("cloud", 48);
  scene["image"]["width"] = 128;
  scene["image"]["height"] = 128;
  scene["quality"] = {{"slices", 200}};
  auto created = c.Post("/v1/scenes", scene.dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const std::string base = "/v1/scenes/" + json::parse(created->body).at("id").get<std::string>();

  std::atomic<bool> done{false};
  std::atomic<int> patches_failed{0};
  std::thread patcher([&] {
    auto pc = client();
    for (int k = 0; !done && k < 200; ++k) {
      json light = {{"intensity", 1.0 + 0.01 * k}};
      auto r = pc.Patch(base, json{{"light", light}}.dump(), "application/json");
      if (!r || r->status != 200) ++patches_failed;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  std::mutex m;
  std::map<int, int> statuses;
  std::vector<std::thread> viewers;
  for (int i = 0; i < 8; ++i)
    viewers.emplace_back([&] {
      auto vc = client();
      for (int k = 0; k < 3; ++k) {
        auto r = vc.Get(base + "/frame");
        std::lock_guard lock(m);
        ++statuses[r ? r->status : -1];
        if (r && r->status != 200) {
          const json body = json::parse(r->body, nullptr, false);
          const std::string code = body.is_object() ? body["error"].value("code", "") : "";
          EXPECT_TRUE(r->status == 409 ? code == "superseded" : code == "queue_full") << r->body;
        }
      }
    });
  for (auto& t : viewers) t.join();
  done = true;
  patcher.join();
  EXPECT_EQ(patches_failed, 0);
  for (const auto& [status, count] : statuses)
    EXPECT_TRUE(status == 200 || status == 409 || status == 503)
        << count << " answers of " << status;
  EXPECT_GT(statuses[200], 0);

  auto last = c.Get(base + "/frame");
  ASSERT_TRUE(last);
  EXPECT_EQ(last->status, 200) << last->body;
  expect_serving();
}

// ---- 6. Concurrency ---------------------------------------------------------------------------

TEST_F(Daemon, ConcurrentClientsGetIdenticalFrames) {
  start();
  const json scene = small_scene();
  constexpr int kClients = 16, kEach = 3;
  std::vector<std::string> bodies(kClients * kEach), failures(kClients * kEach);
  std::vector<int> statuses(kClients * kEach, -1);
  std::vector<std::thread> threads;
  for (int i = 0; i < kClients; ++i)
    threads.emplace_back([&, i] {
      for (int k = 0; k < kEach; ++k) {
        auto r = render(scene);
        if (!r) {
          failures[i * kEach + k] = httplib::to_string(r.error());
          continue;
        }
        statuses[i * kEach + k] = r->status;
        bodies[i * kEach + k] = r->body;
      }
    });
  for (auto& t : threads) t.join();
  ASSERT_FALSE(bodies[0].empty());
  for (int i = 0; i < kClients * kEach; ++i) {
    EXPECT_EQ(statuses[i], 200) << "request " << i << ": " << failures[i]
                                << (statuses[i] == 200 ? "" : bodies[i]);
    EXPECT_TRUE(bodies[i] == bodies[0]) << "request " << i << " got different bytes ("
                                        << bodies[i].size() << " vs " << bodies[0].size() << ")";
  }
}

// ---- 7-9. Persistence -------------------------------------------------------------------------

TEST_F(Daemon, RestartKeepsVolumes) {
  start();
  const std::string a = upload_raw(uint8_volume(), "32,32,32", "uint8");
  const std::string b = upload_raw(float_ball(32, 0.4), "32,32,32", "float32");
  ASSERT_TRUE(is_hex64(a) && is_hex64(b));
  ASSERT_NE(a, b);
  restart();
  EXPECT_EQ(volume_ids(), (std::set<std::string>{a, b}));
  for (const auto& id : {a, b}) {
    auto r = render(id_scene(id));
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << r->body;
  }
}

// A second daemon on a port already served must refuse to start, not share it: with
// SO_REUSEPORT (httplib's default) both bound it and the kernel split the connections between
// two stores, so a volume uploaded to one was missing from every other request.
TEST_F(Daemon, ASecondDaemonOnAServedPortRefusesToStart) {
  start();
  const std::string id = upload_raw(uint8_volume(), "32,32,32", "uint8");
  const std::string other_dir = path("other-data").string(), other_log = path("other.log").string();
  const std::string port_text = std::to_string(port());
  pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    int fd = ::open(other_log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) ::dup2(fd, 1), ::dup2(fd, 2);
    ::execl(PENUMBRAD, PENUMBRAD, "--port", port_text.c_str(), "--data-dir", other_dir.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Its exit is the event; bounded for a loaded machine under the sanitizers.
  int status = 0;
  pid_t done = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while ((done = ::waitpid(pid, &status, WNOHANG)) == 0 && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  if (done == 0) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    FAIL() << "a second penumbrad on port " << port_text << " kept running; its log:\n"
           << read_text(other_log);
  }
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0) << read_text(other_log);
  EXPECT_NE(read_text(other_log).find("cannot listen on 127.0.0.1:" + port_text), std::string::npos)
      << read_text(other_log);
  // Every request still reaches the first daemon and its store.
  for (int i = 0; i < 8; ++i) EXPECT_EQ(volume_ids(), (std::set<std::string>{id}));
  expect_serving();
}

TEST_F(Daemon, EvictsVolumesToStayWithinTheDeviceBudget) {
  start({"--device-budget-mib", "40"});
  std::vector<std::string> ids;
  for (int i = 0; i < 4; ++i)
    ids.push_back(upload_raw(float_ball(128, 0.2 + 0.08 * i), "128,128,128", "float32"));
  for (const auto& id : ids) ASSERT_TRUE(is_hex64(id));
  ASSERT_EQ(std::set<std::string>(ids.begin(), ids.end()).size(), 4u);
  auto c = client();
  for (int round = 0; round < 2; ++round)
    for (const auto& id : ids) {
      SCOPED_TRACE("round " + std::to_string(round) + " volume " + id);
      json scene = id_scene(id);
      scene["light"] = {{"intensity", 1.0 + round}};  // a new frame each round: no cache hit
      auto r = render(scene);
      ASSERT_TRUE(r);
      EXPECT_EQ(r->status, 200) << r->body;
      auto device = c.Get("/v1/device");
      ASSERT_TRUE(device);
      ASSERT_EQ(device->status, 200);
      json d = json::parse(device->body);
      EXPECT_LE(d.at("device_memory_used_bytes").get<std::uint64_t>(),
                d.at("device_memory_budget_bytes").get<std::uint64_t>());
    }
  expect_serving();
}

// An upload is streamed to disk and into the store, never held whole in memory: a 96 MiB
// raw uint16 body (192 MiB as the float values a Volume holds) raises the daemon's peak
// resident memory by a small fraction of that (the body and the values held in memory would
// add 288 MiB), and what was stored is the data sent.
TEST_F(Daemon, AnUploadIsStreamedNotHeldInMemory) {
  start();
  const int nx = 512, ny = 384, nz = 256;
  std::string body(std::size_t(nx) * ny * nz * 2, '\0');
  for (std::size_t i = 0; i < body.size() / 2; ++i) {
    const auto v = std::uint16_t((i * 2654435761u) >> 16);
    body[2 * i] = char(v & 0xff);
    body[2 * i + 1] = char(v >> 8);
  }
  ASSERT_TRUE(reset_peak_memory()) << "cannot reset VmHWM of penumbrad";
  const long before = status_kib("VmRSS");
  ASSERT_GT(before, 0);
  const std::string id = upload_raw(body, "512,384,256", "uint16");
  ASSERT_TRUE(is_hex64(id));
  const long grown_mib = (status_kib("VmHWM") - before) / 1024;
  // About 24 MiB here: the mapped body's pages in flight, the store's write and read-back
  // buffers, and those of the volume's low-resolution copy (50 Mi voxels: over
  // --preview-voxels). Held whole, the body and the values would add 288 MiB. Under
  // AddressSanitizer freed blocks stay resident in its quarantine, so both passes' buffers
  // count at once (51 MiB measured).
#if defined(__SANITIZE_ADDRESS__)
  constexpr long kLimitMib = 80;
#else
  constexpr long kLimitMib = 48;
#endif
  EXPECT_LT(grown_mib, kLimitMib) << "peak resident memory grew by " << grown_mib
                                  << " MiB during a 96 MiB upload";
  std::cerr << "peak resident memory during a 96 MiB upload: +" << grown_mib << " MiB\n";
  body.clear();

  auto meta = client().Get("/v1/volumes/" + id);
  ASSERT_TRUE(meta);
  ASSERT_EQ(meta->status, 200) << meta->body;
  const json info = json::parse(meta->body);
  EXPECT_EQ(info.at("dims"), json({nx, ny, nz}));
  EXPECT_EQ(info.at("dtype"), "uint16");
  std::uint64_t counted = 0;
  for (const auto& n : info.at("histogram")) counted += n.get<std::uint64_t>();
  EXPECT_EQ(counted, std::uint64_t(nx) * ny * nz);
  EXPECT_TRUE(fs::is_empty(data_dir() / "tmp")) << "the body or the part file was left behind";
  auto r = render(id_scene(id));  // the stored file loads (its checksum and content hash hold)
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;

  // Only uploads are streamed: a document body (read into memory) past 64 MiB is refused
  // before it is read.
  const std::string answer = testing::raw_exchange(
      port(),
      "POST /v1/render HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
      "Content-Length: 104857600\r\n\r\n");
  EXPECT_EQ(answer.rfind("HTTP/1.1 413", 0), 0u) << answer;
  EXPECT_NE(answer.find("documents (scenes, phase tables) may have at most 64 MiB"),
            std::string::npos)
      << answer;
  expect_serving();
}

// A daemon told to hold volumes as tiles (--tile-voxels, what a volume past one device image
// gets) renders the frame a daemon with one image renders, and says so.
// An upload refused for its query (before its body is read) still gets its answer, whatever
// the body's size or kind, and stores nothing.
TEST_F(Daemon, AnUploadRefusedForItsQueryIsAnsweredAfterItsBody) {
  start();
  auto c = client();
  const std::string big(40 << 20, '\1');  // past the 32 MiB read into memory
  auto unknown =
      c.Post("/v1/volumes?dims=4096,4096,2&dtype=uint8&colour=1", big, "application/octet-stream");
  EXPECT_API_ERROR(unknown, 400, "unknown_field", "colour");
  auto bad_dims = c.Post("/v1/volumes?dims=0,4,4&dtype=uint8", big, "application/octet-stream");
  ASSERT_TRUE(bad_dims) << httplib::to_string(bad_dims.error());
  EXPECT_EQ(bad_dims->status, 422) << bad_dims->body;
  httplib::MultipartFormDataItems form = {{"file", uint8_volume(), "v.raw", ""}};
  auto multipart = c.Post("/v1/volumes?dims=32,32,32&dtype=uint8", form);
  EXPECT_API_ERROR(multipart, 415, "unsupported_media_type", "body");
  EXPECT_TRUE(volume_ids().empty());
  expect_serving();
}

TEST_F(Daemon, TiledVolumesRenderTheFramesOfOneImage) {
  std::map<int, image::Frame> frames;
  for (int tile : {0, 20}) {
    start({"--tile-voxels", std::to_string(tile)});
    const std::string id =
        upload_raw(float_ball(32, 0.45), "32,32,32", "float32", tile ? 200 : 201);
    ASSERT_TRUE(is_hex64(id));
    auto r = render(id_scene(id, "exr"));
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(r->get_header_value("X-Penumbra-Volume-Tiles"), tile ? "8" : "1");
    frames[tile] = decode_body(r->body);
    EXPECT_EQ(stop(), 0);
  }
  EXPECT_LT(max_abs_difference(frames[0], frames[20]), 2e-5);
  double peak = 0;
  for (float c : frames[0].rgba) peak = std::max(peak, double(c));
  EXPECT_GT(peak, 0.05);
}

TEST_F(Daemon, KillDuringUploadLosesOnlyThatUpload) {
  start();
  const std::string a = upload_raw(float_ball(32, 0.4), "32,32,32", "float32");
  ASSERT_TRUE(is_hex64(a));

  // Half of a 1 MiB upload, then kill -9 while the daemon waits for the rest.
  const int fd = connect_loopback(port());
  ASSERT_GE(fd, 0);
  std::string request =
      "POST /v1/volumes?dims=64,64,64&dtype=float32&upload=half HTTP/1.1\r\nHost: 127.0.0.1\r\n"
      "Content-Type: application/octet-stream\r\nContent-Length: 1048576\r\n\r\n";
  request += float_ball(64, 0.3).substr(0, 524288);
  ASSERT_TRUE(send_all(fd, request));
  // Killed once the daemon has the half (its progress says so), not after a guessed sleep.
  // A 404 first is the daemon not having read the request's headers yet.
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  std::uint64_t received = 0;
  while (received < 524288 && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    auto r = client().Get("/v1/volumes/half");
    ASSERT_TRUE(r);
    if (r->status == 404) continue;
    ASSERT_EQ(r->status, 200) << r->body;
    received = json::parse(r->body).at("received_bytes").get<std::uint64_t>();
  }
  ASSERT_GE(received, 524288u) << "the daemon never had half the body";
  kill9();
  ::close(fd);

  start();
  EXPECT_EQ(volume_ids(), std::set<std::string>{a});
  auto r = render(id_scene(a));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  const fs::path tmp = data_dir() / "tmp";
  ASSERT_TRUE(fs::is_directory(tmp));
  EXPECT_TRUE(fs::is_empty(tmp)) << "leftovers in " << tmp;
}

// Scenes may name files only under --import-allowlist; a file edited in place is read again
// and its frames get a new ETag.
TEST_F(Daemon, PathVolumesOnlyFromTheAllowlist) {
  const fs::path allowed = path("imports");
  fs::create_directories(allowed);
  auto write_nrrd = [&](std::uint8_t fill) {
    std::string nrrd = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 8 8 8\nencoding: raw\n\n";
    for (int i = 0; i < 512; ++i) nrrd.push_back(char(i % 7 == 0 ? fill : 0));
    std::ofstream(allowed / "v.nrrd", std::ios::binary) << nrrd;
  };
  write_nrrd(200);
  std::ofstream(path("outside.nrrd")) << "NRRD0004\n";
  start({"--import-allowlist", allowed.string()});
  auto scene_for = [&](const fs::path& file) {
    json s = small_scene();
    s["volume"] = {{"path", file.string()}};
    s["transfer_function"]["points"][1]["value"] = 255;
    return s;
  };
  auto first = render(scene_for(allowed / "v.nrrd"));
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 200) << first->body;

  auto outside = render(scene_for(path("outside.nrrd")));
  ASSERT_TRUE(outside);
  EXPECT_EQ(outside->status, 403) << outside->body;
  EXPECT_EQ(json::parse(outside->body)["error"]["field"], "volume.path");
  auto traversal = render(scene_for(allowed / ".." / "outside.nrrd"));
  ASSERT_TRUE(traversal);
  EXPECT_EQ(traversal->status, 403) << traversal->body;

  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // a distinct modification time
  write_nrrd(90);
  auto second = render(scene_for(allowed / "v.nrrd"));
  ASSERT_TRUE(second);
  ASSERT_EQ(second->status, 200) << second->body;
  EXPECT_NE(second->get_header_value("ETag"), first->get_header_value("ETag"));
  EXPECT_NE(second->body, first->body);
}

// A client's own deadline (X-Penumbra-Deadline-Ms) shorter than a render: 503
// deadline_exceeded with Retry-After, and the daemon serves the next request normally.
TEST_F(Daemon, HonoursAPerRequestDeadline) {
  start();
  json slow = small_scene("cloud", 64);
  slow["image"]["width"] = slow["image"]["height"] = 256;
  slow["quality"] = {{"slices", 600}};
  auto late = render(slow, {{"X-Penumbra-Deadline-Ms", "1"}});
  ASSERT_TRUE(late);
  EXPECT_EQ(late->status, 503) << late->body;
  EXPECT_EQ(json::parse(late->body)["error"]["code"], "deadline_exceeded");
  EXPECT_TRUE(late->has_header("Retry-After"));
  auto bad = render(small_scene(), {{"X-Penumbra-Deadline-Ms", "soon"}});
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 422) << bad->body;
  EXPECT_EQ(json::parse(bad->body)["error"]["field"], "X-Penumbra-Deadline-Ms");
  auto ok = render(small_scene(), {{"X-Penumbra-Deadline-Ms", "60000"}});
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200) << ok->body;
}

}  // namespace
}  // namespace penumbra
