// The planner of a volume's tiles (server/render/src/volume_tiles.h): one image where the
// device allows, else the fewest tiles within its limits, every voxel in exactly one tile's
// core, and each tile's image holding the next tile's first voxel.
#include <gtest/gtest.h>

#include <set>
#include <tuple>

#include "volume_tiles.h"

namespace penumbra::render {
namespace {

// Each voxel lies in one core; images are within the limits; a tile's image reaches the next
// tile's first voxel (or the volume's end).
void expect_covers(const TileLayout& l, std::uint32_t max_dimension, std::uint64_t max_bytes,
                   std::uint64_t texel_bytes) {
  std::uint64_t core_voxels = 0;
  for (int i = 0; i < l.tiles(); ++i) {
    const glm::ivec3 t = l.tile(i), lo = l.lo(t), hi = l.hi(t);
    const glm::ivec3 core_hi = glm::min(l.dims, lo + l.core);
    core_voxels += std::uint64_t(core_hi.x - lo.x) * std::uint64_t(core_hi.y - lo.y) *
                   std::uint64_t(core_hi.z - lo.z);
    std::uint64_t bytes = texel_bytes;
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(std::uint32_t(hi[a] - lo[a]), max_dimension);
      EXPECT_EQ(hi[a], std::min(l.dims[a], core_hi[a] + (l.tiled() ? 1 : 0)));
      bytes *= std::uint64_t(hi[a] - lo[a]);
    }
    EXPECT_LE(bytes, max_bytes);
  }
  EXPECT_EQ(core_voxels,
            std::uint64_t(l.dims.x) * std::uint64_t(l.dims.y) * std::uint64_t(l.dims.z));
}

TEST(TileLayout, OneImageWhereTheDeviceAllows) {
  auto l = plan_tiles({1024, 1024, 512}, 2, 2048, 2ull << 30);
  ASSERT_TRUE(l.ok());
  EXPECT_FALSE(l->tiled());
  EXPECT_EQ(l->core, glm::ivec3(1024, 1024, 512));
  EXPECT_EQ(l->hi(glm::ivec3(0)), glm::ivec3(1024, 1024, 512));  // no extra voxel untiled
}

TEST(TileLayout, TilesBeyondTheLargestImageOrAllocation) {
  // Axes past maxImageDimension3D: a light-sheet stack 3000 x 2500 x 300 on a 2048 device.
  auto wide = plan_tiles({3000, 2500, 300}, 2, 2048, 8ull << 30);
  ASSERT_TRUE(wide.ok()) << wide.error().message;
  EXPECT_EQ(wide->count, glm::ivec3(2, 2, 1));
  expect_covers(*wide, 2048, 8ull << 30, 2);
  // Bytes past maxMemoryAllocationSize: 1024^3 float32 (4 GiB) with 1 GiB images.
  auto heavy = plan_tiles({1024, 1024, 1024}, 4, 2048, 1ull << 30);
  ASSERT_TRUE(heavy.ok()) << heavy.error().message;
  EXPECT_EQ(heavy->count, glm::ivec3(2, 2, 2));  // four would leave no room for the shared voxels
  expect_covers(*heavy, 2048, 1ull << 30, 4);
  // An axis exactly at the limit needs no tiles, one voxel more does (a tile holds its
  // neighbour's first voxel too).
  EXPECT_FALSE(plan_tiles({2048, 8, 8}, 4, 2048, 1ull << 30)->tiled());
  auto just_over = plan_tiles({2049, 8, 8}, 4, 2048, 1ull << 30);
  ASSERT_TRUE(just_over.ok());
  EXPECT_EQ(just_over->count, glm::ivec3(2, 1, 1));
  expect_covers(*just_over, 2048, 1ull << 30, 4);
}

TEST(TileLayout, ForcedTilesAndTheirLimit) {
  auto forced = plan_tiles({40, 36, 30}, 4, 2048, 1ull << 30, {24, 20, 16});
  ASSERT_TRUE(forced.ok());
  EXPECT_EQ(forced->count, glm::ivec3(2, 2, 2));
  EXPECT_EQ(forced->hi(glm::ivec3(0)), glm::ivec3(25, 21, 17));
  EXPECT_EQ(forced->hi(glm::ivec3(1)), glm::ivec3(40, 36, 30));
  expect_covers(*forced, 2048, 1ull << 30, 4);
  auto too_many = plan_tiles({40, 36, 30}, 4, 2048, 1ull << 30, {16, 12, 10});  // 3 x 3 x 3
  ASSERT_FALSE(too_many.ok());
  EXPECT_EQ(too_many.error().code, "volume_too_large");
  EXPECT_NE(too_many.error().message.find("more than 2 x 2 x 2 tiles"), std::string::npos)
      << too_many.error().message;
  // Never more than two along an axis: 5000 voxels on a 2048 device.
  auto long_axis = plan_tiles({5000, 8, 8}, 2, 2048, 2ull << 30);
  ASSERT_FALSE(long_axis.ok());
  EXPECT_EQ(long_axis.error().code, "volume_too_large");
  auto never = plan_tiles({60000, 60000, 60000}, 2, 2048, 2ull << 30);
  ASSERT_FALSE(never.ok());
  EXPECT_EQ(never.error().code, "volume_too_large");
}

}  // namespace
}  // namespace penumbra::render
