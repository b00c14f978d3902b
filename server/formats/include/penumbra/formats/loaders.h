// Volume files into Volumes: NRRD (attached or detached header; raw and gzip encodings),
// NIfTI-1/2 (.nii, .nii.gz), DICOM (one file, a folder or a zip of slices), OpenVDB, all
// detected from content, or raw bytes described alongside. Hostile input gets a clear error,
// never a crash or an allocation beyond the limits.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/formats/sha256.h"
#include "penumbra/formats/volume.h"

namespace penumbra::formats {

// Two sizes matter: what a file may declare (the source: its samples must fit in host memory
// while they are read) and what a loaded Volume may hold (host cache, device memory and the
// device's largest 3D image). A source within the first but beyond the second is box-averaged
// by the smallest integer factor per axis that fits (`downsample`), and the factor and source
// dims are reported in the Volume; with `downsample` off it is refused. These defaults are
// for callers without a device (the CLI's files, tests); the daemon's follow its device and
// budgets (service::RenderService::load_limits: tiles of its largest 3D image).
struct LoadLimits {
  std::uint64_t max_voxels = 512ull * 512 * 512;  // per loaded volume (512 MiB as float32)
  std::uint64_t max_decoded_bytes = 1ull << 31;   // source samples after decompression (bombs)
  // Per axis of a loaded volume: 2048, the smallest maxImageDimension3D that desktop Vulkan
  // drivers report (lavapipe: 4096); the renderer tiles beyond its own device's.
  int max_dim = 2048;
  bool downsample = true;                        // false: beyond max_voxels/max_dim is an error
  std::uint64_t max_source_voxels = 1ull << 34;  // what a file may declare when downsampling
  int max_source_dim = 65536;                    // per axis of a source when downsampling
  std::uint64_t max_files = 4096;                // slices in a DICOM folder or zip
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

// checked_voxel_count for a source: the source limits when limits.downsample is on (a source
// beyond max_voxels/max_dim is then downsampled, not refused), else the same as above.
Result<std::uint64_t> checked_source_voxel_count(const std::array<std::int64_t, 3>& dims,
                                                 const LoadLimits& limits, std::string_view field);

// The box-averaging factor per axis for a source of `dims` voxels: {1,1,1} when it fits
// max_voxels and max_dim, else the smallest factors (grown on the axis with the most output
// voxels first, so the result stays close to isotropic in voxels) that fit.
std::array<int, 3> downsample_factors(const std::array<int, 3>& dims, const LoadLimits& limits);

// One row of source samples as values: fills `row` (source dims[0] floats) for row y of
// slice z. Returning an error stops the load.
using RowReader = std::function<Status(int y, int z, std::span<float> row)>;
// The rows of a volume in memory (it must outlive the reader).
RowReader rows_of(const Volume& volume);

// Where a load's values go when they must not be held in memory (a streamed upload written
// straight into the store, store::PendingVolume): begin() once with the loaded volume's
// dims, spacing and dtype, then write() with every value in order (x fastest), one whole
// z-slice (dims[0] * dims[1] values) at a time. An error from either stops the load.
class VolumeSink {
 public:
  virtual ~VolumeSink() = default;
  virtual Status begin(const std::array<int, 3>& dims, const std::array<double, 3>& spacing,
                       Dtype dtype) = 0;
  virtual Status write(std::span<const float> slice) = 0;
};

// Rows into a finished Volume, downsampled by downsample_factors if the source exceeds the
// limits (memory: one output slab of doubles besides the Volume). dtype uint8/uint16 keeps
// integer values (averages are rounded to the nearest integer, within half a quantum).
// Errors: NaN or infinite values, naming the source voxel; whatever `read_row` returns.
// With a `sink` the values go there one output slice at a time (memory: one slice of floats
// besides the slab) and the Volume returned holds everything but them: values stays empty,
// range and id are those of the values the sink received.
Result<Volume> volume_from_rows(const std::array<int, 3>& source_dims,
                                const std::array<double, 3>& spacing, Dtype dtype,
                                const RowReader& read_row, const LoadLimits& limits,
                                VolumeSink* sink = nullptr);

// The volume box-averaged by `factors` voxels per axis (each >= 1; one beyond an axis's
// dims averages the whole axis), as volume_from_rows averages a source beyond the limits:
// dims ceil(dims / factor), the physical extent kept, integers rounded. volume.downsample
// ({1, 1, 1} where nothing was averaged) and source_dims say what was done.
Result<Volume> box_average(const Volume& volume, const std::array<int, 3>& factors);

// How stored samples become values: decode `type` in byte order, then
// value = sample * slope + intercept (NIfTI scl_*, DICOM rescale). With slope 1 and intercept
// 0, uint8 and uint16 keep their Dtype; everything else is float32.
struct SampleEncoding {
  SampleType type = SampleType::uint8;
  bool big_endian = false;
  double slope = 1.0;
  double intercept = 0.0;
};
Dtype dtype_of(const SampleEncoding& encoding);

// Decodes out.size() samples of `type` stored in `big_endian` order (samples holds exactly
// out.size() * sample_bytes(type) bytes) into float values.
void decode_samples(std::span<const std::uint8_t> samples, SampleType type, bool big_endian,
                    std::span<float> out);

// Tightly packed samples into a Volume through volume_from_rows (downsampling, limits).
Result<Volume> volume_from_encoded(std::span<const std::uint8_t> samples,
                                   const SampleEncoding& encoding, const std::array<int, 3>& dims,
                                   const std::array<double, 3>& spacing, const LoadLimits& limits,
                                   VolumeSink* sink = nullptr);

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

// The loaders that stream (raw, NRRD, NIfTI) take a `sink` for their values (see
// volume_from_rows); the others assemble the volume in memory (GDCM and OpenVDB read whole
// slices and grids), and load_volume_bytes writes it into the sink afterwards.
Result<Volume> load_raw(std::span<const std::uint8_t> bytes, const RawParams& params,
                        const LoadLimits& limits = {}, VolumeSink* sink = nullptr);

// NRRD0001..NRRD0005 with an attached header: types (u)int8/16/32, float, double; encodings
// raw and gzip; endian; sizes (3 axes, or 4 with a leading axis of size 1); spacings or
// space directions (the length of each direction is the spacing). Values that do not fit the
// Volume's dtypes become float32 (int32 beyond 2^24 loses precision; documented).
// A detached header ("data file: NAME") is read only with a `data_dir`, and NAME must be a
// file inside it (no absolute paths, no ".."), so an allowlisted header cannot reach beyond
// its own folder.
Result<Volume> load_nrrd(std::span<const std::uint8_t> bytes, const LoadLimits& limits = {},
                         const std::filesystem::path& data_dir = {}, VolumeSink* sink = nullptr);

// NIfTI-1 (348-byte header, "n+1") and NIfTI-2 (540 bytes, "n+2"), single file, either byte
// order, possibly gzip-compressed (.nii.gz: inflated no further than the header says it
// needs). Types: (u)int8/16/32/64, float32/64; scl_slope/scl_inter applied (slope 0 means
// none, as the standard says); spacing from pixdim[1..3]; a 4-D file gives volume
// `volume_index` (0-based) of its 4th axis. Axes are taken as stored (qform/sform ignored).
Result<Volume> load_nifti(std::span<const std::uint8_t> bytes, int volume_index = 0,
                          const LoadLimits& limits = {}, VolumeSink* sink = nullptr);

// DICOM through GDCM. One file: a single slice (nz = 1, z spacing from SliceThickness) or a
// multi-frame image. A series: slices sorted by ImagePositionPatient along the slice normal,
// z spacing from those positions (uneven or duplicate positions are errors), one series,
// equal rows, columns, pixel format, spacing and orientation. Rescale slope and intercept per
// slice. x spacing is PixelSpacing[1] (between columns), y is PixelSpacing[0].
Result<Volume> load_dicom(std::span<const std::uint8_t> bytes, const LoadLimits& limits = {});
Result<Volume> load_dicom_series(const std::vector<std::vector<std::uint8_t>>& slices,
                                 const LoadLimits& limits = {});
// The grid a DICOM SEG is placed into: that of the volume it was drawn on (a CT stored
// before, whose VolumeMeta::patient says where its voxels lie).
struct SegmentationGrid {
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> spacing{1, 1, 1};
  protocol::PatientFrame patient;
};
// True for DICOM Part 10 bytes of the Segmentation Storage SOP class (its file meta says so).
bool is_dicom_segmentation(std::span<const std::uint8_t> bytes);
// A DICOM SEG (BINARY or FRACTIONAL) as a label map: each voxel the number of the segment it
// lies in (0: none; overlaps take the higher number), uint8 where every number is below 256,
// else uint16; meta.segments their names and colours, meta.patient the grid. With `grid` the
// map has its dims and spacing and every frame must lie on its voxels (errors name "grid");
// without, the frames are stacked along their normal (dicom_seg.cpp). Never downsampled: beyond
// the limits is an error.
Result<Volume> load_dicom_seg(std::span<const std::uint8_t> bytes, const LoadLimits& limits = {},
                              const SegmentationGrid* grid = nullptr);
// A zip of slices (entries without the DICOM preamble, and DICOMDIR, are skipped); sizes are
// checked against max_decoded_bytes before and while inflating.
Result<Volume> load_dicom_zip(std::span<const std::uint8_t> bytes, const LoadLimits& limits = {});
// Every regular file in `folder` (not recursive) that has the DICOM preamble.
Result<Volume> load_dicom_folder(const std::filesystem::path& folder,
                                 const LoadLimits& limits = {});

// OpenVDB through OpenImageIO's reader: the first scalar grid, over its active bounding box
// (voxels outside it are the background), spacing from the index-to-world transform's
// column lengths. Bytes are written to a private temporary file (OpenVDB reads files only).
Result<Volume> load_vdb(std::span<const std::uint8_t> bytes, const LoadLimits& limits = {});
Result<Volume> load_vdb_file(const std::filesystem::path& path, const LoadLimits& limits = {});

// The formats detect_format tells apart from their first bytes.
enum class VolumeFormat { unknown, nrrd, nifti1, nifti2, nifti_gzip, dicom, zip, vdb };
VolumeFormat detect_format(std::span<const std::uint8_t> bytes);
std::string_view to_string(VolumeFormat format);

// What a caller may say alongside the bytes.
struct LoadOptions {
  std::optional<RawParams> raw;    // for bodies no format claims
  int volume_index = 0;            // NIfTI 4-D: which volume
  std::filesystem::path data_dir;  // detached NRRD data files (empty: refused)
  LoadLimits limits;
  VolumeSink* sink = nullptr;  // where the values go instead of the Volume (volume_from_rows)
  // A DICOM SEG's grid (load_dicom_seg); set for any other body, an error naming "grid".
  std::optional<SegmentationGrid> grid;
};

// Detects the format from content (detect_format) and loads it; bytes no format claims are
// raw, which needs options.raw (else "unsupported_media_type" naming the formats understood).
Result<Volume> load_volume_bytes(std::span<const std::uint8_t> bytes, const LoadOptions& options);
Result<Volume> load_volume_bytes(std::span<const std::uint8_t> bytes,
                                 const std::optional<RawParams>& raw,
                                 const LoadLimits& limits = {});

// A path: a folder is a DICOM series; a file is read (at most max_decoded_bytes + 64 MiB) and
// detected as above, with detached NRRD data files looked up beside it. Errors name "path".
Result<Volume> load_volume_file(const std::filesystem::path& path, LoadOptions options = {});

// Content hash of a volume (SHA-256 hex of dims, spacing, dtype and values): the same data
// uploaded twice, in any file format, has one id. Sets nothing; see Volume::id.
// The hashed bytes, in order: "penumbra-volume-v1", dims as 3 uint32 LE, spacing as 3 IEEE
// doubles LE, the dtype name ("uint8", "uint16" or "float32", no terminator), then the values
// as float32 LE. 64 lowercase hex digits.
std::string content_hash(const Volume& volume);

// content_hash fed one slice at a time, for values that are never in memory together.
class ContentHasher {
 public:
  ContentHasher(const std::array<int, 3>& dims, const std::array<double, 3>& spacing, Dtype dtype);
  ~ContentHasher();
  ContentHasher(const ContentHasher&) = delete;
  ContentHasher& operator=(const ContentHasher&) = delete;
  void update(std::span<const float> values);
  std::string finish();  // 64 lowercase hex digits; call once

 private:
  Sha256 sha_;
};

// Rejects volumes the renderer cannot draw: NaN or infinite values (with the voxel named).
Status check_finite(const Volume& volume);

}  // namespace penumbra::formats
