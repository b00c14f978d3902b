#include "bricks.h"

#include <algorithm>
#include <cmath>

namespace penumbra::render {

BrickGrid compute_bricks(const formats::Volume& volume) {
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
  // Every voxel up to 2^21 of them, a regular subsample beyond (the statistic is robust).
  const std::size_t voxels = std::size_t(dims.x) * dims.y * dims.z;
  const std::size_t stride = std::max<std::size_t>(1, voxels >> 21) | 1;
  std::vector<float> steps;
  steps.reserve(voxels / stride + 1);
  for (std::size_t i = 0; i < voxels; i += stride) {
    const int x = int(i % dims.x), y = int(i / dims.x % dims.y), z = int(i / dims.x / dims.y);
    const float v = volume.at(x, y, z);
    float step = 0.0f;
    if (x + 1 < dims.x) step = std::max(step, std::abs(volume.at(x + 1, y, z) - v));
    if (y + 1 < dims.y) step = std::max(step, std::abs(volume.at(x, y + 1, z) - v));
    if (z + 1 < dims.z) step = std::max(step, std::abs(volume.at(x, y, z + 1) - v));
    if (step > 0.0f) steps.push_back(step);
  }
  if (steps.empty()) return grid;  // constant volume
  auto p90 = steps.begin() + std::ptrdiff_t(steps.size() * 9 / 10);
  std::nth_element(steps.begin(), p90, steps.end());
  grid.value_step = *p90;
  return grid;
}

OccupiedBox occupied_box(const BrickGrid& grid, const std::vector<std::uint8_t>& occupied,
                         const formats::Volume& volume, const scene::FrameSetup& setup) {
  OccupiedBox box;
  glm::ivec3 first(INT32_MAX), last(INT32_MIN);
  std::size_t count = 0;
  auto index = [&](int bx, int by, int bz) {
    return std::size_t(bx) + grid.count.x * (std::size_t(by) + grid.count.y * bz);
  };
  for (int bz = 0; bz < grid.count.z; ++bz)
    for (int by = 0; by < grid.count.y; ++by)
      for (int bx = 0; bx < grid.count.x; ++bx) {
        if (!occupied[index(bx, by, bz)]) continue;
        ++count;
        first = glm::min(first, glm::ivec3(bx, by, bz));
        last = glm::max(last, glm::ivec3(bx, by, bz));
      }
  if (count == 0) return box;
  box.visible = true;
  const glm::ivec3 span = last - first + 1;
  box.empty_fraction = 1.0 - double(count) / (double(span.x) * span.y * span.z);
  const glm::dvec3 dims(volume.dims[0], volume.dims[1], volume.dims[2]);
  const glm::dvec3 voxel_lo = glm::dvec3(first * BrickGrid::kBrick);
  const glm::dvec3 voxel_hi = glm::min(glm::dvec3((last + 1) * BrickGrid::kBrick), dims);
  // Voxel faces -> world: the box spans the outer faces (DESIGN.md).
  box.lo = voxel_lo / dims * 2.0 * setup.box_half - setup.box_half;
  box.hi = voxel_hi / dims * 2.0 * setup.box_half - setup.box_half;
  return box;
}

}  // namespace penumbra::render
