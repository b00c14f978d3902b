#include "bricks.h"

#include <algorithm>

namespace penumbra::render {

BrickGrid compute_bricks(const scene::Volume& volume) {
  BrickGrid grid;
  const glm::ivec3 dims(volume.dims[0], volume.dims[1], volume.dims[2]);
  grid.count = (dims + BrickGrid::kBrick - 1) / BrickGrid::kBrick;
  const std::size_t n = std::size_t(grid.count.x) * grid.count.y * grid.count.z;
  grid.lo.assign(n, 0.0f);
  grid.hi.assign(n, 0.0f);
  for (int bz = 0; bz < grid.count.z; ++bz)
    for (int by = 0; by < grid.count.y; ++by)
      for (int bx = 0; bx < grid.count.x; ++bx) {
        const glm::ivec3 b(bx, by, bz);
        const glm::ivec3 from = glm::max(b * BrickGrid::kBrick - 1, glm::ivec3(0));
        const glm::ivec3 to = glm::min((b + 1) * BrickGrid::kBrick, dims - 1);
        float lo = volume.at(from.x, from.y, from.z), hi = lo;
        for (int z = from.z; z <= to.z; ++z)
          for (int y = from.y; y <= to.y; ++y)
            for (int x = from.x; x <= to.x; ++x) {
              float v = volume.at(x, y, z);
              lo = std::min(lo, v);
              hi = std::max(hi, v);
            }
        std::size_t i = std::size_t(bx) + grid.count.x * (std::size_t(by) + grid.count.y * bz);
        grid.lo[i] = lo;
        grid.hi[i] = hi;
      }
  return grid;
}

bool occupied_box(const BrickGrid& grid, const scene::Volume& volume,
                  const scene::FrameSetup& setup, glm::dvec3& lo, glm::dvec3& hi) {
  glm::ivec3 first(INT32_MAX), last(INT32_MIN);
  for (int bz = 0; bz < grid.count.z; ++bz)
    for (int by = 0; by < grid.count.y; ++by)
      for (int bx = 0; bx < grid.count.x; ++bx) {
        std::size_t i = std::size_t(bx) + grid.count.x * (std::size_t(by) + grid.count.y * bz);
        if (setup.tf.max_opacity(grid.lo[i], grid.hi[i]) <= 0.0) continue;
        first = glm::min(first, glm::ivec3(bx, by, bz));
        last = glm::max(last, glm::ivec3(bx, by, bz));
      }
  if (first.x > last.x) return false;
  const glm::dvec3 dims(volume.dims[0], volume.dims[1], volume.dims[2]);
  const glm::dvec3 voxel_lo = glm::dvec3(first * BrickGrid::kBrick);
  const glm::dvec3 voxel_hi = glm::min(glm::dvec3((last + 1) * BrickGrid::kBrick), dims);
  // Voxel faces -> world: the box spans the outer faces (DESIGN.md).
  lo = voxel_lo / dims * 2.0 * setup.box_half - setup.box_half;
  hi = voxel_hi / dims * 2.0 * setup.box_half - setup.box_half;
  return true;
}

}  // namespace penumbra::render
