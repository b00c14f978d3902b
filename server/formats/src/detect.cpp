// Format detection from content, and the one dispatcher behind every way a volume arrives:
// upload bytes (the daemon), a path (the CLI, allowlisted path scenes).
#include <cstring>
#include <fstream>

#include "penumbra/formats/loaders.h"

namespace penumbra::formats {
namespace {

bool starts_with(std::span<const std::uint8_t> bytes, std::size_t offset, std::string_view magic) {
  return bytes.size() >= offset + magic.size() &&
         std::memcmp(bytes.data() + offset, magic.data(), magic.size()) == 0;
}

// NIfTI's first field, sizeof_hdr, in either byte order.
bool sizeof_hdr_is(std::span<const std::uint8_t> bytes, std::uint32_t size) {
  if (bytes.size() < 4) return false;
  const std::uint32_t le = std::uint32_t(bytes[0]) | std::uint32_t(bytes[1]) << 8 |
                           std::uint32_t(bytes[2]) << 16 | std::uint32_t(bytes[3]) << 24;
  const std::uint32_t be = std::uint32_t(bytes[3]) | std::uint32_t(bytes[2]) << 8 |
                           std::uint32_t(bytes[1]) << 16 | std::uint32_t(bytes[0]) << 24;
  return le == size || be == size;
}

// A path's files are read whole; the samples are bounded by max_decoded_bytes, and headers,
// extensions and container overhead get this much more.
constexpr std::uint64_t kFileSlack = 64ull << 20;

}  // namespace

VolumeFormat detect_format(std::span<const std::uint8_t> bytes) {
  if (starts_with(bytes, 0, "NRRD000")) return VolumeFormat::nrrd;
  if (sizeof_hdr_is(bytes, 348) && (starts_with(bytes, 344, std::string_view("n+1\0", 4)) ||
                                    starts_with(bytes, 344, std::string_view("ni1\0", 4)))) {
    return VolumeFormat::nifti1;
  }
  if (sizeof_hdr_is(bytes, 540) && (starts_with(bytes, 4, std::string_view("n+2\0", 4)) ||
                                    starts_with(bytes, 4, std::string_view("ni2\0", 4)))) {
    return VolumeFormat::nifti2;
  }
  if (starts_with(bytes, 0, "\x1f\x8b")) return VolumeFormat::nifti_gzip;
  if (starts_with(bytes, 128, "DICM")) return VolumeFormat::dicom;
  if (starts_with(bytes, 0, "PK\x03\x04") || starts_with(bytes, 0, "PK\x05\x06")) {
    return VolumeFormat::zip;
  }
  if (starts_with(bytes, 0, " BDV")) return VolumeFormat::vdb;  // 0x56444220 little-endian
  return VolumeFormat::unknown;
}

std::string_view to_string(VolumeFormat format) {
  switch (format) {
    case VolumeFormat::unknown:
      return "unknown";
    case VolumeFormat::nrrd:
      return "nrrd";
    case VolumeFormat::nifti1:
      return "nifti-1";
    case VolumeFormat::nifti2:
      return "nifti-2";
    case VolumeFormat::nifti_gzip:
      return "nifti (gzip)";
    case VolumeFormat::dicom:
      return "dicom";
    case VolumeFormat::zip:
      return "zip (DICOM series)";
    case VolumeFormat::vdb:
      return "vdb";
  }
  return "unknown";
}

namespace {

// A volume assembled in memory, handed to `sink` as a streaming loader would have (begin, then
// one slice at a time), its values then dropped.
Result<Volume> into_sink(Result<Volume> volume, VolumeSink* sink) {
  if (!volume || !sink) return volume;
  if (auto st = sink->begin(volume->dims, volume->spacing, volume->dtype); !st) return st.error();
  const std::size_t slice = std::size_t(volume->dims[0]) * std::size_t(volume->dims[1]);
  for (std::size_t at = 0; at < volume->values.size(); at += slice) {
    if (auto st = sink->write(std::span<const float>(volume->values).subspan(at, slice)); !st)
      return st.error();
  }
  volume->values = {};
  return volume;
}

}  // namespace

Result<Volume> load_volume_bytes(std::span<const std::uint8_t> bytes, const LoadOptions& options) {
  const LoadLimits& limits = options.limits;
  VolumeSink* sink = options.sink;
  const VolumeFormat format = detect_format(bytes);
  if (format == VolumeFormat::dicom && is_dicom_segmentation(bytes)) {
    return into_sink(load_dicom_seg(bytes, limits, options.grid ? &*options.grid : nullptr), sink);
  }
  if (options.grid) {
    return Error{"invalid_value",
                 "grid places a DICOM SEG into a volume's grid, and the body is not a DICOM "
                 "Segmentation",
                 "grid"};
  }
  switch (format) {
    case VolumeFormat::nrrd:
      return load_nrrd(bytes, limits, options.data_dir, sink);
    case VolumeFormat::nifti1:
    case VolumeFormat::nifti2:
    case VolumeFormat::nifti_gzip:
      return load_nifti(bytes, options.volume_index, limits, sink);
    case VolumeFormat::dicom:
      return into_sink(load_dicom(bytes, limits), sink);
    case VolumeFormat::zip:
      return into_sink(load_dicom_zip(bytes, limits), sink);
    case VolumeFormat::vdb:
      return into_sink(load_vdb(bytes, limits), sink);
    case VolumeFormat::unknown:
      break;
  }
  if (options.raw) return load_raw(bytes, *options.raw, limits, sink);
  return Error{"unsupported_media_type",
               "the body is not NRRD, NIfTI-1/2 (.nii, .nii.gz), DICOM (a file, or a zip of a "
               "series), or OpenVDB; raw volumes need the dims and dtype query parameters",
               "body"};
}

Result<Volume> load_volume_bytes(std::span<const std::uint8_t> bytes,
                                 const std::optional<RawParams>& raw, const LoadLimits& limits) {
  LoadOptions options;
  options.raw = raw;
  options.limits = limits;
  return load_volume_bytes(bytes, options);
}

Result<Volume> load_volume_file(const std::filesystem::path& path, LoadOptions options) {
  const auto with_path = [&](Result<Volume> volume) {
    if (!volume && (volume.error().field == "body" || volume.error().field.empty())) {
      Error e = volume.error();
      e.field = "path";
      e.message = path.string() + ": " + e.message;
      return Result<Volume>(e);
    }
    return volume;
  };
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) {
    return Error{"not_found", "cannot open " + path.string(), "path"};
  }
  if (std::filesystem::is_directory(status)) {
    return with_path(into_sink(load_dicom_folder(path, options.limits), options.sink));
  }
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return Error{"not_found", "cannot read " + path.string() + ": " + ec.message(), "path"};
  if (size > options.limits.max_decoded_bytes + kFileSlack) {
    return Error{"too_large",
                 path.string() + " has " + std::to_string(size) +
                     " bytes, more than the limit of " +
                     std::to_string(options.limits.max_decoded_bytes + kFileSlack),
                 "path"};
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{"not_found", "cannot open " + path.string(), "path"};
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(size));
  bytes.resize(std::size_t(in.gcount()));
  if (detect_format(bytes) == VolumeFormat::vdb) {
    // OpenVDB reads the file itself.
    return with_path(into_sink(load_vdb_file(path, options.limits), options.sink));
  }
  if (options.data_dir.empty())
    options.data_dir = path.parent_path().empty() ? "." : path.parent_path();
  return with_path(load_volume_bytes(bytes, options));
}

}  // namespace penumbra::formats
