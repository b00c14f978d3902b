// The error estimate on real frames (issue 15): it must not be fooled into 0 by a distant view
// nor reuse a distant view's estimate for a close-up, its prediction must track the error the
// frame achieves against the CPU reference, and an explicit plan must cost what it needs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

class Estimate : public testing::GpuSuite {
 protected:
  static protocol::Scene cloud_scene(protocol::Vec3 position, double fov) {
    protocol::Scene s;
    s.camera.position = position;
    s.camera.fov_y_deg = fov;
    s.light.direction = {-0.4, 0.8, 0.45};
    s.light.intensity = 2.0;
    s.light.ambient = 0.05;
    s.transfer_function.points = {{0.0, {1.0, 0.95, 0.9}, 0.0, 0.0},
                                  {1.0, {0.9, 0.95, 1.0}, 0.6, 0.0}};
    s.phase.model = protocol::PhaseModel::hg;
    s.phase.g = 0.5;
    s.image.width = s.image.height = 96;
    return s;
  }

  // An n^3 volume of one value.
  static formats::Volume constant_volume(int n, float value, const char* id) {
    formats::Volume v;
    v.dims = {n, n, n};
    v.spacing = {1, 1, 1};
    v.values.assign(v.voxel_count(), value);
    v.id = id;
    formats::update_range(v);
    return v;
  }

  static render::RenderOutput gpu(const scene::FrameSetup& setup, const formats::Volume& volume) {
    auto out = renderer_->render(setup, volume);
    EXPECT_TRUE(out) << out.error().message;
    return out ? std::move(*out) : render::RenderOutput{};
  }
};

// A distant view (the cloud 12 pixels across) and then a close-up in the same direction: each
// meets the 1% target against the reference, each predicts an error within 3x of the one it
// achieves and never 0, and the close-up is estimated anew (its own plan), not from the cache.
TEST_F(Estimate, DistantThenCloseUpInTheSameDirection) {
  auto volume = formats::make_builtin("cloud", 48);
  ASSERT_TRUE(volume);
  const glm::dvec3 direction = glm::normalize(glm::dvec3(1.6, 1.0, 2.4));
  double distant_ms = -1.0;
  for (double distance : {40.0, 2.2}) {
    const glm::dvec3 p = direction * distance;
    protocol::Scene s = cloud_scene({p.x, p.y, p.z}, 30.0);
    auto setup = scene::make_frame_setup(s, *volume);
    ASSERT_TRUE(setup) << setup.error().message;
    const render::RenderOutput out = gpu(*setup, *volume);
    const image::Frame truth = reference::render(*setup, *volume, {.step_voxels = 0.5});
    const auto e = testing::compare(out.frame, truth);
    const auto& st = out.stats;
    std::printf(
        "    distance %5.1f: achieved %.3e predicted %.3e (ratio %.2f) slices %d light %d "
        "estimate %.0f ms\n",
        distance, e.relative_rmse, st.predicted_error, st.predicted_error / e.relative_rmse,
        st.plan.slices, st.plan.light_resolution, st.estimate_ms);
    EXPECT_LT(e.relative_rmse, 0.01) << "distance " << distance;
    EXPECT_TRUE(st.error_estimated);
    EXPECT_GT(st.predicted_error, 0.0) << "distance " << distance;
    EXPECT_LT(st.predicted_error, 3.0 * e.relative_rmse + 1e-5) << "distance " << distance;
    EXPECT_GT(st.predicted_error, e.relative_rmse / 3.0) << "distance " << distance;
    if (distance < 10.0)
      EXPECT_GT(st.estimate_ms, 0.0) << "the close-up reused an estimate";
    else
      distant_ms = st.estimate_ms;
  }
  EXPECT_GT(distant_ms, 0.0);
}

// A full volume's first frame planned on its low-resolution copy while the volume is read
// (Renderer::plan_on_copy, issue 17): the copy's previews at the full volume's spacings, then
// the frame verifies that plan on its own previews. The frame meets the 1% target against the
// reference, predicts within 2x of what it achieves, says which part of the estimate the copy
// made, and is cached as any estimate (the next frame estimates nothing). The same volume
// under another id, estimated cold, reaches the target too; both are printed.
TEST_F(Estimate, PlannedOnTheCopyThenVerifiedOnTheVolume) {
  auto made = formats::make_builtin("cloud", 64);
  ASSERT_TRUE(made);
  formats::Volume full = std::move(*made);
  full.id = "test:estimate:copy-full";
  auto averaged = formats::box_average(full, {2, 2, 2});
  ASSERT_TRUE(averaged) << averaged.error().message;
  formats::Volume copy = std::move(*averaged);
  copy.id = "test:estimate:copy";
  formats::Volume cold = full;
  cold.id = "test:estimate:copy-cold";
  const glm::dvec3 p = glm::normalize(glm::dvec3(1.4, 0.9, 2.2)) * 2.4;
  protocol::Scene s = cloud_scene({p.x, p.y, p.z}, 35.0);
  s.image.width = s.image.height = 112;
  const scene::FullVolume stands_for{full.dims, full.range};
  auto copy_setup = scene::make_frame_setup(s, copy, nullptr, nullptr, &stands_for);
  ASSERT_TRUE(copy_setup) << copy_setup.error().message;
  auto planned = renderer_->plan_on_copy(*copy_setup, copy, full.id, full.dims);
  ASSERT_TRUE(planned) << planned.error().message;
  EXPECT_GT(planned->estimate_ms, 0.0);

  auto setup = scene::make_frame_setup(s, full);
  ASSERT_TRUE(setup) << setup.error().message;
  const image::Frame truth = reference::render(*setup, full, {.step_voxels = 0.5});
  const render::RenderOutput out = gpu(*setup, full);
  const auto e = testing::compare(out.frame, truth);
  const auto& st = out.stats;
  auto cold_setup = scene::make_frame_setup(s, cold);
  ASSERT_TRUE(cold_setup);
  const render::RenderOutput cold_out = gpu(*cold_setup, cold);
  const auto cold_e = testing::compare(cold_out.frame, truth);
  std::printf(
      "    from the copy: achieved %.3e predicted %.3e slices %d light %d, estimate %.0f ms on "
      "the copy + %.0f ms verified\n"
      "    cold:          achieved %.3e predicted %.3e slices %d light %d, estimate %.0f ms\n",
      e.relative_rmse, st.predicted_error, st.plan.slices, st.plan.light_resolution,
      st.estimate_copy_ms, st.estimate_ms, cold_e.relative_rmse, cold_out.stats.predicted_error,
      cold_out.stats.plan.slices, cold_out.stats.plan.light_resolution, cold_out.stats.estimate_ms);
  EXPECT_DOUBLE_EQ(st.estimate_copy_ms, planned->estimate_ms);
  EXPECT_GT(st.estimate_ms, 0.0);  // the verification on the volume's own previews
  EXPECT_TRUE(st.error_estimated);
  EXPECT_LT(e.relative_rmse, 0.01);
  EXPECT_LT(st.predicted_error, 2.0 * e.relative_rmse);
  EXPECT_GT(st.predicted_error, e.relative_rmse / 2.0);
  EXPECT_LT(cold_e.relative_rmse, 0.01);
  EXPECT_EQ(cold_out.stats.estimate_copy_ms, 0.0);

  // Cached: the next frame of the scene estimates nothing, on the copy or the volume.
  const render::RenderOutput again = gpu(*setup, full);
  EXPECT_EQ(again.stats.estimate_ms, 0.0);
  EXPECT_EQ(again.stats.estimate_copy_ms, 0.0);
  EXPECT_EQ(again.stats.plan.slices, st.plan.slices);
  // A plan on the copy for a frame already estimated costs nothing.
  auto replanned = renderer_->plan_on_copy(*copy_setup, copy, full.id, full.dims);
  ASSERT_TRUE(replanned);
  EXPECT_EQ(replanned->estimate_ms, 0.0);
}

// quality.slices 1024 on a 65x65 frame of a 32^3 box: the light buffer follows what the volume
// and the frame resolve, not the slice count, so the frame takes one chunk; its previews would
// cost more than a quarter of it, so it is not estimated and says so. Still exact against the
// closed form of a constant box lit from behind the viewer ((1 - e^-2tau) / 2, tau = 4).
TEST_F(Estimate, ExplicitPlansCostWhatTheyNeed) {
  const formats::Volume v = constant_volume(32, 1.0f, "estimate-explicit");
  protocol::Scene s;
  s.camera.projection = protocol::Projection::orthographic;
  s.camera.position = {0, 0, 3};
  s.camera.height = 0.9;
  s.light.direction = {0, 0, 1};
  s.phase.model = protocol::PhaseModel::isotropic;
  const double tau = 4.0;
  s.transfer_function.points = {{0.0, {1, 1, 1}, -std::expm1(-tau / 32.0), 0.0},
                                {1.0, {1, 1, 1}, -std::expm1(-tau / 32.0), 0.0}};
  s.image.width = s.image.height = 65;
  s.quality.slices = 1024;
  auto setup = scene::make_frame_setup(s, v);
  ASSERT_TRUE(setup);
  const render::RenderOutput out = gpu(*setup, v);
  const auto& st = out.stats;
  std::printf("    slices %d light %d chunks %d estimated %d render %.0f ms\n", st.plan.slices,
              st.plan.light_resolution, st.plan.chunks, int(st.error_estimated), st.render_ms);
  EXPECT_EQ(st.plan.slices, 1024);
  EXPECT_LE(st.plan.light_resolution, 128);
  EXPECT_EQ(st.plan.chunks, 1);
  EXPECT_FALSE(st.error_estimated);
  EXPECT_TRUE(std::isnan(st.predicted_error));
  EXPECT_EQ(st.estimate_ms, 0.0);
  const double expected = 0.5 * (1.0 - std::exp(-2.0 * tau));
  double worst = 0.0;
  for (int i = 0; i < out.frame.width * out.frame.height; ++i)
    worst = std::max(worst, std::abs(out.frame.rgba[4 * i] / expected - 1.0));
  EXPECT_LT(worst, 1e-3);
}

// White noise, one value per voxel up to the box's faces (x fastest), from a fixed seed: a
// medium that changes from voxel to voxel where the light enters it.
formats::Volume noise_volume(int n) {
  formats::Volume v;
  v.dims = {n, n, n};
  v.spacing = {1.0, 1.0, 1.0};
  v.values.resize(v.voxel_count());
  std::uint32_t state = 12345u;
  for (float& x : v.values) {
    state = state * 1664525u + 1013904223u;
    x = float(state >> 8) / float(1u << 24);
  }
  v.id = "test:estimate:noise";
  formats::update_range(v);
  return v;
}

// Light events (eye_pass.comp) are left out where the medium at the faces the light enters
// is too thin for them to matter, and kept where it changes there. The cloud fades out before
// its box: left out, the frame is the events' frame to a small share of the target at the same
// plan, and meets the target against the reference. Voxel noise up to the box's faces, lit
// obliquely: kept, and the frame meets the target too.
TEST_F(Estimate, LightEventsOnlyWhereTheLitFacesNeedThem) {
  auto cloud = formats::make_builtin("cloud", 48);
  ASSERT_TRUE(cloud);
  const formats::Volume noise = noise_volume(24);
  const glm::dvec3 direction = glm::normalize(glm::dvec3(1.6, 1.0, 2.4));
  const formats::Volume& cloud_volume = *cloud;
  for (const formats::Volume* volume : {&cloud_volume, &noise}) {
    const bool is_cloud = volume == &cloud_volume;
    const glm::dvec3 p = direction * 2.6;
    protocol::Scene s = cloud_scene({p.x, p.y, p.z}, 40.0);
    if (!is_cloud) {
      s.transfer_function.points = {{0.0, {1.0, 0.95, 0.9}, 0.0, 0.0},
                                    {1.0, {0.9, 0.95, 1.0}, 0.9, 0.0}};
      s.light.direction = {-0.8, 0.5, -0.3};
    }
    s.quality.max_error = 0.01;
    const scene::FrameSetup setup = setup_of(s, *volume);
    const render::RenderOutput out = gpu(setup, *volume);
    const auto& st = out.stats;
    const image::Frame truth = reference::render(setup, *volume, {.step_voxels = 0.25});
    const double achieved = testing::compare(out.frame, truth).relative_rmse;
    // The same plan with the events kept and left out.
    scene::FrameSetup same = setup;
    same.quality.slices = st.plan.slices;
    same.quality.light_resolution = st.plan.light_resolution;
    renderer_->set_light_events(render::LightEvents::on);
    const render::RenderOutput with = gpu(same, *volume);
    renderer_->set_light_events(render::LightEvents::off);
    const render::RenderOutput without = gpu(same, *volume);
    renderer_->set_light_events(render::LightEvents::automatic);
    EXPECT_TRUE(with.stats.light_events);
    EXPECT_FALSE(without.stats.light_events);
    const double d = testing::compare(without.frame, with.frame).relative_rmse;
    std::printf(
        "    %s: light events %s, slices %d light %d, achieved %.3e predicted %.3e; "
        "without the events against with them at that plan %.2e\n",
        is_cloud ? "cloud" : "noise", st.light_events ? "on" : "off", st.plan.slices,
        st.plan.light_resolution, achieved, st.predicted_error, d);
    EXPECT_LT(achieved, 0.01);
    EXPECT_LT(st.predicted_error, 2.0 * achieved + 1e-5);
    EXPECT_GT(st.predicted_error, achieved / 2.0);
    if (is_cloud) {
      EXPECT_FALSE(st.light_events) << "the cloud fades out before its box";
      EXPECT_LT(d, 0.25 * s.quality.max_error);
    } else {
      EXPECT_TRUE(st.light_events) << "the noise changes at the faces the light enters";
      EXPECT_GT(d, 0.1 * s.quality.max_error);
    }
  }
}

// Thin light (ThinLight: each piece lit at its slab's middle plane, the midpoint rule) is
// taken where the whole medium is thin: the cloud under the demo's transfer function (opacity
// 0.15 per unit distance) meets the 1% target with it against the reference and predicts its
// error within 2x; voxel noise of opacity 0.9 up to its box's faces, lit obliquely, and a box
// of opacity 1 (whose Lommel-Seeliger limit needs the integral) keep the slab integral, which
// at their plans is well over 1.5x closer to the reference than thin light would be.
TEST_F(Estimate, ThinLightOnlyWhereTheWholeMediumIsThin) {
  auto cloud = formats::make_builtin("cloud", 48);
  ASSERT_TRUE(cloud);
  const formats::Volume noise = noise_volume(24);
  const formats::Volume box = constant_volume(16, 1.0f, "estimate-opaque-box");
  const glm::dvec3 p = glm::normalize(glm::dvec3(1.6, 1.0, 2.4)) * 2.6;
  struct Case {
    const char* name;
    const formats::Volume* volume;
    double opacity;
    bool thin;
  };
  for (const Case& c : {Case{"cloud", &*cloud, 0.15, true}, Case{"noise", &noise, 0.9, false},
                        Case{"opaque box", &box, 1.0, false}}) {
    protocol::Scene s = cloud_scene({p.x, p.y, p.z}, 40.0);
    s.transfer_function.points = {{0.0, {1.0, 0.95, 0.9}, 0.0, 0.0},
                                  {1.0, {0.9, 0.95, 1.0}, c.opacity, 0.0}};
    if (c.volume != &*cloud) s.light.direction = {-0.8, 0.5, -0.3};
    s.quality.max_error = 0.01;
    const scene::FrameSetup setup = setup_of(s, *c.volume);
    const render::RenderOutput out = gpu(setup, *c.volume);
    const auto& st = out.stats;
    const image::Frame truth = reference::render(setup, *c.volume, {.step_voxels = 0.25});
    const double achieved = testing::compare(out.frame, truth).relative_rmse;
    // The same plan with the slab integral (thin off) and thin (on).
    scene::FrameSetup same = setup;
    same.quality.slices = st.plan.slices;
    same.quality.light_resolution = st.plan.light_resolution;
    renderer_->set_thin_light(render::ThinLight::on);
    const render::RenderOutput thin = gpu(same, *c.volume);
    renderer_->set_thin_light(render::ThinLight::off);
    const render::RenderOutput integral = gpu(same, *c.volume);
    renderer_->set_thin_light(render::ThinLight::automatic);
    EXPECT_TRUE(thin.stats.thin_light);
    EXPECT_FALSE(integral.stats.thin_light);
    const double d = testing::compare(thin.frame, integral.frame).relative_rmse;
    const double thin_error = testing::compare(thin.frame, truth).relative_rmse;
    const double integral_error = testing::compare(integral.frame, truth).relative_rmse;
    std::printf(
        "    %s: thin light %s, slices %d light %d, achieved %.3e predicted %.3e; at that plan "
        "thin %.3e and the integral %.3e from the reference, %.2e apart\n",
        c.name, st.thin_light ? "on" : "off", st.plan.slices, st.plan.light_resolution, achieved,
        st.predicted_error, thin_error, integral_error, d);
    EXPECT_EQ(st.thin_light, c.thin) << c.name;
    if (st.thin_light) {
      EXPECT_FALSE(st.light_events);
    }
    EXPECT_LT(achieved, 0.01) << c.name;
    EXPECT_LT(st.predicted_error, 2.0 * achieved + 1e-5) << c.name;
    EXPECT_GT(st.predicted_error, achieved / 2.0) << c.name;
    if (!c.thin) {
      EXPECT_GT(thin_error, 1.5 * integral_error) << c.name << ": the integral is the better one";
    }
  }
}

// Light events left out (LightEvents::off, as the estimate may choose where they do not
// matter) in opaque media up to the faces the light enters: a piece may then straddle the point
// where the light's way in changes, and each of its ends takes its own (eye_pass.comp), so the
// light's depth is never negative. The plane's formula at an end lit through a face gave a
// negative depth in opaque media and an infinite transmittance (the MRI under a bone preset
// rendered inf in the bench).
TEST_F(Estimate, WithoutLightEventsOpaqueFacesStayFinite) {
  const formats::Volume noise = noise_volume(24);
  for (double opacity : {1.0, 0.999}) {
    protocol::Scene s = cloud_scene({1.6, 1.0, 2.4}, 40.0);
    s.light.direction = {-0.8, 0.5, -0.3};
    s.transfer_function.points = {{0.0, {1.0, 1.0, 1.0}, 0.0, 0.0},
                                  {0.5, {1.0, 1.0, 1.0}, 0.02, 0.0},
                                  {0.55, {0.95, 0.9, 0.8}, opacity, 0.0},
                                  {1.0, {0.95, 0.9, 0.8}, opacity, 0.0}};
    s.quality.slices = 24;
    const scene::FrameSetup setup = setup_of(s, noise);
    renderer_->set_light_events(render::LightEvents::off);
    const render::RenderOutput without = gpu(setup, noise);
    renderer_->set_light_events(render::LightEvents::on);
    const render::RenderOutput with = gpu(setup, noise);
    renderer_->set_light_events(render::LightEvents::automatic);
    EXPECT_FALSE(without.stats.light_events);
    EXPECT_TRUE(with.stats.light_events);
    int bad = 0;
    for (float v : without.frame.rgba) bad += std::isfinite(v) && v >= 0.0f && v <= 1.0f ? 0 : 1;
    const double d = testing::compare(without.frame, with.frame).relative_rmse;
    std::printf("    opacity %g: %d values outside [0, 1]; without events against with %.3e\n",
                opacity, bad, d);
    EXPECT_EQ(bad, 0) << "opacity " << opacity;
    EXPECT_GT(d, 0.0) << "the events changed nothing: not the case this test is for";
    EXPECT_LT(d, 0.5) << "opacity " << opacity;  // 0.32 and 0.25 at 24 slices: they matter here
  }
}

}  // namespace
}  // namespace penumbra
