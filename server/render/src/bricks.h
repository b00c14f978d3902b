// Min/max bricks of a volume for empty-space skipping: the part of the box where the current
// transfer function can give a non-zero opacity.
#pragma once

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
};

BrickGrid compute_bricks(const scene::Volume& volume);

// World-space bounds of the bricks whose value range maps to a non-zero opacity.
// Returns false when nothing is visible.
bool occupied_box(const BrickGrid& grid, const scene::Volume& volume,
                  const scene::FrameSetup& setup, glm::dvec3& lo, glm::dvec3& hi);

}  // namespace penumbra::render
