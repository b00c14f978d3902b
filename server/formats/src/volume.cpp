// Volume helpers shared by every loader and the builtin generators.
#include "penumbra/formats/volume.h"

#include <algorithm>

namespace penumbra::formats {

std::string_view to_string(Dtype dtype) {
  switch (dtype) {
    case Dtype::uint8:
      return "uint8";
    case Dtype::uint16:
      return "uint16";
    case Dtype::float32:
      return "float32";
  }
  return "unknown";
}

void update_range(Volume& volume) {
  if (volume.values.empty()) {
    volume.range = {0.0f, 0.0f};
    return;
  }
  const auto [lo, hi] = std::minmax_element(volume.values.begin(), volume.values.end());
  volume.range = {*lo, *hi};
}

}  // namespace penumbra::formats
