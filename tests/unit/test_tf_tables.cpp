// The CPU side of pre-integration and empty-space skipping (server/render/src/tf_tables.h):
// cumulative transfer-function integrals against direct quadrature, their float hi/lo split,
// the brick occupancy against brute force over the sampled table, and the feature width that
// switches pre-integration on.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "bricks.h"
#include "tf_tables.h"

namespace penumbra::render {
namespace {

scene::TransferFunctionSetup spike() {
  scene::TransferFunctionSetup tf;
  tf.points = {{0.0, {1.0, 0.5, 0.2}, 0.0, 0.0},
               {0.49, {1.0, 0.5, 0.2}, 0.0, 0.0},
               {0.5, {0.2, 0.4, 1.0}, 0.9, 0.0},
               {0.51, {1.0, 0.5, 0.2}, 0.0, 0.0},
               {1.0, {0.3, 0.3, 0.3}, 0.2, 0.0}};
  return tf;
}

double od_bits(double a) { return a >= 1.0 ? kPreintegrationOdCap : -std::log2(1.0 - a); }

// F(i) reconstructed from the hi/lo pair must equal the trapezoid sum of the table's od in
// double to float32's relative precision of the *difference* between nearby entries.
TEST(TfTables, CumulativeIntegralsMatchDirectSums) {
  const auto tf = spike();
  const TfTables t = build_tf_tables(tf);
  ASSERT_EQ(int(t.integral_a.size()), kTfEntries);
  double f = 0.0, g_r = 0.0;
  double prev_od = 0.0, prev_q = 0.0;
  for (int i = 0; i < kTfEntries; ++i) {
    const scene::TfSample s =
        tf.evaluate(t.first_value + (t.last_value - t.first_value) * i / (kTfEntries - 1));
    const double od = od_bits(s.opacity), q = od * double(float(s.color.r));
    if (i > 0) {
      f += 0.5 * (prev_od + od);
      g_r += 0.5 * (prev_q + q);
    }
    prev_od = od;
    prev_q = q;
    const double stored_f = double(t.integral_a[i].x) + double(t.integral_a[i].y);
    const double stored_g = double(t.integral_a[i].z) + double(t.integral_a[i].w);
    ASSERT_NEAR(stored_f, f, 1e-8 * std::max(1.0, f)) << i;  // float32 alone: ~6e-8
    ASSERT_NEAR(stored_g, g_r, 1e-7 * std::max(1e-3, g_r)) << i;
  }
}

// The difference of two entries near the top of a large sum keeps its digits: a plain float
// sum would lose ~2^-24 of the total.
TEST(TfTables, DifferencesKeepTheirPrecisionWhereSumsAreLarge) {
  scene::TransferFunctionSetup tf;
  tf.points = {{0.0, {1, 1, 1}, 0.999, 0.0},  // od ~10 bits per entry below 0.5
               {0.5, {1, 1, 1}, 0.999, 0.0},
               {0.5001, {1, 1, 1}, 0.001, 0.0},  // then ~1.4e-3 bits per entry
               {1.0, {1, 1, 1}, 0.001, 0.0}};
  const TfTables t = build_tf_tables(tf);
  const int a = kTfEntries - 100, b = kTfEntries - 1;
  const double hi = double(t.integral_a[b].x) - double(t.integral_a[a].x);
  const double lo = double(t.integral_a[b].y) - double(t.integral_a[a].y);
  const double expected = od_bits(0.001) * (b - a);
  EXPECT_NEAR(hi + lo, expected, 1e-5 * expected);
  // The same difference from the float sums alone is off by far more than 1e-5.
  EXPECT_GT(std::abs(hi - expected), 1e-5 * expected);
}

// Opaque entries stay finite (capped) in the integrals.
TEST(TfTables, OpaqueEntriesStayFinite) {
  scene::TransferFunctionSetup tf;
  tf.points = {{0.0, {1, 1, 1}, 1.0, 0.0}, {1.0, {1, 1, 1}, 1.0, 0.0}};
  const TfTables t = build_tf_tables(tf);
  for (const auto& v : t.integral_a) ASSERT_TRUE(std::isfinite(v.x) && std::isfinite(v.y));
  EXPECT_GT(t.color_opacity[0].a, 1e30f);  // the sampled table keeps a = 1 exactly opaque
}

// A brick is empty exactly when every table entry its value range touches is transparent:
// checked against brute force over random ranges.
TEST(TfTables, OccupancyMatchesBruteForceOverTheTable) {
  const auto tf = spike();
  const TfTables t = build_tf_tables(tf);
  BrickGrid grid;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> value(-0.2f, 1.2f);
  for (int i = 0; i < 2000; ++i) {
    float a = value(rng), b = value(rng);
    if (a > b) std::swap(a, b);
    if (i % 3 == 0) b = a + 0.001f * (i % 7);  // narrow ranges near the spike's edges
    grid.lo.push_back(a);
    grid.hi.push_back(b);
  }
  const auto occupied = brick_occupancy(grid, t);
  const double scale = (kTfEntries - 1) / (t.last_value - t.first_value);
  for (std::size_t i = 0; i < grid.lo.size(); ++i) {
    const double xa = std::clamp((grid.lo[i] - t.first_value) * scale, 0.0, kTfEntries - 1.0);
    const double xb = std::clamp((grid.hi[i] - t.first_value) * scale, 0.0, kTfEntries - 1.0);
    bool any = false;
    for (int e = int(std::floor(xa)); e <= int(std::ceil(xb)); ++e)
      any = any || t.color_opacity[e].a > 0.0f;
    ASSERT_EQ(bool(occupied[i]), any) << grid.lo[i] << " .. " << grid.hi[i];
  }
  // Values exactly at a transparent control point next to a rising segment stay empty.
  grid.lo = {0.0f};
  grid.hi = {0.0f};
  EXPECT_EQ(brick_occupancy(grid, t)[0], 0);
}

TEST(TfTables, NarrowestOpacityFeature) {
  EXPECT_NEAR(narrowest_opacity_feature(spike()), 0.01, 1e-12);
  scene::TransferFunctionSetup flat;
  flat.points = {{0.0, {1, 1, 1}, 0.3, 0.0}, {1.0, {0, 0, 0}, 0.3, 0.0}};
  EXPECT_TRUE(std::isinf(narrowest_opacity_feature(flat)));  // colour changes do not count
}

}  // namespace
}  // namespace penumbra::render
