// Builtin volumes: shapes, ids, ranges, determinism and errors (DESIGN.md 2a).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>

#include "penumbra/formats/volume.h"

namespace penumbra::formats {
namespace {

// FNV-1a over the float bit patterns: equal hashes mean bit-identical values.
std::uint64_t hash_values(const Volume& volume) {
  std::uint64_t h = 1469598103934665603ull;
  for (float v : volume.values) {
    std::uint32_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    h = (h ^ bits) * 1099511628211ull;
  }
  return h;
}

// Voxel centre of index i along an axis of n voxels, box coordinates.
double centre(int i, int n) { return (i + 0.5) / n - 0.5; }

TEST(Dtype, Names) {
  EXPECT_EQ(to_string(Dtype::uint8), "uint8");
  EXPECT_EQ(to_string(Dtype::uint16), "uint16");
  EXPECT_EQ(to_string(Dtype::float32), "float32");
}

TEST(UpdateRange, MinAndMax) {
  Volume volume;
  volume.dims = {2, 2, 1};
  volume.values = {3.0f, -1.5f, 7.25f, 0.0f};
  update_range(volume);
  EXPECT_EQ(volume.range[0], -1.5f);
  EXPECT_EQ(volume.range[1], 7.25f);
}

class EveryBuiltin : public ::testing::TestWithParam<const char*> {};

TEST_P(EveryBuiltin, DimsIdRangeAndMetadata) {
  const std::string name = GetParam();
  auto volume = make_builtin(name, 24);
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  EXPECT_EQ(volume->dims, (std::array<int, 3>{24, 24, 24}));
  EXPECT_EQ(volume->spacing, (std::array<double, 3>{1.0, 1.0, 1.0}));
  EXPECT_EQ(volume->dtype, Dtype::float32);
  EXPECT_EQ(volume->id, "builtin:" + name + ":24");
  ASSERT_EQ(volume->values.size(), 24u * 24u * 24u);
  float lo = 1e30f, hi = -1e30f;
  for (float v : volume->values) {
    ASSERT_TRUE(std::isfinite(v));
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  EXPECT_EQ(volume->range[0], lo);
  EXPECT_EQ(volume->range[1], hi);
  EXPECT_GE(lo, 0.0f) << name;
  EXPECT_EQ(hi, 1.0f) << name;
}

TEST_P(EveryBuiltin, DeterministicAcrossCalls) {
  auto a = make_builtin(GetParam(), 48);
  auto b = make_builtin(GetParam(), 48);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(hash_values(*a), hash_values(*b));
  EXPECT_EQ(a->values, b->values);
}

TEST_P(EveryBuiltin, SizeOneWorks) {
  auto volume = make_builtin(GetParam(), 1);
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  ASSERT_EQ(volume->values.size(), 1u);
  EXPECT_GE(volume->values[0], 0.0f);
  EXPECT_LE(volume->values[0], 1.0f);
  EXPECT_EQ(volume->range[0], volume->values[0]);
  EXPECT_EQ(volume->range[1], volume->values[0]);
}

INSTANTIATE_TEST_SUITE_P(Builtins, EveryBuiltin,
                         ::testing::Values("cloud", "box", "sphere", "shell"));

TEST(Box, ConstantOne) {
  auto volume = make_builtin("box", 17);
  ASSERT_TRUE(volume.ok());
  for (float v : volume->values) ASSERT_EQ(v, 1.0f);
}

TEST(Sphere, InsideOutsideAndEdge) {
  const int n = 64;
  auto volume = make_builtin("sphere", n);
  ASSERT_TRUE(volume.ok());
  EXPECT_EQ(volume->at(n / 2, n / 2, n / 2), 1.0f);
  EXPECT_EQ(volume->at(0, 0, 0), 0.0f);
  EXPECT_EQ(volume->at(n - 1, n - 1, n - 1), 0.0f);
  // Along +x through the centre row the value is the linear one-voxel ramp centred on r = 0.4.
  for (int x = n / 2; x < n; ++x) {
    const double r =
        std::sqrt(centre(x, n) * centre(x, n) + 2 * centre(n / 2, n) * centre(n / 2, n));
    const double expected = std::clamp((0.4 - r) * n + 0.5, 0.0, 1.0);
    EXPECT_NEAR(volume->at(x, n / 2, n / 2), expected, 1e-5) << "x = " << x;
  }
}

TEST(Shell, HollowWithUnitShell) {
  const int n = 100;
  auto volume = make_builtin("shell", n);
  ASSERT_TRUE(volume.ok());
  EXPECT_EQ(volume->at(n / 2, n / 2, n / 2), 0.0f);
  EXPECT_EQ(volume->at(0, 0, 0), 0.0f);
  // x = 90: r ~ 0.405 (y, z half a voxel off axis), half a voxel from the shell centre: ~1.
  EXPECT_NEAR(volume->at(90, n / 2, n / 2), 1.0f, 0.01f);
  EXPECT_NEAR(volume->at(9, n / 2, n / 2), 1.0f, 0.01f);
  // Thickness: 2 voxels (0.02 box units) at n = 100, so 0.03 from the radius is empty.
  EXPECT_EQ(volume->at(93, n / 2, n / 2), 0.0f);
  EXPECT_EQ(volume->at(86, n / 2, n / 2), 0.0f);
}

TEST(Shell, ThicknessGrowsToTwoPercentAtLargeSizes) {
  const int n = 200;  // 0.02 box units = 4 voxels > 2 voxels
  auto volume = make_builtin("shell", n);
  ASSERT_TRUE(volume.ok());
  int solid = 0;
  for (int x = n / 2; x < n; ++x) solid += volume->at(x, n / 2, n / 2) == 1.0f;
  EXPECT_GE(solid, 3);
  EXPECT_LE(solid, 4);
}

TEST(Cloud, CornersEmptyCoreDenseEdgeWispy) {
  const int n = 96;
  auto volume = make_builtin("cloud", n);
  ASSERT_TRUE(volume.ok());
  for (int z : {0, n - 1})
    for (int y : {0, n - 1})
      for (int x : {0, n - 1}) EXPECT_EQ(volume->at(x, y, z), 0.0f);
  EXPECT_EQ(volume->at(n / 2, n / 2, n / 2), 1.0f);
  std::size_t partial = 0, nonzero = 0;
  for (float v : volume->values) {
    partial += v > 0.0f && v < 1.0f;
    nonzero += v > 0.0f;
  }
  const double partial_fraction = double(partial) / double(volume->values.size());
  EXPECT_GE(partial_fraction, 0.15);
  EXPECT_LE(partial_fraction, 0.30);
  // A dense core: some voxels are exactly 1, not only the wispy edge.
  EXPECT_GT(nonzero, partial);
}

TEST(Cloud, NotSphericallySymmetric) {
  const int n = 64;
  auto volume = make_builtin("cloud", n);
  ASSERT_TRUE(volume.ok());
  // Values on the shell r ~ 0.3 vary strongly with direction.
  float lo = 1.0f, hi = 0.0f;
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const double r = std::sqrt(centre(x, n) * centre(x, n) + centre(y, n) * centre(y, n) +
                                   centre(z, n) * centre(z, n));
        if (std::abs(r - 0.3) > 0.01) continue;
        lo = std::min(lo, volume->at(x, y, z));
        hi = std::max(hi, volume->at(x, y, z));
      }
  EXPECT_GT(hi - lo, 0.5f);
}

TEST(Builtin, UnknownNameIsInvalidValue) {
  auto volume = make_builtin("teapot", 32);
  ASSERT_FALSE(volume.ok());
  EXPECT_EQ(volume.error().code, "invalid_value");
  EXPECT_EQ(volume.error().field, "volume.builtin");
  EXPECT_NE(volume.error().message.find("allowed: cloud, box, sphere, shell"), std::string::npos);
}

TEST(Builtin, SizeOutOfRange) {
  for (int size : {0, -3, 513}) {
    auto volume = make_builtin("sphere", size);
    ASSERT_FALSE(volume.ok()) << size;
    EXPECT_EQ(volume.error().code, "out_of_range");
    EXPECT_EQ(volume.error().field, "volume.size");
  }
}

}  // namespace
}  // namespace penumbra::formats
