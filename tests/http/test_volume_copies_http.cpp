// Multi-resolution over HTTP (issue 17), against a real penumbrad: a large stored volume keeps
// a low-resolution copy beside it (--preview-voxels, --preview-max-dim; small here so that a
// 64^3 volume has one), and a preview frame (quality.preview) of it while the full volume is
// not on the device shows the copy at once, says so, and is neither cached nor given the
// scene's ETag; the full volume is loaded and uploaded behind it, after which the same scene
// shows the full volume, equal to a frame without quality.preview. The copy is the store's:
// it survives a restart, stays out of listings, and goes when its volume is deleted.
// volume.downsample is the scene's own lower resolution (a frame like any other, that says so),
// and a volume the device cannot hold is box-averaged until it fits, and says so.
#include <gtest/gtest.h>
#include <httplib.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "../support/daemon_process.h"

namespace penumbra {
namespace {

using json = nlohmann::json;
using testing::decode_body;
using testing::is_hex64;

class Daemon : public testing::DaemonProcess {
 protected:
  // The value of a counter in /metrics.
  double metric(const std::string& name) {
    auto r = client().Get("/metrics");
    EXPECT_TRUE(r);
    if (!r) return -1;
    const auto at = r->body.find("\n" + name + " ");
    if (at == std::string::npos) return -1;
    return std::stod(r->body.substr(at + name.size() + 2));
  }
  int copies_on_disk() {
    int n = 0;
    for (const auto& e : std::filesystem::directory_iterator(data_dir() / "volumes"))
      n += e.path().extension() == ".preview" ? 1 : 0;
    return n;
  }
};

constexpr int kN = 64;

// A uint8 ball of radius 20 voxels (200 inside) with a smaller dense core.
std::string ball() {
  std::string out;
  const double c = 0.5 * (kN - 1);
  for (int z = 0; z < kN; ++z)
    for (int y = 0; y < kN; ++y)
      for (int x = 0; x < kN; ++x) {
        const double r = std::hypot(x - c, y - c, z - c);
        out.push_back(char(r < 8 ? 250 : r < 20 ? 120 : 0));
      }
  return out;
}

json scene_of(const std::string& id, bool preview) {
  json quality = {{"slices", 96}, {"light_resolution", 64}};
  if (preview) quality["preview"] = true;
  return {{"volume", {{"id", id}}},
          {"light", {{"direction", {-0.5, 0.5, -0.7}}, {"intensity", 3.0}, {"ambient", 0.1}}},
          {"transfer_function",
           {{"points", {{{"value", 0}, {"opacity", 0}}, {{"value", 255}, {"opacity", 0.5}}}}}},
          {"image", {{"width", 64}, {"height", 64}, {"format", "exr"}}},
          {"quality", quality}};
}

// Mean |a - b| over the colour channels, against the mean of a.
double relative_l1(const image::Frame& a, const image::Frame& b) {
  double diff = 0, sum = 0;
  for (std::size_t i = 0; i < a.rgba.size(); ++i) {
    if (i % 4 == 3) continue;
    diff += std::abs(double(a.rgba[i]) - double(b.rgba[i]));
    sum += std::abs(double(a.rgba[i]));
  }
  return sum > 0 ? diff / sum : 1.0;
}

TEST_F(Daemon, APreviewFrameShowsTheCopyWhileTheFullVolumeLoads) {
  const std::vector<std::string> flags = {"--preview-voxels", "32768", "--preview-max-dim", "32"};
  start(flags);
  const std::string id = upload_raw(ball(), "64,64,64", "uint8");
  ASSERT_TRUE(is_hex64(id));
  EXPECT_EQ(copies_on_disk(), 1);
  EXPECT_EQ(volume_ids(), std::set<std::string>{id}) << "the copy is not a volume of its own";

  // Not on the device yet (uploads never render): the copy, box-averaged 2 x 2 x 2.
  auto first = render(scene_of(id, true));
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 200) << first->body;
  EXPECT_EQ(first->get_header_value("X-Penumbra-Volume-Copy"), "2x2x2");
  EXPECT_EQ(first->get_header_value("X-Penumbra-Predicted-Error"), "not_estimated");
  const std::string copy_etag = first->get_header_value("ETag");
  // The file says what it shows: the scene's volume, through its copy.
  auto provenance = testing::provenance_of(first->body);
  EXPECT_EQ(provenance["volume"], id);
  EXPECT_EQ(provenance["volume_copy"], "2x2x2");
  EXPECT_EQ(provenance["predicted_error"], "not_estimated");
  const image::Frame copy_frame = decode_body(first->body);

  // The full volume is read and uploaded behind it while the device is idle.
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  while (metric("penumbra_volumes_prefetched_total") < 1 && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_GE(metric("penumbra_volumes_prefetched_total"), 1);
  EXPECT_EQ(metric("penumbra_frames_from_copy_total"), 1);

  // The same scene now shows the full volume: not the copy's frame from the cache, another ETag.
  auto again = render(scene_of(id, true));
  ASSERT_TRUE(again);
  ASSERT_EQ(again->status, 200) << again->body;
  EXPECT_EQ(again->get_header_value("X-Penumbra-Volume-Copy"), "full");
  EXPECT_EQ(again->get_header_value("X-Penumbra-Cache"), "miss");
  EXPECT_EQ(std::stod(again->get_header_value("X-Penumbra-Upload-Ms")), 0.0)
      << "uploaded behind the copy";
  EXPECT_NE(again->get_header_value("ETag"), copy_etag);
  const image::Frame full_preview = decode_body(again->body);

  // ... the very frame a scene without quality.preview gets.
  auto plain = render(scene_of(id, false));
  ASSERT_TRUE(plain);
  ASSERT_EQ(plain->status, 200) << plain->body;
  EXPECT_EQ(plain->get_header_value("X-Penumbra-Volume-Copy"), "full");
  const image::Frame full = decode_body(plain->body);
  ASSERT_EQ(full.rgba.size(), full_preview.rgba.size());
  EXPECT_LT(relative_l1(full, full_preview), 1e-6);
  // The copy looks like the volume (its edges softer), and is not it.
  ASSERT_EQ(full.rgba.size(), copy_frame.rgba.size());
  const double copy_error = relative_l1(full, copy_frame);
  std::cout << "copy frame against the full frame: relative L1 " << copy_error << "\n";
  EXPECT_LT(copy_error, 0.2);
  EXPECT_GT(copy_error, 1e-4);

  // After a restart nothing is on the device: the copy again, from the store.
  restart();
  auto restarted = render(scene_of(id, true));
  ASSERT_TRUE(restarted);
  ASSERT_EQ(restarted->status, 200) << restarted->body;
  EXPECT_EQ(restarted->get_header_value("X-Penumbra-Volume-Copy"), "2x2x2");
  EXPECT_LT(relative_l1(copy_frame, decode_body(restarted->body)), 1e-6);

  // Deleting the volume deletes its copy.
  auto removed = client().Delete("/v1/volumes/" + id);
  ASSERT_TRUE(removed);
  EXPECT_EQ(removed->status, 204);
  EXPECT_EQ(copies_on_disk(), 0);
}

// Relative RMSE of a's colour channels against b's (b's RMS the denominator).
double relative_rmse(const image::Frame& a, const image::Frame& b) {
  double diff = 0, sum = 0;
  for (std::size_t i = 0; i < a.rgba.size(); ++i) {
    if (i % 4 == 3) continue;
    const double d = double(a.rgba[i]) - double(b.rgba[i]);
    diff += d * d;
    sum += double(b.rgba[i]) * b.rgba[i];
  }
  return sum > 0 ? std::sqrt(diff / sum) : 1.0;
}

// A full frame (no quality.preview) of a volume that must be read from the store first: its
// error estimate is made on the copy while the volume is read, then verified on the volume's
// own previews (X-Penumbra-Estimate-Copy-Ms, penumbra_estimates_on_copy_total). The frame is
// the full volume's, meets its target against a converged frame (1024 slices, a 256^2 light
// buffer) and predicts within 2x of what it achieves. Once the volume is on the device, a new
// view's estimate is the volume's own.
TEST_F(Daemon, AFullFrameIsPlannedOnTheCopyWhileTheVolumeIsRead) {
  start({"--preview-voxels", "32768", "--preview-max-dim", "32"});
  const std::string id = upload_raw(ball(), "64,64,64", "uint8");
  ASSERT_TRUE(is_hex64(id));
  restart();  // nothing in host memory or on the device
  json scene = scene_of(id, false);
  scene["quality"] = {{"max_error", 0.04}};
  auto first = render(scene);
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 200) << first->body;
  EXPECT_EQ(first->get_header_value("X-Penumbra-Volume-Copy"), "full");
  const double copy_ms = std::stod(first->get_header_value("X-Penumbra-Estimate-Copy-Ms"));
  const double verify_ms = std::stod(first->get_header_value("X-Penumbra-Estimate-Ms"));
  EXPECT_GT(copy_ms, 0.0);
  EXPECT_GT(verify_ms, 0.0);
  EXPECT_EQ(metric("penumbra_estimates_on_copy_total"), 1);
  const std::string predicted_text = first->get_header_value("X-Penumbra-Predicted-Error");
  ASSERT_NE(predicted_text, "not_estimated");
  const double predicted = std::stod(predicted_text);

  json converged_scene = scene;
  converged_scene["quality"] = {{"slices", 1024}, {"light_resolution", 256}};
  auto converged = render(converged_scene);
  ASSERT_TRUE(converged);
  ASSERT_EQ(converged->status, 200) << converged->body;
  const double achieved = relative_rmse(decode_body(first->body), decode_body(converged->body));
  std::cout << "planned on the copy: achieved " << achieved << " predicted " << predicted
            << " slices " << first->get_header_value("X-Penumbra-Slices") << ", estimate "
            << copy_ms << " ms on the copy + " << verify_ms << " ms verified\n";
  EXPECT_LT(achieved, 0.04);
  EXPECT_LT(predicted, 2.0 * achieved);
  EXPECT_GT(predicted, 0.5 * achieved);

  // On the device now: another view is estimated on the volume itself.
  scene["camera"] = {{"position", {-2.2, 1.4, 2.0}}};
  auto other = render(scene);
  ASSERT_TRUE(other);
  ASSERT_EQ(other->status, 200) << other->body;
  EXPECT_EQ(std::stod(other->get_header_value("X-Penumbra-Estimate-Copy-Ms")), 0.0);
  EXPECT_GT(std::stod(other->get_header_value("X-Penumbra-Estimate-Ms")), 0.0);
  EXPECT_EQ(metric("penumbra_estimates_on_copy_total"), 1);
}

// volume.downsample: the scene's own choice of resolution, a frame like any other (cached, the
// scene's ETag, its error estimated) that says what it shows; box-averaged by 2 it is the
// store's 2 x 2 x 2 copy exactly, so its frame is the preview copy's.
TEST_F(Daemon, AnExplicitDownsampleIsTheSceneAtThatResolution) {
  start({"--preview-voxels", "32768", "--preview-max-dim", "32"});
  const std::string id = upload_raw(ball(), "64,64,64", "uint8");
  ASSERT_TRUE(is_hex64(id));
  auto copy = render(scene_of(id, true));
  ASSERT_TRUE(copy);
  ASSERT_EQ(copy->status, 200) << copy->body;
  ASSERT_EQ(copy->get_header_value("X-Penumbra-Volume-Copy"), "2x2x2");

  json halved = scene_of(id, false);
  halved["volume"]["downsample"] = 2;
  auto r = render(halved);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("X-Penumbra-Volume-Copy"), "2x2x2");
  EXPECT_EQ(r->get_header_value("X-Penumbra-Cache"), "miss");
  EXPECT_LT(relative_l1(decode_body(copy->body), decode_body(r->body)), 1e-6);
  auto again = render(halved);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->get_header_value("X-Penumbra-Cache"), "hit") << "a frame of its own scene";
  EXPECT_EQ(again->get_header_value("ETag"), r->get_header_value("ETag"));

  // Per axis, and at max_error: estimated like any frame.
  halved["volume"]["downsample"] = {1, 2, 4};
  halved["quality"] = {{"max_error", 0.05}};
  r = render(halved);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("X-Penumbra-Volume-Copy"), "1x2x4");
  EXPECT_NE(r->get_header_value("X-Penumbra-Predicted-Error"), "not_estimated");

  // Refused at the edge: out of range, malformed, or with a label map.
  for (const json& bad : {json(0), json(65), json({2, 2}), json("2"), json({1, 0, 1})}) {
    json s = scene_of(id, false);
    s["volume"]["downsample"] = bad;
    auto refused = render(s);
    ASSERT_TRUE(refused);
    EXPECT_EQ(refused->status, bad.is_string() ? 400 : 422) << bad.dump() << ": " << refused->body;
    EXPECT_NE(refused->body.find("volume.downsample"), std::string::npos) << refused->body;
  }
  json labelled = scene_of(id, false);
  labelled["volume"]["downsample"] = 2;
  labelled["volume"]["labels"] = {{"table", {{{"label", 120}, {"color", {1, 0, 0}}}}}};
  testing::expect_error(render(labelled), 422, "unsupported", "volume.downsample");
}

// A stored volume this daemon's device cannot hold (stored by a daemon with a larger device
// budget) is box-averaged until it fits, and the frame says so, instead of failing.
TEST_F(Daemon, AVolumeTheDeviceCannotHoldIsBoxAveragedAndSaysSo) {
  start();
  std::string big(160 * 160 * 160, '\0');
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = char((i * 7919) % 200);
  const std::string id = upload_raw(big, "160,160,160", "uint8");
  ASSERT_TRUE(is_hex64(id));
  json s = scene_of(id, false);
  s["image"]["width"] = s["image"]["height"] = 32;
  auto full = render(s);  // this daemon's device holds it: the scene's frame
  ASSERT_TRUE(full);
  ASSERT_EQ(full->status, 200) << full->body;
  EXPECT_EQ(full->get_header_value("X-Penumbra-Volume-Copy"), "full");
  const std::string scene_etag = full->get_header_value("ETag");
  EXPECT_EQ(stop(), 0);
  // 24 MiB of device: half of it, at 4 bytes a voxel, holds 3 Mi voxels of the 3.9 Mi.
  start({"--device-budget-mib", "24"});
  auto r = render(s);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const std::string copy = r->get_header_value("X-Penumbra-Volume-Copy");
  EXPECT_NE(copy, "full");
  EXPECT_TRUE(copy == "2x1x1" || copy == "1x2x1" || copy == "1x1x2") << copy;
  // Not the scene's frame: an ETag of its own, which this daemon answers with 304 from its
  // cache, while a client holding the full frame's keeps it (304 too).
  const std::string fit_etag = r->get_header_value("ETag");
  EXPECT_NE(fit_etag, scene_etag);
  EXPECT_NE(fit_etag.find("-fit" + copy), std::string::npos) << fit_etag;
  for (const std::string& held : {fit_etag, scene_etag}) {
    auto again = render(s, {{"If-None-Match", held}});
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 304) << held;
  }
  auto cached = render(s);
  ASSERT_TRUE(cached);
  EXPECT_EQ(cached->get_header_value("X-Penumbra-Cache"), "hit");
  EXPECT_EQ(cached->get_header_value("ETag"), fit_etag);
}

// A volume stored without a copy (before copies were kept; here under a policy that named
// none) gets one: its first preview frame shows the full volume and the copy is written behind
// it, and after a restart previews show the copy.
TEST_F(Daemon, AVolumeStoredWithoutACopyGetsOneBehindItsFirstPreview) {
  start({"--preview-voxels", "1000000000"});
  const std::string id = upload_raw(ball(), "64,64,64", "uint8");
  ASSERT_TRUE(is_hex64(id));
  EXPECT_EQ(copies_on_disk(), 0);
  ASSERT_EQ(stop(), 0);
  start({"--preview-voxels", "32768", "--preview-max-dim", "32"});
  auto first = render(scene_of(id, true));
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 200) << first->body;
  EXPECT_EQ(first->get_header_value("X-Penumbra-Volume-Copy"), "full");
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  while (metric("penumbra_copies_written_total") < 1 && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_EQ(metric("penumbra_copies_written_total"), 1);
  EXPECT_EQ(copies_on_disk(), 1);
  restart();
  auto copied = render(scene_of(id, true));
  ASSERT_TRUE(copied);
  ASSERT_EQ(copied->status, 200) << copied->body;
  EXPECT_EQ(copied->get_header_value("X-Penumbra-Volume-Copy"), "2x2x2");
  EXPECT_EQ(metric("penumbra_copies_written_total"), 0);  // found, not written again
}

TEST_F(Daemon, SmallVolumesAndLabelMapsAlwaysShowTheFullVolume) {
  start({"--preview-voxels", "32768", "--preview-max-dim", "16"});
  // 32^3 = 32768 voxels: not more than --preview-voxels, so no copy.
  std::string small(32 * 32 * 32, '\0');
  for (std::size_t i = 0; i < small.size(); i += 3) small[i] = char(200);
  const std::string small_id = upload_raw(small, "32,32,32", "uint8");
  ASSERT_TRUE(is_hex64(small_id));
  EXPECT_EQ(copies_on_disk(), 0);
  auto r = render(scene_of(small_id, true));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("X-Penumbra-Volume-Copy"), "full");

  // A label map has the full volume's dims: a preview frame with one shows the full volume.
  const std::string id = upload_raw(ball(), "64,64,64", "uint8");
  ASSERT_TRUE(is_hex64(id));
  json scene = scene_of(id, true);
  scene["volume"]["labels"] = {
      {"table", {{{"label", 120}, {"color", {1, 0, 0}}, {"opacity", 0.3}}}}};
  r = render(scene);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("X-Penumbra-Volume-Copy"), "full");
}

}  // namespace
}  // namespace penumbra
