// Hard cases for the half-angle slicer: near-delta phase functions, opacity 0 and 1, extreme
// opacity_unit_distance, degenerate light angles, a camera inside the volume, degenerate
// volume shapes, radiance beyond float16 and thousands of slices. Every frame must be finite
// with alpha in [0, 1]; where the CPU reference is meaningful the frame must also match it
// within a bound stated (with its reason) at each case. Validation messages fail the test.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/image/frame.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

using protocol::Normalization;
using protocol::Projection;

// The largest finite float16.
constexpr float kHalfMax = 65504.0f;

class HardCases : public testing::GpuSuite {
 protected:
  // The test_slicer scene: a perspective view of the cloud from (1.6, 1, 2.4), HG g = 0.6.
  static protocol::Scene base_scene() {
    protocol::Scene s;
    s.camera.position = {1.6, 1.0, 2.4};
    s.light.direction = {0.0, 1.0, 0.0};
    s.light.intensity = 2.0;
    s.light.ambient = 0.1;
    s.transfer_function.points = {{0.0, {1.0, 0.9, 0.8}, 0.0, 0.0},
                                  {1.0, {0.9, 0.95, 1.0}, 0.2, 0.0}};
    s.phase.model = protocol::PhaseModel::hg;
    s.phase.g = 0.6;
    s.image.width = s.image.height = 40;
    return s;
  }

  static glm::dvec3 view_of(const protocol::Scene& s) {
    const auto& c = s.camera;
    return glm::normalize(glm::dvec3(c.target[0] - c.position[0], c.target[1] - c.position[1],
                                     c.target[2] - c.position[2]));
  }

  // The light at `radians` from the view direction, rotated towards the camera's right
  // (0: light behind the volume, pi: behind the viewer). 0, pi/2 and pi are exact vectors.
  static protocol::Vec3 light_at(const protocol::Scene& s, double radians) {
    const glm::dvec3 view = view_of(s);
    const glm::dvec3 side = glm::normalize(glm::cross(view, glm::dvec3(0, 1, 0)));
    glm::dvec3 d = std::cos(radians) * view + std::sin(radians) * side;
    if (radians == 0.0) d = view;
    if (radians == 0.5 * M_PI) d = side;
    if (radians == M_PI) d = -view;
    return {d.x, d.y, d.z};
  }

  // Direction of pixel (px, py)'s eye ray (camera.glsl, perspective), so a light can be aimed
  // exactly along one ray: that pixel then sees the phase function's peak.
  static protocol::Vec3 pixel_direction(const scene::FrameSetup& f, int px, int py) {
    const double nx = 2.0 * (px + 0.5) / f.image.width - 1.0;
    const double ny = 1.0 - 2.0 * (py + 0.5) / f.image.height;
    const auto& c = f.camera;
    glm::dvec3 d =
        glm::normalize(c.forward + c.right * (nx * c.scale * c.aspect) + c.up * (ny * c.scale));
    return {d.x, d.y, d.z};
  }

  static image::Frame ref(const scene::FrameSetup& setup, const formats::Volume& volume,
                          double step_voxels = 0.5) {
    return reference::render(setup, volume, {.step_voxels = step_voxels});
  }

  // Every value finite, every alpha in [0, 1].
  static void expect_sane(const image::Frame& f, const std::string& what) {
    ASSERT_EQ(f.rgba.size(), std::size_t(f.width) * f.height * 4) << what;
    int bad_values = 0, bad_alpha = 0;
    for (std::size_t i = 0; i < f.rgba.size(); ++i) {
      if (!std::isfinite(f.rgba[i])) ++bad_values;
      if (i % 4 == 3 && !(f.rgba[i] >= 0.0f && f.rgba[i] <= 1.0f)) ++bad_alpha;
    }
    EXPECT_EQ(bad_values, 0) << what << ": non-finite values";
    EXPECT_EQ(bad_alpha, 0) << what << ": alpha outside [0, 1]";
  }

  static testing::FrameError report(const char* label, const std::string& what,
                                    const image::Frame& test, const image::Frame& against) {
    auto e = testing::compare(test, against);
    std::printf("    %-10s %-52s rel_rmse %.3e max_abs %.3e alpha %.2e (rel %.2e)\n", label,
                what.c_str(), e.relative_rmse, e.max_abs, e.alpha_max_abs, e.alpha_relative_rmse);
    return e;
  }
};

formats::Volume cloud(int size) {
  auto v = formats::make_builtin("cloud", size);
  EXPECT_TRUE(v);
  return *v;
}

formats::Volume constant_volume(std::array<int, 3> dims, const char* id) {
  formats::Volume v;
  v.dims = dims;
  v.spacing = {1.0, 1.0, 1.0};
  v.values.assign(v.voxel_count(), 1.0f);
  v.id = id;
  formats::update_range(v);
  return v;
}

std::string describe_g(double g, Normalization n, bool forward, bool from_tf) {
  char text[96];
  std::snprintf(text, sizeof text, "g %+.4f %-12s %s %s", g,
                n == Normalization::normalized ? "normalized" : "renormalized",
                forward ? "forward-lit" : "back-lit", from_tf ? "g(tf)" : "g const");
  return text;
}

// 1. Near-delta HG. The light is aimed exactly along the eye ray of pixel (25, 22), about 4
// degrees from the view centre and through the cloud (forward-lit: light behind the volume,
// theta = 0 there; back-lit: light behind the viewer, theta = 180), so the peak of either sign
// of g lands on a pixel. The phase factor of one ray is the same function of (d, l) in both
// renderers, evaluated without cancellation (phase.glsl), so the difference left is the
// slicer's quadrature of the light integral: the 1% target of the default quality plus the
// peak pixel's weight in the RMSE. Renormalized: < 2%. Normalized at |g| = 0.9999 the peak is
// (1 + g) / (4 pi (1 - g)^2) = 1.6e7 / sr on one pixel, which then carries the whole RMSE: < 5%.
// Measured (cloud 32, 40 px): renormalized <= 2.5e-3; normalized <= 4.4e-3, the peak pixel
// 1.1e7 (g = +0.9999, forward-lit) and 1.3e7 (g = -0.9999, back-lit) with finite frames.
// Constant g (one evaluation per ray) and g from the transfer function (per sample) agree.
TEST_F(HardCases, NearDeltaPhaseFunctions) {
  const formats::Volume volume = cloud(32);
  for (double magnitude : {0.99, 0.999, 0.9999}) {
    for (double sign : {1.0, -1.0}) {
      const double g = sign * magnitude;
      for (auto normalization : {Normalization::renormalized, Normalization::normalized}) {
        for (bool forward : {true, false}) {
          protocol::Scene s = base_scene();
          s.phase.normalization = normalization;
          s.phase.g = g;
          for (auto& p : s.transfer_function.points) p.g = g;
          const protocol::Vec3 peak = pixel_direction(setup_of(s, volume), 25, 22);
          s.light.direction = forward ? peak : protocol::Vec3{-peak[0], -peak[1], -peak[2]};
          const image::Frame reference = ref(setup_of(s, volume), volume);
          double peak_value = 0.0;
          for (int c = 0; c < 3; ++c)
            peak_value = std::max(peak_value, double(reference.pixel(25, 22)[c]));
          for (bool from_tf : {false, true}) {
            s.phase.g_source =
                from_tf ? protocol::GSource::transfer_function : protocol::GSource::constant;
            const std::string what = describe_g(g, normalization, forward, from_tf);
            render::FrameStats stats;
            const image::Frame frame = gpu(setup_of(s, volume), volume, &stats);
            expect_sane(frame, what);
            EXPECT_EQ(stats.phase_path, from_tf ? "per_sample_analytic" : "per_ray") << what;
            auto e = report("phase", what, frame, reference);
            const bool peaked = normalization == Normalization::normalized && magnitude > 0.9995;
            EXPECT_LT(e.relative_rmse, peaked ? 0.05 : 0.02)
                << what << " peak pixel " << peak_value;
            // Alpha is within the target too: the estimate measures it apart from the
            // radiance, which one peak pixel carries here (without it, 5.6e-2 off at one pixel
            // for g = -0.9999 normalized).
            EXPECT_LT(e.alpha_max_abs, 0.05) << what;
            EXPECT_LT(e.alpha_relative_rmse, 0.01) << what;
          }
          std::printf("      peak pixel radiance (reference) %.4g\n", peak_value);
        }
      }
    }
  }
}

// 2. Opacity 1 and 0 over a non-zero background. Opacity 0: the frame is exactly the
// background (no slice contributes, the clip box is empty). Opacity 1: orthographic, face on,
// so every ray enters the box through the z = +0.5 face, where the medium is opaque: each pixel
// is ambient * c(s) plus, where the light reaches the face, the Lommel-Seeliger limit
// c E p mu0 / (mu0 + mu) (slab.glsl; tests/gpu/test_closed_forms checks it against the closed
// form), in both renderers exact up to the colour of the face's skin (the cloud's value near
// the face varies slowly): within 1e-3 relative RMSE. Light parallel (the face unlit),
// perpendicular (grazing: unlit) and antiparallel (mu0 = 1) to the view are all tried.
TEST_F(HardCases, OpacityZeroAndOne) {
  const formats::Volume volume = cloud(32);
  for (double opacity : {0.0, 1.0}) {
    for (double radians : {0.0, 0.5 * M_PI, M_PI}) {
      protocol::Scene s = base_scene();
      s.camera.projection = Projection::orthographic;
      s.camera.position = {0.0, 0.0, 2.0};
      s.camera.height = 0.9;  // inside the face: every ray crosses the box
      s.transfer_function.points = {{0.0, {1, 1, 1}, opacity, 0.0},
                                    {1.0, {0.5, 0.7, 0.9}, opacity, 0.0}};
      s.image.background = {0.1, 0.2, 0.3, 0.5};
      s.light.direction = light_at(s, radians);
      char what[64];
      std::snprintf(what, sizeof what, "opacity %.0f light %.0f deg", opacity,
                    glm::degrees(radians));
      render::FrameStats stats;
      const image::Frame frame = gpu(setup_of(s, volume), volume, &stats);
      expect_sane(frame, what);
      if (opacity == 0.0) {
        int differing = 0;
        for (int i = 0; i < frame.width * frame.height; ++i)
          for (int c = 0; c < 4; ++c)
            if (frame.rgba[i * 4 + c] != float(s.image.background[c])) ++differing;
        EXPECT_EQ(differing, 0) << what;
        EXPECT_EQ(stats.occupied_fraction, 0.0) << what;
        std::printf("    %-10s %-52s %d values differ from the background\n", "opacity", what,
                    differing);
      } else {
        auto e = report("opacity", what, frame, ref(setup_of(s, volume), volume));
        EXPECT_LT(e.relative_rmse, 1e-3) << what;
        EXPECT_LT(e.alpha_max_abs, 1e-6) << what;
      }
    }
  }
}

// 3. opacity_unit_distance 1e-6 (every sample with a > 0 is opaque: optical depth ~1e4 per
// voxel) and 1e3 (optical depth ~1e-5 per voxel, nearly transparent): finite, alpha in
// [0, 1]. Tiny: the surface the slicer finds lies on its slice planes and the reference's on
// its ray steps, so silhouette pixels differ entirely; no reference bound, the error is
// reported. The large case's 1% bound against the reference is LargeUnitDistance...
// below (a renderer precision bug).
TEST_F(HardCases, ExtremeOpacityUnitDistance) {
  const formats::Volume volume = cloud(32);
  for (double unit : {1e-6, 1e3}) {
    protocol::Scene s = base_scene();
    s.transfer_function.opacity_unit_distance = unit;
    s.light.direction = light_at(s, glm::radians(60.0));
    char what[64];
    std::snprintf(what, sizeof what, "opacity_unit_distance %.0e", unit);
    const image::Frame frame = gpu(setup_of(s, volume), volume);
    expect_sane(frame, what);
    report("unit", what, frame, ref(setup_of(s, volume), volume));
  }
}

// BUG (renderer, shaders/eye_pass.comp): a nearly transparent medium misses the reference by
// an error proportional to opacity_unit_distance. The eye pass computes a sample's opacity as
// alpha = 1 - exp2(-od * d / u) in float32; for od * d / u ~ 1e-6 the subtraction keeps only
// ~2^-24 / 1e-6 of alpha's digits (catastrophic cancellation; an expm1-style form would not).
// Measured on this scene (cloud 32, 40 px, light 60 deg, defaults otherwise), relative RMSE
// vs the reference: u = 1: 6.8e-4, 10: 7.2e-4, 100: 2.4e-3, 1000: 2.1e-2 (bound 1e-2).
// Single scattering of a thin medium is nearly linear in the optical depth, which any slice
// count integrates well, so the bound is the 1% quality target.
TEST_F(HardCases, LargeUnitDistanceMatchesReference) {
  const formats::Volume volume = cloud(32);
  protocol::Scene s = base_scene();
  s.transfer_function.opacity_unit_distance = 1e3;
  s.light.direction = light_at(s, glm::radians(60.0));
  const image::Frame frame = gpu(setup_of(s, volume), volume);
  expect_sane(frame, "opacity_unit_distance 1e3");
  auto e = report("unit", "opacity_unit_distance 1e3", frame, ref(setup_of(s, volume), volume));
  EXPECT_LT(e.relative_rmse, 0.01);
}

// 4. Light exactly parallel (0), perpendicular (90 degrees: the boundary between the two
// slicing branches) and antiparallel (180) to the view, and each rotated by +-1e-6 rad. Each
// is the ordinary 1% quality target against the reference; the +-1e-6 pairs see the same
// integral (the phase moves by ~1e-6) through different slicing branches or axes: within the
// sum of their errors, 2%.
TEST_F(HardCases, DegenerateLightAngles) {
  const formats::Volume volume = cloud(32);
  for (double base : {0.0, 0.5 * M_PI, M_PI}) {
    image::Frame pair[2];
    for (int i = 0; i < 3; ++i) {
      const double delta = (i - 1) * 1e-6;
      protocol::Scene s = base_scene();
      s.light.direction = light_at(s, base + delta);
      char what[64];
      std::snprintf(what, sizeof what, "light %.0f deg %+.0e rad", glm::degrees(base), delta);
      render::FrameStats stats;
      image::Frame frame = gpu(setup_of(s, volume), volume, &stats);
      expect_sane(frame, what);
      auto e = report("angle", what, frame, ref(setup_of(s, volume), volume));
      EXPECT_LT(e.relative_rmse, 0.01)
          << what << " viewer side " << stats.plan.light_on_viewer_side;
      if (i != 1) pair[i / 2] = std::move(frame);
    }
    // At 90 degrees the two sides of the angle slice along different half-angle axes: each
    // frame is within the 1% target of the reference (above), with its own slab pattern, so
    // the two differ by up to the sum of their errors.
    auto e = report("angle", "  -1e-6 vs +1e-6 at " + std::to_string(int(glm::degrees(base) + 0.5)),
                    pair[0], pair[1]);
    EXPECT_LT(e.relative_rmse, 0.02) << glm::degrees(base);
  }
}

// 5. The camera at the centre of the cloud looking along +x: eye rays start inside the box
// (t_near clamped to 0) and the slicer starts each ray at the camera. Light in front of and
// behind the camera. Bound 2%: the default 1% target plus the nearest slices, which start
// at the camera and are the ones the perspective rays cross most obliquely.
TEST_F(HardCases, CameraInsideTheVolume) {
  const formats::Volume volume = cloud(32);
  for (double degrees : {50.0, 130.0}) {
    protocol::Scene s = base_scene();
    s.camera.position = {0.0, 0.0, 0.0};
    s.camera.target = {1.0, 0.0, 0.0};
    s.camera.fov_y_deg = 40.0;
    s.light.direction = light_at(s, glm::radians(degrees));
    char what[64];
    std::snprintf(what, sizeof what, "camera inside, light %.0f deg", degrees);
    const image::Frame frame = gpu(setup_of(s, volume), volume);
    expect_sane(frame, what);
    auto e = report("inside", what, frame, ref(setup_of(s, volume), volume));
    EXPECT_LT(e.relative_rmse, 0.02) << what;
  }
}

// 6. Degenerate volume shapes. A 64x64x1 slab (box 1 x 1 x 1/64) is about as thin as the
// slice spacing, so most rays cross it at one or two slice planes: finite and alpha in
// [0, 1], error reported. A 1x1x1 volume is a uniform cube (trilinear clamp-to-edge of one
// value). Its sharp faces make it the hardest case for the slab quadrature: with 320 slices
// (4x the default here) it matches the reference within 1%; the default plan misses 1% (see
// OneVoxelDefaultPlan...). The reference's step is relative to the smallest voxel,
// which here is the whole box, so 0.5 voxels would be two steps per ray; it runs at 1/128 of
// the box instead (1/128 vs 1/512 differ by 5e-6 relative RMSE).
TEST_F(HardCases, DegenerateVolumeShapes) {
  const formats::Volume slab = constant_volume({64, 64, 1}, "test:hard:slab");
  const formats::Volume voxel = constant_volume({1, 1, 1}, "test:hard:voxel");
  protocol::Scene s = base_scene();
  s.transfer_function.points = {{1.0, {0.9, 0.8, 0.7}, 0.3, 0.0}};
  s.light.direction = light_at(s, glm::radians(40.0));
  {
    render::FrameStats stats;
    const image::Frame frame = gpu(setup_of(s, slab), slab, &stats);
    expect_sane(frame, "slab 64x64x1");
    report("shape", "slab 64x64x1 (default plan)", frame, ref(setup_of(s, slab), slab));
    std::printf("      slices %d light %d\n", stats.plan.slices, stats.plan.light_resolution);
  }
  s.quality.slices = 320;
  s.quality.light_resolution = 320;
  for (double opacity : {0.05, 0.3, 0.9}) {
    s.transfer_function.points[0].opacity = opacity;
    char what[64];
    std::snprintf(what, sizeof what, "one voxel, opacity %.2f, 320 slices", opacity);
    const image::Frame frame = gpu(setup_of(s, voxel), voxel);
    expect_sane(frame, what);
    auto e = report("shape", what, frame, ref(setup_of(s, voxel), voxel, 1.0 / 128));
    EXPECT_LT(e.relative_rmse, 0.01) << what;
  }
}

// BUG (renderer plan, server/render/src/slicing.cpp): the default slice count misses the
// quality target (max_error 0.01) on a uniform cube. The floor of 80 slices across the box
// was calibrated on the cloud, whose density falls smoothly to 0 at the box; a uniform
// medium with sharp faces needs more. The same error appears for the 32^3 builtin box, so it
// is the sharp faces, not the one-voxel volume. Measured (1x1x1 value 1, TF one point at value
// 1 with colour (0.9, 0.8, 0.7), default u = 1, light 40 deg, 40 px), relative RMSE vs the
// reference: opacity 0.05: 1.06e-2, 0.3: 1.11e-2 (320 slices: 2.8e-3, 1280: 7.4e-4),
// 0.9: 2.03e-2.
TEST_F(HardCases, OneVoxelDefaultPlanMeetsTarget) {
  const formats::Volume voxel = constant_volume({1, 1, 1}, "test:hard:voxel");
  protocol::Scene s = base_scene();
  s.transfer_function.points = {{1.0, {0.9, 0.8, 0.7}, 0.3, 0.0}};
  s.light.direction = light_at(s, glm::radians(40.0));
  for (double opacity : {0.05, 0.3, 0.9}) {
    s.transfer_function.points[0].opacity = opacity;
    char what[64];
    std::snprintf(what, sizeof what, "one voxel, opacity %.2f, default plan", opacity);
    auto e = report("shape", what, gpu(setup_of(s, voxel), voxel),
                    ref(setup_of(s, voxel), voxel, 1.0 / 128));
    EXPECT_LT(e.relative_rmse, 0.01) << what;
  }
}

// 7. Radiance above the float16 maximum: intensity 1e6. In float32 the EXR round trip keeps
// every value bit for bit (EXR frames are float32). In float16 the frame buffer is RGBA16F;
// it must not hold NaN. Measured on lavapipe: every value above 65504 is stored as 65504
// (saturated, no Inf: Vulkan leaves the overflow rounding to the implementation, so Inf is
// not an error), so float16 frames under-report radiance above 65504.
TEST_F(HardCases, RadianceAboveTheFloat16Maximum) {
  const formats::Volume volume = cloud(32);
  protocol::Scene s = base_scene();
  s.light.intensity = 1e6;
  s.light.direction = light_at(s, glm::radians(20.0));
  const image::Frame frame = gpu(setup_of(s, volume), volume);
  expect_sane(frame, "float32, intensity 1e6");
  int above = 0;
  float largest = 0.0f;
  for (std::size_t i = 0; i < frame.rgba.size(); ++i)
    if (i % 4 != 3 && frame.rgba[i] > kHalfMax) ++above, largest = std::max(largest, frame.rgba[i]);
  EXPECT_GT(above, 0) << "the scene must exceed the float16 range";
  auto bytes = image::encode(frame, protocol::ImageFormat::exr, 1.0);
  ASSERT_TRUE(bytes) << bytes.error().message;
  auto decoded = image::decode(*bytes);
  ASSERT_TRUE(decoded) << decoded.error().message;
  ASSERT_EQ(decoded->rgba.size(), frame.rgba.size());
  int differing = 0;
  for (std::size_t i = 0; i < frame.rgba.size(); ++i)
    if (std::memcmp(&frame.rgba[i], &decoded->rgba[i], sizeof(float)) != 0) ++differing;
  EXPECT_EQ(differing, 0) << "EXR round trip";
  std::printf("    float32: %d values above 65504, largest %.6g; EXR round trip: %d differ\n",
              above, largest, differing);

  s.quality.precision = protocol::Precision::float16;
  render::FrameStats stats;
  const image::Frame half = gpu(setup_of(s, volume), volume, &stats);
  EXPECT_EQ(stats.precision, "float16");
  int nan = 0, inf = 0, clamped = 0;
  for (float v : half.rgba) {
    if (std::isnan(v)) ++nan;
    if (std::isinf(v)) ++inf;
    if (v == kHalfMax) ++clamped;
  }
  EXPECT_EQ(nan, 0) << "float16 frame";
  std::printf("    float16: %d NaN, %d Inf, %d at 65504 (float32 frame had %d above 65504)\n", nan,
              inf, clamped, above);
}

// 8. 3000 slices (the default would be ~80 here). The light pass keeps the running
// transmittance in float32 registers and writes each layer once, so float16 light buffers
// round each value once (relative 2^-11) rather than accumulating 3000 roundings: float16
// and float32 frames within 1e-2 relative RMSE. The light buffer is held at 96 texels across
// so 3000 layers stay cheap on lavapipe, and a renderer whose light-buffer budget holds 1000
// float16 (500 float32) layers keeps each chunk under the device's 2048 array layers (the
// default budget does not: ThousandsOfSlicesInOneChunk).
TEST_F(HardCases, ThousandsOfSlices) {
  const formats::Volume volume = cloud(32);
  auto chunked = render::Renderer::create(*context_, {.light_buffer_bytes = 96 * 96 * 2 * 1000});
  ASSERT_TRUE(chunked) << chunked.error().message;
  protocol::Scene s = base_scene();
  s.light.direction = light_at(s, glm::radians(120.0));
  s.quality.slices = 3000;
  s.quality.light_resolution = 96;
  auto full = (*chunked)->render(setup_of(s, volume), volume);
  s.quality.precision = protocol::Precision::float16;
  auto half = (*chunked)->render(setup_of(s, volume), volume);
  ASSERT_TRUE(full && half);
  expect_sane(full->frame, "3000 slices float32");
  expect_sane(half->frame, "3000 slices float16");
  EXPECT_EQ(half->stats.precision, "float16");
  auto e = report("slices", "3000 slices float16 vs float32", half->frame, full->frame);
  std::printf("      slices %d, chunks %d (float32) %d (float16), light %d\n",
              half->stats.plan.slices, full->stats.plan.chunks, half->stats.plan.chunks,
              half->stats.plan.light_resolution);
  EXPECT_GT(full->stats.plan.slices, 1000);
  EXPECT_GT(half->stats.plan.chunks, 1);
  EXPECT_LT(e.relative_rmse, 1e-2);
}

// BUG (renderer, server/render/src/slicing.cpp plan_slicing / renderer.cpp): the chunk size
// is bounded only by the light-buffer byte budget, not by the device's maxImageArrayLayers.
// quality.slices 3000 with light_resolution 96 on the 32^3 cloud (light 120 deg) fits one
// chunk of 3000 layers in 256 MiB, and vkCreateImage fails validation:
// VUID-VkImageCreateInfo-arrayLayers-02256 "arrayLayers=3000 exceeds allowable maximum
// supported by format of 2048" (for the R32F and the R16F buffers alike). Lavapipe renders it
// anyway (float16 vs float32 relative RMSE 4.3e-4); another driver may fail or corrupt memory.
TEST_F(HardCases, ThousandsOfSlicesInOneChunk) {
  const formats::Volume volume = cloud(32);
  protocol::Scene s = base_scene();
  s.light.direction = light_at(s, glm::radians(120.0));
  s.quality.slices = 3000;
  s.quality.light_resolution = 96;
  render::FrameStats stats;
  const image::Frame frame = gpu(setup_of(s, volume), volume, &stats);
  expect_sane(frame, "3000 slices, one chunk");
  std::printf("      slices %d chunks %d chunk_slices %d\n", stats.plan.slices, stats.plan.chunks,
              stats.plan.chunk_slices);
}

}  // namespace
}  // namespace penumbra
