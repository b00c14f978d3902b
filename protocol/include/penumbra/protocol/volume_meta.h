// What a volume file says about a volume beyond its voxels (issue 17): where it lies in the
// patient (DICOM's patient coordinates) and, for a segmentation, what its labels are. The
// loaders fill it in (formats::Volume), the store keeps it beside the volume, and the API
// reports it (VolumeDescription): a client builds a label table from a DICOM SEG's own names
// and colours, and places a SEG into the grid of the CT it was drawn on (?grid=<id>).
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "penumbra/protocol/result.h"

namespace penumbra::protocol {

// A volume's grid in DICOM patient coordinates (millimetres, LPS): the centre of voxel
// (0, 0, 0) at `origin`, and voxel (i, j, k) at origin + i dx axes[0] + j dy axes[1] +
// k dz axes[2], where (dx, dy, dz) is the volume's spacing. axes[0] is the row direction
// (ImageOrientationPatient's first three), axes[1] the column direction, axes[2] the
// direction the slices were sorted along (their normal, row x column).
struct PatientFrame {
  std::array<double, 3> origin{0, 0, 0};
  std::array<std::array<double, 3>, 3> axes{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  std::string frame_of_reference;  // FrameOfReferenceUID; "" where the file has none
  friend bool operator==(const PatientFrame&, const PatientFrame&) = default;
};

inline constexpr int kMaxSegments = 255;

// One segment of a segmentation: the label value its voxels hold in the label map, its name,
// and its recommended display colour as linear sRGB in [0, 1] (what a scene's label table
// takes; DICOM's RecommendedDisplayCIELabValue converted through XYZ under D65).
struct Segment {
  int label = 1;
  std::string name;  // SegmentLabel (at most kMaxLabelNameLength bytes)
  std::optional<std::array<double, 3>> color;
  // Voxels this segment claims that a segment with a higher label also claims: a label map
  // holds one label per voxel, so those voxels show the higher one (DICOM SEG segments may
  // overlap).
  std::uint64_t hidden_voxels = 0;
  friend bool operator==(const Segment&, const Segment&) = default;
};

struct VolumeMeta {
  std::optional<PatientFrame> patient;
  std::vector<Segment> segments;  // ascending label; empty: not a segmentation from a file
  bool empty() const { return !patient && segments.empty(); }
  friend bool operator==(const VolumeMeta&, const VolumeMeta&) = default;
};

nlohmann::json to_json(const PatientFrame& frame);
nlohmann::json to_json(const Segment& segment);
// {"patient": {...}, "segments": [...]}, each only where present.
nlohmann::json to_json(const VolumeMeta& meta);
// Each part where `body` has it; errors: invalid_type naming what was wrong.
Result<VolumeMeta> parse_volume_meta(const nlohmann::json& body);

}  // namespace penumbra::protocol
