// Multiple scattering on the slicer (issue 18; quality.multiple_scattering): the eye pass's
// diffuse light against the CPU reference's (both from the same diffusion::Field, so what is
// compared is the slicer's integration of it), what "auto" chooses, and what a frame reports.
// The approximation itself is measured against the path tracer in test_diffusion and
// bench_multiple_scattering.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "../support/gpu_suite.h"
#include "../support/thick_cloud.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

// The thick cloud (thick_cloud.h) at 48x48, a coloured albedo, max_error 0.01 and `mode`.
protocol::Scene cloud(protocol::Vec3 light, double opacity, protocol::MultipleScattering mode) {
  protocol::Scene s = testing::thick_cloud(light, opacity, 0.99, {1, 0.9, 0.8}, 48);
  s.quality.max_error = 0.01;
  s.quality.multiple_scattering = mode;
  return s;
}

formats::Volume cloud_volume() {
  auto v = formats::make_builtin("cloud", 32);
  EXPECT_TRUE(v);
  return *v;
}

class MultipleScattering : public testing::GpuSuite {};

// The slicer adds the same diffuse light as the reference: back-lit and front-lit, with a
// coloured albedo (three channels solved), within the slicer's own error target and the
// texture filter's; and the term is the larger part of such a cloud's light.
TEST_F(MultipleScattering, SlicerMatchesTheReferenceOnAThickCloud) {
  const formats::Volume v = cloud_volume();
  for (const protocol::Vec3& l : {protocol::Vec3{0.3, 0.2, -1.0}, protocol::Vec3{0.3, 0.5, 1.0}}) {
    SCOPED_TRACE(l[2] < 0 ? "back-lit" : "front-lit");
    const scene::FrameSetup on = setup_of(cloud(l, 0.55, protocol::MultipleScattering::on), v);
    const scene::FrameSetup off = setup_of(cloud(l, 0.55, protocol::MultipleScattering::off), v);
    render::FrameStats stats;
    const image::Frame frame = gpu(on, v, &stats);
    EXPECT_TRUE(stats.multiple_scattering) << stats.multiple_scattering_reason;
    EXPECT_EQ(stats.multiple_cells, 16);
    EXPECT_NE(stats.multiple_scattering_reason.find("multiple scattering: 0."), std::string::npos)
        << stats.multiple_scattering_reason;
    const image::Frame truth =
        reference::render(on, v, {.step_voxels = 0.5, .multiple_scattering = true});
    const testing::FrameError e =
        report("multiple scattering on, against the reference", frame, truth, &stats);
    EXPECT_LT(e.relative_rmse, 0.03);
    render::FrameStats off_stats;
    const image::Frame single = gpu(off, v, &off_stats);
    EXPECT_FALSE(off_stats.multiple_scattering);
    EXPECT_TRUE(off_stats.multiple_scattering_reason.empty());
    EXPECT_GT(testing::compare(single, frame).relative_rmse, 0.4);
  }
}

// The diffuse light stands in for the ambient term: with it on, ambient changes nothing. The
// field does not depend on the view: a second view of the same light reuses it (no solve).
TEST_F(MultipleScattering, ReplacesAmbientAndIsSolvedOncePerLight) {
  const formats::Volume v = cloud_volume();
  protocol::Scene s = cloud({0.3, 0.2, -1.0}, 0.55, protocol::MultipleScattering::on);
  s.light.direction = {0.2, 0.3, -1.0};  // a light no other test solves
  render::FrameStats first, second;
  const image::Frame a = gpu(setup_of(s, v), v, &first);
  EXPECT_GT(first.multiple_ms, 0.0);
  s.light.ambient = 0.5;
  const image::Frame b = gpu(setup_of(s, v), v, &second);
  EXPECT_EQ(second.multiple_ms, 0.0);
  EXPECT_EQ(testing::compare(a, b).max_abs, 0.0);
  s.camera.position = {0.6, 0.3, 1.9};
  render::FrameStats moved;
  const scene::FrameSetup f = setup_of(s, v);
  const image::Frame c = gpu(f, v, &moved);
  EXPECT_EQ(moved.multiple_ms, 0.0);
  const image::Frame truth =
      reference::render(f, v, {.step_voxels = 0.5, .multiple_scattering = true});
  EXPECT_LT(report("another view, the same field", c, truth, &moved).relative_rmse, 0.03);
}

// "auto" models what the frame needs: a thin cloud's single scattering is within max_error
// (no field in the frame, the reason says so), a thick one's is not.
TEST_F(MultipleScattering, AutoIsOffForThinMediaAndOnForThickOnes) {
  const formats::Volume v = cloud_volume();
  render::FrameStats thin, thick;
  gpu(setup_of(cloud({0.3, 0.2, -1.0}, 0.0005, protocol::MultipleScattering::automatic), v), v,
      &thin);
  std::printf("    thin: %s\n    ", thin.multiple_scattering_reason.c_str());
  EXPECT_FALSE(thin.multiple_scattering);
  EXPECT_NE(thin.multiple_scattering_reason.find("within max_error"), std::string::npos);
  gpu(setup_of(cloud({0.3, 0.2, -1.0}, 0.55, protocol::MultipleScattering::automatic), v), v,
      &thick);
  std::printf("thick: %s\n", thick.multiple_scattering_reason.c_str());
  EXPECT_TRUE(thick.multiple_scattering);
  // A scene it cannot model: "auto" stays single-scattering and says why.
  protocol::Scene renormalized =
      cloud({0.3, 0.2, -1.0}, 0.55, protocol::MultipleScattering::automatic);
  renormalized.phase.normalization = protocol::Normalization::renormalized;
  render::FrameStats why;
  gpu(setup_of(renormalized, v), v, &why);
  EXPECT_FALSE(why.multiple_scattering);
  EXPECT_NE(why.multiple_scattering_reason.find("renormalized"), std::string::npos);
}

}  // namespace
}  // namespace penumbra
