// Volume files into Volumes: NRRD (attached header; raw and gzip encodings) detected from
// content, or raw bytes described alongside. Hostile input gets a clear error, never a crash
// or an allocation beyond the limits.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "penumbra/scene/volume.h"

namespace penumbra::scene {

struct LoadLimits {
  std::uint64_t max_voxels = 512ull * 512 * 512;  // per volume
  std::uint64_t max_decoded_bytes = 1ull << 31;   // after decompression (gzip bombs)
  int max_dim = 8192;                             // per axis
};

// Raw samples described by the caller (the daemon's query parameters dims, dtype, spacing,
// endian). Sample types: uint8, uint16, int16, float32 (int16 arrives as float32 values).
struct RawParams {
  std::array<int, 3> dims{0, 0, 0};
  std::string dtype = "uint8";  // uint8 | uint16 | int16 | float32
  std::array<double, 3> spacing{1.0, 1.0, 1.0};
  bool big_endian = false;
};

// Every sample type a file can carry (NRRD's whole set; raw uploads use four of them). uint8
// and uint16 keep their Dtype; every other type arrives as float32 values.
enum class SampleType {
  int8,
  uint8,
  int16,
  uint16,
  int32,
  uint32,
  int64,
  uint64,
  float32,
  float64
};
std::size_t sample_bytes(SampleType type);
std::string_view to_string(SampleType type);

// The one place the limits are checked: each axis in 1..max_dim and the product at most
// max_voxels, computed without overflow. Returns the voxel count, or "out_of_range" naming
// `field` ("dims" for raw uploads, "sizes" for NRRD).
Result<std::uint64_t> checked_voxel_count(const std::array<std::int64_t, 3>& dims,
                                          const LoadLimits& limits, std::string_view field);

// Tightly packed samples (x fastest) into a finished Volume: values, dtype, range and id.
// `samples` holds exactly voxel_count * sample_bytes(type) bytes; callers check that and report
// a mismatch in their own terms (a broken precondition returns "internal"). Errors: NaN or
// infinite values (check_finite; a double beyond float32's range becomes infinite).
Result<Volume> volume_from_samples(std::span<const std::uint8_t> samples, SampleType type,
                                   bool big_endian, const std::array<int, 3>& dims,
                                   const std::array<double, 3>& spacing);

// Parses the daemon's raw query parameters ("64,64,32", "uint16", "1,1,2.5", "little"|"big").
// Errors name the parameter ("dims", "dtype", "spacing", "endian").
Result<RawParams> parse_raw_params(std::optional<std::string> dims,
                                   std::optional<std::string> dtype,
                                   std::optional<std::string> spacing,
                                   std::optional<std::string> endian,
                                   const LoadLimits& limits = {});

Result<Volume> load_raw(std::span<const std::uint8_t> bytes, const RawParams& params,
                        const LoadLimits& limits = {});

// NRRD0001..NRRD0005 with an attached header: types (u)int8/16/32, float, double; encodings
// raw and gzip; endian; sizes (3 axes, or 4 with a leading axis of size 1); spacings or
// space directions (the length of each direction is the spacing). Values that do not fit the
// Volume's dtypes become float32 (int32 beyond 2^24 loses precision; documented).
Result<Volume> load_nrrd(std::span<const std::uint8_t> bytes, const LoadLimits& limits = {});

// Detects the format from content: "NRRD000" magic -> NRRD; otherwise raw, which needs
// params (else an "unsupported_media_type" error that names the formats understood).
Result<Volume> load_volume_bytes(std::span<const std::uint8_t> bytes,
                                 const std::optional<RawParams>& raw,
                                 const LoadLimits& limits = {});

// Content hash of a volume (SHA-256 hex of dims, spacing, dtype and values): the same data
// uploaded twice, in any file format, has one id. Sets nothing; see Volume::id.
// The hashed bytes, in order: "penumbra-volume-v1", dims as 3 uint32 LE, spacing as 3 IEEE
// doubles LE, the dtype name ("uint8", "uint16" or "float32", no terminator), then the values
// as float32 LE. 64 lowercase hex digits.
std::string content_hash(const Volume& volume);

// Rejects volumes the renderer cannot draw: NaN or infinite values (with the voxel named).
Status check_finite(const Volume& volume);

}  // namespace penumbra::scene
