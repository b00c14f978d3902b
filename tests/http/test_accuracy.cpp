// Accuracy as a client sees it (issue 15, "Over HTTP"): frames of a real penumbrad at
// quality.max_error 0.01, fetched as EXR (linear, premultiplied), against ground truth computed
// here for the same protocol::Scene (the document the daemon rendered, parsed by the protocol
// library) and the same volume (the uploaded bytes, loaded as the daemon loads them). Hard media
// for the slicer and its error estimate: voxel noise, a thin sheet behind a hard
// transfer-function edge, and a close-up after a distant view in the same direction (an
// estimate cached by view direction alone would be reused for it).
//
// What must hold for every frame: the achieved relative RMSE (tests/support/compare.h: RMSE of
// linear RGB over the RMS of the truth's RGB; background 0, so the denominator is the volume's
// own radiance) is at most max_error, and X-Penumbra-Predicted-Error is a finite number > 0
// within 2x of the achieved error: achieved / 2 <= predicted <= 2 * achieved. Each frame prints
// its figures: achieved, predicted, slices, light buffer, chunks, the daemon's render ms (its
// error estimate included) and the truth's own ms.
//
// Ground truth. The noise frames are the CPU reference (server/reference) at 0.25 voxel steps on
// every other pixel in x and y (a quarter of the rays, 4096 of a 128^2 frame; all of them for
// the distant view); on these scenes it is within 4.5e-4 of itself at half the step
// (DISABLED_ReferenceConvergence prints it), a few percent of the errors measured. The sheet's
// is its closed form (slab_truth), since the reference is no ground truth for a hard edge: its
// steps take the extinction of their middle, and a step that straddles the edge is kept while
// its three samples allow 0.25 nepers, so the face lies up to 0.08 voxel off in a medium of 3
// nepers per voxel while the light is taken where the face truly is. Against the closed form the
// reference is 2.8-3.3% off at 0.5-0.1 voxel steps and still 0.7% off at 0.02 (linear in the
// step; 0.02 takes 20 s for 1/64 of the frame's rays).
#include <gtest/gtest.h>
#include <httplib.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "../support/compare.h"
#include "../support/daemon_process.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/protocol/scene.h"
#include "penumbra/reference/reference.h"
#include "penumbra/scene/frame_setup.h"
#include "shared_math.h"

namespace penumbra {
namespace {

namespace sm = shared::f64;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr double kMaxError = 0.01;
constexpr int kNoiseSide = 32;  // voxels per axis of the noise volume
constexpr int kSheetSide = 48;  // voxels per axis of the sheet's volume
constexpr int kFrameSide = 128;
constexpr double kReferenceStep = 0.25;  // voxels (reference.h: its error falls as step^2)
// The reference's rays: every kReferenceStride-th pixel in x and y. Under the sanitizers
// (tests/sanitizers/run.sh: gcc defines __SANITIZE_ADDRESS__) the reference is instrumented and
// took 20 s for a close-up at 2; a run there checks the daemon's memory and behaviour, the same
// lavapipe renders the same frames, so a sixteenth of the rays (about 900 in the volume) will do.
#ifdef __SANITIZE_ADDRESS__
constexpr int kReferenceStride = 4;
#else
constexpr int kReferenceStride = 2;
#endif

// The sheet: voxel layers z = 23 and 24 of 48 hold 255, all else 0, across the whole box in x
// and y. Its transfer function steps from opacity 0 at value 127 to 0.95 per voxel at 128.
constexpr int kSheetFirstLayer = kSheetSide / 2 - 1;
constexpr double kSheetOpacity = 0.95, kEdgeLow = 127.0, kEdgeHigh = 128.0;

// n^3 uint8 samples of white noise (x fastest): each voxel independent, from a fixed seed
// (mt19937's output is fixed by the standard; the top 8 bits of each draw).
std::string noise_volume(int n) {
  std::mt19937 draw(15);
  std::string bytes(std::size_t(n) * n * n, '\0');
  for (char& b : bytes) b = char(std::uint8_t(draw() >> 24));
  return bytes;
}

// kSheetSide^3 uint8: 255 in the two layers of the sheet, 0 elsewhere.
std::string sheet_volume() {
  const std::size_t layer = std::size_t(kSheetSide) * kSheetSide;
  std::string bytes(layer * kSheetSide, '\0');
  std::fill_n(bytes.begin() + std::ptrdiff_t(layer * kSheetFirstLayer), 2 * layer, char(255));
  return bytes;
}

json tf_point(double value, std::array<double, 3> color, double opacity) {
  return {{"value", value}, {"color", color}, {"opacity", opacity}};
}

// A scene of an uploaded volume at max_error 0.01, EXR, background 0, seen obliquely.
json scene_of(const std::string& volume_id, const json& transfer_function, const json& light) {
  return {{"volume", {{"id", volume_id}}},
          {"camera", {{"position", {1.6, 1.1, 2.3}}, {"fov_y_deg", 30}}},
          {"light", light},
          {"transfer_function", transfer_function},
          {"phase", {{"model", "hg"}, {"g", 0.4}}},
          {"image",
           {{"width", kFrameSide},
            {"height", kFrameSide},
            {"format", "exr"},
            {"background", {0, 0, 0, 0}}}},
          {"quality", {{"max_error", kMaxError}}}};
}

// Noise of values 0..255 under a ramp to opacity 0.15 per voxel (about 2.5 nepers across the
// box at the mean), coloured warm to cold, so the medium changes from voxel to voxel in colour
// and in extinction; lit obliquely from above.
json noise_document(const std::string& volume_id) {
  return scene_of(
      volume_id,
      {{"points", {tf_point(0, {1.0, 0.7, 0.4}, 0.0), tf_point(255, {0.4, 0.7, 1.0}, 0.15)}}},
      {{"direction", {-0.4, 0.8, 0.45}}, {"intensity", 2.0}, {"ambient", 0.05}});
}

// The sheet's medium begins within the 1/255-voxel layer where the trilinear values cross
// 127..128, and is about 6 nepers thick; lit from the viewer's side.
json sheet_document(const std::string& volume_id) {
  const std::array<double, 3> white{0.9, 0.85, 0.8};
  return scene_of(
      volume_id,
      {{"points",
        {tf_point(0, white, 0.0), tf_point(kEdgeLow, white, 0.0),
         tf_point(kEdgeHigh, white, kSheetOpacity), tf_point(255, white, kSheetOpacity)}}},
      {{"direction", {0.3, 0.5, 0.8}}, {"intensity", 2.0}, {"ambient", 0.05}});
}

// The camera `distance` units from the volume's centre, in the direction of scene_of's camera.
json along_view(double distance) {
  const double d[3] = {1.6, 1.1, 2.3}, norm = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  return json::array({d[0] / norm * distance, d[1] / norm * distance, d[2] / norm * distance});
}

// n^3 uint8 samples loaded here as the daemon loads a raw upload of them.
formats::Volume load_here(const std::string& bytes, int n) {
  formats::RawParams params;
  params.dims = {n, n, n};
  params.dtype = "uint8";
  auto volume = formats::load_raw(
      std::span(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()), params);
  EXPECT_TRUE(volume) << volume.error().message;
  return volume ? std::move(*volume) : formats::Volume{};
}

// The frame setup of a scene document (a failure is the test's).
scene::FrameSetup setup_of(const json& document, const formats::Volume& volume) {
  auto scene = protocol::parse_scene(document);
  EXPECT_TRUE(scene) << scene.error().message;
  if (!scene) return {};
  auto setup = scene::make_frame_setup(*scene, volume);
  EXPECT_TRUE(setup) << setup.error().message;
  return setup ? *setup : scene::FrameSetup{};
}

// Distance from x (relative to the centre of the box [-half, half], inside it) along the unit
// vector l to the box's exit, through face axis `axis` (infinite if l is parallel to it).
double exit_through(glm::dvec3 x, glm::dvec3 l, glm::dvec3 half, int axis) {
  if (l[axis] == 0.0) return INFINITY;
  return ((l[axis] > 0.0 ? half[axis] : -half[axis]) - x[axis]) / l[axis];
}

double exit_distance(glm::dvec3 x, glm::dvec3 l, glm::dvec3 half) {
  return std::min(
      {exit_through(x, l, half, 0), exit_through(x, l, half, 1), exit_through(x, l, half, 2)});
}

// integral_0^1 sigma_len exp(-(p_a + (p_b - p_a) s)) ds, exactly (p_b - p_a of either sign).
double affine_scatter(double sigma_len, double p_a, double p_b) {
  const double d = std::abs(p_b - p_a);
  const double phi = d < 1e-9 ? 1.0 - 0.5 * d : -std::expm1(-d) / d;
  return sigma_len * std::exp(-std::min(p_a, p_b)) * phi;
}

// The sheet's frame in closed form. Its medium is constant, sigma = -ln(1 - a) / u, in the slab
// S = box x [z0, z1] and empty elsewhere: the trilinear values are 255 between the layers'
// centres and fall linearly to 0 one voxel beyond, so the transfer function's edge (opacity 0 at
// 127 to a at 128, linear in value) is a layer 1/255 voxel thick at each face whose optical depth
// is that of a full-extinction layer F = (a + (1 - a) ln(1 - a)) / (a (-ln(1 - a))) as thick
// (F = 0.28 for a = 0.95); z0 and z1 are the faces of those equivalent layers (the two
// descriptions differ at second order in the layer's 0.008 nepers). Along an eye ray through S,
// from ta to tb, the eye's optical depth is sigma (t - ta) and the light's is sigma e(t), e the
// distance from the point to the exit of S toward the light, so
//   L = C (E p(theta) integral_ta^tb sigma exp(-sigma (t - ta + e(t))) dt
//          + ambient (1 - exp(-sigma (tb - ta)))).
// e is the least of three functions linear in t (one per face the light may leave through), so
// the exponent is linear between the points where two of them cross, and each piece is
// integrated exactly.
image::Frame slab_truth(const scene::FrameSetup& f) {
  const double voxel = 2.0 * f.box_half.z / kSheetSide;  // world units
  const double a = kSheetOpacity, depth = -std::log1p(-a);
  const double equivalent = (a + (1 - a) * std::log1p(-a)) / (a * depth);
  const double ramp = (kEdgeHigh - kEdgeLow) / 255.0;  // voxels
  // The layers' centres are kSheetFirstLayer + 0.5 and + 1.5; value 128 lies 127/255 voxel
  // beyond each (where 255 has fallen by 127).
  const double inner0 = kSheetFirstLayer + 0.5 - (255.0 - kEdgeHigh) / 255.0;
  const double inner1 = kSheetFirstLayer + 1.5 + (255.0 - kEdgeHigh) / 255.0;
  const double z0 = -f.box_half.z + voxel * (inner0 - equivalent * ramp);
  const double z1 = -f.box_half.z + voxel * (inner1 + equivalent * ramp);
  const glm::dvec3 centre(0.0, 0.0, 0.5 * (z0 + z1));
  const glm::dvec3 half(f.box_half.x, f.box_half.y, 0.5 * (z1 - z0));
  const double sigma = depth / f.tf.opacity_unit_distance;
  const glm::dvec3 color(f.tf.points.back().color[0], f.tf.points.back().color[1],
                         f.tf.points.back().color[2]);
  const glm::dvec3 l = f.light.direction;

  image::Frame frame;
  frame.width = f.image.width;
  frame.height = f.image.height;
  frame.rgba.assign(std::size_t(frame.width) * frame.height * 4, 0.0f);
  for (int py = 0; py < frame.height; ++py)
    for (int px = 0; px < frame.width; ++px) {
      glm::dvec3 origin, d;
      sm::pen_camera_ray(sm::PEN_PERSPECTIVE, f.camera.position, f.camera.forward, f.camera.right,
                         f.camera.up, f.camera.scale, f.camera.aspect,
                         sm::pen_pixel_ndc(px, py, frame.width, frame.height), origin, d);
      origin -= centre;
      const glm::dvec2 span = sm::pen_ray_box(origin, d, half);
      const double ta = std::max(span.x, 0.0), tb = span.y;
      if (!(tb > ta)) continue;
      // The pieces: where two faces' exit distances cross inside (ta, tb).
      std::vector<double> cuts = {ta, tb};
      for (int i = 0; i < 3; ++i)
        for (int j = i + 1; j < 3; ++j) {
          const auto gap = [&](double t) {
            return exit_through(origin + t * d, l, half, i) -
                   exit_through(origin + t * d, l, half, j);
          };
          const double g_a = gap(ta), g_b = gap(tb);
          if (std::isfinite(g_a) && std::isfinite(g_b) && (g_a < 0) != (g_b < 0))
            cuts.push_back(ta + (tb - ta) * g_a / (g_a - g_b));  // gap is linear in t
        }
      std::sort(cuts.begin(), cuts.end());
      double scatter = 0.0;
      for (std::size_t k = 0; k + 1 < cuts.size(); ++k) {
        const double t_a = cuts[k], t_b = cuts[k + 1];
        scatter += affine_scatter(sigma * (t_b - t_a),
                                  sigma * (t_a - ta + exit_distance(origin + t_a * d, l, half)),
                                  sigma * (t_b - ta + exit_distance(origin + t_b * d, l, half)));
      }
      const glm::dvec3 dm = d - l, dp = d + l;  // 1 -/+ cos theta, as phase.glsl takes them
      const double p = sm::pen_hg(0.5 * glm::dot(dm, dm), 0.5 * glm::dot(dp, dp), f.phase.g,
                                  int(f.phase.normalization));
      const double alpha = -std::expm1(-sigma * (tb - ta));
      const glm::dvec3 radiance =
          color * (f.light.radiance * (p * scatter) + glm::dvec3(f.light.ambient * alpha));
      float* out = frame.pixel(px, py);
      for (int c = 0; c < 3; ++c) out[c] = float(radiance[c]);
      out[3] = float(alpha);
    }
  return frame;
}

// The CPU reference on every `stride`-th pixel in x and y (the others 0).
image::Frame reference_truth(const scene::FrameSetup& setup, const formats::Volume& volume,
                             int stride = kReferenceStride, double step = kReferenceStep) {
  return reference::render(setup, volume, {.step_voxels = step, .pixel_stride = stride});
}

class Accuracy : public testing::DaemonProcess {
 protected:
  // These tests measure accuracy, not latency: a frame (its estimate's previews included) may
  // take more than the daemon's default 30 s deadline under the sanitizers on a busy 2-core
  // machine (Accuracy.ThinSheetBehindAHardEdge answered 503 deadline_exceeded once so), so
  // their daemon waits up to 110 s, inside the test client's 120 s read timeout.
  void start_daemon() { start({"--deadline-ms", "110000"}); }

  // Uploads raw uint8 samples and loads the same bytes here as the daemon does; the two must
  // be the same volume (the id is the content hash).
  formats::Volume upload(const std::string& bytes, int n) {
    const std::string side = std::to_string(n);
    const std::string id = upload_raw(bytes, side + "," + side + "," + side, "uint8");
    formats::Volume volume = load_here(bytes, n);
    EXPECT_EQ(volume.id, id) << "the daemon stored other values than the test loaded";
    return volume;
  }

  // Checks one frame of the daemon (an EXR response) against `truth`, compared on every
  // `stride`-th pixel, and prints its figures under `label`.
  static void check_frame(const std::string& label, const httplib::Result& r,
                          const image::Frame& truth, int stride, double truth_ms) {
    SCOPED_TRACE(label);
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    ASSERT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "image/x-exr");
    const image::Frame frame = testing::decode_body(r->body);
    ASSERT_EQ(frame.width, truth.width);
    ASSERT_EQ(frame.height, truth.height);
    const testing::FrameError e = testing::compare(frame, truth, stride);
    const double achieved = e.relative_rmse;
    const std::string text = r->get_header_value("X-Penumbra-Predicted-Error");
    double predicted = NAN;  // "not_estimated", or not a number at all
    try {
      predicted = std::stod(text);
    } catch (const std::exception&) {
    }
    std::printf(
        "    %-20s achieved %.3e predicted %-13s (predicted/achieved %.2f) alpha %.3e predicted "
        "%s slices %s light %s chunks %s estimate %s ms of render %s ms (truth %.0f ms)\n",
        label.c_str(), achieved, text.c_str(), predicted / achieved, e.alpha_relative_rmse,
        r->get_header_value("X-Penumbra-Predicted-Alpha-Error").c_str(),
        r->get_header_value("X-Penumbra-Slices").c_str(),
        r->get_header_value("X-Penumbra-Light-Resolution").c_str(),
        r->get_header_value("X-Penumbra-Chunks").c_str(),
        r->get_header_value("X-Penumbra-Estimate-Ms").c_str(),
        r->get_header_value("X-Penumbra-Render-Ms").c_str(), truth_ms);
    std::fflush(stdout);

    EXPECT_TRUE(e.finite) << "the frame holds NaN or Inf";
    EXPECT_LE(achieved, kMaxError) << "the frame misses its max_error";
    EXPECT_LE(e.alpha_relative_rmse, kMaxError) << "the frame's alpha misses its max_error";
    EXPECT_TRUE(std::isfinite(predicted) && predicted > 0.0)
        << "X-Penumbra-Predicted-Error is \"" << text << "\": a frame at max_error " << kMaxError
        << " must say how far off it is, and a visible volume is never exact";
    EXPECT_GE(predicted, 0.5 * achieved) << "predicted more than 2x below the achieved error";
    EXPECT_LE(predicted, 2.0 * achieved) << "predicted more than 2x above the achieved error";
  }

  // A frame of the noise volume against the reference for `document`, the scene it rendered,
  // on every `stride`-th pixel.
  static void check_against_reference(const std::string& label, const httplib::Result& r,
                                      const json& document, const formats::Volume& volume,
                                      int stride = kReferenceStride) {
    const scene::FrameSetup setup = setup_of(document, volume);
    const auto began = Clock::now();
    const image::Frame truth = reference_truth(setup, volume, stride);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - began).count();
    check_frame(label, r, truth, stride, ms);
  }
};

// White noise: the medium changes at every voxel, in colour and extinction, so the slab
// integral's error and what the estimate's previews can see of it both depend on resolving
// voxels, not smooth structure.
TEST_F(Accuracy, VoxelNoise) {
  start_daemon();
  const formats::Volume volume = upload(noise_volume(kNoiseSide), kNoiseSide);
  ASSERT_FALSE(volume.id.empty());
  const json document = noise_document(volume.id);
  check_against_reference("noise", render(document), document, volume);
}

// A sheet two voxels thick behind a hard transfer-function edge (sheet_document), lit from the
// viewer's side and seen obliquely, against its closed form on every pixel.
TEST_F(Accuracy, ThinSheetBehindAHardEdge) {
  start_daemon();
  const formats::Volume volume = upload(sheet_volume(), kSheetSide);
  ASSERT_FALSE(volume.id.empty());
  const json document = sheet_document(volume.id);
  const auto began = Clock::now();
  const image::Frame truth = slab_truth(setup_of(document, volume));
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - began).count();
  check_frame("thin sheet", render(document), truth, 1, ms);
}

// One scene of the noise volume seen from 40 units (about 9 pixels across) and then, its camera
// PATCHed along the same direction, from 2.2 (filling the frame): both meet the target and both
// predict their own error. The daemon's renderer keeps its estimates between frames, so a cache
// keyed by view direction alone would hand the close-up the distant view's estimate.
TEST_F(Accuracy, CloseUpAfterADistantViewInTheSameDirection) {
  start_daemon();
  const formats::Volume volume = upload(noise_volume(kNoiseSide), kNoiseSide);
  ASSERT_FALSE(volume.id.empty());
  json document = noise_document(volume.id);
  document["camera"]["position"] = along_view(40.0);

  auto c = client();
  auto created = c.Post("/v1/scenes", document.dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const json answer = json::parse(created->body);
  const std::string base = "/v1/scenes/" + answer.at("id").get<std::string>();
  // Every pixel: the volume covers only about 60 of them, and their rays are few.
  check_against_reference("distant (40 units)", c.Get(base + "/frame"), answer.at("scene"), volume,
                          1);

  auto patched =
      c.Patch(base, json{{"camera", {{"position", along_view(2.2)}}}}.dump(), "application/json");
  ASSERT_TRUE(patched);
  ASSERT_EQ(patched->status, 200) << patched->body;
  const json close_up = json::parse(patched->body).at("scene");
  EXPECT_NE(close_up.at("camera"), answer.at("scene").at("camera"));
  check_against_reference("close-up (2.2 units)", c.Get(base + "/frame"), close_up, volume);
}

// Not a test of the daemon: how far the ground truth above is from converged. The reference at
// kReferenceStep against half of it on the noise scenes (the distant view's rays are a few of
// the close-up's), and on the sheet against its closed form (the edge the reference cannot
// resolve; on every 8th pixel, the reference is slow there). Run with
// --gtest_also_run_disabled_tests (about 2 minutes).
TEST_F(Accuracy, DISABLED_ReferenceConvergence) {
  const formats::Volume noise = load_here(noise_volume(kNoiseSide), kNoiseSide);
  json close_up = noise_document(noise.id);
  close_up["camera"]["position"] = along_view(2.2);
  for (const auto& [label, document] :
       {std::pair{"noise", noise_document(noise.id)}, std::pair{"close-up", close_up}}) {
    const scene::FrameSetup setup = setup_of(document, noise);
    const auto e = testing::compare(
        reference_truth(setup, noise),
        reference_truth(setup, noise, kReferenceStride, 0.5 * kReferenceStep), kReferenceStride);
    std::printf("    %-10s reference at %.3f voxel steps vs %.3f: relative RMSE %.3e\n", label,
                kReferenceStep, 0.5 * kReferenceStep, e.relative_rmse);
  }
  const formats::Volume sheet = load_here(sheet_volume(), kSheetSide);
  const scene::FrameSetup setup = setup_of(sheet_document(sheet.id), sheet);
  const image::Frame truth = slab_truth(setup);
  for (double step : {0.5, 0.25, 0.1, 0.02})
    std::printf("    sheet      reference at %.3f voxel steps vs the closed form: %.3e\n", step,
                testing::compare(reference_truth(setup, sheet, 8, step), truth, 8).relative_rmse);
}

}  // namespace
}  // namespace penumbra
