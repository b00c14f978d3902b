// Point and spot lights (issue 16): a light at a position, with inverse-square falloff and a
// cone, its shadows from the light grid (shaders/light_grid.comp). On the slicer and the CPU
// reference against the integral of DESIGN.md for a constant box, where the light's optical
// depth at x is sigma times the length of the segment from x to the light inside the box: an
// analytic integrand, integrated here along each eye ray by fine midpoint quadrature (no code
// of the renderers in it but the shared cone's smoothstep). The light outside the box, inside
// it, as a spot whose cone cuts the box, unshadowed, and next to a directional light.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "../support/constant_box.h"
#include "../support/gpu_suite.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

namespace sm = shared::f64;

constexpr int kSide = 32;

double opacity_for(double sigma) { return -std::expm1(-sigma / kSide); }

// A constant box seen face on along -z, orthographic, 40x40 pixels, lit by one light.
protocol::Scene box_scene(double sigma, const protocol::Light& light) {
  protocol::Scene s = testing::constant_scene(opacity_for(sigma));
  s.camera.projection = protocol::Projection::orthographic;
  s.camera.position = {0.0, 0.0, 3.0};
  s.camera.height = 1.1;
  s.image.width = s.image.height = 40;
  s.light = light;
  return s;
}

protocol::Light point_light(protocol::Vec3 position, double intensity) {
  protocol::Light l;
  l.type = "point";
  l.position = position;
  l.intensity = intensity;
  l.ambient = 0.0;
  return l;
}

// The integral of DESIGN.md for a constant box (colour kBoxColour, renormalized isotropic
// phase, p = 1) of extinction sigma under a point light: along each eye ray,
// L = int T_eye(t) sigma c E falloff(r) spot T_light(x) dt, T_light = exp(-sigma * (the length of
// x -> light inside the box)), by the midpoint rule at 1e-4 world units (the eye's
// transmittance changes by at most e^-0.003 across a step).
image::Frame integral_frame(const scene::FrameSetup& f, double sigma) {
  image::Frame out;
  out.width = f.image.width;
  out.height = f.image.height;
  out.rgba.assign(std::size_t(out.width) * out.height * 4, 0.0f);
  const auto& cam = f.camera;
  const scene::LightSetup& light = f.light;
  const glm::dvec3 half = f.box_half;
  const double r_min2 = light.min_distance * light.min_distance;
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x) {
      glm::dvec3 origin, d;
      sm::pen_camera_ray(sm::PEN_ORTHOGRAPHIC, cam.position, cam.forward, cam.right, cam.up,
                         cam.scale, cam.aspect, sm::pen_pixel_ndc(x, y, out.width, out.height),
                         origin, d);
      const glm::dvec2 span = sm::pen_ray_box(origin, d, half);
      float* p = out.pixel(x, y);
      if (!(span.x < span.y)) continue;
      const double chord = span.y - span.x;
      const int steps = int(std::ceil(chord / 1e-4));
      const double h = chord / steps;
      double sum = 0.0;
      for (int i = 0; i < steps; ++i) {
        const double t = (i + 0.5) * h;
        const glm::dvec3 xi = origin + (span.x + t) * d;
        const glm::dvec3 to = light.position - xi;
        const double r2 = glm::dot(to, to), r = std::sqrt(r2);
        const glm::dvec3 l = to / r;
        double depth = 0.0;
        if (light.shadows) {
          const glm::dvec2 out_of_box = sm::pen_ray_box(xi, l, half);
          depth = sigma * std::min(std::max(out_of_box.y, 0.0), r);
        }
        const double falloff = light.falloff ? 1.0 / (r2 + r_min2) : 1.0;
        const double spot =
            sm::pen_spot_factor(-glm::dot(l, light.spot_axis), light.cos_outer, light.cos_inner);
        sum += std::exp(-sigma * t) * sigma * falloff * spot * std::exp(-depth) * h;
      }
      for (int c = 0; c < 3; ++c) p[c] = float(testing::kBoxColour[c] * light.radiance[c] * sum);
      p[3] = float(-std::expm1(-sigma * chord));
    }
  return out;
}

class PointLights : public testing::GpuSuite {
 protected:
  // The slicer at the default target and the reference, each against the integral.
  void check(const std::string& what, const protocol::Scene& s, const formats::Volume& v,
             double sigma, double gpu_tolerance) {
    const scene::FrameSetup f = setup_of(s, v);
    const image::Frame exact = integral_frame(f, sigma);
    render::FrameStats stats;
    const image::Frame slicer = gpu(f, v, &stats);
    const image::Frame ref = reference::render(f, v);
    const auto e_ref = report(what + ": reference", ref, exact);
    const auto e_gpu = report(what + ": slicer", slicer, exact, &stats);
    EXPECT_TRUE(e_gpu.finite);
    EXPECT_LT(e_ref.relative_rmse, 0.003) << what;
    EXPECT_LT(e_gpu.relative_rmse, gpu_tolerance) << what;
    EXPECT_LT(e_gpu.alpha_max_abs, 2e-3) << what;
    // The error it predicted is within 2x of the one it made (issue 15's promise, here too).
    if (stats.error_estimated && s.light.shadows) {
      EXPECT_LT(e_gpu.relative_rmse, 2.0 * std::max(stats.predicted_error, 1e-3)) << what;
    }
    const glm::ivec3 nodes = stats.plan.grid_nodes;
    EXPECT_EQ(nodes.x > 0, s.light.shadows)
        << what << ": a grid only where the light casts shadows";
    EXPECT_FALSE(stats.light_events || stats.thin_light || stats.surfaces) << what;
  }
};

// The light above and in front of the box, its falloff across the box 1/0.6^2 to 1/2.1^2 and
// its shadow growing toward the far corner: thin (sigma 2) and dense (sigma 12) media.
TEST_F(PointLights, OutsideTheBoxFollowTheIntegral) {
  const formats::Volume v = testing::constant_box(kSide, "point-box");
  for (double sigma : {2.0, 12.0}) {
    const protocol::Scene s = box_scene(sigma, point_light({0.4, 0.9, 0.8}, 1.5));
    check("outside, sigma " + std::to_string(int(sigma)), s, v, sigma, 0.01);
  }
}

// The light inside the medium: paths fan out from it in every direction, through every slice;
// its softening of 1/r^2 at half a voxel keeps the rays that pass through it finite.
TEST_F(PointLights, InsideTheBoxFollowTheIntegral) {
  const formats::Volume v = testing::constant_box(kSide, "point-box");
  const protocol::Scene s = box_scene(3.0, point_light({0.11, -0.07, 0.13}, 0.05));
  check("inside, sigma 3", s, v, 3.0, 0.02);
}

// A spot aimed into the box from the side: a cone of 50 degrees with a soft rim cuts the box,
// the part outside it unlit.
TEST_F(PointLights, SpotConeCutsTheLitRegion) {
  const formats::Volume v = testing::constant_box(kSide, "point-box");
  protocol::Light spot = point_light({-1.2, 0.3, 0.2}, 2.0);
  spot.type = "spot";
  spot.target = {0.0, 0.0, 0.0};
  spot.cone_angle_deg = 50.0;
  spot.cone_softness = 0.3;
  const protocol::Scene s = box_scene(2.0, spot);
  check("spot, sigma 2", s, v, 2.0, 0.01);
  // Outside the cone no light: the frame's corner far from the axis is black (no ambient).
  const image::Frame frame = gpu(setup_of(s, v), v);
  const image::Frame exact = integral_frame(setup_of(s, v), 2.0);
  EXPECT_EQ(exact.pixel(39, 0)[0], 0.0f);
  EXPECT_LT(std::abs(frame.pixel(39, 0)[0]), 1e-4f);
  EXPECT_GT(frame.pixel(12, 20)[0], 0.01f);
}

// light.shadows false: T_light = 1, no grid, only the falloff.
TEST_F(PointLights, UnshadowedHasOnlyItsFalloff) {
  const formats::Volume v = testing::constant_box(kSide, "point-box");
  protocol::Light l = point_light({0.4, 0.9, 0.8}, 1.5);
  l.shadows = false;
  check("unshadowed, sigma 5", box_scene(5.0, l), v, 5.0, 0.01);
}

// In a medium that varies (the builtin cloud, 40^3, perspective, HG g = 0.4), where the grid's
// mean extinctions are interpolated between nodes: against the reference (converged, step a
// quarter voxel), a point light outside the box (a thin and a dense cloud) and one inside the
// cloud (thin, and as dense as still lets its light out); the predicted error within 2x of the
// achieved one.
TEST_F(PointLights, InACloudFollowTheReference) {
  auto built = formats::make_builtin("cloud", 40);
  ASSERT_TRUE(built);
  const formats::Volume& v = *built;
  struct Case {
    double density;
    protocol::Vec3 position;
  };
  for (const Case& c : {Case{1.0, {0.5, 0.8, 0.9}}, Case{8.0, {0.5, 0.8, 0.9}},
                        Case{1.0, {0.05, 0.1, 0.0}}, Case{3.0, {0.05, 0.1, 0.0}}}) {
    const double density = c.density;
    const protocol::Vec3 position = c.position;
    protocol::Scene s;
    s.image.width = s.image.height = 64;
    s.transfer_function.points = {{0.0, {1.0, 1.0, 1.0}, 0.0, 0.0},
                                  {1.0, {0.9, 0.85, 0.8}, std::min(1.0, 0.15 * density), 0.0}};
    s.phase.model = protocol::PhaseModel::hg;
    s.phase.g = 0.4;
    const bool inside = position[0] == 0.05;
    s.light = point_light(position, inside ? 0.05 : 2.0);
    const scene::FrameSetup f = setup_of(s, v);
    render::FrameStats stats;
    const image::Frame slicer = gpu(f, v, &stats);
    const image::Frame ref = reference::render(f, v);
    const std::string what =
        std::string(inside ? "inside" : "outside") + ", density " + std::to_string(int(density));
    const auto e = report(what, slicer, ref, &stats);
    std::printf("      grid %dx%dx%d\n", stats.plan.grid_nodes.x, stats.plan.grid_nodes.y,
                stats.plan.grid_nodes.z);
    EXPECT_LT(e.relative_rmse, 0.01) << what;
    EXPECT_LT(e.relative_rmse, 2.0 * stats.predicted_error) << what;
    EXPECT_GT(e.relative_rmse, 0.5 * stats.predicted_error) << what;
  }
}

// A point light and a directional one: the frame is the sum of each one's frame alone.
TEST_F(PointLights, WithADirectionalLightIsTheSumOfTheirFrames) {
  const formats::Volume v = testing::constant_box(kSide, "point-box");
  protocol::Scene s = box_scene(4.0, point_light({0.4, 0.9, 0.8}, 1.5));
  protocol::Light sun;
  sun.direction = {-0.6, 0.0, 0.8};
  sun.color = {0.3, 0.5, 1.0};
  sun.ambient = 0.0;
  s.more_lights = {sun};
  s.quality.slices = 48;
  s.quality.light_resolution = 64;
  const scene::FrameSetup f = setup_of(s, v);
  const image::Frame both = gpu(f, v);
  image::Frame sum = gpu(scene::single_light_setup(f, 0, f.quality.max_error), v);
  image::add_radiance(sum, gpu(scene::single_light_setup(f, 1, f.quality.max_error), v));
  const auto e = report("point + directional against the sum", both, sum);
  EXPECT_LT(e.max_abs, 1e-5);
}

}  // namespace
}  // namespace penumbra
