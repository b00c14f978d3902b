// Response bodies of the /v1 API, shared by the daemon and its C++ clients (tests, benchmarks,
// load generators): the same types on both sides of the wire.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/protocol/result.h"
#include "penumbra/protocol/volume_meta.h"

namespace penumbra::protocol {

// GET /v1/volumes (array), GET /v1/volumes/{id} (with histogram), POST /v1/volumes (201/200).
struct VolumeDescription {
  std::string id;  // content hash, 64 lowercase hex
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> spacing{1, 1, 1};
  std::string dtype;  // uint8 | uint16 | float32
  std::array<double, 2> range{0, 0};
  std::uint64_t voxels = 0;
  std::uint64_t file_bytes = 0;
  std::vector<std::uint64_t> histogram;  // 256 bins over range; metadata endpoint only
  // Metadata endpoint only: the values an integer volume holds and their voxel counts, where
  // its range spans at most 256 integers (a label map's labels: volume.labels); else empty.
  struct ValueCount {
    int value = 0;
    std::uint64_t voxels = 0;
    friend bool operator==(const ValueCount&, const ValueCount&) = default;
  };
  std::vector<ValueCount> values;
  // Metadata endpoint and upload answers only: where the file placed the volume in the patient
  // (DICOM) and a segmentation's segments (DICOM SEG); see volume_meta.h.
  VolumeMeta meta;
  friend bool operator==(const VolumeDescription&, const VolumeDescription&) = default;
};

// POST /v1/phase, GET /v1/scenes/{id}/phase.
struct PhaseCurve {
  std::string model, normalization;
  double g = 0.0;
  std::vector<double> angles_deg, values;
};

// GET /v1/volumes/{name} while an upload named `name` (POST /v1/volumes?upload=name) loads,
// and for a while after it ends. The stages follow one another:
//   receiving  the body arrives: received_bytes of body_bytes;
//   decoding   the volume's values are decoded and written into the store, one slice of the
//              stored volume at a time: slices_written of slices (0 until the header is read);
//   finishing  its histogram is read back, the file synced and put in place;
//   stored     done: ids holds the stored volume's id (a 4-D NIfTI's, volume=all: each one's);
//   failed     error says why (the upload's own answer said the same).
// With volume=all, decoding and finishing repeat for each volume; ids grows as they are stored.
struct UploadProgress {
  std::string upload;  // the name
  std::string state;   // receiving | decoding | finishing | stored | failed
  std::uint64_t body_bytes = 0, received_bytes = 0;
  int slices = 0, slices_written = 0;  // of the volume being decoded
  std::vector<std::string> ids;        // volumes stored so far
  double elapsed_ms = 0;               // since the upload began (to its end, once ended)
  std::optional<Error> error;          // failed only
};
inline constexpr std::size_t kMaxUploadNameBytes = 64;
// An upload's name: 1 to 64 of A-Z a-z 0-9 . _ -, and not a volume id (64 lowercase hex
// digits), so that GET /v1/volumes/{name} names one or the other. Error: invalid_value, field
// "upload".
Status check_upload_name(std::string_view name);
nlohmann::json to_json(const UploadProgress& progress);
Result<UploadProgress> parse_upload_progress(const nlohmann::json& body);

// Every error: {"error": {"code", "message", "field"}} (field null when none).
nlohmann::json error_body(const Error& error);
// An error body as the daemon sends it; nullopt when the JSON is not one.
std::optional<Error> parse_error_body(const nlohmann::json& body);

nlohmann::json to_json(const VolumeDescription& volume);
Result<VolumeDescription> parse_volume_description(const nlohmann::json& body);
nlohmann::json to_json(const PhaseCurve& curve);
Result<PhaseCurve> parse_phase_curve(const nlohmann::json& body);

}  // namespace penumbra::protocol
