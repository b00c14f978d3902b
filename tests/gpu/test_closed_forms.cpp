// The slicer and the CPU reference against closed forms of the DESIGN.md integral, on the cases
// where a shared discretisation could hide a shared bias (issue 15): opaque and near-opaque
// media, several optical depths per voxel, a bright light behind a thick medium, grazing and
// side light, a camera inside the medium with a wide field of view, a camera far away, and a
// nearly transparent medium.
//
// The ground truth is computed here, independently of shaders/common/slab.glsl: a constant box
// of extinction sigma seen along a ray is
//   L = c E p integral_0^D sigma exp(-sigma t) exp(-sigma l(t)) dt,   alpha = 1 - exp(-sigma D),
// where l(t), the light ray's path inside the box from x(t), is the least of one affine
// function per box face the light can leave through. The integral is exact piecewise (split
// where the least one changes), and sigma -> infinity gives the Lommel-Seeliger limit
// mu0 / (mu0 + mu) on every face the light reaches.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "../support/closed_form_box.h"
#include "../support/compare.h"
#include "../support/constant_box.h"
#include "../support/gpu_suite.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"
#include "shared_math.h"

namespace penumbra {
namespace {

namespace sm = shared::f64;
constexpr double kInf = std::numeric_limits<double>::infinity();

// The integral above divided by c E p, for one ray through the box [-half, half]
// (tests/support/closed_form_box.h).
using testing::BoxRay;

BoxRay box_ray(glm::dvec3 origin, glm::dvec3 d, glm::dvec3 l, glm::dvec3 half, double sigma) {
  const testing::ClipRegion box{-half, half, {}};
  return testing::box_ray(origin, d, l, box, box, sigma);
}

using testing::constant_box;

class ClosedForms : public testing::GpuSuite {
 protected:
  static protocol::Scene box_scene(double opacity) { return testing::constant_scene(opacity); }

  static void orthographic_face_on(protocol::Scene& s, double height = 0.9) {
    s.camera.projection = protocol::Projection::orthographic;
    s.camera.position = {0.0, 0.0, 3.0};
    s.camera.target = {0.0, 0.0, 0.0};
    s.camera.up = {0.0, 1.0, 0.0};
    s.camera.height = height;
  }

  // sigma in nepers per world unit of opacity a over the default unit distance (one voxel).
  static double sigma_of(double opacity, int n) {
    return opacity >= 1.0 ? kInf : -std::log1p(-opacity) * n;
  }

  // The closed-form frame of a constant box scene (ambient 0, isotropic renormalized).
  static image::Frame closed_form(const scene::FrameSetup& f, double sigma) {
    const testing::ClipRegion box{-f.box_half, f.box_half, {}};
    return testing::closed_form_frame(f, sigma, box, box);
  }

  static testing::FrameError report(const char* label, const std::string& what,
                                    const image::Frame& test, const image::Frame& against,
                                    const render::FrameStats* stats = nullptr) {
    auto e = testing::compare(test, against);
    std::printf("    %-9s %-46s rel_rmse %.3e max_abs %.3e alpha %.2e", label, what.c_str(),
                e.relative_rmse, e.max_abs, e.alpha_max_abs);
    if (stats)
      std::printf("  slices %d light %d predicted %.2e", stats->plan.slices,
                  stats->plan.light_resolution, stats->predicted_error);
    std::printf("\n");
    return e;
  }
};

protocol::Vec3 unit(double x, double y, double z) {
  const double n = std::sqrt(x * x + y * y + z * z);
  return {x / n, y / n, z / n};
}

// The closed form itself, against the limits it must have: a = 1 lit from the viewer's side is
// 1/2 (Lommel-Seeliger, mu = mu0 = 1), oblique light mu0 / (mu0 + 1), light behind a slab of
// optical depth tau gives tau e^-tau, and a finite sigma tends to the opaque value.
TEST(ClosedFormBox, HasTheKnownLimits) {
  const glm::dvec3 half(0.5), o(0.1, -0.2, 3.0), d(0, 0, -1);
  EXPECT_NEAR(box_ray(o, d, {0, 0, 1}, half, kInf).scatter, 0.5, 1e-15);
  EXPECT_NEAR(box_ray(o, d, {0, 0, 1}, half, 1e6).scatter, 0.5, 1e-9);
  const double mu0 = std::cos(1.0);
  const glm::dvec3 oblique(std::sin(1.0), 0.0, mu0);
  EXPECT_NEAR(box_ray({-0.3, 0.0, 3.0}, d, oblique, half, kInf).scatter, mu0 / (mu0 + 1.0), 1e-12);
  EXPECT_NEAR(box_ray({-0.3, 0.0, 3.0}, d, oblique, half, 1e7).scatter, mu0 / (mu0 + 1.0), 1e-6);
  const double tau = 14.0;
  EXPECT_NEAR(box_ray(o, d, {0, 0, -1}, half, tau).scatter, tau * std::exp(-tau), 1e-15);
  EXPECT_NEAR(box_ray(o, d, {0, 0, -1}, half, tau).alpha, -std::expm1(-tau), 1e-15);
  // A face the light does not reach is dark.
  EXPECT_EQ(box_ray(o, d, {1, 0, 0}, half, kInf).scatter, 0.0);
}

// The CPU reference converges to the closed form where it matters: opaque, dense, back-lit.
TEST(ClosedFormBox, ReferenceMatches) {
  const formats::Volume v = constant_box(16, "closed-ref");
  for (double opacity : {1.0, 1.0 - 1e-12, 0.99, 0.3}) {
    for (auto l : {unit(0, 0, 1), unit(0.6, 0.2, 0.7), unit(0.1, 0.0, -1.0)}) {
      protocol::Scene s = []() {
        protocol::Scene s;
        s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 1, 1}, 0.0, 0.0}};
        s.phase.model = protocol::PhaseModel::isotropic;
        s.light.ambient = 0.0;
        s.image.width = s.image.height = 16;
        s.camera.position = {1.2, 0.9, 2.0};
        return s;
      }();
      for (auto& p : s.transfer_function.points) p.opacity = opacity;
      s.light.direction = l;
      auto setup = scene::make_frame_setup(s, v);
      ASSERT_TRUE(setup);
      const double sigma = opacity >= 1.0 ? kInf : -std::log1p(-opacity) * 16;
      image::Frame truth;
      truth.width = truth.height = 16;
      truth.rgba.assign(16 * 16 * 4, 0.0f);
      for (int y = 0; y < 16; ++y)
        for (int x = 0; x < 16; ++x) {
          glm::dvec3 origin, d;
          const auto& c = setup->camera;
          sm::pen_camera_ray(sm::PEN_PERSPECTIVE, c.position, c.forward, c.right, c.up, c.scale,
                             c.aspect, sm::pen_pixel_ndc(x, y, 16, 16), origin, d);
          const BoxRay r = box_ray(origin, d, setup->light.direction, setup->box_half, sigma);
          for (int k = 0; k < 3; ++k) truth.pixel(x, y)[k] = float(r.scatter);
          truth.pixel(x, y)[3] = float(r.alpha);
        }
      const image::Frame ref = reference::render(*setup, v, {.step_voxels = 0.25});
      const auto e = testing::compare(ref, truth);
      EXPECT_LT(e.relative_rmse, 2e-3)
          << "opacity " << opacity << " light " << l[0] << "," << l[1] << "," << l[2];
      EXPECT_LT(e.alpha_max_abs, 1e-6) << "opacity " << opacity;
    }
  }
}

// Opacity 1 and 1 - 1e-12, face on and orthographic, lit from the viewer's side (mu0 = 1) and
// obliquely (50 degrees): each within 1% of the Lommel-Seeliger value at default quality, and
// the two within 1% of each other (no jump as a user drags opacity to the top).
TEST_F(ClosedForms, OpaqueMediaReachTheLommelSeeligerLimit) {
  const formats::Volume v = constant_box(32, "closed-opaque");
  const double angle = glm::radians(50.0);
  for (auto l : {unit(0, 0, 1), unit(std::sin(angle), 0.0, std::cos(angle))}) {
    image::Frame frames[2];
    int i = 0;
    for (double opacity : {1.0, 1.0 - 1e-12}) {
      protocol::Scene s = box_scene(opacity);
      orthographic_face_on(s);
      s.light.direction = l;
      const scene::FrameSetup f = setup_of(s, v);
      render::FrameStats stats;
      frames[i] = gpu(f, v, &stats);
      char what[96];
      std::snprintf(what, sizeof what, "opacity 1-%.0e light (%.2f, 0, %.2f)", 1.0 - opacity, l[0],
                    l[2]);
      const auto e = report("gpu", what, frames[i], closed_form(f, kInf), &stats);
      EXPECT_LT(e.relative_rmse, 0.01) << what;
      // Rays stop once what lies behind changes them by a tenth of the target: alpha too.
      EXPECT_LT(e.alpha_max_abs, 1e-3) << what;
      EXPECT_GT(stats.predicted_error, 0.0) << what;
      ++i;
    }
    const auto between = testing::compare(frames[0], frames[1]);
    EXPECT_LT(between.relative_rmse, 0.01);
  }
}

// The same opaque box in perspective from an oblique position (three faces, edges and
// silhouettes), lit from the side: every face at its own mu and mu0.
TEST_F(ClosedForms, OpaqueBoxInPerspective) {
  const formats::Volume v = constant_box(32, "closed-opaque-persp");
  protocol::Scene s = box_scene(1.0);
  s.camera.position = {1.4, 1.1, 2.2};
  s.light.direction = unit(0.9, 0.5, 0.3);
  const scene::FrameSetup f = setup_of(s, v);
  render::FrameStats stats;
  const image::Frame frame = gpu(f, v, &stats);
  const image::Frame truth = closed_form(f, kInf);
  const auto e = report("gpu", "opaque box, perspective, side light", frame, truth, &stats);
  // Silhouette pixels are point samples of the same rays in both: the bound is the target.
  EXPECT_LT(e.relative_rmse, 0.01);
}

// Several optical depths per voxel (5 nepers per voxel): within 1% with no more slices than a
// thin medium (0.05 nepers per voxel) gets for the same target. The dense box is rendered at
// the thin one's automatic slice count (explicitly) and must meet the target there; its own
// automatic plan must meet it too, at most 2x the thin count (the estimate may overstate an
// error 2x: at 8-13 slices, 2.0e-3 to 3.7e-3, the dense box's error does not fall with the
// slices, and the estimate's Richardson over such previews is conservative).
TEST_F(ClosedForms, DenseMediaConvergeAtTheThinSliceCount) {
  const formats::Volume v = constant_box(32, "closed-dense");
  const double angle = glm::radians(35.0);
  int thin_slices = 0;
  for (double depth_per_voxel : {0.05, 5.0}) {
    protocol::Scene s = box_scene(-std::expm1(-depth_per_voxel));
    s.camera.position = {0.9, 0.6, 2.4};
    s.light.direction = unit(-std::sin(angle), 0.3, std::cos(angle));
    const scene::FrameSetup f = setup_of(s, v);
    render::FrameStats stats;
    const image::Frame frame = gpu(f, v, &stats);
    char what[64];
    std::snprintf(what, sizeof what, "%.2f nepers per voxel", depth_per_voxel);
    const auto e =
        report("gpu", what, frame,
               closed_form(f, sigma_of(s.transfer_function.points[0].opacity, 32)), &stats);
    EXPECT_LT(e.relative_rmse, 0.01) << what;
    EXPECT_LT(e.alpha_max_abs, 1e-3) << what;
    if (depth_per_voxel < 1.0) {
      thin_slices = stats.plan.slices;
      continue;
    }
    EXPECT_LE(stats.plan.slices, 2 * thin_slices) << what;
    s.quality.slices = thin_slices;
    const scene::FrameSetup at_thin = setup_of(s, v);
    render::FrameStats thin_stats;
    const auto e_thin = report(
        "gpu", std::string(what) + ", thin's slices", gpu(at_thin, v, &thin_stats),
        closed_form(at_thin, sigma_of(s.transfer_function.points[0].opacity, 32)), &thin_stats);
    EXPECT_EQ(thin_stats.plan.slices, thin_slices);
    EXPECT_LT(e_thin.relative_rmse, 0.01) << what << " at " << thin_slices << " slices";
  }
}

// A light of intensity 1e4 behind a box of optical depth 14, seen face on through it: every
// depth contributes alike (tau e^-tau), so a cut-off blind to the radiance behind loses half.
TEST_F(ClosedForms, BrightLightBehindAThickMedium) {
  const formats::Volume v = constant_box(32, "closed-thick");
  protocol::Scene s = box_scene(-std::expm1(-14.0 / 32.0));  // 14 nepers across 32 voxels
  orthographic_face_on(s);
  s.light.direction = unit(0.0, 0.0, -1.0);  // behind the volume, shining at the viewer
  s.light.intensity = 1e4;
  const scene::FrameSetup f = setup_of(s, v);
  render::FrameStats stats;
  const image::Frame frame = gpu(f, v, &stats);
  const auto e =
      report("gpu", "intensity 1e4 behind optical depth 14", frame, closed_form(f, 14.0), &stats);
  EXPECT_LT(e.relative_rmse, 0.01);
}

// A nearly transparent medium (optical depth 1e-4 across the box): alpha within 0.5%.
TEST_F(ClosedForms, AlphaOfANearlyTransparentMedium) {
  const formats::Volume v = constant_box(32, "closed-thin");
  protocol::Scene s = box_scene(-std::expm1(-1e-4 / 32.0));
  orthographic_face_on(s);
  s.light.direction = unit(0.3, 0.2, 0.9);
  const scene::FrameSetup f = setup_of(s, v);
  const image::Frame frame = gpu(f, v);
  const image::Frame truth = closed_form(f, 1e-4);
  double worst = 0.0;
  for (int i = 0; i < frame.width * frame.height; ++i)
    worst = std::max(worst, std::abs(frame.rgba[4 * i + 3] / truth.rgba[4 * i + 3] - 1.0));
  std::printf("    alpha of optical depth 1e-4: worst relative error %.2e\n", worst);
  EXPECT_LT(worst, 0.005);
  EXPECT_LT(report("gpu", "optical depth 1e-4", frame, truth).relative_rmse, 0.01);
}

// The camera inside the medium with a 110-degree field of view, the light near 90 degrees to
// the view: rays at the frame's edge run nearly along the slice planes.
TEST_F(ClosedForms, CameraInsideWithAWideFieldOfView) {
  const formats::Volume v = constant_box(32, "closed-inside");
  for (double depth : {0.3, 3.0}) {  // nepers per voxel
    protocol::Scene s = box_scene(-std::expm1(-depth / 32.0 * 4.0));
    s.camera.position = {0.05, -0.1, 0.3};
    s.camera.target = {0.0, 0.0, -1.0};
    s.camera.fov_y_deg = 110.0;
    s.light.direction = unit(1.0, 0.2, 0.08);  // about 85 degrees from the view
    const scene::FrameSetup f = setup_of(s, v);
    render::FrameStats stats;
    const image::Frame frame = gpu(f, v, &stats);
    char what[64];
    std::snprintf(what, sizeof what, "inside, fov 110, %.1f nepers per 1/8 box", depth);
    const auto e =
        report("gpu", what, frame,
               closed_form(f, sigma_of(s.transfer_function.points[0].opacity, 32)), &stats);
    EXPECT_LT(e.relative_rmse, 0.01) << what;
    EXPECT_LT(e.alpha_max_abs, 0.01) << what;
  }
}

// A camera 1000 units away with a telephoto field of view (the box fills the frame): float32
// positions there are 6e-5 apart, so the march must not take them from the camera.
TEST_F(ClosedForms, CameraFarAwayWithATelephotoLens) {
  const formats::Volume v = constant_box(32, "closed-far");
  for (double opacity : {0.2, 1.0}) {
    protocol::Scene s = box_scene(opacity);
    s.camera.position = {600.0, 500.0, 624.5};  // |p| = 1000
    s.camera.fov_y_deg = 0.07;
    s.light.direction = unit(0.2, 0.9, 0.4);
    const scene::FrameSetup f = setup_of(s, v);
    render::FrameStats stats;
    const image::Frame frame = gpu(f, v, &stats);
    char what[64];
    std::snprintf(what, sizeof what, "1000 units away, fov 0.07, opacity %.1f", opacity);
    const auto e = report("gpu", what, frame, closed_form(f, sigma_of(opacity, 32)), &stats);
    EXPECT_LT(e.relative_rmse, 0.01) << what;
    EXPECT_LT(e.alpha_max_abs, 1e-3) << what;
  }
}

}  // namespace
}  // namespace penumbra
