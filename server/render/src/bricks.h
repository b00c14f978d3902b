// Min/max bricks of a volume for empty-space skipping: the part of the box where the current
// transfer function can give a non-zero opacity.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "penumbra/scene/frame_setup.h"

namespace penumbra::render {

struct BrickGrid {
  static constexpr int kBrick = 8;  // voxels per brick side: 32^3 bricks for a 256^3 volume
  glm::ivec3 count{0};
  // Value range of each brick including a one-voxel apron, since trilinear samples inside a
  // brick read the neighbouring voxels.
  std::vector<float> lo, hi;
  // The 90th percentile, over voxels whose value differs from a neighbour, of the largest
  // value change to a neighbour along an axis: how far the value moves in one voxel step
  // where the volume has structure (0 for a constant volume).
  double value_step = 0.0;
};

BrickGrid compute_bricks(const formats::Volume& volume);

struct OccupiedBox {
  bool visible = false;         // some brick can give a non-zero opacity
  glm::dvec3 lo{0.0}, hi{0.0};  // world-space bounds of the occupied bricks
  double empty_fraction = 0.0;  // of the bricks inside those bounds, the share that is empty
};

// occupied: one byte per brick (tf_tables.h brick_occupancy), x fastest.
OccupiedBox occupied_box(const BrickGrid& grid, const std::vector<std::uint8_t>& occupied,
                         const formats::Volume& volume, const scene::FrameSetup& setup);

}  // namespace penumbra::render
