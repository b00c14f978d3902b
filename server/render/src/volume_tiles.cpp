#include "volume_tiles.h"

#include <string>

#include "gpu_structs.h"
#include "penumbra/render/renderer.h"

namespace penumbra::render {

static_assert(kMaxVolumeTiles == gpu::PEN_MAX_VOLUME_TILES);

Result<TileLayout> plan_tiles(glm::ivec3 dims, std::uint64_t texel_bytes,
                              std::uint32_t max_dimension, std::uint64_t max_image_bytes,
                              glm::ivec3 forced) {
  TileLayout layout;
  layout.dims = dims;
  const auto fits = [&](const TileLayout& l) {
    const glm::ivec3 extent = l.hi(glm::ivec3(0)) - l.lo(glm::ivec3(0));  // the largest tile
    std::uint64_t bytes = texel_bytes;
    for (int a = 0; a < 3; ++a) {
      if (std::uint32_t(extent[a]) > max_dimension) return false;
      bytes *= std::uint64_t(extent[a]);
    }
    return bytes <= max_image_bytes;
  };
  const auto with_counts = [&](glm::ivec3 count) {
    TileLayout l = layout;
    l.core = (dims + count - 1) / count;
    l.count = (dims + l.core - 1) / l.core;  // a core rounded up may need fewer tiles
    return l;
  };
  if (forced.x > 0 && forced.y > 0 && forced.z > 0) {
    layout.core = glm::min(forced, dims);
    layout.count = (dims + layout.core - 1) / layout.core;
  } else {
    glm::ivec3 count(1);
    layout = with_counts(count);
    while (!fits(layout)) {
      int axis = -1;
      for (int a = 0; a < 3; ++a)
        if (count[a] == 1 && layout.core[a] > 1 && (axis < 0 || layout.core[a] > layout.core[axis]))
          axis = a;
      if (axis < 0) break;
      count[axis] = 2;
      layout = with_counts(count);
    }
  }
  const bool two_at_most = layout.count.x <= 2 && layout.count.y <= 2 && layout.count.z <= 2;
  if (!two_at_most || (forced.x <= 0 && !fits(layout))) {
    return Error{"volume_too_large",
                 "a volume of " + std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" +
                     std::to_string(dims.z) +
                     " voxels needs more than 2 x 2 x 2 tiles of the device's largest 3D image (" +
                     std::to_string(max_dimension) + " voxels per axis, " +
                     std::to_string(max_image_bytes >> 20) + " MiB)",
                 "volume"};
  }
  return layout;
}

}  // namespace penumbra::render
