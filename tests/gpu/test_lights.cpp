// Several lights (issue 16): `lights`, up to four, each rendered with its own half-angle slicing
// and shadows and summed (server/render/src/lights.cpp). On the slicer and the CPU reference
// against the closed form of a constant box lit by each light, and against the single-light
// frames the sum is made of, with lights on either side of the view (both slicing branches).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "../support/constant_box.h"
#include "../support/gpu_suite.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

constexpr int kSide = 32;

double opacity_for(double sigma) { return -std::expm1(-sigma / kSide); }

// A constant box seen face on along -z, orthographic, lit by `lights`.
protocol::Scene box_scene(double sigma, const std::vector<protocol::Light>& lights) {
  protocol::Scene s = testing::constant_scene(opacity_for(sigma));
  s.camera.projection = protocol::Projection::orthographic;
  s.camera.position = {0.0, 0.0, 3.0};
  s.camera.height = 1.1;
  s.light = lights.at(0);
  s.more_lights.assign(lights.begin() + 1, lights.end());
  return s;
}

protocol::Light light(protocol::Vec3 direction, protocol::Vec3 color, double intensity = 1.0) {
  protocol::Light l;
  const double n = std::hypot(direction[0], direction[1], direction[2]);
  l.direction = {direction[0] / n, direction[1] / n, direction[2] / n};
  l.color = color;
  l.intensity = intensity;
  l.ambient = 0.0;
  return l;
}

// Behind the viewer (theta > 90 degrees: the slices' inverse half-angle branch) and behind the
// box (forward scattering: the other branch), of different colours.
const protocol::Light kFront = light({0.5, 0.3, 0.81}, {1.0, 0.4, 0.2});
const protocol::Light kBehind = light({-0.45, 0.2, -0.87}, {0.2, 0.5, 1.0}, 2.0);
const protocol::Light kSide_ = light({0.95, -0.1, 0.2}, {0.6, 1.0, 0.6});

testing::ClipRegion whole_box() { return {glm::dvec3(-0.5), glm::dvec3(0.5), {}}; }

// The closed form of the lights' sum: each light's over the first's background.
image::Frame closed_form_lights(const scene::FrameSetup& f, double sigma) {
  image::Frame sum = testing::closed_form_frame(
      scene::single_light_setup(f, 0, f.quality.max_error), sigma, whole_box(), whole_box());
  for (std::size_t i = 1; i <= f.more_lights.size(); ++i) {
    const image::Frame one = testing::closed_form_frame(
        scene::single_light_setup(f, i, f.quality.max_error), sigma, whole_box(), whole_box());
    image::add_radiance(sum, one);
  }
  return sum;
}

class Lights : public testing::GpuSuite {};

// The frame of two lights is the sum of the frames of each light alone, over the background
// once, to float rounding, at an explicit plan (the lights' own, as the scene of one light
// would have it at the same target): one light in front of the view and one behind, so both
// branches of the half-angle slicing, over a background.
TEST_F(Lights, TwoLightsAreTheSumOfEachLightsFrame) {
  const formats::Volume v = testing::constant_box(kSide, "lights-box");
  for (double sigma : {2.0, 12.0}) {
    protocol::Scene s = box_scene(sigma, {kFront, kBehind});
    s.quality.slices = 48;
    s.quality.light_resolution = 96;
    s.image.background = {0.1, 0.2, 0.3, 1.0};
    render::FrameStats stats;
    const image::Frame both = gpu(setup_of(s, v), v, &stats);
    ASSERT_EQ(stats.lights.size(), 2u);
    for (const auto& l : stats.lights) {
      EXPECT_EQ(l.plan.slices, 48);
      EXPECT_TRUE(l.light_pass);
    }

    // Each light in a scene of its own, at the share of the target it was given.
    protocol::Scene front = s, behind = s;
    front.more_lights.clear();
    behind.light = kBehind;
    behind.more_lights.clear();
    behind.image.background = {0.0, 0.0, 0.0, 0.0};
    front.quality.max_error = stats.lights[0].max_error;
    behind.quality.max_error = stats.lights[1].max_error;
    image::Frame sum = gpu(setup_of(front, v), v);
    const image::Frame second = gpu(setup_of(behind, v), v);
    ASSERT_EQ(sum.rgba.size(), second.rgba.size());
    image::add_radiance(sum, second);
    const std::string what = "two lights vs the sum, sigma " + std::to_string(int(sigma));
    const auto e = report("gpu " + what, both, sum, &stats);
    EXPECT_LT(e.max_abs, 1e-6) << what;
    EXPECT_EQ(e.alpha_max_abs, 0.0) << what;  // the first light's frame's alpha

    // The two lights are told apart: either alone is far from both.
    EXPECT_GT(testing::compare(second, both).relative_rmse, 0.2) << what;
  }
}

// Three coloured lights on a thin and a dense box at the automatic plan: the slicer within its
// predicted error of the closed form (and within 1.5%), its prediction at most the target; the
// CPU reference within 2e-3.
TEST_F(Lights, ThreeLightsMatchTheClosedForm) {
  const formats::Volume v = testing::constant_box(kSide, "lights-box");
  for (double sigma : {1.6, 11.0}) {
    const protocol::Scene s = box_scene(sigma, {kFront, kBehind, kSide_});
    const scene::FrameSetup f = setup_of(s, v);
    ASSERT_EQ(f.more_lights.size(), 2u);
    const image::Frame truth = closed_form_lights(f, sigma);
    render::FrameStats stats;
    const image::Frame frame = gpu(f, v, &stats);
    const std::string what = "three lights, sigma " + std::to_string(sigma).substr(0, 4);
    const auto e = report("gpu " + what, frame, truth, &stats);
    ASSERT_EQ(stats.lights.size(), 3u);
    EXPECT_TRUE(stats.error_estimated);
    EXPECT_LE(stats.predicted_error, s.quality.max_error) << what;
    EXPECT_LT(e.relative_rmse, 1.5e-2) << what;
    EXPECT_LT(e.relative_rmse, 2.0 * stats.predicted_error) << what;
    const image::Frame ref = reference::render(f, v, {.step_voxels = 0.25});
    EXPECT_LT(report("reference " + what, ref, truth).relative_rmse, 2e-3) << what;

    // The first light alone is far from it: the test sees each light's part.
    EXPECT_GT(testing::compare(
                  testing::closed_form_frame(scene::single_light_setup(f, 0, f.quality.max_error),
                                             sigma, whole_box(), whole_box()),
                  truth)
                  .relative_rmse,
              0.2)
        << what;
  }
}

// The frame's target is shared by each light's part of it: a dim light is planned at a looser
// target of its own frame than a bright one (its error weighs less in the sum), and the sum
// still meets the frame's target against the closed form.
TEST_F(Lights, ADimLightIsPlannedCoarserAndTheSumMeetsTheTarget) {
  const formats::Volume v = testing::constant_box(kSide, "lights-box");
  protocol::Light dim = kSide_;
  dim.intensity = 0.03;
  const protocol::Scene s = box_scene(6.0, {kFront, dim});
  const scene::FrameSetup f = setup_of(s, v);
  render::FrameStats stats;
  const image::Frame frame = gpu(f, v, &stats);
  ASSERT_EQ(stats.lights.size(), 2u);
  const auto& bright = stats.lights[0];
  const auto& faint = stats.lights[1];
  std::printf(
      "    bright: target %.4f slices %d predicted %.2e; dim: target %.4f slices %d "
      "predicted %.2e\n",
      bright.max_error, bright.plan.slices, bright.predicted_error, faint.max_error,
      faint.plan.slices, faint.predicted_error);
  EXPECT_GT(faint.max_error, 2.0 * bright.max_error);
  EXPECT_LE(faint.plan.slices, bright.plan.slices);
  EXPECT_LE(bright.max_error, s.quality.max_error);
  const auto e = report("gpu bright and dim light", frame, closed_form_lights(f, 6.0), &stats);
  EXPECT_LE(stats.predicted_error, s.quality.max_error);
  EXPECT_LT(e.relative_rmse, 1.5e-2);
  EXPECT_LT(e.relative_rmse, 2.0 * stats.predicted_error);

  // The same scene again (an interactive session's next frame): the lights' shares and their
  // estimates are kept, so nothing is previewed, and the frame is the same.
  EXPECT_GT(stats.estimate_ms, 0.0);
  render::FrameStats again;
  const image::Frame second = gpu(f, v, &again);
  EXPECT_EQ(again.estimate_ms, 0.0);
  EXPECT_EQ(again.lights[1].max_error, faint.max_error);
  EXPECT_EQ(testing::compare(second, frame).max_abs, 0.0);
}

// The closed form of an unshadowed light on the constant box: T_light = 1, so each pixel is
// colour E (1 - T_eye), alpha from the shadowed closed form (the eye's part is the same).
image::Frame closed_form_unshadowed(const scene::FrameSetup& one, double sigma) {
  image::Frame out = testing::closed_form_frame(one, sigma, whole_box(), whole_box());
  const auto& bg = one.image.background;
  for (std::size_t k = 0; k < out.rgba.size(); k += 4) {
    const double alpha = (out.rgba[k + 3] - bg[3]) / (1.0 - bg[3]);  // 1 - T_eye
    for (int c = 0; c < 3; ++c)
      out.rgba[k + c] =
          float(testing::kBoxColour[c] * one.light.radiance[c] * alpha + (1.0 - alpha) * bg[c]);
  }
  return out;
}

// A light with shadows false lights every point fully (T_light = 1): no light pass, and the
// frame the closed form's; with a shadowed key light, the sum of the two closed forms.
TEST_F(Lights, AnUnshadowedLightLightsEveryPointFully) {
  const formats::Volume v = testing::constant_box(kSide, "lights-box");
  protocol::Light fill = kBehind;
  fill.shadows = false;
  for (double sigma : {2.0, 12.0}) {
    const std::string what = "sigma " + std::to_string(int(sigma));
    const protocol::Scene alone = box_scene(sigma, {fill});
    const scene::FrameSetup f = setup_of(alone, v);
    EXPECT_FALSE(f.light.shadows);
    render::FrameStats stats;
    const image::Frame frame = gpu(f, v, &stats);
    EXPECT_FALSE(stats.light_pass) << what;
    EXPECT_EQ(stats.phase_path, "isotropic") << what;
    const image::Frame truth = closed_form_unshadowed(f, sigma);
    const auto e = report("gpu unshadowed light, " + what, frame, truth, &stats);
    EXPECT_LT(e.relative_rmse, 1e-3) << what;
    EXPECT_LT(
        report("reference unshadowed light, " + what, reference::render(f, v), truth).relative_rmse,
        1e-4)
        << what;
    // The same light with its shadows is far from it.
    protocol::Scene shadowed = alone;
    shadowed.light.shadows = true;
    EXPECT_GT(testing::compare(gpu(setup_of(shadowed, v), v), truth).relative_rmse, 0.2) << what;

    // A shadowed key light and the unshadowed fill: the sum of their closed forms.
    const protocol::Scene both = box_scene(sigma, {kFront, fill});
    const scene::FrameSetup fb = setup_of(both, v);
    image::Frame sum = testing::closed_form_frame(scene::single_light_setup(fb, 0, 0.01), sigma,
                                                  whole_box(), whole_box());
    const image::Frame second =
        closed_form_unshadowed(scene::single_light_setup(fb, 1, 0.01), sigma);
    image::add_radiance(sum, second);
    const image::Frame key_and_fill = gpu(fb, v, &stats);
    ASSERT_EQ(stats.lights.size(), 2u);
    EXPECT_TRUE(stats.lights[0].light_pass);
    EXPECT_FALSE(stats.lights[1].light_pass);
    const auto eb = report("gpu key and unshadowed fill, " + what, key_and_fill, sum, &stats);
    EXPECT_LT(eb.relative_rmse, 1.5e-2) << what;
    EXPECT_LT(eb.relative_rmse, 2.0 * stats.predicted_error) << what;
    EXPECT_LT(report("reference key and unshadowed fill, " + what,
                     reference::render(fb, v, {.step_voxels = 0.25}), sum)
                  .relative_rmse,
              2e-3)
        << what;
  }
}

// A light that is off costs nothing: it is not rendered, and its ambient term goes with the
// first light's frame, which is then the frame of one light with the ambient summed.
TEST_F(Lights, ALightThatIsOffIsNotRendered) {
  const formats::Volume v = testing::constant_box(kSide, "lights-box");
  protocol::Light off = kSide_;
  off.intensity = 0.0;
  off.ambient = 0.25;
  protocol::Light first = kFront;
  first.ambient = 0.5;
  protocol::Scene s = box_scene(3.0, {first, off});
  s.quality.slices = 40;
  s.quality.light_resolution = 64;
  render::FrameStats stats;
  const image::Frame frame = gpu(setup_of(s, v), v, &stats);
  ASSERT_EQ(stats.lights.size(), 2u);
  EXPECT_EQ(stats.lights[1].plan.slices, 0);
  EXPECT_FALSE(stats.lights[1].light_pass);

  protocol::Scene one = s;
  one.more_lights.clear();
  one.light.ambient = 0.75;
  one.quality.max_error = stats.lights[0].max_error;
  const image::Frame single = gpu(setup_of(one, v), v);
  EXPECT_LT(report("gpu a light off vs one light", frame, single).max_abs, 1e-7);
  // The reference agrees: ambient is additive over the lights.
  const scene::FrameSetup f = setup_of(s, v);
  const image::Frame ref = reference::render(f, v);
  const image::Frame ref_one = reference::render(setup_of(one, v), v);
  EXPECT_LT(report("reference a light off vs one light", ref, ref_one).max_abs, 1e-6);
}

}  // namespace
}  // namespace penumbra
