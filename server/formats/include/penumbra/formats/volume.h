// A scalar volume in host memory: the one representation every loader produces and every
// consumer (GPU upload, CPU reference, metadata) reads.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "penumbra/protocol/result.h"
#include "penumbra/protocol/volume_meta.h"

namespace penumbra::formats {

enum class Dtype { uint8, uint16, float32 };
std::string_view to_string(Dtype dtype);

struct Volume {
  std::array<int, 3> dims{0, 0, 0};              // voxels along x, y, z; each >= 1
  std::array<double, 3> spacing{1.0, 1.0, 1.0};  // physical size of a voxel, each > 0
  Dtype dtype = Dtype::float32;                  // type the data arrived in
  // Values in the volume's own units, x fastest: index = x + nx * (y + ny * z). Stored as
  // float32 whatever the source dtype (exact for uint8/uint16), finite.
  std::vector<float> values;
  std::array<float, 2> range{0.0f, 0.0f};  // min, max of values
  std::string id;                          // content hash, or "builtin:<name>:<size>"
  // Where the values came from (loaders set these; builtins leave them empty/unit). A source
  // larger than LoadLimits is box-averaged by `downsample` voxels per axis: then dims =
  // ceil(source_dims / downsample) and spacing grows so that dims * spacing, the physical
  // extent, is the source's exactly (loaders.h, LoadLimits).
  std::string format;                       // "nrrd", "nifti-1", "nifti-2", "dicom", "vdb", "raw"
  std::array<int, 3> source_dims{0, 0, 0};  // voxels in the file; 0: same as dims
  std::array<int, 3> downsample{1, 1, 1};   // source voxels averaged per voxel, per axis
  std::string source_dtype;                 // sample type in the file ("int16", ...); "": dtype
  // Where the file placed the volume in the patient (DICOM) and a segmentation's segments
  // (DICOM SEG): kept beside the volume by the store, not part of its content hash.
  protocol::VolumeMeta meta;

  std::size_t voxel_count() const {
    return std::size_t(dims[0]) * std::size_t(dims[1]) * std::size_t(dims[2]);
  }
  float at(int x, int y, int z) const {
    return values[std::size_t(x) +
                  std::size_t(dims[0]) * (std::size_t(y) + std::size_t(dims[1]) * std::size_t(z))];
  }
};

// Builtin procedural volumes (DESIGN.md 2a): "cloud" (noise-perturbed sphere with fractal
// noise, values in [0,1]), "box" (constant 1.0), "sphere" (1 inside radius 0.4 of the box,
// smooth 1-voxel edge), "shell" (a thin shell, 2 voxels thick at radius 0.4). size: voxels per
// axis, 1..512. Deterministic: the same name and size give the same values on every machine.
Result<Volume> make_builtin(std::string_view name, int size);

// Recomputes range from values.
void update_range(Volume& volume);

}  // namespace penumbra::formats
