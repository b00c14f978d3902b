// Clipping (issue 16): a crop box and clip planes, for the eye and the light, on the slicer and
// the CPU reference against the closed form of a constant medium filling the cut region
// (tests/support/closed_form_box.h): the cut has its exact shape, the removed part's shadow is
// gone (clip.shadows "remove") or still cast ("keep"), and a scene without clipping renders
// bit for bit as before.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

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

formats::Volume constant_box(int n) {
  return testing::constant_box(n, "clip-box-" + std::to_string(n));
}

// The slicer's error bound here: the frame's own target, which the estimate may miss by a
// share where a lit face fills much of the frame (a seam along the face: the uncut box lit
// from its side is 0.76% off at the default target, a crop box whose lit face is in view
// 1.05%, both predicted 0.8%); the cut itself adds none (clip.shadows "keep" with its lit face
// outside the view: 3e-7).
constexpr double kFrameBound = 1.5e-2;

class Clipping : public testing::GpuSuite {
 protected:
  // A constant box (testing::constant_scene) seen face on along -z, orthographic.
  static protocol::Scene box_scene(double opacity) {
    protocol::Scene s = testing::constant_scene(opacity);
    s.camera.projection = protocol::Projection::orthographic;
    s.camera.position = {0.0, 0.0, 3.0};
    s.camera.up = {0.0, 1.0, 0.0};
    s.camera.height = 1.1;
    return s;
  }

  // The eye's and the light's regions of a setup, as the closed form takes them.
  static testing::ClipRegion eye_region(const scene::FrameSetup& f) {
    return {f.clip.lo, f.clip.hi, f.clip.planes};
  }
  static testing::ClipRegion light_region(const scene::FrameSetup& f) {
    if (f.clip.light_clipped) return eye_region(f);
    return {-f.box_half, f.box_half, {}};
  }

  static image::Frame closed_form(const scene::FrameSetup& f, double sigma) {
    return testing::closed_form_frame(f, sigma, eye_region(f), light_region(f));
  }

  // The frame and the reference against the closed form: within the slicer's bound (and twice
  // its own prediction), the cut's shape exact, the reference within 2e-3. Returns the frame.
  static image::Frame check(const scene::FrameSetup& f, const formats::Volume& v,
                            const image::Frame& truth, const std::string& what) {
    render::FrameStats stats;
    image::Frame frame = gpu(f, v, &stats);
    const auto e = report("gpu " + what, frame, truth, &stats);
    EXPECT_LT(e.relative_rmse, kFrameBound) << what;
    EXPECT_LT(e.relative_rmse, 2.0 * stats.predicted_error) << what;
    expect_shape(f, frame, 0.02);
    const image::Frame ref = reference::render(f, v, {.step_voxels = 0.25});
    EXPECT_LT(report("reference " + what, ref, truth).relative_rmse, 2e-3) << what;
    return frame;
  }

  // Every pixel whose ray misses the cut region, exactly 0 (the cut's shape), and every pixel
  // whose ray crosses it by more than `margin` world units, not (silhouette pixels between).
  static void expect_shape(const scene::FrameSetup& f, const image::Frame& frame, double margin) {
    const auto& cam = f.camera;
    int empty = 0, full = 0;
    for (int y = 0; y < frame.height; ++y)
      for (int x = 0; x < frame.width; ++x) {
        glm::dvec3 origin, d;
        sm::pen_camera_ray(sm::PEN_ORTHOGRAPHIC, cam.position, cam.forward, cam.right, cam.up,
                           cam.scale, cam.aspect,
                           sm::pen_pixel_ndc(x, y, frame.width, frame.height), origin, d);
        // The ray's distance inside the region, by the closed form's own chord: alpha of a
        // medium of 1 neper per unit is 1 - exp(-length).
        const double length = -std::log1p(
            -testing::box_ray(origin, d, f.light.direction, eye_region(f), light_region(f), 1.0)
                 .alpha);
        const float alpha = frame.pixel(x, y)[3];
        if (length == 0.0) {
          EXPECT_EQ(alpha, 0.0f) << "pixel " << x << "," << y << " sees the removed part";
          ++empty;
        } else if (length > margin) {
          EXPECT_GT(alpha, 0.0f) << "pixel " << x << "," << y << " lost the kept part";
          ++full;
        }
      }
    EXPECT_GT(empty, 0);
    EXPECT_GT(full, 0);
  }
};

// An oblique plane through a constant box, lit from the cut's side, its shadow removed and
// kept: the cut has its exact shape, the light reaches the kept part through the cut face (or
// through the removed part, kept), the GPU and the reference against the closed form.
TEST_F(Clipping, APlaneCutsTheBoxAndItsShadow) {
  const formats::Volume v = constant_box(32);
  for (double opacity : {0.05, 0.5}) {
    image::Frame truths[2];
    for (auto shadows : {protocol::ClipShadows::remove, protocol::ClipShadows::keep}) {
      protocol::Scene s = box_scene(opacity);
      s.light.direction = {0.8, 0.1, 0.59};
      const double n = std::hypot(0.8, 0.3);
      s.clip.planes = {{{0.1, 0.0, 0.0}, {-0.8 / n, 0.3 / n, 0.0}}};
      s.clip.shadows = shadows;
      const scene::FrameSetup f = setup_of(s, v);
      const double sigma = -std::log1p(-opacity) * 32;
      const image::Frame truth = closed_form(f, sigma);
      check(f, v, truth,
            "plane cut, opacity " + std::to_string(opacity) + ", shadows " +
                std::string(protocol::to_string(shadows)));
      truths[shadows == protocol::ClipShadows::keep] = truth;
    }
    // The two conventions differ where the removed part shaded the kept one: by more than
    // the bounds above, so the test tells them apart.
    EXPECT_GT(testing::compare(truths[0], truths[1]).relative_rmse, 5.0 * kFrameBound);
  }
}

// A crop box, in world units and in voxel indices (the same box), with shadows removed and
// kept: the kept one is lit as if the crop were not there, through the cropped-away part.
TEST_F(Clipping, ACropBoxRemovesOrKeepsItsShadow) {
  const formats::Volume v = constant_box(32);
  protocol::Scene s = box_scene(0.3);
  s.light.direction = {0.6, 0.0, 0.8};  // from +x, in front: the crop's +x side was in front
  protocol::ClipBox world;
  world.min = {-0.5, -0.3, -0.5};
  world.max = {0.1, 0.35, 0.5};
  protocol::ClipBox voxels;  // voxel i's centre at i, the box spanning [-0.5, 31.5]
  voxels.space = protocol::ClipSpace::voxel;
  for (int a = 0; a < 3; ++a) {
    voxels.min[a] = (world.min[a] + 0.5) * 32.0 - 0.5;
    voxels.max[a] = (world.max[a] + 0.5) * 32.0 - 0.5;
  }
  const double sigma = -std::log1p(-0.3) * 32;
  for (auto shadows : {protocol::ClipShadows::remove, protocol::ClipShadows::keep}) {
    const std::string what =
        std::string("crop box, shadows ") + std::string(protocol::to_string(shadows));
    s.clip.shadows = shadows;
    s.clip.box = world;
    const scene::FrameSetup f = setup_of(s, v);
    const image::Frame truth = closed_form(f, sigma);
    const image::Frame frame = check(f, v, truth, what);
    s.clip.box = voxels;
    const image::Frame in_voxels = gpu(setup_of(s, v), v);
    EXPECT_LT(testing::compare(in_voxels, frame).max_abs, 1e-5) << what;
  }
}

// No clipping, an empty clip section and a crop box holding the whole volume: the same frame,
// bit for bit (a scene that does not cut pays nothing and changes nothing); a crop box outside
// the volume leaves nothing to see.
TEST_F(Clipping, NothingCutIsTheFrameAsBefore) {
  const formats::Volume v = constant_box(24);
  protocol::Scene s = box_scene(0.2);
  s.camera.projection = protocol::Projection::perspective;
  s.camera.position = {1.2, 0.9, 1.7};
  s.light.direction = {0.3, 0.9, 0.3};
  const image::Frame plain = gpu(setup_of(s, v), v);
  s.clip.box = protocol::ClipBox{{-2.0, -2.0, -2.0}, {2.0, 2.0, 2.0}, protocol::ClipSpace::world};
  EXPECT_EQ(gpu(setup_of(s, v), v).rgba, plain.rgba);
  s.clip.shadows = protocol::ClipShadows::keep;
  EXPECT_EQ(gpu(setup_of(s, v), v).rgba, plain.rgba);
  s.clip.box = protocol::ClipBox{{0.6, -2.0, -2.0}, {2.0, 2.0, 2.0}, protocol::ClipSpace::world};
  const image::Frame nothing = gpu(setup_of(s, v), v);
  for (std::size_t i = 0; i < nothing.rgba.size(); ++i) ASSERT_EQ(nothing.rgba[i], 0.0f) << i;
}

}  // namespace
}  // namespace penumbra
