// Time series over HTTP (issue 17, volume.series), against a real penumbrad: a scene names its
// frames' volume ids and the one it shows; played back at the browser client's preview size,
// no frame after the first waits on an upload (the daemon prefetches the next frames while it
// is idle); a 4-D NIfTI uploaded with ?volume=all answers its frames as a series; a bad index
// or frame is an error naming it.
#include <gtest/gtest.h>
#include <httplib.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../support/daemon_process.h"

namespace penumbra {
namespace {

using json = nlohmann::json;
using testing::expect_error;
using testing::is_hex64;

class Daemon : public testing::DaemonProcess {};

constexpr int kN = 32;

// A uint8 ball of radius r voxels, 200 inside.
std::string ball(double r) {
  std::string out;
  const double c = 0.5 * (kN - 1);
  for (int z = 0; z < kN; ++z)
    for (int y = 0; y < kN; ++y)
      for (int x = 0; x < kN; ++x)
        out.push_back(char(std::hypot(x - c, y - c, z - c) < r ? 200 : 0));
  return out;
}

double header_ms(const httplib::Result& r, const char* name) {
  return std::stod(r->get_header_value(name));
}

json series_scene(const std::vector<std::string>& ids, int index) {
  // The client's preview: 128 pixels, a fixed plan, no estimate.
  return {{"volume", {{"series", ids}, {"index", index}}},
          {"light", {{"direction", {-0.5, 0.5, -0.7}}, {"intensity", 3.0}, {"ambient", 0.1}}},
          {"transfer_function",
           {{"points", {{{"value", 0}, {"opacity", 0}}, {{"value", 200}, {"opacity", 0.3}}}}}},
          {"image", {{"width", 128}, {"height", 128}, {"format", "jpeg"}}},
          {"quality", {{"slices", 96}, {"light_resolution", 64}}}};
}

TEST_F(Daemon, ASeriesPlaysBackWithoutWaitingOnUploads) {
  start();
  std::vector<std::string> ids;
  for (int i = 0; i < 8; ++i) {
    ids.push_back(upload_raw(ball(5.0 + 1.2 * i), "32,32,32", "uint8"));
    ASSERT_TRUE(is_hex64(ids.back()));
  }
  // Twice through (a loop of playback; the second from another side, so that no frame comes
  // from the frame cache): the first frame uploads its volume, every other finds it on the
  // device.
  std::vector<std::string> etags;
  double render_ms = 0.0, queue_ms = 0.0;
  for (int k = 0; k < 16; ++k) {
    const int index = k % 8;
    json scene = series_scene(ids, index);
    if (k >= 8) scene["camera"] = {{"position", {-2.0, 1.5, 2.5}}};
    auto r = render(scene);
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(r->get_header_value("X-Penumbra-Cache"), "miss");
    const double upload = header_ms(r, "X-Penumbra-Upload-Ms");
    if (k == 0) {
      EXPECT_GT(upload, 0.0);
    } else {
      EXPECT_EQ(upload, 0.0) << "frame " << index << " waited on its upload";
      render_ms += header_ms(r, "X-Penumbra-Render-Ms");
      queue_ms += header_ms(r, "X-Penumbra-Queue-Ms");
    }
    if (k < 8) etags.push_back(r->get_header_value("ETag"));
  }
  std::printf("    frames 2..16: render %.1f ms, queue %.1f ms a frame (mean), no upload\n",
              render_ms / 15, queue_ms / 15);
  for (int i = 1; i < 8; ++i) EXPECT_NE(etags[std::size_t(i)], etags[std::size_t(i - 1)]);
  auto metrics = client().Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("penumbra_volumes_prefetched_total 7"), std::string::npos)
      << "seven frames prefetched";

  // Errors name the index or the frame.
  expect_error(render(series_scene(ids, 8)), 422, "out_of_range", "volume.index");
  std::vector<std::string> gap = ids;
  gap[3] = std::string(64, 'e');
  expect_error(render(series_scene(gap, 3)), 404, "not_found", "volume.series[3]");
  // Any frame, not only the one shown, and frames of another grid.
  expect_error(render(series_scene(gap, 0)), 404, "not_found", "volume.series[3]");
  std::vector<std::string> mixed = ids;
  mixed[5] = upload_raw(std::string(32 * 32 * 16, char(100)), "32,32,16", "uint8");
  expect_error(render(series_scene(mixed, 0)), 422, "invalid_value", "volume.series[5]");
  auto stretched = client().Post("/v1/volumes?dims=32,32,32&dtype=uint8&spacing=1,1,2",
                                 std::string(32 * 32 * 32, char(100)), "application/octet-stream");
  ASSERT_TRUE(stretched);
  ASSERT_EQ(stretched->status, 201) << stretched->body;
  mixed[5] = json::parse(stretched->body)["id"];
  expect_error(render(series_scene(mixed, 0)), 422, "invalid_value", "volume.series[5]");
  json stray = series_scene(ids, 0);
  stray["volume"] = {{"id", ids[0]}, {"index", 1}};
  expect_error(render(stray), 422, "invalid_value", "volume.index");
}

TEST_F(Daemon, AFourDimensionalNiftiUploadsAsASeries) {
  start();
  std::ifstream in("/usr/lib/python3/dist-packages/nibabel/tests/data/example4d.nii.gz",
                   std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_FALSE(bytes.empty());
  auto c = client();
  auto all = c.Post("/v1/volumes?volume=all", bytes, "application/octet-stream");
  ASSERT_TRUE(all);
  ASSERT_EQ(all->status, 201) << all->body;
  const json answer = json::parse(all->body);
  ASSERT_EQ(answer["series"].size(), 2u);  // 128 x 96 x 24 x 2
  EXPECT_EQ(answer["volumes"][1]["dims"], json({128, 96, 24}));
  EXPECT_EQ(answer["format"], "nifti-1");
  // The frames are the volumes ?volume=i stores (the same content, the same id).
  for (int i = 0; i < 2; ++i) {
    auto one = c.Post("/v1/volumes?volume=" + std::to_string(i), bytes, "application/octet-stream");
    ASSERT_TRUE(one);
    EXPECT_EQ(one->status, 200) << one->body;  // already stored
    EXPECT_EQ(json::parse(one->body)["id"], answer["series"][std::size_t(i)]);
  }
  auto frame = render(series_scene(answer["series"].get<std::vector<std::string>>(), 1));
  ASSERT_TRUE(frame);
  EXPECT_EQ(frame->status, 200) << frame->body;
  // volume=all of a file that is no 4-D NIfTI: the error says so, nothing else is stored.
  const auto before = volume_ids();
  auto raw = c.Post("/v1/volumes?volume=all&dims=8,8,8&dtype=uint8", std::string(512, char(1)),
                    "application/octet-stream");
  expect_error(raw, 422, "invalid_value", "volume");
  EXPECT_EQ(volume_ids(), before);
  auto bad = c.Post("/v1/volumes?volume=every", bytes, "application/octet-stream");
  expect_error(bad, 422, "invalid_value", "volume");
}

}  // namespace
}  // namespace penumbra
