// The error estimate's CPU side (server/render/src/error_estimate.h): where its previews look,
// what its cache tells apart, when an explicit plan is not estimated, and that a visible volume
// is never predicted exact. The previews are synthetic frames here; tests/gpu/test_estimate
// renders real ones.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <string>
#include <vector>

#include "error_estimate.h"
#include "penumbra/formats/volume.h"
#include "penumbra/scene/frame_setup.h"

namespace penumbra::render {
namespace {

scene::FrameSetup setup_at(glm::dvec3 position, double fov_deg, int size = 256) {
  protocol::Scene s;
  s.camera.position = {position.x, position.y, position.z};
  s.camera.fov_y_deg = fov_deg;
  s.image.width = s.image.height = size;
  formats::Volume v;
  v.dims = {32, 32, 32};
  v.spacing = {1, 1, 1};
  v.values.assign(v.voxel_count(), 0.5f);
  formats::update_range(v);
  auto setup = scene::make_frame_setup(s, v);
  EXPECT_TRUE(setup) << setup.error().message;
  return *setup;
}

// A distant volume covers a few pixels of the frame: the previews are those pixels, at the
// frame's own resolution, not a 64x64 shrink of the whole frame in which it would vanish.
TEST(ErrorEstimate, PreviewsCoverTheVolumesFootprint) {
  const scene::FrameSetup distant = setup_at({0, 0, 60}, 30.0);
  const PreviewWindow w = preview_window(distant, glm::dvec3(-0.5), glm::dvec3(0.5));
  ASSERT_FALSE(w.empty());
  // The box spans 2 * atan(0.5 / 59.5) of 30 degrees: about 8.6 of 256 pixels, plus margins.
  EXPECT_LE(w.x1 - w.x0, 14);
  EXPECT_GE(w.x1 - w.x0, 9);
  EXPECT_EQ(w.width, w.x1 - w.x0);  // the frame's own pixels
  EXPECT_EQ(w.height, w.y1 - w.y0);
  EXPECT_LT(w.x0, 128);
  EXPECT_GT(w.x1, 128);

  // A close-up fills the frame: 4096 preview pixels over it.
  const scene::FrameSetup close = setup_at({0, 0, 1.2}, 60.0);
  const PreviewWindow c = preview_window(close, glm::dvec3(-0.5), glm::dvec3(0.5));
  EXPECT_EQ(c.x0, 0);
  EXPECT_EQ(c.x1, 256);
  EXPECT_NEAR(double(c.width) * c.height, 4096.0, 200.0);

  // A camera inside the box sees it everywhere.
  const scene::FrameSetup inside = setup_at({0.1, 0, 0.2}, 90.0);
  const PreviewWindow i = preview_window(inside, glm::dvec3(-0.5), glm::dvec3(0.5));
  EXPECT_EQ(i.x0, 0);
  EXPECT_EQ(i.y0, 0);
  EXPECT_EQ(i.x1, 256);
  EXPECT_EQ(i.y1, 256);

  // A volume beside an orthographic frame is outside it: nothing to preview.
  scene::FrameSetup away = setup_at({0, 0, 3}, 30.0);
  away.camera.projection = protocol::Projection::orthographic;
  away.camera.scale = 0.5;
  const PreviewWindow o = preview_window(away, glm::dvec3(3.0), glm::dvec3(4.0));
  EXPECT_TRUE(o.empty()) << o.x0 << " " << o.x1 << " " << o.y0 << " " << o.y1;
}

// The estimate of a distant view is not reused for a close-up in the same direction.
TEST(ErrorEstimate, CacheKeyTellsACloseUpFromADistantView) {
  const scene::FrameSetup distant = setup_at({0, 0, 60}, 30.0);
  const scene::FrameSetup close = setup_at({0, 0, 2.5}, 30.0);
  const PreviewWindow wd = preview_window(distant, glm::dvec3(-0.5), glm::dvec3(0.5));
  const PreviewWindow wc = preview_window(close, glm::dvec3(-0.5), glm::dvec3(0.5));
  EXPECT_NE(estimate_key(distant, "v", false, false, false, wd),
            estimate_key(close, "v", false, false, false, wc));
  // An orbit at the same distance keeps it (the view direction is rounded).
  const scene::FrameSetup orbit = setup_at({0.01, 0, 2.5}, 30.0);
  const PreviewWindow wo = preview_window(orbit, glm::dvec3(-0.5), glm::dvec3(0.5));
  EXPECT_EQ(estimate_key(close, "v", false, false, false, wc),
            estimate_key(orbit, "v", false, false, false, wo));
}

// A clip plane or crop-box face moved a little (the browser's gizmo drags them), whether the
// cut still shadows, and a light's shadows are other frames: their estimates are not shared.
TEST(ErrorEstimate, CacheKeyTellsClippingAndShadowsApart) {
  const scene::FrameSetup base = setup_at({0, 0, 2.5}, 30.0);
  const PreviewWindow w = preview_window(base, glm::dvec3(-0.5), glm::dvec3(0.5));
  const std::string key = estimate_key(base, "v", false, false, false, w);
  scene::FrameSetup plane = base;
  plane.clip.planes = {glm::dvec4(0.0, 1.0, 0.0, 0.0)};
  scene::FrameSetup moved = plane;
  moved.clip.planes[0].w = -0.01;
  scene::FrameSetup kept = plane;
  kept.clip.light_clipped = false;
  scene::FrameSetup cropped = base;
  cropped.clip.hi.x = 0.49;
  scene::FrameSetup fill = base;
  fill.light.shadows = false;
  const std::string keys[] = {key,
                              estimate_key(plane, "v", false, false, false, w),
                              estimate_key(moved, "v", false, false, false, w),
                              estimate_key(kept, "v", false, false, false, w),
                              estimate_key(cropped, "v", false, false, false, w),
                              estimate_key(fill, "v", false, false, false, w)};
  for (std::size_t i = 0; i < std::size(keys); ++i)
    for (std::size_t j = i + 1; j < std::size(keys); ++j)
      EXPECT_NE(keys[i], keys[j]) << i << " " << j;
}

SlicingPlan plan_of(int slices, int light) {
  SlicingPlan p;
  p.slices = slices;
  p.light_resolution = light;
  return p;
}

// Previews whose differences are given: identical previews (the volume changes nowhere
// with the spacing) predict the floor, never 0; an explicit plan whose previews would cost more
// than a quarter of the frame is not estimated, and says so.
TEST(ErrorEstimate, NeverZeroAndExplicitPlansWithinTheirShare) {
  scene::FrameSetup setup = setup_at({0, 0, 2.5}, 30.0, 64);
  const PreviewWindow window = preview_window(setup, glm::dvec3(-0.5), glm::dvec3(0.5));
  int previews = 0;
  EstimateProblem problem{setup};
  problem.light_on = true;
  problem.light_free = true;
  problem.window = window;
  problem.plan_for = [](double s, double l) {
    return plan_of(int(std::ceil(100 / s)), int(std::ceil(64 / l)));
  };
  problem.preview = [&](const SlicingPlan&) -> Result<image::Frame> {
    ++previews;
    image::Frame f;
    f.width = window.width;
    f.height = window.height;
    f.rgba.assign(std::size_t(f.width) * f.height * 4, 0.25f);
    return f;
  };
  auto e = estimate_error(problem);
  ASSERT_TRUE(e);
  EXPECT_TRUE(e->estimated);
  EXPECT_EQ(e->error, kErrorFloor);
  EXPECT_GT(previews, 0);

  // 1024 slices of a 1024^2 light buffer on a 65^2 frame: the previews' light passes alone
  // are five frames' worth.
  setup.quality.slices = 1024;
  setup.image.width = setup.image.height = 65;
  problem.plan_for = [](double s, double l) {
    return plan_of(int(std::ceil(1024 / s)), int(std::ceil(1024 / l)));
  };
  problem.window = preview_window(setup, glm::dvec3(-0.5), glm::dvec3(0.5));
  previews = 0;
  e = estimate_error(problem);
  ASSERT_TRUE(e);
  EXPECT_FALSE(e->estimated);
  EXPECT_TRUE(std::isnan(e->error));
  EXPECT_EQ(previews, 0);
}

// A preview of `window`: radiance and alpha (base.x, base.y) times 1 +- a relative error
// (error.x on the radiance, error.y on alpha) in a fixed +-1 pattern over the pixels.
image::Frame patterned(const PreviewWindow& window, glm::dvec2 base, glm::dvec2 error) {
  image::Frame f;
  f.width = window.width;
  f.height = window.height;
  f.rgba.resize(std::size_t(f.width) * f.height * 4);
  for (std::size_t i = 0; i < f.rgba.size(); i += 4) {
    const double sign = (i / 4) % 2 ? 1.0 : -1.0;
    for (int c = 0; c < 3; ++c) f.rgba[i + c] = float(base.x * (1.0 + sign * error.x));
    f.rgba[i + 3] = float(base.y * (1.0 + sign * error.y));
  }
  return f;
}

// An error that is the sum of two power laws of the slice spacing h, E(h) = 30 h^1.5 +
// 1e5 h^4, the second dominating at the model's plan (100 slices) and coarser: the previews
// there show an order above the asymptotic one, and a correction extrapolated from them to a
// finer plan lands where the error falls more slowly than they say (in the scalar model of the
// estimate, 2.1x over a 1% target). The error measured again at the chosen plan (its Richardson
// over 1/2, 1 and 2 times its spacing) must be within 1.3x of the truth, and the plan within
// the target. The previews differ by E(h) times a fixed +-1 pattern on a unit radiance.
TEST(ErrorEstimate, VerifiesAtTheChosenPlanWhereCoarsePreviewsMislead) {
  scene::FrameSetup setup = setup_at({0, 0, 2.5}, 30.0, 64);
  setup.quality.max_error = 0.01;
  const PreviewWindow window = preview_window(setup, glm::dvec3(-0.5), glm::dvec3(0.5));
  auto truth = [](int slices) {
    const double h = 1.0 / slices;
    return 30.0 * std::pow(h, 1.5) + 1e5 * std::pow(h, 4.0);
  };
  EstimateProblem problem{setup};
  problem.window = window;
  problem.plan_for = [](double s, double) { return plan_of(int(std::ceil(100 / s)), 8); };
  std::vector<int> rendered;
  problem.preview = [&](const SlicingPlan& p) -> Result<image::Frame> {
    rendered.push_back(p.slices);
    return patterned(window, {1.0, 1.0}, {truth(p.slices), 0.0});
  };
  Estimator estimator(problem);
  auto first = estimator.first();
  ASSERT_TRUE(first);
  const int first_slices = problem.plan_for(first->spacing_scale, 1.0).slices;
  auto e = estimator.verify();
  ASSERT_TRUE(e);
  const int slices = problem.plan_for(e->spacing_scale, 1.0).slices;
  const double achieved = truth(slices);
  std::printf(
      "    round 0 chose %d slices (true error %.4f, predicted %.4f); verified: %d slices, "
      "true %.4f, predicted %.4f, %d verification(s), %zu previews\n",
      first_slices, truth(first_slices), first->error, slices, achieved, e->error, e->verifications,
      rendered.size());
  EXPECT_GT(truth(first_slices), 0.01);  // the case this test is about
  EXPECT_GE(e->verifications, 1);
  EXPECT_LE(achieved, 0.01);
  EXPECT_LT(e->error, 1.3 * achieved);
  EXPECT_GT(e->error, achieved / 1.3);
  // No plan is rendered twice.
  std::sort(rendered.begin(), rendered.end());
  EXPECT_EQ(std::adjacent_find(rendered.begin(), rendered.end()), rendered.end());
}

// A problem with its own cap (a label map's: EstimateProblem::max_slices) whose target lies
// beyond it (first-order steps, error 3 h): the plan stops at the cap, no verification renders
// previews beyond it, and the estimate says it is beyond (the frame: not_estimated). Within the
// cap (a looser target) the same problem is estimated as any other.
TEST(ErrorEstimate, ATargetBeyondTheProblemsCapStopsAtItAndSaysSo) {
  for (const double target : {0.01, 0.5}) {
    SCOPED_TRACE(target);
    scene::FrameSetup setup = setup_at({0, 0, 2.5}, 30.0, 64);
    setup.quality.max_error = target;
    const PreviewWindow window = preview_window(setup, glm::dvec3(-0.5), glm::dvec3(0.5));
    EstimateProblem problem{setup};
    problem.window = window;
    problem.max_slices = 120;
    problem.plan_for = [](double s, double) { return plan_of(int(std::ceil(100 / s)), 8); };
    int finest = 0;
    problem.preview = [&](const SlicingPlan& p) -> Result<image::Frame> {
      finest = std::max(finest, p.slices);
      return patterned(window, {1.0, 1.0}, {3.0 / p.slices, 0.0});
    };
    auto e = estimate_error(problem);
    ASSERT_TRUE(e);
    const int slices = problem.plan_for(e->spacing_scale, 1.0).slices;
    if (target == 0.01) {
      EXPECT_TRUE(e->beyond_cap);
      EXPECT_LE(slices, 120);
      EXPECT_GE(slices, 110);  // at the cap, not short of it
      EXPECT_EQ(e->verifications, 0);
      EXPECT_LE(finest, 120);
    } else {
      EXPECT_FALSE(e->beyond_cap);
      EXPECT_LT(slices, 120);
    }
  }
}

// Previews whose radiance is the same at every spacing while their alpha is not (alpha error
// 20 h^2 on an alpha of 0.5, relative): the radiance alone would take the coarsest plan; the
// plan must bring alpha within the target, and predict it.
TEST(ErrorEstimate, AlphaMeetsTheTargetToo) {
  scene::FrameSetup setup = setup_at({0, 0, 2.5}, 30.0, 64);
  setup.quality.max_error = 0.01;
  const PreviewWindow window = preview_window(setup, glm::dvec3(-0.5), glm::dvec3(0.5));
  auto truth = [](int slices) { return 20.0 * std::pow(1.0 / slices, 2.0); };
  EstimateProblem problem{setup};
  problem.window = window;
  problem.plan_for = [](double s, double) { return plan_of(int(std::ceil(100 / s)), 8); };
  problem.preview = [&](const SlicingPlan& p) -> Result<image::Frame> {
    return patterned(window, {0.25, 0.5}, {0.0, truth(p.slices)});
  };
  auto e = estimate_error(problem);
  ASSERT_TRUE(e);
  const int slices = problem.plan_for(e->spacing_scale, 1.0).slices;
  const double achieved = truth(slices);
  std::printf("    %d slices: alpha's true error %.4f, predicted %.4f; radiance predicted %.2e\n",
              slices, achieved, e->alpha_error, e->error);
  EXPECT_LE(achieved, 0.01);
  EXPECT_GT(achieved, 0.004);  // not far finer than it needs
  EXPECT_LT(e->alpha_error, 1.3 * achieved);
  EXPECT_GT(e->alpha_error, achieved / 1.3);
  EXPECT_EQ(e->error, kErrorFloor);  // the radiance does not change
}

// Early termination's budget (a tenth of max_error in the plan, bounded as if all that lies
// behind a ray were opaque and fully lit) is loosened to the largest multiple whose measured
// error is within kTerminationShare of max_error: previews whose radiance moves by 0.2 times
// the budget (relative) fail at 32 times it (6.4e-3 > 2e-3), which predicts 10 times, rounded
// down to 8 (1.6e-3 <= 2e-3); the frame's floor goes into those previews, and the measured
// error into the prediction. A frame no larger than its previews makes no such test.
TEST(ErrorEstimate, EarlyTerminationLoosenedByItsMeasuredError) {
  scene::FrameSetup setup = setup_at({0, 0, 2.5}, 30.0, 256);
  setup.quality.max_error = 0.01;
  const PreviewWindow window = preview_window(setup, glm::dvec3(-0.5), glm::dvec3(0.5));
  EstimateProblem problem{setup};
  problem.window = window;
  problem.plan_for = [&](double s, double) {
    SlicingPlan p = plan_of(int(std::ceil(100 / s)), 8);
    p.early_termination = 0.1 * setup.quality.max_error;
    return p;
  };
  std::vector<double> floors;
  problem.preview = [&](const SlicingPlan& p) -> Result<image::Frame> {
    floors.push_back(p.radiance_floor);
    return patterned(window, {0.5, 0.5}, {0.2 * p.early_termination, 0.0});
  };
  auto e = estimate_error(problem);
  ASSERT_TRUE(e);
  std::printf("    termination scale %g, its error %.2e, predicted %.2e\n", e->termination_scale,
              e->termination_error, e->error);
  EXPECT_EQ(e->termination_scale, 8.0);
  EXPECT_NEAR(e->termination_error, 0.2 * 8.0 * 1e-3, 1e-5);
  EXPECT_GE(e->error, e->termination_error);
  // The Richardson rounds' previews have no floor; the termination test's have the frame's.
  EXPECT_GT(e->radiance_rms, 0.0);
  EXPECT_EQ(std::count(floors.begin(), floors.end(), e->radiance_rms), 3);  // full, 32, 8
  EXPECT_EQ(std::count(floors.begin(), floors.end(), 0.0), std::ptrdiff_t(floors.size()) - 3);
  // An explicit plan keeps the plan's budget, and so does a frame the size of its previews.
  setup.quality.slices = 100;
  auto explicit_plan = estimate_error(problem);
  ASSERT_TRUE(explicit_plan);
  EXPECT_EQ(explicit_plan->termination_scale, 1.0);
  setup = setup_at({0, 0, 2.5}, 30.0, 64);
  setup.quality.max_error = 0.01;
  problem.window = preview_window(setup, glm::dvec3(-0.5), glm::dvec3(0.5));
  auto small = estimate_error(problem);
  ASSERT_TRUE(small);
  EXPECT_EQ(small->termination_scale, 1.0);
}

// The light events' test (render_frame.cpp) compares two previews: the relative RMS
// difference of the radiance over the first's RMS (all channels), and of alpha over its RMS
// alpha; 0 for identical previews and for an empty one.
TEST(ErrorEstimate, PreviewDifferenceIsRelativeToTheFirst) {
  image::Frame a, b;
  a.width = b.width = 2;
  a.height = b.height = 1;
  a.rgba = {0.5f, 0.5f, 0.5f, 0.5f, 0.0f, 0.0f, 0.0f, 0.0f};
  b.rgba = {0.5f, 0.5f, 0.8f, 0.5f, 0.0f, 0.4f, 0.0f, 0.25f};
  const PreviewDifference same = preview_difference(a, a);
  EXPECT_EQ(same.radiance, 0.0);
  EXPECT_EQ(same.alpha, 0.0);
  const PreviewDifference d = preview_difference(a, b);
  // Radiance: (0.3^2 + 0.4^2) over 3 * 0.5^2; alpha: 0.25^2 over 0.5^2.
  EXPECT_NEAR(d.radiance, std::sqrt((0.09 + 0.16) / 0.75), 1e-6);
  EXPECT_NEAR(d.alpha, 0.5, 1e-6);
  image::Frame empty = a;
  empty.rgba.assign(8, 0.0f);
  EXPECT_EQ(preview_difference(empty, b).radiance, 0.0);
  EXPECT_EQ(preview_difference(empty, b).alpha, 0.0);
}

}  // namespace
}  // namespace penumbra::render
