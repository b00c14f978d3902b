// Hard surfaces inside the volume (issue 15): a CT bone preset in miniature, the builtin sphere
// with opacity 1 above its edge. The light reaches the surface through empty space, so what
// the slicer must get right is where the surface lies inside a slab and how the light is
// attenuated below it; sampled at the slice planes that gave "wood grain" rings, 640 slices and
// 9.5% error. The ground truth is the CPU reference, whose steps shrink to 0.25 nepers at its
// default step, Simpson's rule in each (it converges to the closed forms of
// tests/gpu/test_closed_forms on opaque media, and to Lommel-Seeliger below a graded plane
// skin: tests/unit/test_reference); the sphere's own closed form (Lommel-Seeliger, mu0 / (mu0 + mu) at every lit point) checks it in turn.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/formats/volume.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"
#include "shared_math.h"

namespace penumbra {
namespace {

namespace sm = shared::f64;

class DenseMedia : public testing::GpuSuite {
 protected:
  // The sphere of radius 0.4, value 1 inside falling to 0 across one voxel: opaque above
  // `edge` (a ramp of 0.1 in value below it), faint below.
  static protocol::Scene bone_scene(double edge_opacity) {
    protocol::Scene s;
    s.camera.position = {1.3, 0.8, 1.9};
    s.light.direction = {0.55, 0.75, 0.35};
    s.light.intensity = 1.0;
    s.light.ambient = 0.0;
    s.phase.model = protocol::PhaseModel::isotropic;
    s.transfer_function.points = {{0.0, {1.0, 1.0, 1.0}, 0.0, 0.0},
                                  {0.45, {1.0, 1.0, 1.0}, 0.0, 0.0},
                                  {0.55, {0.95, 0.9, 0.8}, edge_opacity, 0.0},
                                  {1.0, {0.95, 0.9, 0.8}, edge_opacity, 0.0}};
    s.image.width = s.image.height = 80;
    return s;
  }

  // A frame of the opaque sphere against its closed form (Lommel-Seeliger, 0.95 mu0 / (mu0 +
  // mu) at every lit point) on the pixels well inside the silhouette and away from the
  // terminator (the surface sits at r ~ 0.4 - 0.05 voxels, its normal radial): RMS and worst
  // relative deviation, and the pixels checked.
  struct LawFit {
    double rms = 0.0, worst = 0.0;
    int checked = 0;
  };
  // The camera ray of pixel (x, y) of a frame of the setup's size (perspective).
  static void pixel_ray(const scene::FrameSetup& setup, int x, int y, glm::dvec3& o,
                        glm::dvec3& d) {
    const auto& c = setup.camera;
    sm::pen_camera_ray(sm::PEN_PERSPECTIVE, c.position, c.forward, c.right, c.up, c.scale,
                       c.aspect, sm::pen_pixel_ndc(x, y, setup.image.width, setup.image.height),
                       o, d);
  }

  static LawFit lommel_seeliger_fit(const image::Frame& frame, const scene::FrameSetup& setup) {
    LawFit fit;
    double sum_sq = 0.0;
    for (int y = 0; y < frame.height; ++y)
      for (int x = 0; x < frame.width; ++x) {
        glm::dvec3 o, d;
        pixel_ray(setup, x, y, o, d);
        const double r = 0.4 - 0.05 / 64.0;
        const double b = glm::dot(o, d), disc = b * b - (glm::dot(o, o) - r * r);
        if (disc <= 0.0) continue;
        const glm::dvec3 n = glm::normalize(o + (-b - std::sqrt(disc)) * d);
        const double mu = -glm::dot(n, d), mu0 = glm::dot(n, setup.light.direction);
        if (mu < 0.3 || mu0 < 0.1) continue;  // near the silhouette or the terminator
        const double expected = 0.95 * mu0 / (mu0 + mu);
        const double rel = frame.pixel(x, y)[0] / expected - 1.0;
        fit.worst = std::max(fit.worst, std::abs(rel));
        sum_sq += rel * rel;
        ++fit.checked;
      }
    fit.rms = std::sqrt(sum_sq / std::max(fit.checked, 1));
    return fit;
  }

  // The sphere's frame at this opacity on the GPU and from the reference, and their error.
  struct Measured {
    scene::FrameSetup setup;
    render::RenderOutput out;
    image::Frame truth;
    testing::FrameError e;
  };
  static Measured measure(const formats::Volume& volume, double opacity) {
    Measured m;
    m.setup = setup_of(bone_scene(opacity), volume);
    auto out = renderer_->render(m.setup, volume);
    EXPECT_TRUE(out) << out.error().message;
    if (out) m.out = std::move(*out);
    m.truth = reference::render(m.setup, volume, {.step_voxels = 0.25});
    m.e = testing::compare(m.out.frame, m.truth);
    return m;
  }
};

// The sphere at the default target (max_error 0.01), thin (opacity 0.05 above the edge) and
// opaque: within 1% of the reference, the opaque one at no more slices than the thin one gets,
// and predictions within 3x of the achieved error.
//
// OPEN (issue 15, the dense-scene rows): the opaque sphere is at 5.5% of the reference with
// the skin model (5.7% before its pieces were sampled at five points; 73% before the skin
// model), at the automatic plan's 640-slice cap, its error not estimated (the test below).
// The GPU frame is as close to the sphere's Lommel-Seeliger law as the reference is (8% RMS
// each) but they differ from it differently: the normal from the
// gradient of the trilinear field against the reference's faceted skin, the reference's own
// steps at the edge, and the light at the surface from the least of four light-buffer texels.
// Run with --gtest_also_run_disabled_tests to see the figures.
TEST_F(DenseMedia, DISABLED_OpaqueSphereHasNoSliceRings) {
  auto volume = formats::make_builtin("sphere", 64);
  ASSERT_TRUE(volume);
  int thin_slices = 0;
  for (double opacity : {0.05, 1.0}) {
    const Measured m = measure(*volume, opacity);
    const auto& [setup_value, out_value, truth, e] = m;
    const auto* setup = &setup_value;
    const auto* out = &out_value;
    const auto& st = out->stats;
    std::printf(
        "    opacity %.2f: rel_rmse %.3e max_abs %.3e predicted %.3e slices %d light %d "
        "preintegrated %d render %.0f ms\n",
        opacity, e.relative_rmse, e.max_abs, st.predicted_error, st.plan.slices,
        st.plan.light_resolution, int(st.preintegrated), st.render_ms);
    EXPECT_LT(e.relative_rmse, 0.01) << "opacity " << opacity;
    EXPECT_LT(e.alpha_max_abs, 0.02) << "opacity " << opacity;
    if (st.error_estimated) {
      EXPECT_GT(st.predicted_error, e.relative_rmse / 3.0) << "opacity " << opacity;
      EXPECT_LT(st.predicted_error, 3.0 * e.relative_rmse + 1e-5) << "opacity " << opacity;
    }
    if (opacity < 1.0)
      thin_slices = st.plan.slices;
    else
      EXPECT_LE(st.plan.slices, thin_slices);

    if (opacity == 1.0) {
      const LawFit fit = lommel_seeliger_fit(truth, *setup);
      std::printf(
          "    reference vs the sphere's Lommel-Seeliger law: rms %.3e worst %.3e over %d px\n",
          fit.rms, fit.worst, fit.checked);
      EXPECT_GT(fit.checked, 1000);
      // The trilinear sphere's skin is faceted at the voxel scale (its value is clamped half a
      // voxel either side of the surface), so its normals, and mu0 / (mu0 + mu), scatter.
      EXPECT_LT(fit.rms, 0.08);
    }
  }
}

// The opaque sphere's skin (SPEC_SURFACES, eye_pass.comp): located inside its pieces and lit
// through it, the frame follows the closed form as closely as the reference does (7.8% RMS
// against the reference's 6.7%: the trilinear sphere's faceted normals) at 128 slices, 11.5%
// from the reference, where sampling at the planes gave black rings (62% from the reference;
// 30% at the 640-slice cap). Its error is reported as not
// estimated: the skin model's does not shrink with the slices the estimate varies.
TEST_F(DenseMedia, OpaqueSphereIsLitThroughItsSkin) {
  auto volume = formats::make_builtin("sphere", 64);
  ASSERT_TRUE(volume);
  protocol::Scene s = bone_scene(1.0);
  s.quality.slices = 128;
  const scene::FrameSetup setup = setup_of(s, *volume);
  auto out = renderer_->render(setup, *volume);
  ASSERT_TRUE(out) << out.error().message;
  const image::Frame truth = reference::render(setup, *volume, {.step_voxels = 0.25});
  const auto e = testing::compare(out->frame, truth);
  const LawFit gpu = lommel_seeliger_fit(out->frame, setup);
  const LawFit ref = lommel_seeliger_fit(truth, setup);
  std::printf(
      "    128 slices: rel_rmse %.3e vs the reference; vs Lommel-Seeliger rms %.3e (reference "
      "%.3e) worst %.3e over %d px; alpha max_abs %.3e; surfaces %d\n",
      e.relative_rmse, gpu.rms, ref.rms, gpu.worst, gpu.checked, e.alpha_max_abs,
      int(out->stats.surfaces));
  EXPECT_TRUE(out->stats.surfaces);
  EXPECT_GT(gpu.checked, 1000);
  EXPECT_LT(gpu.rms, 1.25 * ref.rms);
  EXPECT_LT(e.relative_rmse, 0.2);
  // (Alpha differs by up to 0.17 on the silhouette, where grazing chords cross the skin over
  // less than a piece and the surface's place along them decides their coverage.)

  s.quality.slices.reset();  // the automatic plan: its error is not a number it can bound
  auto automatic = renderer_->render(setup_of(s, *volume), *volume);
  ASSERT_TRUE(automatic) << automatic.error().message;
  EXPECT_FALSE(automatic->stats.error_estimated);
}

// The thin sphere (opacity 0.05 above a hard transfer-function edge: pre-integrated) within 1% of
// the reference at the default target, predicted within 3x.
TEST_F(DenseMedia, SphereBehindAHardTransferFunctionEdge) {
  auto volume = formats::make_builtin("sphere", 64);
  ASSERT_TRUE(volume);
  const Measured m = measure(*volume, 0.05);
  const auto& e = m.e;
  const auto& st = m.out.stats;
  std::printf("    rel_rmse %.3e predicted %.3e slices %d light %d preintegrated %d\n",
              e.relative_rmse, st.predicted_error, st.plan.slices, st.plan.light_resolution,
              int(st.preintegrated));
  EXPECT_LT(e.relative_rmse, 0.01);
  EXPECT_GT(st.predicted_error, e.relative_rmse / 3.0);
  EXPECT_LT(st.predicted_error, 3.0 * e.relative_rmse + 1e-5);
}

// A body that reaches the box's top face (the MRI's bone under its bone preset touches its
// top slice): a vertical skin, value rising with x, opaque above x = 8.5 voxels and denser
// than a neper per voxel across the half voxel in front of it, up to the face. An eye ray that
// enters the face inside that dense band starts its first piece already dense, then turns
// opaque: the light at the surface has crossed the band's thin top, not the body (mu0 is the
// skin's, through its normal -x). Taken as one medium the piece lit its body through the face
// at the body's own extinction, so those pixels showed the ambient term alone (the MRI's
// black speckle along its top face, 40% off). Ground truth: the reference (its steps shrink to
// a thirtieth of a neper there). At the automatic plan (max_error 0.01): the band 1.6% from it
// (worst pixel 6.9%) and the frame 1.2%, at 62 slices and light 451; before, the band was 10%
// (worst 56%) and the frame 4.3%, at the 640-slice cap.
TEST_F(DenseMedia, ASkinCutByTheBoxFaceIsLitThroughIt) {
  formats::Volume v;
  v.dims = {16, 16, 16};
  v.values.resize(v.voxel_count());
  for (int z = 0; z < 16; ++z)
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) v.values[std::size_t(x + 16 * (y + 16 * z))] = float(x);
  v.id = "dense-face-cut-skin";
  formats::update_range(v);
  protocol::Scene s;
  s.camera.position = {-1.1, 0.25, 1.7};
  s.camera.target = {0.05, 0.0, 0.35};
  s.camera.fov_y_deg = 20.0;
  s.light.direction = {-0.6, 0.2, 0.77};
  s.light.intensity = 1.0;
  s.light.ambient = 0.05;
  s.phase.model = protocol::PhaseModel::isotropic;
  s.transfer_function.points = {{7.0, {0.9, 0.8, 0.7}, 0.0, 0.0},
                                {8.5, {0.9, 0.8, 0.7}, 1.0, 0.0},
                                {15.0, {0.9, 0.8, 0.7}, 1.0, 0.0}};
  s.image.width = s.image.height = 64;
  s.image.background = {0.0, 0.0, 0.0, 0.0};
  const scene::FrameSetup setup = setup_of(s, v);
  render::FrameStats stats;
  const image::Frame frame = gpu(setup, v, &stats);
  ASSERT_EQ(frame.width, 64);
  EXPECT_TRUE(stats.surfaces);
  const image::Frame truth = reference::render(setup, v, {.step_voxels = 0.125});
  // The band: pixels whose ray enters the top face where the medium is dense (x from 7.95
  // voxels, -ln(1 - a) = 1 per opacity unit of a voxel) but not yet opaque (8.5).
  double band_sq = 0.0, band_ref_sq = 0.0, worst = 0.0;
  int band = 0;
  for (int py = 0; py < frame.height; ++py)
    for (int px = 0; px < frame.width; ++px) {
      glm::dvec3 o, d;
      pixel_ray(setup, px, py, o, d);
      const glm::dvec2 span = sm::pen_ray_box(o, d, setup.box_half);
      if (!(span.x < span.y)) continue;
      const glm::dvec3 entry = o + span.x * d;
      const double vx = (entry.x + 0.5) * 16.0 - 0.5;  // the value there
      if (std::abs(entry.z - 0.5) > 1e-9 || std::abs(entry.y) > 0.45 || vx < 8.0 || vx > 8.45)
        continue;
      const double g = frame.pixel(px, py)[0], r = truth.pixel(px, py)[0];
      band_sq += (g - r) * (g - r);
      band_ref_sq += r * r;
      worst = std::max(worst, std::abs(g / r - 1.0));
      ++band;
    }
  const auto e = testing::compare(frame, truth);
  const double band_rel = std::sqrt(band_sq / std::max(band_ref_sq, 1e-30));
  std::printf(
      "    %d band pixels: rel RMSE %.3e worst %.3e; frame rel RMSE %.3e at %d slices, light %d\n",
      band, band_rel, worst, e.relative_rmse, stats.plan.slices, stats.plan.light_resolution);
  EXPECT_GT(band, 20);
  EXPECT_LT(band_rel, 0.04);
  EXPECT_LT(e.relative_rmse, 0.025);
}

}  // namespace
}  // namespace penumbra
