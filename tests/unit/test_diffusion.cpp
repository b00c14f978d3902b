// Multiple scattering's diffuse light (issue 18; server/diffusion/diffusion.h): the
// approximation against the path tracer, its limits, and what the frames report of it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "../support/compare.h"
#include "../support/thick_cloud.h"
#include "penumbra/diffusion/diffusion.h"
#include "penumbra/formats/volume.h"
#include "penumbra/reference/path_tracer.h"
#include "penumbra/reference/reference.h"

namespace penumbra {
namespace {

using testing::thick_cloud;

struct Case {
  formats::Volume volume;
  scene::FrameSetup setup;
};
Case make(const protocol::Scene& s) {
  auto v = formats::make_builtin("cloud", s.volume.size);
  EXPECT_TRUE(v);
  auto f = scene::make_frame_setup(s, *v);
  EXPECT_TRUE(f) << f.error().message;
  return {*v, *f};
}

double rel_rmse(const image::Frame& a, const image::Frame& b) {
  return testing::compare(a, b).relative_rmse;
}

// The ground truth decides: on the thick cloud, back-lit and front-lit, single scattering is
// off by 40-95% and the approximation (on the reference's eye rays) comes within 25% of the
// path tracer, its noise taken out (bench_multiple_scattering at 64^3: 15.5% and 9.2%).
TEST(Diffusion, ComesCloseToThePathTracerWhereSingleScatteringIsFarOff) {
  const protocol::Vec3 lights[] = {{0.3, 0.2, -1.0}, {0.3, 0.5, 1.0}};
  for (const protocol::Vec3& l : lights) {
    SCOPED_TRACE(l[2] < 0 ? "back-lit" : "front-lit");
    const Case c = make(thick_cloud(l));
    reference::PathOptions po;
    po.samples = 1024;  // noise ~5% and ~14%
    const reference::PathFrame pt = reference::path_trace(c.setup, c.volume, po);
    double var = 0.0, sum2 = 0.0;
    for (std::size_t i = 0; i < pt.frame.rgba.size(); i += 4)
      for (int k = 0; k < 3; ++k) {
        var += pt.variance[i + k];
        sum2 += double(pt.frame.rgba[i + k]) * pt.frame.rgba[i + k];
      }
    const double noise = std::sqrt(var / sum2);
    const image::Frame ss = reference::render(c.setup, c.volume, {.step_voxels = 0.5});
    const image::Frame ms =
        reference::render(c.setup, c.volume, {.step_voxels = 0.5, .multiple_scattering = true});
    const double e_ss = rel_rmse(ss, pt.frame), e_ms = rel_rmse(ms, pt.frame);
    const double e_ms_true = std::sqrt(std::max(e_ms * e_ms - noise * noise, 0.0));
    std::printf(
        "    single scattering %.3f, multiple %.3f (%.3f without the tracer's noise %.3f)\n", e_ss,
        e_ms, e_ms_true, noise);
    EXPECT_GT(e_ss, 0.4);
    EXPECT_LT(e_ms_true, 0.25);
    // The field's own estimate of what single scattering misses is that error's size.
    const diffusion::Field field = diffusion::solve(c.setup, c.volume);
    const double share = diffusion::radiance_share(field, c.setup);
    std::printf("    radiance share %.3f\n", share);
    EXPECT_GT(share, 0.5 * e_ss);
    EXPECT_LT(share, 1.5 * e_ss);
  }
}

// Nothing scattered, no diffuse light: albedo 0 leaves the field 0, and the frame with it is
// the single-scattering frame (which is then black: the medium only absorbs).
TEST(Diffusion, AbsorbingMediumHasNoDiffuseLight) {
  const Case c = make(thick_cloud({0.3, 0.2, -1.0}, 0.55, 0.0));
  const diffusion::Field field = diffusion::solve(c.setup, c.volume);
  for (const auto& texture : {field.textures[0], field.textures[1]})
    for (const glm::vec4& t : texture)
      for (int k = 0; k < 3; ++k) ASSERT_EQ(t[k], 0.0f);
  EXPECT_EQ(diffusion::radiance_share(field, c.setup), 0.0);
}

// A thin medium scatters little twice: single scattering misses less than 1% there, which
// "auto" weighs against max_error; thick, more than half.
TEST(Diffusion, ShareGrowsWithOpticalDepth) {
  const Case thin = make(thick_cloud({0.3, 0.2, -1.0}, 0.002));
  const Case thick = make(thick_cloud({0.3, 0.2, -1.0}, 0.55));
  const double s_thin =
      diffusion::radiance_share(diffusion::solve(thin.setup, thin.volume), thin.setup);
  const double s_thick =
      diffusion::radiance_share(diffusion::solve(thick.setup, thick.volume), thick.setup);
  std::printf("    share: thin %.4f, thick %.3f\n", s_thin, s_thick);
  EXPECT_LT(s_thin, 0.01);
  EXPECT_GT(s_thick, 0.5);
}

// Grey media solve one channel; the field does not depend on the thread count.
TEST(Diffusion, DeterministicAndOneSolveForGreyMedia) {
  const Case c = make(thick_cloud({0.3, 0.5, 1.0}));
  const diffusion::Field a = diffusion::solve(c.setup, c.volume, {.threads = 1});
  const diffusion::Field b = diffusion::solve(c.setup, c.volume, {.threads = 3});
  EXPECT_EQ(a.stats.channels_solved, 1);
  for (int t = 0; t < 5; ++t) EXPECT_TRUE(a.textures[t] == b.textures[t]) << t;
  protocol::Scene s = thick_cloud({0.3, 0.5, 1.0});
  s.transfer_function.points[1].color = {1.0, 0.8, 0.6};
  const Case coloured = make(s);
  EXPECT_EQ(diffusion::solve(coloured.setup, coloured.volume).stats.channels_solved, 3);
}

// What the approximation does not model is refused with the reason, not approximated.
TEST(Diffusion, RefusesWhatItDoesNotModel) {
  protocol::Scene s = thick_cloud({0.3, 0.2, -1.0});
  s.phase.normalization = protocol::Normalization::renormalized;
  Case c = make(s);
  ASSERT_TRUE(diffusion::unsupported(c.setup));
  EXPECT_NE(diffusion::unsupported(c.setup)->find("renormalized"), std::string::npos);
  EXPECT_THROW(diffusion::solve(c.setup, c.volume), std::invalid_argument);
  EXPECT_THROW(reference::render(c.setup, c.volume, {.multiple_scattering = true}),
               std::invalid_argument);
  s = thick_cloud({0.3, 0.2, -1.0});
  s.light.shadows = false;
  c = make(s);
  EXPECT_TRUE(diffusion::unsupported(c.setup));
}

}  // namespace
}  // namespace penumbra
