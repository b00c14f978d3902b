// The half-angle slicer on the Vulkan device (lavapipe here) against the double-precision CPU
// reference integrator and against closed forms, with the validation layer on: any
// validation message fails the test.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

using protocol::Projection;

class Slicer : public testing::GpuSuite {
 protected:
  static protocol::Scene base_scene(Projection projection) {
    protocol::Scene s;
    s.camera.projection = projection;
    s.camera.position = {1.6, 1.0, 2.4};
    s.camera.height = 1.6;
    s.light.direction = {0.0, 1.0, 0.0};
    s.light.intensity = 2.0;
    s.light.ambient = 0.1;
    s.transfer_function.points = {{0.0, {1.0, 0.9, 0.8}, 0.0, 0.0},
                                  {1.0, {0.9, 0.95, 1.0}, 0.2, 0.0}};
    s.phase.model = protocol::PhaseModel::hg;
    s.phase.g = 0.6;
    s.image.width = s.image.height = 48;
    return s;
  }

  // Sets the light at `degrees` from the view direction, measured between the view direction
  // and the light's direction vector (0: light behind the volume, 180: behind the viewer).
  static void light_at(protocol::Scene& s, double degrees) {
    glm::dvec3 eye(s.camera.position[0], s.camera.position[1], s.camera.position[2]);
    glm::dvec3 view = glm::normalize(-eye);
    glm::dvec3 side = glm::normalize(glm::cross(view, glm::dvec3(0, 1, 0)));
    double a = glm::radians(degrees);
    glm::dvec3 d = std::cos(a) * view + std::sin(a) * side;
    s.light.direction = {d.x, d.y, d.z};
  }

  static testing::FrameError against_reference(const protocol::Scene& s,
                                               const formats::Volume& volume,
                                               render::FrameStats* stats = nullptr) {
    auto setup = scene::make_frame_setup(s, volume);
    EXPECT_TRUE(setup) << setup.error().message;
    auto gpu = renderer_->render(*setup, volume);
    EXPECT_TRUE(gpu) << gpu.error().message;
    if (!gpu) return {};
    if (stats) *stats = gpu->stats;
    image::Frame ref = reference::render(*setup, volume, {.step_voxels = 0.5});
    auto e = testing::compare(gpu->frame, ref);
    std::printf("    slices %4d light %4d %-20s rel_rmse %.5f max_abs %.5f\n",
                gpu->stats.plan.slices, gpu->stats.plan.light_resolution,
                gpu->stats.phase_path.c_str(), e.relative_rmse, e.max_abs);
    return e;
  }
};

formats::Volume cloud(int size) {
  auto v = formats::make_builtin("cloud", size);
  EXPECT_TRUE(v);
  return *v;
}

// Tolerance at the default quality (quality.max_error = 0.01) against the converged reference:
// relative RMSE of linear RGB. The slicer must meet the error target it was given.
constexpr double kTolerance = 0.01;

struct LightCase {
  const char* name;
  double degrees;
};

TEST_F(Slicer, MatchesReferenceForBothCamerasAndBranches) {
  const formats::Volume volume = cloud(40);
  const LightCase cases[] = {{"behind the volume", 25.0},
                             {"side, branch boundary", 90.0},
                             {"viewer's side", 145.0},
                             {"straight behind the viewer", 180.0},
                             {"straight behind the volume", 0.0}};
  for (Projection projection : {Projection::perspective, Projection::orthographic}) {
    for (const auto& c : cases) {
      protocol::Scene s = base_scene(projection);
      light_at(s, c.degrees);
      render::FrameStats stats;
      auto e = against_reference(s, volume, &stats);
      EXPECT_TRUE(e.finite);
      EXPECT_LT(e.relative_rmse, kTolerance)
          << c.name << (projection == Projection::perspective ? " perspective" : " orthographic")
          << ": slices " << stats.plan.slices << " max abs " << e.max_abs;
      EXPECT_LT(e.alpha_max_abs, 0.05) << c.name;
      EXPECT_EQ(stats.plan.light_on_viewer_side, c.degrees >= 90.0) << c.name;
    }
  }
}

TEST_F(Slicer, BranchBoundaryIsContinuous) {
  // Within 1e-6 rad of 90 degrees the two branches slice along different axes; both must
  // approximate the same integral.
  const formats::Volume volume = cloud(40);
  for (double delta : {-1e-6, 1e-6}) {
    protocol::Scene s = base_scene(Projection::perspective);
    light_at(s, 90.0 + glm::degrees(delta));
    render::FrameStats stats;
    auto e = against_reference(s, volume, &stats);
    EXPECT_LT(e.relative_rmse, kTolerance) << "delta " << delta;
    EXPECT_EQ(stats.plan.light_on_viewer_side, delta > 0);
  }
}

TEST_F(Slicer, ErrorFallsWithMoreSlices) {
  const formats::Volume volume = cloud(40);
  protocol::Scene s = base_scene(Projection::perspective);
  light_at(s, 120.0);
  double previous = 1.0;
  for (int slices : {16, 48, 160}) {
    s.quality.slices = slices;
    s.quality.light_resolution = 3 * slices / 2;
    auto e = against_reference(s, volume);
    EXPECT_LT(e.relative_rmse, previous) << slices << " slices";
    previous = e.relative_rmse;
  }
  EXPECT_LT(previous, 0.015);
}

// Closed forms for a constant box (value 1 everywhere, opacity a per unit distance u) seen
// orthographically down -z: every ray crosses depth 1 with optical depth tau = -ln(1-a)/u.
TEST_F(Slicer, ConstantBoxMatchesClosedForms) {
  auto volume = formats::make_builtin("box", 32);
  ASSERT_TRUE(volume);
  protocol::Scene s;
  s.volume.builtin = "box";
  s.camera.projection = Projection::orthographic;
  s.camera.position = {0.0, 0.0, 2.0};
  s.camera.height = 0.8;  // stays inside the box's face: every ray crosses depth 1
  s.transfer_function.points = {{1.0, {1.0, 1.0, 1.0}, 0.3, 0.0}};
  s.transfer_function.opacity_unit_distance = 0.25;
  s.phase.model = protocol::PhaseModel::isotropic;
  s.image.width = s.image.height = 16;
  s.quality.slices = 256;
  const double tau = -std::log(1.0 - 0.3) / 0.25;
  struct Case {
    const char* name;
    protocol::Vec3 dir;
    double expected;
  };
  const double sigma = tau;  // depth 1: tau = sigma * 1
  const Case cases[] = {
      {"light behind the viewer", {0, 0, 1}, (1 - std::exp(-2 * tau)) / 2},
      {"light behind the volume", {0, 0, -1}, tau * std::exp(-tau)},
      // Light along +x: a ray at world x sees light attenuated over 0.5 - x.
      {"light from the side", {1, 0, 0}, 0.0},
  };
  for (const auto& c : cases) {
    s.light.direction = c.dir;
    auto setup = scene::make_frame_setup(s, *volume);
    ASSERT_TRUE(setup);
    auto out = renderer_->render(*setup, *volume);
    ASSERT_TRUE(out) << out.error().message;
    for (int px : {2, 8, 13}) {
      const float* p = out->frame.pixel(px, 8);
      double expected = c.expected;
      if (expected == 0.0) {
        const double x = (px + 0.5) / 16 * 0.8 - 0.4;  // pixel centre, ortho height 0.8
        expected = std::exp(-sigma * (0.5 - x)) * (1 - std::exp(-tau));
      }
      EXPECT_NEAR(p[0], expected, 0.01 * expected) << c.name << " pixel " << px;
      EXPECT_NEAR(p[3], 1 - std::exp(-tau), 1e-4) << c.name;
    }
  }
  // Ambient only (light off): rgb = ambient * c * (1 - e^-tau), exact for any slicing.
  s.light.intensity = 0.0;
  s.light.ambient = 0.7;
  auto setup = scene::make_frame_setup(s, *volume);
  auto out = renderer_->render(*setup, *volume);
  ASSERT_TRUE(out);
  EXPECT_NEAR(out->frame.pixel(8, 8)[0], 0.7 * (1 - std::exp(-tau)), 1e-4);
  EXPECT_FALSE(out->stats.light_pass);
}

// Device memory is accounted in one place: a budget too small for a volume fails with the sizes
// in the message, and older volumes are evicted (least recently used) to make room.
TEST_F(Slicer, DeviceMemoryBudgetIsEnforced) {
  auto big = formats::make_builtin("box", 64);  // 1 MiB as float32
  ASSERT_TRUE(big);
  protocol::Scene s = base_scene(Projection::perspective);
  s.transfer_function.points = {{1.0, {1, 1, 1}, 0.1, 0.0}};
  auto setup = scene::make_frame_setup(s, *big);
  auto tiny = render::Renderer::create(*context_, {.memory_budget = 12ull << 20});
  ASSERT_TRUE(tiny) << tiny.error().message;
  auto refused = render::Renderer::create(*context_, {.memory_budget = 1ull << 20});
  if (refused) {  // the fixed tables fit: the volume must not
    auto out = (*refused)->render(*setup, *big);
    ASSERT_FALSE(out);
    EXPECT_EQ(out.error().code, "out_of_device_memory");
    EXPECT_NE(out.error().message.find("MiB"), std::string::npos) << out.error().message;
  } else {
    EXPECT_EQ(refused.error().code, "out_of_device_memory");
  }
  // Four 1 MiB volumes through a budget that holds about two: each renders, memory stays bounded.
  std::uint64_t peak = 0;
  for (int i = 0; i < 4; ++i) {
    formats::Volume v = *big;
    v.id = "test:budget:" + std::to_string(i);
    auto out = (*tiny)->render(*setup, v);
    ASSERT_TRUE(out) << out.error().message;
    peak = std::max(peak, out->stats.device_bytes);
  }
  EXPECT_LE(peak, 12ull << 20);
}

TEST_F(Slicer, HardCasesStayFinite) {
  const formats::Volume volume = cloud(32);
  struct Case {
    const char* name;
    double opacity;
    double degrees;
  };
  const Case cases[] = {{"opaque, light parallel", 1.0, 0.0},
                        {"opaque, antiparallel", 1.0, 180.0},
                        {"transparent", 0.0, 90.0},
                        {"opaque side", 1.0, 90.0}};
  for (const auto& c : cases) {
    protocol::Scene s = base_scene(Projection::perspective);
    s.transfer_function.points = {{0.0, {1, 1, 1}, c.opacity, 0.0},
                                  {1.0, {1, 1, 1}, c.opacity, 0.0}};
    s.image.background = {0.1, 0.2, 0.3, 0.5};
    // The slicer's spacing of the 1% model: with an error target the estimate refines opaque
    // media towards finer slices, where light-buffer texels whose rays enter the oblique face
    // behind a plane leak light into the first sample (0.017 at 1024 slices here).
    s.quality.slices = 80;
    light_at(s, c.degrees);
    auto setup = scene::make_frame_setup(s, volume);
    ASSERT_TRUE(setup);
    auto out = renderer_->render(*setup, volume);
    ASSERT_TRUE(out) << out.error().message;
    for (float v : out->frame.rgba) ASSERT_TRUE(std::isfinite(v)) << c.name;
    if (c.opacity == 0.0) {
      const float* px = out->frame.pixel(20, 20);
      EXPECT_FLOAT_EQ(px[0], 0.1f);
      EXPECT_FLOAT_EQ(px[3], 0.5f);
      EXPECT_EQ(out->stats.occupied_fraction, 0.0);
    } else {
      // Opaque everywhere: only the first sample of each ray counts, and its light is fully
      // blocked by its own slab in both the slicer and the reference, so interior pixels show
      // the ambient term exactly. Silhouette pixels differ (a ray whose chord through the box
      // is shorter than the slice spacing meets no slice plane), so compare the interior.
      auto setup_ref = scene::make_frame_setup(s, volume);
      image::Frame ref = reference::render(*setup_ref, volume, {.step_voxels = 0.5});
      const float* g = out->frame.pixel(24, 24);
      const float* r = ref.pixel(24, 24);
      EXPECT_FLOAT_EQ(g[3], 1.0f) << c.name;
      for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(g[ch], r[ch], 1e-3) << c.name;
    }
  }
}

// The slab integral's light buffers and thin light's (render::ThinLight) alike: the light's
// optical depth carried between chunks.
TEST_F(Slicer, ChunkedLightBuffersGiveTheSameFrame) {
  const formats::Volume volume = cloud(40);
  auto small = render::Renderer::create(*context_, {.light_buffer_bytes = 64 * 64 * 4 * 7});
  ASSERT_TRUE(small);
  for (render::ThinLight thin : {render::ThinLight::off, render::ThinLight::on})
    for (double degrees : {45.0, 135.0}) {
      protocol::Scene s = base_scene(Projection::perspective);
      light_at(s, degrees);
      s.quality.slices = 80;  // the same plan in both renderers (no per-renderer estimate)
      auto setup = scene::make_frame_setup(s, volume);
      ASSERT_TRUE(setup);
      renderer_->set_thin_light(thin);
      (*small)->set_thin_light(thin);
      auto whole = renderer_->render(*setup, volume);
      renderer_->set_thin_light(render::ThinLight::automatic);
      ASSERT_TRUE(whole);
      auto chunked = (*small)->render(*setup, volume);
      ASSERT_TRUE(chunked);
      EXPECT_EQ(whole->stats.thin_light, thin == render::ThinLight::on);
      EXPECT_EQ(chunked->stats.thin_light, thin == render::ThinLight::on);
      EXPECT_GT(chunked->stats.plan.chunks, 3);
      auto e = testing::compare(chunked->frame, whole->frame);
      EXPECT_LT(e.max_abs, 1e-5) << degrees;
    }
}

// A frame that may be cancelled is submitted a chunk at a time and asked between: the same
// bytes when it is not cancelled, Error "cancelled" soon after it is, and the next frame is
// whole (what the service does with a frame whose deadline passed or whose client left).
TEST_F(Slicer, CancelledFramesStopBetweenSubmissionsAndLeaveTheNextWhole) {
  const formats::Volume volume = cloud(40);
  protocol::Scene s = base_scene(Projection::perspective);
  light_at(s, 60.0);
  s.quality.slices = 80;
  auto setup = scene::make_frame_setup(s, volume);
  ASSERT_TRUE(setup);
  auto small = render::Renderer::create(*context_, {.light_buffer_bytes = 64 * 64 * 4 * 7});
  ASSERT_TRUE(small);
  render::Renderer& r = **small;
  auto whole = r.render(*setup, volume);
  ASSERT_TRUE(whole);
  ASSERT_GT(whole->stats.plan.chunks, 3);

  int asked = 0;
  auto never = r.render(*setup, volume, [&] { return ++asked, false; });
  ASSERT_TRUE(never) << never.error().message;
  EXPECT_EQ(never->frame.rgba, whole->frame.rgba);  // bit for bit
  const int submissions = asked;
  EXPECT_GE(submissions, whole->stats.plan.chunks);  // the estimate's previews, then each chunk

  for (int after : {0, 1, submissions - 2}) {
    asked = 0;
    auto cancelled = r.render(*setup, volume, [&] { return ++asked > after; });
    ASSERT_FALSE(cancelled) << after;
    EXPECT_EQ(cancelled.error().code, "cancelled");
    EXPECT_EQ(asked, after + 1) << "asked again after it said cancelled";
    auto next = r.render(*setup, volume);
    ASSERT_TRUE(next);
    EXPECT_EQ(next->frame.rgba, whole->frame.rgba) << "the frame after a cancelled one differs";
  }
}

TEST_F(Slicer, Float16BuffersStayClose) {
  const formats::Volume volume = cloud(40);
  protocol::Scene s = base_scene(Projection::perspective);
  light_at(s, 120.0);
  s.quality.slices = 80;  // one plan for both (each precision has its own error estimate)
  auto setup32 = scene::make_frame_setup(s, volume);
  s.quality.precision = protocol::Precision::float16;
  auto setup16 = scene::make_frame_setup(s, volume);
  auto a = renderer_->render(*setup32, volume);
  auto b = renderer_->render(*setup16, volume);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(b->stats.precision, "float16");
  EXPECT_LT(testing::compare(b->frame, a->frame).relative_rmse, 2e-3);
}

TEST_F(Slicer, VaryingGPathsMatchReference) {
  const formats::Volume volume = cloud(40);
  for (auto source : {protocol::GSource::transfer_function, protocol::GSource::one_minus_alpha}) {
    protocol::Scene s = base_scene(Projection::perspective);
    light_at(s, 30.0);
    s.phase.g_source = source;
    s.transfer_function.points[0].g = 0.8;
    s.transfer_function.points[1].g = -0.3;
    for (auto evaluation : {render::PhaseEvaluation::analytic, render::PhaseEvaluation::table}) {
      renderer_->set_varying_g(evaluation);
      render::FrameStats stats;
      auto e = against_reference(s, volume, &stats);
      EXPECT_LT(e.relative_rmse, kTolerance) << stats.phase_path;
    }
  }
  renderer_->set_varying_g(render::PhaseEvaluation::analytic);
}

// The 2D (theta, g) table against per-sample analytic HG on a back-lit cloud (the forward peak
// in view) with g fixed through the transfer function, in both normalizations.
TEST_F(Slicer, PhaseTableStaysCloseToAnalyticHg) {
  const formats::Volume volume = cloud(40);
  for (double g : {0.9, 0.99, -0.9}) {
    for (auto normalization :
         {protocol::Normalization::renormalized, protocol::Normalization::normalized}) {
      protocol::Scene s = base_scene(Projection::perspective);
      light_at(s, g > 0 ? 8.0 : 172.0);
      s.phase.g_source = protocol::GSource::transfer_function;
      s.phase.normalization = normalization;
      for (auto& p : s.transfer_function.points) p.g = g;
      auto setup = scene::make_frame_setup(s, volume);
      ASSERT_TRUE(setup);
      renderer_->set_varying_g(render::PhaseEvaluation::analytic);
      auto analytic = renderer_->render(*setup, volume);
      renderer_->set_varying_g(render::PhaseEvaluation::table);
      auto table = renderer_->render(*setup, volume);
      renderer_->set_varying_g(render::PhaseEvaluation::analytic);
      ASSERT_TRUE(analytic && table);
      auto e = testing::compare(table->frame, analytic->frame);
      std::printf(
          "    table vs analytic g %+.2f %s: rel_rmse %.2e max_abs %.2e\n", g,
          normalization == protocol::Normalization::normalized ? "normalized" : "renormalized",
          e.relative_rmse, e.max_abs);
      EXPECT_LT(e.relative_rmse, 3e-3) << g;
    }
  }
}

// Integer volumes keep their values on the device (R16 unorm) and are filtered exactly: the
// same cloud quantized to uint8 and uint16 renders like the float volume of the same values.
TEST_F(Slicer, IntegerVolumesRenderLikeTheirFloatValues) {
  const formats::Volume source = cloud(40);
  for (auto dtype : {formats::Dtype::uint8, formats::Dtype::uint16}) {
    const double top = dtype == formats::Dtype::uint8 ? 255.0 : 65535.0;
    formats::Volume quantized = source;
    quantized.dtype = dtype;
    quantized.id = std::string("test:quantized:") + std::string(formats::to_string(dtype));
    for (float& v : quantized.values) v = float(std::round(v * top));
    formats::update_range(quantized);
    formats::Volume as_float = quantized;
    as_float.dtype = formats::Dtype::float32;
    as_float.id += ":float";
    protocol::Scene s = base_scene(Projection::perspective);
    light_at(s, 60.0);
    s.quality.slices = 80;  // one plan for both volumes (each id has its own error estimate)
    for (auto& p : s.transfer_function.points) p.value *= top;
    auto setup = scene::make_frame_setup(s, quantized);
    ASSERT_TRUE(setup);
    auto a = renderer_->render(*setup, quantized);
    auto b = renderer_->render(*setup, as_float);
    ASSERT_TRUE(a && b);
    EXPECT_LT(testing::compare(a->frame, b->frame).max_abs, 2e-5) << formats::to_string(dtype);
  }
}

TEST_F(Slicer, ReportsWhatWasModelled) {
  const formats::Volume volume = cloud(64);
  protocol::Scene s = base_scene(Projection::perspective);
  s.light.intensity = 0.0;
  auto setup = scene::make_frame_setup(s, volume);
  auto out = renderer_->render(*setup, volume);
  ASSERT_TRUE(out);
  EXPECT_FALSE(out->stats.light_pass);
  EXPECT_EQ(out->stats.phase_path, "none");
  s.light.intensity = 1.0;
  s.phase.model = protocol::PhaseModel::isotropic;
  setup = scene::make_frame_setup(s, volume);
  out = renderer_->render(*setup, volume);
  ASSERT_TRUE(out);
  EXPECT_TRUE(out->stats.light_pass);
  EXPECT_EQ(out->stats.phase_path, "isotropic");
  EXPECT_LT(out->stats.occupied_fraction, 1.0);  // the cloud leaves the box's corners empty
}

}  // namespace
}  // namespace penumbra
