// plan_slicing: the half-angle axis and its branch, slice coverage and spacing, the light
// buffer's basis, size and chunking (DESIGN.md 1, "Slicing"). The expectations are derived
// here from the design's definitions, not by calling the planner's own helpers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "penumbra/render/slicing.h"

namespace penumbra::render {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Light-dependent opacity, constant colour: opacity 0 at value 0 rising to max_opacity at 1,
// a slab of 1/64 world units (4 voxels of a 256^3 volume) thick.
scene::FrameSetup make_setup(glm::dvec3 view, glm::dvec3 light_direction,
                             double max_opacity = 0.15) {
  scene::FrameSetup setup;
  setup.camera.forward = glm::normalize(view);
  setup.light.direction = glm::normalize(light_direction);
  setup.tf.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 1, 1}, max_opacity, 0.0}};
  setup.tf.opacity_unit_distance = 1.0 / 64.0;
  return setup;
}

SlicingPlan plan(const scene::FrameSetup& setup, glm::ivec3 dims = glm::ivec3(256),
                 const SlicingLimits& limits = {}) {
  return plan_slicing(setup, dims, -setup.box_half, setup.box_half, limits);
}

SlicingPlan plan_clipped(const scene::FrameSetup& setup, glm::ivec3 dims, glm::dvec3 clip_min,
                         glm::dvec3 clip_max, const SlicingLimits& limits = {}) {
  return plan_slicing(setup, dims, clip_min, clip_max, limits);
}

// The half-angle vector of DESIGN.md 1: between the view direction and the light's travel
// (-direction) when the light is on the viewer's side, between the inverted view and the
// light's travel otherwise.
glm::dvec3 expected_axis(glm::dvec3 view, glm::dvec3 light_direction) {
  const bool viewer_side =
      view.x * light_direction.x + view.y * light_direction.y + view.z * light_direction.z <= 0.0;
  const glm::dvec3 half = viewer_side ? view - light_direction : -view - light_direction;
  return half / std::sqrt(half.x * half.x + half.y * half.y + half.z * half.z);
}

// Extremes of dot(corner, axis) over the 8 corners of [lo, hi].
std::pair<double, double> projected_extent(glm::dvec3 lo, glm::dvec3 hi, glm::dvec3 axis) {
  double low = 1e300, high = -1e300;
  for (double x : {lo.x, hi.x}) {
    for (double y : {lo.y, hi.y}) {
      for (double z : {lo.z, hi.z}) {
        const double p = x * axis.x + y * axis.y + z * axis.z;
        low = std::min(low, p);
        high = std::max(high, p);
      }
    }
  }
  return {low, high};
}

bool finite(glm::dvec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// Roughly uniform unit vectors (Fibonacci sphere), plus the axes and the cube diagonals, where
// degenerate bases and exact ties live.
std::vector<glm::dvec3> directions(int spiral_count) {
  std::vector<glm::dvec3> out;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < spiral_count; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / spiral_count;
    const double r = std::sqrt(1.0 - z * z);
    out.push_back({r * std::cos(golden * i), r * std::sin(golden * i), z});
  }
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {1.0, -1.0}) {
      glm::dvec3 d(0.0);
      d[axis] = sign;
      out.push_back(d);
    }
  }
  for (double x : {1.0, -1.0}) {
    for (double y : {1.0, -1.0}) {
      for (double z : {1.0, -1.0}) out.push_back(glm::normalize(glm::dvec3(x, y, z)));
    }
  }
  return out;
}

std::string describe(glm::dvec3 v) {
  return "(" + std::to_string(v.x) + ", " + std::to_string(v.y) + ", " + std::to_string(v.z) + ")";
}

// ---- Axis and branch ----------------------------------------------------------------------

TEST(Slicing, BranchAndAxisFollowHalfAngleOverAllDirections) {
  const std::vector<glm::dvec3> dirs = directions(40);
  for (const glm::dvec3& view : dirs) {
    for (const glm::dvec3& light : dirs) {
      const scene::FrameSetup setup = make_setup(view, light);
      const glm::dvec3 v = setup.camera.forward, l = setup.light.direction;
      const SlicingPlan p = plan(setup);
      SCOPED_TRACE("view " + describe(v) + ", light " + describe(l));
      EXPECT_EQ(p.light_on_viewer_side, glm::dot(v, l) <= 0.0);
      const glm::dvec3 axis = expected_axis(v, l);
      EXPECT_NEAR(glm::length(p.axis), 1.0, 1e-12);
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(p.axis[i], axis[i], 1e-12);
      // Light order is ascending s, and the axis lies between the (possibly inverted) view
      // and the light's travel.
      EXPECT_GT(glm::dot(p.axis, -l), 0.0);
      if (p.light_on_viewer_side) {
        EXPECT_GE(glm::dot(p.axis, v), -1e-12);
      } else {
        EXPECT_LE(glm::dot(p.axis, v), 1e-12);
      }
    }
  }
}

TEST(Slicing, HandComputedAxes) {
  const double h = 1.0 / std::sqrt(2.0);
  struct Case {
    glm::dvec3 view, light, axis;
    bool viewer_side;
  };
  const Case cases[] = {
      // Light behind the viewer: s is the view direction itself.
      {{0, 0, -1}, {0, 0, 1}, {0, 0, -1}, true},
      // Light behind the volume, shining at the viewer: s is the light's travel.
      {{0, 0, -1}, {0, 0, -1}, {0, 0, 1}, false},
      // Light overhead at 90 degrees: the viewer-side half angle of (0,0,-1) and (0,-1,0).
      {{0, 0, -1}, {0, 1, 0}, {0, -h, -h}, true},
      // 45 degrees behind the volume: half angle of (0,0,1) and the travel (0,-h,h).
      {{0, 0, -1}, {0, h, -h}, glm::normalize(glm::dvec3(0, -h, 1 + h)), false},
  };
  for (const Case& c : cases) {
    const SlicingPlan p = plan(make_setup(c.view, c.light));
    SCOPED_TRACE("view " + describe(c.view) + ", light " + describe(c.light));
    EXPECT_EQ(p.light_on_viewer_side, c.viewer_side);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(p.axis[i], c.axis[i], 1e-12);
  }
}

TEST(Slicing, ExactlyNinetyDegreesIsViewerSide) {
  const double h = 1.0 / std::sqrt(2.0);
  // Pairs whose dot product is exactly 0 in floating point.
  const std::pair<glm::dvec3, glm::dvec3> pairs[] = {
      {{0, 0, -1}, {0, 1, 0}}, {{1, 0, 0}, {0, 0, 1}},  {{0, 1, 0}, {-1, 0, 0}},
      {{h, -h, 0}, {h, h, 0}}, {{h, h, 0}, {0, 0, -1}}, {{0, 0, 1}, {h, -h, 0}},
  };
  for (const auto& [view, light] : pairs) {
    const scene::FrameSetup setup = make_setup(view, light);
    ASSERT_EQ(glm::dot(setup.camera.forward, setup.light.direction), 0.0);
    const SlicingPlan p = plan(setup);
    SCOPED_TRACE("view " + describe(view) + ", light " + describe(light));
    EXPECT_TRUE(p.light_on_viewer_side);
    const glm::dvec3 axis = glm::normalize(setup.camera.forward - setup.light.direction);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(p.axis[i], axis[i], 1e-12);
    EXPECT_GT(glm::dot(p.axis, -setup.light.direction), 0.0);
  }
}

TEST(Slicing, BranchesFlipWithinAMicroradianOfNinetyDegrees) {
  const glm::dvec3 views[] = {
      {0, 0, -1}, glm::normalize(glm::dvec3(1, 2, 3)), glm::normalize(glm::dvec3(-0.3, 0.9, -0.1))};
  for (const glm::dvec3& raw_view : views) {
    const glm::dvec3 view = glm::normalize(raw_view);
    // A unit vector perpendicular to the view, tilted 1e-6 toward or away from it.
    const glm::dvec3 helper = std::abs(view.y) < 0.9 ? glm::dvec3(0, 1, 0) : glm::dvec3(1, 0, 0);
    const glm::dvec3 perpendicular = glm::normalize(helper - glm::dot(helper, view) * view);
    for (double tilt : {1e-6, -1e-6}) {
      const scene::FrameSetup setup = make_setup(view, perpendicular + tilt * view);
      const SlicingPlan p = plan(setup);
      SCOPED_TRACE("view " + describe(view) + ", tilt " + std::to_string(tilt));
      // tilt > 0: the light leans toward the view direction, i.e. behind the volume.
      EXPECT_EQ(p.light_on_viewer_side, tilt < 0.0);
      EXPECT_TRUE(finite(p.axis));
      EXPECT_NEAR(glm::length(p.axis), 1.0, 1e-12);
      EXPECT_GT(glm::dot(p.axis, -setup.light.direction), 0.0);
      const glm::dvec3 axis = expected_axis(setup.camera.forward, setup.light.direction);
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(p.axis[i], axis[i], 1e-12);
      EXPECT_TRUE(std::isfinite(p.light_step));
      EXPECT_GT(p.slices, 0);
    }
  }
}

// ---- Light step and light-plane basis -----------------------------------------------------

TEST(Slicing, LightStepAndLightBasis) {
  const double r2 = 1.0 / std::sqrt(2.0), r3 = 1.0 / std::sqrt(3.0);
  std::vector<glm::dvec3> lights = {{1, 0, 0},      {-1, 0, 0},     {0, 1, 0},
                                    {0, -1, 0},     {0, 0, 1},      {0, 0, -1},
                                    {r2, r2, 0},    {0, -r2, r2},   {r2, 0, -r2},
                                    {r3, r3, r3},   {-r3, r3, -r3}, {0.9, std::sqrt(1 - 0.81), 0},
                                    {0.8, 0.6, 0.0}};
  for (const glm::dvec3& d : directions(12)) lights.push_back(d);
  const glm::dvec3 views[] = {{0, 0, -1}, {1, 0, 0}, glm::normalize(glm::dvec3(-2, -1.5, -2.5))};
  for (const glm::dvec3& view : views) {
    for (const glm::dvec3& light : lights) {
      const scene::FrameSetup setup = make_setup(view, light);
      const glm::dvec3 l = setup.light.direction;
      const SlicingPlan p = plan(setup);
      SCOPED_TRACE("view " + describe(view) + ", light " + describe(l));
      const glm::dvec3 axis = expected_axis(setup.camera.forward, l);
      const double cos_light = -(axis.x * l.x + axis.y * l.y + axis.z * l.z);
      ASSERT_GT(cos_light, 0.0);
      EXPECT_NEAR(p.light_step, p.spacing / cos_light, 1e-12 * p.light_step);
      EXPECT_GE(p.light_step, p.spacing * (1.0 - 1e-12));  // never shorter than the spacing

      EXPECT_TRUE(finite(p.light_u) && finite(p.light_v));
      EXPECT_NEAR(glm::dot(p.light_u, p.light_u), 1.0, 1e-12);
      EXPECT_NEAR(glm::dot(p.light_v, p.light_v), 1.0, 1e-12);
      EXPECT_NEAR(glm::dot(p.light_u, p.light_v), 0.0, 1e-12);
      EXPECT_NEAR(glm::dot(p.light_u, l), 0.0, 1e-12);
      EXPECT_NEAR(glm::dot(p.light_v, l), 0.0, 1e-12);

      // The light buffer's extent holds the whole clip box seen from the light.
      const auto [u_lo, u_hi] = projected_extent(p.clip_min, p.clip_max, p.light_u);
      const auto [v_lo, v_hi] = projected_extent(p.clip_min, p.clip_max, p.light_v);
      EXPECT_LE(p.u_min, u_lo + 1e-12);
      EXPECT_GE(p.u_max, u_hi - 1e-12);
      EXPECT_LE(p.v_min, v_lo + 1e-12);
      EXPECT_GE(p.v_max, v_hi - 1e-12);
    }
  }
}

// ---- Coverage and spacing -----------------------------------------------------------------

void expect_planes_cover(const SlicingPlan& p, glm::dvec3 clip_min, glm::dvec3 clip_max) {
  ASSERT_GT(p.slices, 0);
  ASSERT_GT(p.spacing, 0.0);
  const auto [lo, hi] = projected_extent(clip_min, clip_max, p.axis);
  EXPECT_LE(p.first_plane - 0.5 * p.spacing, lo + 1e-9);
  EXPECT_GE(p.first_plane + (p.slices - 0.5) * p.spacing, hi - 1e-9);
}

TEST(Slicing, PlanesCoverTheClipBoxAlongTheAxis) {
  struct Box {
    glm::dvec3 half;
    glm::ivec3 dims;
    glm::dvec3 clip_min, clip_max;
  };
  const Box boxes[] = {
      {glm::dvec3(0.5), glm::ivec3(64), glm::dvec3(-0.5), glm::dvec3(0.5)},
      {glm::dvec3(0.5), glm::ivec3(64), {-0.2, -0.1, 0.0}, {0.3, 0.4, 0.5}},
      {{0.5, 0.25, 0.125}, {128, 64, 32}, {-0.5, -0.25, -0.125}, {0.5, 0.25, 0.125}},
      {{0.5, 0.25, 0.125}, {40, 20, 10}, {0.1, -0.2, -0.125}, {0.45, 0.0, 0.1}},
      {glm::dvec3(0.5), glm::ivec3(32), glm::dvec3(0.25), glm::dvec3(0.25 + 1e-3)},
  };
  const std::vector<glm::dvec3> dirs = directions(16);
  for (const Box& box : boxes) {
    for (const glm::dvec3& view : dirs) {
      for (const glm::dvec3& light : dirs) {
        for (std::optional<int> slices : {std::optional<int>{}, std::optional<int>{37}}) {
          scene::FrameSetup setup = make_setup(view, light);
          setup.box_half = box.half;
          setup.quality.slices = slices;
          const SlicingPlan p = plan_clipped(setup, box.dims, box.clip_min, box.clip_max);
          SCOPED_TRACE("box " + describe(box.half) + ", clip " + describe(box.clip_min) + " to " +
                       describe(box.clip_max) + ", view " + describe(view) + ", light " +
                       describe(light) + ", slices " + (slices ? std::to_string(*slices) : "auto"));
          expect_planes_cover(p, box.clip_min, box.clip_max);
          EXPECT_EQ(p.clip_min, box.clip_min);
          EXPECT_EQ(p.clip_max, box.clip_max);
        }
      }
    }
  }
}

TEST(Slicing, ExplicitSlicesSpanTheWholeBox) {
  const glm::dvec3 halves[] = {glm::dvec3(0.5), {0.5, 0.25, 0.125}};
  for (const glm::dvec3& half : halves) {
    for (const glm::dvec3& view : directions(10)) {
      for (const glm::dvec3& light : directions(10)) {
        for (int slices : {1, 7, 100, 256, 4096}) {
          scene::FrameSetup setup = make_setup(view, light);
          setup.box_half = half;
          setup.quality.slices = slices;
          const SlicingPlan p = plan(setup, {128, 64, 32});
          SCOPED_TRACE("view " + describe(view) + ", light " + describe(light) + ", slices " +
                       std::to_string(slices));
          // The box's extent along a unit axis a is 2 * sum_i |a_i| * half_i.
          const glm::dvec3 a = expected_axis(setup.camera.forward, setup.light.direction);
          const double extent =
              2.0 * (std::abs(a.x) * half.x + std::abs(a.y) * half.y + std::abs(a.z) * half.z);
          EXPECT_NEAR(p.spacing, extent / slices, 1e-12 * extent / slices);
          EXPECT_EQ(p.slices, slices);
          expect_planes_cover(p, -half, half);

          // A smaller non-empty region keeps the spacing and needs no more planes.
          const SlicingPlan clipped = plan_clipped(setup, {128, 64, 32}, -0.5 * half, half);
          EXPECT_NEAR(clipped.spacing, extent / slices, 1e-12 * extent / slices);
          EXPECT_LE(clipped.slices, slices);
          expect_planes_cover(clipped, -0.5 * half, half);
        }
      }
    }
  }
}

TEST(Slicing, ExplicitLightResolutionHonouredAndClamped) {
  scene::FrameSetup setup = make_setup({0, 0, -1}, {0.48, 0.8, 0.36});
  for (int resolution : {8, 16, 300, 1024, 2048}) {
    setup.quality.light_resolution = resolution;
    EXPECT_EQ(plan(setup).light_resolution, resolution);
    SlicingLimits limits;
    limits.max_light_resolution = 512;
    EXPECT_EQ(plan(setup, glm::ivec3(256), limits).light_resolution, std::min(resolution, 512));
  }
  // An automatic choice obeys the limit too.
  setup.quality.light_resolution.reset();
  SlicingLimits limits;
  limits.max_light_resolution = 20;
  EXPECT_LE(plan(setup, glm::ivec3(256), limits).light_resolution, 20);
}

TEST(Slicing, SlicesClampedToMaxSlices) {
  scene::FrameSetup setup = make_setup({0, 0, -1}, {0.48, 0.8, 0.36}, 0.9);
  SlicingLimits limits;
  limits.max_slices = 50;
  setup.quality.slices = 400;
  EXPECT_EQ(plan(setup, glm::ivec3(256), limits).slices, 50);
  setup.quality.slices.reset();
  ASSERT_GT(plan(setup).slices, 50);
  EXPECT_EQ(plan(setup, glm::ivec3(256), limits).slices, 50);
}

// Disabled until plan_slicing widens the spacing when it clamps the count: today it keeps the
// spacing and drops planes, so the clamped planes cover only the middle of the box (1024^3,
// opaque medium, max_error 1e-4: [-0.5, 0.5] of [-0.80, 0.80] along s) and the rest of the
// volume is never drawn.
TEST(Slicing, ClampedPlansStillCoverTheBox) {
  scene::FrameSetup setup = make_setup({0, 0, -1}, {0.48, 0.8, 0.36}, 1.0);
  setup.quality.max_error = 1e-4;
  const SlicingPlan fine = plan(setup, glm::ivec3(1024));
  EXPECT_EQ(fine.slices, SlicingLimits{}.max_slices);
  expect_planes_cover(fine, -setup.box_half, setup.box_half);

  SlicingLimits limits;
  limits.max_slices = 50;
  setup.quality.max_error = 0.01;
  for (std::optional<int> slices : {std::optional<int>{}, std::optional<int>{400}}) {
    setup.quality.slices = slices;
    const SlicingPlan p = plan(setup, glm::ivec3(256), limits);
    EXPECT_EQ(p.slices, 50);
    expect_planes_cover(p, -setup.box_half, setup.box_half);
  }
}

// ---- Automatic choice ---------------------------------------------------------------------

TEST(Slicing, HalvingMaxErrorAddsAboutSqrtTwoSlices) {
  struct Case {
    glm::dvec3 view, light;
    double opacity;
  };
  // Either way the per-voxel density, not the floor on the slice count, sets the spacing:
  // a sparse medium sliced diagonally (extent sqrt 2) and a dense one sliced along z.
  const Case cases[] = {{{0, 0, -1}, {0, 1, 0}, 0.15}, {{0, 0, -1}, {0, 0, 1}, 0.9}};
  for (const Case& c : cases) {
    scene::FrameSetup setup = make_setup(c.view, c.light, c.opacity);
    int previous = 0;
    for (double max_error = 0.04; max_error > 0.0006; max_error /= 2.0) {
      setup.quality.max_error = max_error;
      const SlicingPlan p = plan(setup);
      SCOPED_TRACE("opacity " + std::to_string(c.opacity) + ", max_error " +
                   std::to_string(max_error));
      EXPECT_EQ(p.early_termination, 0.1 * max_error);
      if (previous > 0) {
        EXPECT_GT(p.slices, previous);
        const double ratio = double(p.slices) / previous;
        EXPECT_GE(ratio, 1.3);
        EXPECT_LE(ratio, 1.5);
      }
      previous = p.slices;
    }
  }
}

// Each slab is integrated in closed form for its extinction (slab.glsl), so a dense medium
// needs no more slices than a thin one for the same target: the plan follows the volume's
// resolution, not its density (tests/gpu/test_closed_forms: 5 nepers per voxel within 1% at
// the thin medium's count).
TEST(Slicing, DenseMediaGetNoMoreSlicesThanThinOnes) {
  for (const glm::dvec3& view : directions(8)) {
    for (const glm::dvec3& light : directions(8)) {
      for (double max_error : {0.05, 0.01, 0.002}) {
        scene::FrameSetup sparse = make_setup(view, light, 0.05);
        scene::FrameSetup dense = make_setup(view, light, 1.0);
        sparse.quality.max_error = dense.quality.max_error = max_error;
        SCOPED_TRACE("view " + describe(view) + ", light " + describe(light) + ", max_error " +
                     std::to_string(max_error));
        EXPECT_EQ(plan(dense).slices, plan(sparse).slices);
        EXPECT_EQ(plan(dense).light_resolution, plan(sparse).light_resolution);
      }
    }
  }
}

TEST(Slicing, SmallVolumesGetAtLeastEightySlicesAtOnePercent) {
  for (const glm::dvec3& view : directions(12)) {
    for (const glm::dvec3& light : directions(12)) {
      for (double opacity : {0.05, 0.15, 0.9}) {
        const scene::FrameSetup setup = make_setup(view, light, opacity);
        SCOPED_TRACE("view " + describe(view) + ", light " + describe(light) + ", opacity " +
                     std::to_string(opacity));
        EXPECT_GE(plan(setup, glm::ivec3(40)).slices, 80);
      }
    }
  }
}

TEST(Slicing, AutomaticLightResolutionInRange) {
  for (int size : {4, 40, 256, 1024}) {
    for (double max_error : {1.0, 0.1, 0.01, 0.0001}) {
      for (double opacity : {0.0, 0.05, 0.9, 1.0}) {
        for (const glm::dvec3& light : directions(6)) {
          scene::FrameSetup setup = make_setup({0, 0, -1}, light, opacity);
          setup.quality.max_error = max_error;
          const SlicingPlan p = plan(setup, glm::ivec3(size));
          SCOPED_TRACE("size " + std::to_string(size) + ", max_error " + std::to_string(max_error) +
                       ", opacity " + std::to_string(opacity) + ", light " + describe(light));
          EXPECT_GE(p.light_resolution, 8);
          EXPECT_LE(p.light_resolution, 1024);
          EXPECT_GT(p.slices, 0);
          EXPECT_TRUE(std::isfinite(p.spacing) && p.spacing > 0.0);
        }
      }
    }
  }
}

// ---- Chunking and early termination -------------------------------------------------------

TEST(Slicing, ChunksFitTheLightBufferBound) {
  const std::uint64_t budgets[] = {1, 100'000, 1u << 20, 3u << 20, 256ull << 20};
  for (std::uint64_t bytes : budgets) {
    for (int texel_bytes : {2, 4}) {
      for (int resolution : {16, 256, 700, 2048}) {
        for (int slices : {1, 3, 100, 1000}) {
          scene::FrameSetup setup = make_setup({0, 0, -1}, {0.48, 0.8, 0.36});
          setup.quality.slices = slices;
          setup.quality.light_resolution = resolution;
          SlicingLimits limits;
          limits.light_buffer_bytes = bytes;
          limits.light_texel_bytes = texel_bytes;
          const SlicingPlan p = plan(setup, glm::ivec3(256), limits);
          SCOPED_TRACE("bytes " + std::to_string(bytes) + ", texel " + std::to_string(texel_bytes) +
                       ", resolution " + std::to_string(resolution) + ", slices " +
                       std::to_string(slices));
          ASSERT_EQ(p.slices, slices);
          const std::uint64_t layer = std::uint64_t(resolution) * resolution * texel_bytes;
          EXPECT_GE(p.chunk_slices, 1);
          EXPECT_LE(p.chunk_slices, p.slices);
          if (p.chunk_slices != 1) {
            EXPECT_LE(p.chunk_slices * layer, bytes);
          }
          // No smaller a chunk than the bound requires.
          if (p.chunk_slices < p.slices) {
            EXPECT_GT((p.chunk_slices + 1) * layer, bytes);
          }
          EXPECT_EQ(p.chunks, (p.slices + p.chunk_slices - 1) / p.chunk_slices);
          EXPECT_GE(p.chunks * p.chunk_slices, p.slices);
          EXPECT_LT((p.chunks - 1) * p.chunk_slices, p.slices);
        }
      }
    }
  }
}

TEST(Slicing, EarlyTerminationIsATenthOfTheErrorTarget) {
  for (double max_error : {1.0, 0.1, 0.01, 0.003, 1e-5}) {
    scene::FrameSetup setup = make_setup({0, 0, -1}, {0.48, 0.8, 0.36});
    setup.quality.max_error = max_error;
    EXPECT_DOUBLE_EQ(plan(setup).early_termination, 0.1 * max_error);
  }
}

}  // namespace
}  // namespace penumbra::render
