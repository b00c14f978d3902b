// Response bodies of the /v1 API, shared by the daemon and its C++ clients (tests, benchmarks,
// load generators): the same types on both sides of the wire.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "penumbra/protocol/result.h"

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
  friend bool operator==(const VolumeDescription&, const VolumeDescription&) = default;
};

// POST /v1/phase, GET /v1/scenes/{id}/phase.
struct PhaseCurve {
  std::string model, normalization;
  double g = 0.0;
  std::vector<double> angles_deg, values;
};

// Every error: {"error": {"code", "message", "field"}} (field null when none).
nlohmann::json error_body(const Error& error);
// An error body as the daemon sends it; nullopt when the JSON is not one.
std::optional<Error> parse_error_body(const nlohmann::json& body);

nlohmann::json to_json(const VolumeDescription& volume);
Result<VolumeDescription> parse_volume_description(const nlohmann::json& body);
nlohmann::json to_json(const PhaseCurve& curve);
Result<PhaseCurve> parse_phase_curve(const nlohmann::json& body);

}  // namespace penumbra::protocol
