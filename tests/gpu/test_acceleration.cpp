// The frontier-moving techniques of the slicer against plain slicing and the CPU reference:
// empty-space skipping must not change the frame, pre-integration must resolve transfer-
// function features narrower than a slab's value change, and the automatic choices must pick
// each only where the scene needs it. Validation layer on: any message fails the test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

using render::Preintegration;
using render::SpaceSkipping;

class Acceleration : public testing::GpuSuite {
 protected:
  void TearDown() override {
    GpuSuite::TearDown();
    renderer_->set_preintegration(Preintegration::automatic);
    renderer_->set_space_skipping(SpaceSkipping::automatic);
  }

  static protocol::Scene scene_of(const char* builtin, int size) {
    protocol::Scene s;
    s.volume.builtin = builtin;
    s.volume.size = size;
    s.camera.position = {1.4, 0.9, 2.2};
    s.light.direction = {0.5, 0.8, 0.3};
    s.light.intensity = 2.0;
    s.light.ambient = 0.1;
    s.phase.model = protocol::PhaseModel::hg;
    s.phase.g = 0.5;
    s.image.width = s.image.height = 48;
    return s;
  }

  // The cloud at 32x32 under a transfer function with an opacity spike 0.04 wide in value.
  static protocol::Scene narrow_feature_scene() {
    protocol::Scene s = scene_of("cloud", 48);
    s.image.width = s.image.height = 32;
    s.transfer_function.points = {{0.30, {1.0, 0.9, 0.8}, 0.0, 0.0},
                                  {0.32, {1.0, 0.6, 0.3}, 0.8, 0.0},
                                  {0.34, {1.0, 0.9, 0.8}, 0.0, 0.0}};
    return s;
  }

  static render::RenderOutput render(const protocol::Scene& s, const formats::Volume& volume) {
    auto setup = scene::make_frame_setup(s, volume);
    EXPECT_TRUE(setup) << setup.error().message;
    auto out = renderer_->render(*setup, volume);
    EXPECT_TRUE(out) << out.error().message;
    return out ? std::move(*out) : render::RenderOutput{};
  }

  static image::Frame reference(const protocol::Scene& s, const formats::Volume& volume,
                                double step_voxels) {
    auto setup = scene::make_frame_setup(s, volume);
    return reference::render(*setup, volume, {.step_voxels = step_voxels});
  }
};

formats::Volume builtin(const char* name, int size) {
  auto v = formats::make_builtin(name, size);
  EXPECT_TRUE(v);
  return *v;
}

// A hollow shell leaves most bricks inside its bounding box empty. Skipping them changes no
// sample that is taken (midpoint: each skipped plane lies in a brick whose every value is
// transparent; pre-integrated: only slabs wholly inside such a brick are skipped), so the
// frame must agree with the unskipped one to float rounding: the ray parameter advances by
// skip * dt instead of skip steps of dt, which moves later samples by ~1e-7 on a shell whose
// one-voxel edges change the value by 64 per world unit (measured max 1.5e-5 on values of
// order 0.1; bound 1e-4). Both branches of the light, both integration schemes. Explicit
// slices, so both frames share one plan.
TEST_F(Acceleration, SkippingLeavesTheFrameUnchanged) {
  const formats::Volume shell = builtin("shell", 64);
  for (double light_z : {1.0, -1.0}) {  // light on the viewer's side, and behind the volume
    for (auto pre : {Preintegration::off, Preintegration::on}) {
      protocol::Scene s = scene_of("shell", 64);
      s.light.direction = {0.3, 0.4, light_z};
      s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 0.8, 0.6}, 0.3, 0.0}};
      s.quality.slices = 96;
      renderer_->set_preintegration(pre);
      renderer_->set_space_skipping(SpaceSkipping::off);
      auto plain = render(s, shell);
      renderer_->set_space_skipping(SpaceSkipping::on);
      auto skipped = render(s, shell);
      EXPECT_FALSE(plain.stats.space_skipping);
      EXPECT_TRUE(skipped.stats.space_skipping);
      auto e = testing::compare(skipped.frame, plain.frame);
      std::printf("    light z %+.0f pre %d: max_abs %.2e rel_rmse %.2e\n", light_z,
                  int(pre == Preintegration::on), e.max_abs, e.relative_rmse);
      EXPECT_TRUE(e.finite);
      EXPECT_LT(e.max_abs, 1e-4);
      EXPECT_LT(e.alpha_max_abs, 1e-4);
    }
  }
}

// The eye pass covers only the pixels whose rays may meet the clip box (its projection's
// bounding rectangle, a pixel of margin); the frame is cleared to the background elsewhere.
// That must be the frame the eye pass over every pixel makes, bit for bit: a small box far off
// axis in perspective and in orthographic projection, float16 buffers, a background with
// alpha < 1, a camera inside the volume (the whole frame) and a transparent transfer function
// (no pixel). Each frame must also cover what it says it covers.
TEST_F(Acceleration, TheEyePassOverTheClipBoxProjectionMakesTheWholeFrame) {
  auto whole = render::Renderer::create(*context_, {.whole_frame_eye_pass = true});
  ASSERT_TRUE(whole) << whole.error().message;
  const formats::Volume cloud = builtin("cloud", 32);
  struct Case {
    const char* name;
    protocol::Projection projection;
    std::array<double, 3> position;
    double opacity;
    protocol::Precision precision;
    double least, most;  // the bounds on the eye window's share of the frame
  };
  using P = protocol::Projection;
  const Case cases[] = {
      {"far off axis",
       P::perspective,
       {5.0, 3.5, 7.0},
       0.4,
       protocol::Precision::float32,
       0.0,
       0.2},
      {"orthographic",
       P::orthographic,
       {1.4, 0.9, 2.2},
       0.4,
       protocol::Precision::float32,
       0.1,
       0.9},
      {"float16", P::perspective, {5.0, 3.5, 7.0}, 0.4, protocol::Precision::float16, 0.0, 0.2},
      {"camera inside",
       P::perspective,
       {0.05, 0.02, 0.1},
       0.4,
       protocol::Precision::float32,
       1.0,
       1.0},
      {"transparent",
       P::perspective,
       {1.4, 0.9, 2.2},
       0.0,
       protocol::Precision::float32,
       0.0,
       0.0}};
  for (const Case& c : cases) {
    protocol::Scene s = scene_of("cloud", 32);
    s.camera.projection = c.projection;
    s.camera.position = c.position;
    // Aimed away from the box's centre, so that the box lies off the frame's middle.
    s.camera.target = {0.6, 0.3, 0.0};
    if (c.projection == P::orthographic) s.camera.height = 3.0;
    s.image.width = 64;
    s.image.height = 40;
    s.image.background = {0.2, 0.3, 0.4, 0.7};
    s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 0.8, 0.6}, c.opacity, 0.0}};
    s.quality.slices = 48;
    s.quality.precision = c.precision;
    auto setup = scene::make_frame_setup(s, cloud);
    ASSERT_TRUE(setup) << setup.error().message;
    auto windowed = renderer_->render(*setup, cloud);
    auto full = (*whole)->render(*setup, cloud);
    ASSERT_TRUE(windowed && full) << c.name;
    std::printf("    %-14s eye window %.3f of the frame\n", c.name,
                windowed->stats.eye_window_fraction);
    EXPECT_GE(windowed->stats.eye_window_fraction, c.least) << c.name;
    EXPECT_LE(windowed->stats.eye_window_fraction, c.most) << c.name;
    EXPECT_EQ(full->stats.eye_window_fraction, 1.0) << c.name;
    ASSERT_EQ(windowed->frame.rgba.size(), full->frame.rgba.size());
    std::size_t differing = 0;
    for (std::size_t i = 0; i < full->frame.rgba.size(); ++i)
      differing += windowed->frame.rgba[i] != full->frame.rgba[i];
    EXPECT_EQ(differing, 0u) << c.name;
  }
}

// A transfer function with an opacity spike 0.04 wide in value on the cloud, whose values move
// by more than that between slices: the midpoint samples alias the spike into bands, the
// pre-integrated slabs integrate it. The reference steps 0.04 voxel (its own error against
// 0.02: printed). At 96 slices pre-integration must be at least 3x more accurate than the
// midpoint rule; at the default quality the automatic choice must pick it and meet the 1%
// target (to within the reference's own error), with a predicted error within 2x of the
// achieved one.
//
// The target is met: 7.8e-3 achieved for 8.0e-3 predicted at 501 slices (the reference's own
// error 5.8e-4). Before the estimate verified its choice at the chosen plan it extrapolated a
// second round 2.2x finer at the order its coarse previews showed (1.7), where the error falls
// at about 1.2: 1.2e-2 achieved for 8.0e-3 predicted at 470 slices.
TEST_F(Acceleration, PreintegrationResolvesNarrowFeatures) {
  const formats::Volume volume = builtin("cloud", 48);
  protocol::Scene s = narrow_feature_scene();
  const image::Frame ref = reference(s, volume, 0.04);
  const double ref_error = testing::compare(ref, reference(s, volume, 0.02)).relative_rmse;
  s.quality.slices = 96;
  renderer_->set_preintegration(Preintegration::off);
  auto midpoint = render(s, volume);
  renderer_->set_preintegration(Preintegration::on);
  auto integrated = render(s, volume);
  auto e_mid = testing::compare(midpoint.frame, ref);
  auto e_pre = testing::compare(integrated.frame, ref);
  std::printf("    reference's own error %.2e; 96 slices: midpoint %.2e, pre-integrated %.2e\n",
              ref_error, e_mid.relative_rmse, e_pre.relative_rmse);
  EXPECT_TRUE(e_pre.finite);
  EXPECT_LT(e_pre.relative_rmse * 3.0, e_mid.relative_rmse);

  s.quality.slices.reset();
  renderer_->set_preintegration(Preintegration::automatic);
  auto chosen = render(s, volume);
  auto e = testing::compare(chosen.frame, ref);
  std::printf("    default quality: %d slices, pre-integrated %d, predicted %.2e, achieved %.2e\n",
              chosen.stats.plan.slices, int(chosen.stats.preintegrated),
              chosen.stats.predicted_error, e.relative_rmse);
  EXPECT_TRUE(chosen.stats.preintegrated);
  EXPECT_LT(e.relative_rmse, 0.01 + ref_error);
  EXPECT_GT(chosen.stats.predicted_error, 0.5 * e.relative_rmse);
  EXPECT_LT(chosen.stats.predicted_error, 2.0 * e.relative_rmse);
}

// On a smooth ramp pre-integration must agree with the midpoint rule and the reference (both
// are second order there) and the automatic choice must leave it off.
TEST_F(Acceleration, PreintegrationMatchesOnSmoothTransferFunctions) {
  const formats::Volume volume = builtin("cloud", 40);
  protocol::Scene s = scene_of("cloud", 40);
  s.transfer_function.points = {{0.0, {1.0, 0.9, 0.8}, 0.0, 0.0},
                                {1.0, {0.9, 0.95, 1.0}, 0.2, 0.0}};
  const image::Frame ref = reference(s, volume, 0.5);
  EXPECT_FALSE(render(s, volume).stats.preintegrated);
  renderer_->set_preintegration(Preintegration::on);
  auto integrated = render(s, volume);
  auto e = testing::compare(integrated.frame, ref);
  std::printf("    pre-integrated smooth ramp: %.2e\n", e.relative_rmse);
  EXPECT_TRUE(integrated.stats.preintegrated);
  EXPECT_LT(e.relative_rmse, 0.01);
}

// Opaque entries (a = 1) stay opaque and finite through the pre-integration tables (capped
// optical depth), and opacity 0 leaves the background.
TEST_F(Acceleration, PreintegrationKeepsOpaqueAndEmptyFinite) {
  const formats::Volume volume = builtin("sphere", 32);
  protocol::Scene s = scene_of("sphere", 32);
  s.image.background = {0.2, 0.3, 0.4, 1.0};
  renderer_->set_preintegration(Preintegration::on);
  renderer_->set_space_skipping(SpaceSkipping::on);
  for (double a : {0.0, 1.0}) {
    s.transfer_function.points = {
        {0.0, {1, 1, 1}, 0.0, 0.0}, {0.5, {1, 1, 1}, a, 0.0}, {1.0, {1, 1, 1}, a, 0.0}};
    auto out = render(s, volume);
    const image::Frame ref = reference(s, volume, 0.25);
    auto e = testing::compare(out.frame, ref);
    std::printf("    opacity %.0f: rel_rmse %.2e alpha %.2e\n", a, e.relative_rmse,
                e.alpha_max_abs);
    EXPECT_TRUE(e.finite);
    for (float v : out.frame.rgba) ASSERT_TRUE(v >= 0.0f && v <= 1.0f + 1e-6f) << v;
    if (a == 0.0) {
      EXPECT_LT(e.max_abs, 1e-6);
    }
  }
}

// Automatic skipping: on for the hollow shell (at 128^3 most bricks in its box are empty), off for
// the constant box (every brick visible).
TEST_F(Acceleration, SkippingIsChosenWhereBricksAreEmpty) {
  EXPECT_TRUE(render(scene_of("shell", 128), builtin("shell", 128)).stats.space_skipping);
  EXPECT_FALSE(render(scene_of("box", 16), builtin("box", 16)).stats.space_skipping);
}

}  // namespace
}  // namespace penumbra
