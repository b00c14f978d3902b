// The gradient surface term (issue 16; protocol::Surface, shaders/common/surface.glsl): on the
// slicer and the CPU reference against the surface's closed form on an opaque sphere (its
// reflectance R, Lambert and a Blinn-Phong lobe, facing the light and toward the silhouette),
// the slicer against the reference on a thin medium, and a scene without it unchanged.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/formats/volume.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"
#include "shared_math.h"

namespace penumbra {
namespace {

namespace sm = shared::f64;

constexpr int kSide = 64;
constexpr double kColour = 0.9;

// The builtin sphere (radius 0.4, a one-voxel linear edge) made opaque above the edge's middle,
// seen face on along -z (orthographic), isotropic phase, no ambient.
protocol::Scene sphere_scene(glm::dvec3 light, double specular) {
  protocol::Scene s;
  s.camera.projection = protocol::Projection::orthographic;
  s.camera.position = {0.0, 0.0, 3.0};
  s.camera.height = 1.0;
  s.light.direction = {light.x, light.y, light.z};
  s.light.ambient = 0.0;
  s.phase.model = protocol::PhaseModel::isotropic;
  const protocol::Vec3 c{kColour, kColour, kColour};
  s.transfer_function.points = {
      {0.0, c, 0.0, 0.0}, {0.45, c, 0.0, 0.0}, {0.55, c, 1.0, 0.0}, {1.0, c, 1.0, 0.0}};
  s.surface =
      protocol::Surface{.weight = 1.0, .gradient = 0.1, .specular = specular, .shininess = 16.0};
  s.image.width = s.image.height = 64;
  return s;
}

// The surface's closed form at pixel (x, y): colour times R(n, l, v) with the sphere's normal
// where the ray meets it (the edge's middle, r = 0.4 - 0.5 / 64 + 0.5 / 64), or -1 where the
// ray misses it or meets it within `margin` of the silhouette (mu below it).
// With `lommel_seeliger`, the closed form without the surface term: colour mu0 / (mu0 + mu).
double closed_form(const scene::FrameSetup& f, int x, int y, double margin,
                   bool lommel_seeliger = false) {
  const auto& c = f.camera;
  glm::dvec3 o, d;
  sm::pen_camera_ray(sm::PEN_ORTHOGRAPHIC, c.position, c.forward, c.right, c.up, c.scale, c.aspect,
                     sm::pen_pixel_ndc(x, y, f.image.width, f.image.height), o, d);
  const double r = 0.4;
  const double b = glm::dot(o, d), disc = b * b - (glm::dot(o, o) - r * r);
  if (disc <= 0.0) return -1.0;
  const glm::dvec3 n = glm::normalize(o + (-b - std::sqrt(disc)) * d);
  if (-glm::dot(n, d) < margin) return -1.0;
  const glm::dvec3 l = f.light.direction, v = -d;
  const double mu0 = glm::dot(n, l);
  if (mu0 <= 0.0) return 0.0;
  if (lommel_seeliger) return kColour * mu0 / (mu0 - glm::dot(n, d));
  const double nh = std::max(glm::dot(n, glm::normalize(l + v)), 0.0);
  const double ks = f.surface.specular;
  return kColour * ((1.0 - ks) + ks * std::pow(nh, f.surface.shininess)) * mu0;
}

struct Fit {
  double rms = 0.0, worst = 0.0, centre = 0.0;
  int checked = 0;
};

// The frame against the closed form on the pixels at least `margin` in mu from the silhouette
// and 0.1 in mu0 from the terminator: RMS and worst deviation relative to the brightest value
// (the closed form's 0.9), and the deviation at the centre pixel.
Fit fit(const image::Frame& frame, const scene::FrameSetup& f, double margin,
        bool lommel_seeliger = false) {
  Fit out;
  double sum = 0.0;
  for (int y = 0; y < frame.height; ++y)
    for (int x = 0; x < frame.width; ++x) {
      const double expected = closed_form(f, x, y, margin, lommel_seeliger);
      if (expected < 0.0) continue;
      const double e = (frame.pixel(x, y)[0] - expected) / kColour;
      out.worst = std::max(out.worst, std::abs(e));
      sum += e * e;
      ++out.checked;
    }
  out.rms = std::sqrt(sum / std::max(out.checked, 1));
  out.centre = (frame.pixel(frame.width / 2, frame.height / 2)[0] -
                closed_form(f, frame.width / 2, frame.height / 2, 0.0, lommel_seeliger)) /
               kColour;
  return out;
}

class SurfaceTerm : public testing::GpuSuite {};

// An opaque sphere with the surface term at full weight: where it faces the light it returns
// the light itself times its colour (R = 1), toward the silhouette and the terminator R falls
// as mu0 (Lambert) and with the Blinn-Phong lobe. The slicer and the reference follow the
// closed form to a few percent RMS, as closely as the same sphere without the term follows its
// own (Lommel-Seeliger, mu0 / (mu0 + mu): half the light where it faces it): what is left is
// the voxel sphere's, a trilinear field's faceted skin and normals, not the term's.
TEST_F(SurfaceTerm, AnOpaqueSphereReturnsTheSurfacesReflectance) {
  auto volume = formats::make_builtin("sphere", kSide);
  ASSERT_TRUE(volume);
  struct Case {
    const char* what;
    glm::dvec3 light;
    double specular;
  };
  const Case cases[] = {{"light from the eye, Lambert", {0.0, 0.0, 1.0}, 0.0},
                        {"light from the side, Lambert", {0.6, 0.3, 0.74}, 0.0},
                        {"light from the side, specular 0.5", {0.6, 0.3, 0.74}, 0.5}};
  for (const Case& c : cases) {
    protocol::Scene s = sphere_scene(glm::normalize(c.light), c.specular);
    s.quality.slices = 128;
    const scene::FrameSetup f = setup_of(s, *volume);
    render::FrameStats stats;
    const image::Frame frame = gpu(f, *volume, &stats);
    EXPECT_TRUE(stats.surface_term);
    const image::Frame ref = reference::render(f, *volume, {.step_voxels = 0.25});
    const Fit g = fit(frame, f, 0.3), r = fit(ref, f, 0.3);
    std::printf(
        "    %-36s gpu rms %.4f worst %.4f centre %+.4f | reference rms %.4f worst %.4f "
        "centre %+.4f (%d px)\n",
        c.what, g.rms, g.worst, g.centre, r.rms, r.worst, r.centre, g.checked);
    EXPECT_GT(g.checked, 1000);
    EXPECT_LT(r.rms, 0.06) << c.what;
    EXPECT_LT(g.rms, 0.06) << c.what;
    EXPECT_LT(g.worst, 0.25) << c.what;
    EXPECT_LT(std::abs(r.centre), 0.06) << c.what;
    EXPECT_LT(std::abs(g.centre), 0.03) << c.what;
    if (c.light.z != 1.0 && c.specular == 0.0) {  // without the term, against Lommel-Seeliger
      protocol::Scene plain = s;
      plain.surface.reset();
      const scene::FrameSetup fp = setup_of(plain, *volume);
      const image::Frame lit = gpu(fp, *volume);
      const image::Frame lit_ref = reference::render(fp, *volume, {.step_voxels = 0.25});
      const Fit gp = fit(lit, fp, 0.3, true), rp = fit(lit_ref, fp, 0.3, true);
      std::printf(
          "    %-36s gpu rms %.4f worst %.4f centre %+.4f | reference rms %.4f worst %.4f "
          "centre %+.4f\n",
          "without the term (Lommel-Seeliger)", gp.rms, gp.worst, gp.centre, rp.rms, rp.worst,
          rp.centre);
      EXPECT_LT(g.rms, gp.rms + 0.01);
      EXPECT_LT(r.rms, rp.rms + 0.01);
    }
    // Toward the silhouette (mu below 0.1) the light from the eye leaves little: R = mu0 = mu.
    if (c.light.z == 1.0) {
      double rim = 0.0;
      int rim_pixels = 0;
      for (int y = 0; y < frame.height; ++y)
        for (int x = 0; x < frame.width; ++x) {
          const double inner = closed_form(f, x, y, 0.0), outer = closed_form(f, x, y, 0.1);
          if (inner >= 0.0 && outer < 0.0) {
            rim = std::max(rim, double(frame.pixel(x, y)[0]));
            ++rim_pixels;
          }
        }
      std::printf("      silhouette ring: %d px, brightest %.4f\n", rim_pixels, rim);
      // Facing the light the term doubles the light returned: R = 1 against Lommel-Seeliger's
      // 1 / 2 (the frame without the term, at the same plan).
      protocol::Scene plain = s;
      plain.surface.reset();
      const image::Frame lit = gpu(setup_of(plain, *volume), *volume);
      EXPECT_NEAR(frame.pixel(32, 32)[0] / lit.pixel(32, 32)[0], 2.0, 0.02);
      EXPECT_GT(rim_pixels, 20);
      EXPECT_LT(rim, 0.2 * kColour);
    }
  }
}

// The surface term on a thin medium (the cloud, whose gradient is steep at its wisps' edges):
// the slicer within its target of the reference, and visibly another frame than without it.
TEST_F(SurfaceTerm, AThinMediumIsShadedWhereItsGradientIsSteep) {
  auto volume = formats::make_builtin("cloud", 48);
  ASSERT_TRUE(volume);
  protocol::Scene s;
  s.light.direction = {0.5, 0.7, 0.5};
  s.light.ambient = 0.0;
  s.image.width = s.image.height = 64;
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 1, 1}, 0.2, 0.0}};
  const image::Frame plain = gpu(setup_of(s, *volume), *volume);
  s.surface =
      protocol::Surface{.weight = 0.8, .gradient = 0.05, .specular = 0.3, .shininess = 20.0};
  const scene::FrameSetup f = setup_of(s, *volume);
  render::FrameStats stats;
  const image::Frame frame = gpu(f, *volume, &stats);
  const image::Frame ref = reference::render(f, *volume, {.step_voxels = 0.25});
  const auto e = report("gpu cloud with the surface term", frame, ref, &stats);
  EXPECT_LT(e.relative_rmse, 2.0 * 0.01);
  EXPECT_LT(e.relative_rmse, 3.0 * stats.predicted_error);
  EXPECT_GT(testing::compare(plain, frame).relative_rmse, 0.1);
}

// Weight 0 is no surface term: the frame bit for bit as without the section, which compiles
// the term out (no gradient samples).
TEST_F(SurfaceTerm, WeightZeroIsTheFrameAsBefore) {
  auto volume = formats::make_builtin("sphere", 32);
  ASSERT_TRUE(volume);
  protocol::Scene s = sphere_scene(glm::normalize(glm::dvec3(0.3, 0.8, 0.5)), 0.0);
  s.quality.slices = 64;
  s.surface.reset();
  render::FrameStats stats;
  const image::Frame without = gpu(setup_of(s, *volume), *volume, &stats);
  EXPECT_FALSE(stats.surface_term);
  s.surface = protocol::Surface{.weight = 0.0};
  EXPECT_EQ(gpu(setup_of(s, *volume), *volume, &stats).rgba, without.rgba);
  EXPECT_FALSE(stats.surface_term);
}

}  // namespace
}  // namespace penumbra
