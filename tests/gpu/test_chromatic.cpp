// Chromatic attenuation (issue 16; Kniss et al. 2003): a medium whose extinction differs per
// colour channel (transfer_function.extinction_color, phase.mie.extinction "spectral"), on the
// slicer and the CPU reference against the closed form of a constant box per channel: light
// through the medium takes its colour, so do its shadows, and a grey medium renders bit for bit
// as before.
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

namespace penumbra {
namespace {

constexpr int kSide = 32;
const glm::dvec3 kRelative(1.0, 2.0, 4.0);  // the extinction per channel

formats::Volume constant_box() { return testing::constant_box(kSide, "chromatic-box"); }

// The transfer-function opacity whose extinction is `sigma` nepers per world unit (the
// default opacity_unit_distance, one voxel).
double opacity_for(double sigma) { return -std::expm1(-sigma / kSide); }

// A constant box seen face on along -z, orthographic (testing::constant_scene).
protocol::Scene box_scene(double sigma, glm::dvec3 relative) {
  protocol::Scene s = testing::constant_scene(opacity_for(sigma));
  s.camera.projection = protocol::Projection::orthographic;
  s.camera.position = {0.0, 0.0, 3.0};
  s.camera.height = 1.1;
  s.transfer_function.extinction_color = protocol::Vec3{relative.x, relative.y, relative.z};
  return s;
}

testing::ClipRegion whole_box() { return {glm::dvec3(-0.5), glm::dvec3(0.5), {}}; }

class Chromatic : public testing::GpuSuite {
 protected:
};

// No light, a white background: each pixel is the medium's transmittance per channel,
// exp(-tau (1, 2, 4)), tau the ray's optical depth; one world unit of 1 neper here, so the
// box's middle transmits (e^-1, e^-2, e^-4) on the slicer and the reference alike.
TEST_F(Chromatic, EachChannelTransmitsItsOwnOpticalDepth) {
  const formats::Volume v = constant_box();
  protocol::Scene s = box_scene(1.0, kRelative);
  s.light.intensity = 0.0;
  s.image.background = {1.0, 1.0, 1.0, 1.0};
  const scene::FrameSetup f = setup_of(s, v);
  EXPECT_TRUE(f.tf.chromatic());
  EXPECT_EQ(f.tf.extinction, glm::dvec3(0.25, 0.5, 1.0));
  const image::Frame truth =
      testing::closed_form_chromatic_frame(f, kRelative, whole_box(), whole_box());
  render::FrameStats stats;
  const image::Frame frame = gpu(f, v, &stats);
  EXPECT_TRUE(stats.chromatic);
  EXPECT_LT(report("gpu transmittance", frame, truth, &stats).max_abs, 2e-5);
  const image::Frame ref = reference::render(f, v);
  EXPECT_LT(report("reference transmittance", ref, truth).max_abs, 1e-9);
  for (const image::Frame* test : {&frame, &ref}) {
    const float* middle = test->pixel(kSide / 2 + 8, kSide / 2 + 8);  // 48 x 48: inside
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(middle[c], std::exp(-kRelative[c]), 2e-5) << "channel " << c;
    EXPECT_NEAR(middle[3], 1.0, 1e-6);  // over an opaque background
  }
  // Over a transparent background alpha is 1 - T_eye of the channels' mean.
  s.image.background = {0.0, 0.0, 0.0, 0.0};
  const image::Frame over_nothing = gpu(setup_of(s, v), v);
  EXPECT_NEAR(over_nothing.pixel(24, 24)[3],
              1.0 - (std::exp(-1.0) + std::exp(-2.0) + std::exp(-4.0)) / 3.0, 2e-5);
}

// Lit from the side, a thin and a dense box: the light reaching each point has crossed the
// medium at each channel's extinction, so the shadowed side turns red; the slicer within its
// bound of the closed form per channel (twice its own prediction), the reference within 2e-3.
TEST_F(Chromatic, ShadowsTakeTheMediumsColour) {
  const formats::Volume v = constant_box();
  for (double sigma : {1.6, 11.0}) {
    protocol::Scene s = box_scene(sigma, kRelative);
    s.light.direction = {0.8, 0.1, 0.59};
    const scene::FrameSetup f = setup_of(s, v);
    const image::Frame truth =
        testing::closed_form_chromatic_frame(f, sigma * kRelative, whole_box(), whole_box());
    render::FrameStats stats;
    const std::string what = "lit box, sigma " + std::to_string(sigma).substr(0, 4);
    const image::Frame frame = gpu(f, v, &stats);
    const auto e = report("gpu " + what, frame, truth, &stats);
    EXPECT_LT(e.relative_rmse, 1.5e-2) << what;
    EXPECT_LT(e.relative_rmse, 2.0 * stats.predicted_error) << what;
    const image::Frame ref = reference::render(f, v, {.step_voxels = 0.25});
    EXPECT_LT(report("reference " + what, ref, truth).relative_rmse, 2e-3) << what;
    if (sigma < 2.0) {  // thin light (the thin medium's other way), its transmittance per channel
      renderer_->set_thin_light(render::ThinLight::on);
      const image::Frame thin = gpu(f, v, &stats);
      renderer_->set_thin_light(render::ThinLight::automatic);
      EXPECT_TRUE(stats.thin_light);
      EXPECT_LT(report("gpu thin light " + what, thin, truth, &stats).relative_rmse, 1.5e-2);
    }

    // Grey media of the least and the densest channel's extinction differ from it by several
    // times the bounds above (by 7.8% and more): the test tells the models apart.
    for (double m : {1.0, 4.0})
      EXPECT_GT(testing::compare(testing::closed_form_chromatic_frame(f, glm::dvec3(m * sigma),
                                                                      whole_box(), whole_box()),
                                 truth)
                    .relative_rmse,
                0.05)
          << what << ", grey x" << m;
  }
}

// A chromatic pillar over an opaque floor, lit obliquely, seen from straight above: its shadow
// on the floor is coloured, each channel darkened by its own optical depth along the light's
// path, exp(-k_c tau), so that ln(shadowed / lit) per channel stands as (1, 2, 4). (An opaque
// floor answers the light it gets whatever its extinction: its radiance is the
// Lommel-Seeliger limit times the light reaching its skin.) A grey pillar's shadow is grey.
TEST_F(Chromatic, ShadowsOnAnOpaqueFloorTakeTheCastersColour) {
  formats::Volume v;
  v.dims = {kSide, kSide, kSide};
  v.spacing = {1.0, 1.0, 1.0};
  v.values.assign(v.voxel_count(), 0.0f);
  v.id = "chromatic-pillar";
  for (int z = 0; z < kSide; ++z)
    for (int y = 0; y < kSide; ++y)
      for (int x = 0; x < kSide; ++x) {
        float& value = v.values[(std::size_t(z) * kSide + y) * kSide + x];
        if (y < 6) value = 1.0f;                                                        // the floor
        if (x >= 20 && x < 25 && z >= 12 && z < 20 && y >= 10 && y < 26) value = 0.5f;  // pillar
      }
  formats::update_range(v);
  for (glm::dvec3 relative : {kRelative, glm::dvec3(1.0)}) {
    protocol::Scene s;
    s.volume.kind = protocol::VolumeRef::Kind::builtin;  // (the volume is given directly)
    const protocol::Vec3 white{1.0, 1.0, 1.0};
    s.transfer_function.points = {{0.0, white, 0.0, 0.0},
                                  {0.5, white, opacity_for(6.0), 0.0},
                                  {0.75, white, opacity_for(6.0), 0.0},
                                  {1.0, white, 1.0, 0.0}};
    if (relative != glm::dvec3(1.0))
      s.transfer_function.extinction_color = protocol::Vec3{relative.x, relative.y, relative.z};
    s.phase.model = protocol::PhaseModel::isotropic;
    s.light.direction = {0.6, 0.8, 0.0};
    s.light.ambient = 0.0;
    s.camera.projection = protocol::Projection::orthographic;
    s.camera.position = {0.0, 3.0, 0.0};
    s.camera.up = {0.0, 0.0, -1.0};
    s.camera.height = 1.1;
    s.image.width = s.image.height = 64;
    const scene::FrameSetup f = setup_of(s, v);
    const image::Frame frame = gpu(f, v);
    // Floor pixels at x = -0.2 world: under the pillar's shadow (z = 0) and out of it
    // (z = 0.35, beside the pillar's z extent [-0.125, 0.125]).
    const auto column = [](double world) { return int(std::floor((world / 1.1 + 0.5) * 64)); };
    const int x = column(-0.2);
    for (bool on_gpu : {true, false}) {
      const char* who = on_gpu ? "gpu" : "reference";
      glm::dvec4 shadowed, lit;  // (the reference traces the two pixels only: an opaque floor
      if (on_gpu) {              // costs it tiny steps)
        for (int c = 0; c < 4; ++c) shadowed[c] = frame.pixel(x, column(0.0))[c];
        for (int c = 0; c < 4; ++c) lit[c] = frame.pixel(x, column(0.35))[c];
      } else {
        shadowed = reference::trace_pixel(f, v, x, column(0.0), {});
        lit = reference::trace_pixel(f, v, x, column(0.35), {});
      }
      glm::dvec3 depth;
      for (int c = 0; c < 3; ++c) depth[c] = -std::log(shadowed[c] / lit[c]);
      std::printf("    %-9s %s pillar: shadow depth per channel (%.4f, %.4f, %.4f)\n", who,
                  relative == glm::dvec3(1.0) ? "grey" : "chromatic", depth.x, depth.y, depth.z);
      EXPECT_GT(depth.x, 0.3) << who;  // a shadow
      for (int c = 1; c < 3; ++c)
        EXPECT_NEAR(depth[c] / depth.x, relative[c] / relative.x, 0.03 * relative[c]) << who << c;
    }
  }
}

// The eye's transmittance per channel carried between chunks (the eye state's second half),
// front to back and back to front, with the slab integral and with thin light: the frame a
// renderer with one chunk renders.
TEST_F(Chromatic, ChunkedFramesCarryEachChannelsTransmittance) {
  const formats::Volume v = constant_box();
  auto small = render::Renderer::create(*context_, {.light_buffer_bytes = 64 * 64 * 4 * 7});
  ASSERT_TRUE(small);
  for (render::ThinLight thin : {render::ThinLight::off, render::ThinLight::on})
    for (glm::dvec3 light : {glm::dvec3(0.3, 0.8, 0.52), glm::dvec3(0.3, 0.5, -0.81)}) {
      protocol::Scene s = box_scene(3.0, kRelative);
      s.camera.projection = protocol::Projection::perspective;
      s.camera.position = {1.2, 0.9, 1.7};
      s.light.direction = {light.x, light.y, light.z};
      s.light.ambient = 0.2;
      s.image.background = {0.1, 0.2, 0.3, 0.5};
      s.quality.slices = 80;
      s.quality.light_resolution = 64;
      const scene::FrameSetup f = setup_of(s, v);
      renderer_->set_thin_light(thin);
      (*small)->set_thin_light(thin);
      auto whole = renderer_->render(f, v);
      renderer_->set_thin_light(render::ThinLight::automatic);
      auto chunked = (*small)->render(f, v);
      ASSERT_TRUE(whole);
      ASSERT_TRUE(chunked);
      EXPECT_EQ(whole->stats.plan.chunks, 1);
      EXPECT_GT(chunked->stats.plan.chunks, 3);
      EXPECT_LT(testing::compare(chunked->frame, whole->frame).max_abs, 1e-5)
          << "light z " << light.z << (thin == render::ThinLight::on ? " thin" : "");
    }
}

// A grey extinction colour is no chromatic frame: (1, 1, 1) renders bit for bit as no colour,
// and (2, 2, 2) as the medium with half the opacity_unit_distance.
TEST_F(Chromatic, AGreyExtinctionColourIsTheFrameAsBefore) {
  const formats::Volume v = constant_box();
  protocol::Scene s = box_scene(3.0, glm::dvec3(1.0));
  s.camera.projection = protocol::Projection::perspective;
  s.camera.position = {1.2, 0.9, 1.7};
  s.light.direction = {0.3, 0.9, 0.3};
  const image::Frame ones = gpu(setup_of(s, v), v);
  s.transfer_function.extinction_color.reset();
  render::FrameStats stats;
  EXPECT_EQ(gpu(setup_of(s, v), v, &stats).rgba, ones.rgba);
  EXPECT_FALSE(stats.chromatic);
  s.transfer_function.opacity_unit_distance = 0.5 / kSide;
  const image::Frame denser = gpu(setup_of(s, v), v);
  s.transfer_function.opacity_unit_distance.reset();
  s.transfer_function.extinction_color = protocol::Vec3{2.0, 2.0, 2.0};
  EXPECT_EQ(gpu(setup_of(s, v), v).rgba, denser.rgba);
}

// A haze of small water droplets (r = 0.1 um: Rayleigh-like, Q_ext falling steeply with
// wavelength) with phase.mie.extinction "spectral": blue is extinguished most, so a white
// background seen through the haze turns red, each channel by its own extinction; large fog
// droplets (the extinction paradox, Q_ext near 2 at every wavelength) stay grey.
TEST_F(Chromatic, SmallDropletsRedden) {
  const formats::Volume v = constant_box();
  protocol::Scene s = box_scene(1.5, glm::dvec3(1.0));
  s.transfer_function.extinction_color.reset();
  s.light.intensity = 0.0;
  s.image.background = {1.0, 1.0, 1.0, 1.0};
  s.phase.model = protocol::PhaseModel::mie;
  s.phase.mie.source = protocol::MieSource::parameters;
  s.phase.mie.radius_um = 0.1;
  s.phase.mie.wavelengths = 81;
  s.phase.mie.table_size = 256;
  s.phase.mie.extinction = protocol::MieExtinction::spectral;
  const scene::FrameSetup f = setup_of(s, v);
  ASSERT_TRUE(f.phase_table);
  const auto& k = f.phase_table->extinction;
  std::printf("    r = 0.1 um: extinction relative to luminance (%.3f, %.3f, %.3f)\n", k[0], k[1],
              k[2]);
  EXPECT_LT(k[0], k[1]);
  EXPECT_LT(k[1], k[2]);
  EXPECT_GT(k[2] / k[0], 2.0);  // (650 / 450)^4 = 4.4 for a pure Rayleigh medium
  const image::Frame frame = gpu(f, v);
  const float* middle = frame.pixel(24, 24);
  std::printf("    white seen through the haze: (%.4f, %.4f, %.4f)\n", middle[0], middle[1],
              middle[2]);
  EXPECT_GT(middle[0], middle[1]);
  EXPECT_GT(middle[1], middle[2]);
  // Each channel by its own depth: 1.5 nepers of luminance extinction across the box.
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(middle[c], std::exp(-1.5 * k[c]), 5e-5) << c;

  s.phase.mie.source = protocol::MieSource::preset;
  s.phase.mie.preset = "fog";
  const scene::FrameSetup fog = setup_of(s, v);
  ASSERT_TRUE(fog.phase_table);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(fog.phase_table->extinction[c], 1.0, 0.02) << c;
}

}  // namespace
}  // namespace penumbra
