// How a volume is held on the device: one 3D image where the device's limits allow it, else
// tiles (at most PEN_MAX_VOLUME_TILES), each its own image, which the passes sample without
// seams (shaders/common/pass_common.glsl volume_value). Not the occupancy grid's bricks
// (bricks.h), which only say where the transfer function leaves a region empty.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>

#include "penumbra/protocol/result.h"

namespace penumbra::render {

struct TileLayout {
  glm::ivec3 dims{1};   // the volume's voxels per axis
  glm::ivec3 core{1};   // voxels per tile along each axis (dims: one image, untiled)
  glm::ivec3 count{1};  // tiles along each axis

  int tiles() const { return count.x * count.y * count.z; }
  bool tiled() const { return tiles() > 1; }
  // Tile t's image holds voxels [lo, hi): its core and, along each axis where another tile
  // follows, that tile's first voxel (what trilinear filtering reads across the seam).
  glm::ivec3 lo(glm::ivec3 t) const { return t * core; }
  glm::ivec3 hi(glm::ivec3 t) const { return glm::min(dims, t * core + core + (tiled() ? 1 : 0)); }
  glm::ivec3 tile(int index) const {
    return {index % count.x, index / count.x % count.y, index / (count.x * count.y)};
  }
  // Where tile t's image goes in the passes' array of volume images (pass_common.glsl).
  static int slot(glm::ivec3 t) { return t.x + 2 * t.y + 4 * t.z; }
};

// The layout for a volume of `dims` voxels of `texel_bytes` each: one image if it is within
// `max_dimension` voxels per axis and `max_image_bytes`, else the fewest tiles (split in two
// along the axis with the longest core, one axis at a time) whose images are. `forced` > 0
// (tests) sets the core per axis instead. Error "volume_too_large" where two tiles along each
// axis are not enough.
Result<TileLayout> plan_tiles(glm::ivec3 dims, std::uint64_t texel_bytes,
                              std::uint32_t max_dimension, std::uint64_t max_image_bytes,
                              glm::ivec3 forced = glm::ivec3(0));

}  // namespace penumbra::render
