// NIfTI-1 and NIfTI-2 single files (.nii), plain or gzip-compressed (.nii.gz). Header layouts:
// nifti1.h and nifti2.h of the NIfTI Data Format Working Group. Every header field that sizes
// anything is checked against LoadLimits before the data is touched; a gzip stream is inflated
// only as far as the chosen volume ends.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <string>

#include "inflate.h"
#include "penumbra/formats/loaders.h"

namespace penumbra::formats {
namespace {

constexpr std::size_t kNifti1HeaderBytes = 348;
constexpr std::size_t kNifti2HeaderBytes = 540;
// Extensions between the header and the data are skipped; real ones are a few KiB.
constexpr std::uint64_t kMaxVoxOffset = 64ull << 20;

Error nifti_error(std::string code, std::string field, std::string message) {
  return Error{std::move(code), "NIfTI " + std::move(message), std::move(field)};
}

// Reads a T at `offset` of the header in the file's byte order.
struct HeaderReader {
  std::span<const std::uint8_t> bytes;
  bool swap = false;

  template <class T>
  T get(std::size_t offset) const {
    std::array<std::uint8_t, sizeof(T)> raw;
    std::memcpy(raw.data(), bytes.data() + offset, sizeof(T));
    if (swap) std::reverse(raw.begin(), raw.end());
    T value;
    std::memcpy(&value, raw.data(), sizeof(T));
    return value;
  }
};

// The fields of either version, widened to one shape.
struct Header {
  int version = 1;
  bool big_endian = false;
  int datatype = 0;
  int bitpix = 0;
  std::array<std::int64_t, 8> dim{};
  std::array<double, 8> pixdim{};
  double vox_offset = 0.0;
  double scl_slope = 0.0;
  double scl_inter = 0.0;
};

std::int32_t byteswap32(std::int32_t v) {
  const auto u = std::uint32_t(v);
  return std::int32_t((u >> 24) | ((u >> 8) & 0xff00u) | ((u << 8) & 0xff0000u) | (u << 24));
}

Result<Header> parse_header(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < kNifti1HeaderBytes) {
    return nifti_error("size_mismatch", "body",
                       "file has " + std::to_string(bytes.size()) +
                           " bytes, fewer than the 348 of a NIfTI-1 header");
  }
  std::int32_t sizeof_hdr = 0;
  std::memcpy(&sizeof_hdr, bytes.data(), 4);
  if constexpr (std::endian::native == std::endian::big) sizeof_hdr = byteswap32(sizeof_hdr);
  Header header;
  bool file_little = true;
  if (sizeof_hdr == 348 || sizeof_hdr == 540) {
    file_little = true;
  } else if (byteswap32(sizeof_hdr) == 348 || byteswap32(sizeof_hdr) == 540) {
    file_little = false;
    sizeof_hdr = byteswap32(sizeof_hdr);
  } else {
    return nifti_error("invalid_value", "sizeof_hdr",
                       "sizeof_hdr is " + std::to_string(sizeof_hdr) + ", not 348 or 540");
  }
  header.big_endian = !file_little;
  const HeaderReader r{bytes, file_little != (std::endian::native == std::endian::little)};
  if (sizeof_hdr == 348) {
    const std::string_view magic(reinterpret_cast<const char*>(bytes.data()) + 344, 4);
    if (magic == std::string_view("ni1\0", 4)) {
      return nifti_error("unsupported", "magic",
                         "header/image pairs (.hdr + .img) are not supported; use one .nii file");
    }
    if (magic != std::string_view("n+1\0", 4)) {
      return nifti_error("unsupported", "magic",
                         "magic is not \"n+1\" (an ANALYZE 7.5 header?); NIfTI-1 .nii needed");
    }
    header.version = 1;
    header.datatype = r.get<std::int16_t>(70);
    header.bitpix = r.get<std::int16_t>(72);
    for (int i = 0; i < 8; ++i) {
      header.dim[i] = r.get<std::int16_t>(40 + 2 * i);
      header.pixdim[i] = r.get<float>(76 + 4 * i);
    }
    header.vox_offset = r.get<float>(108);
    header.scl_slope = r.get<float>(112);
    header.scl_inter = r.get<float>(116);
    return header;
  }
  if (bytes.size() < kNifti2HeaderBytes) {
    return nifti_error("size_mismatch", "body",
                       "file has " + std::to_string(bytes.size()) +
                           " bytes, fewer than the 540 of a NIfTI-2 header");
  }
  const std::string_view magic(reinterpret_cast<const char*>(bytes.data()) + 4, 8);
  if (magic.substr(0, 4) == std::string_view("ni2\0", 4)) {
    return nifti_error("unsupported", "magic",
                       "header/image pairs (.hdr + .img) are not supported; use one .nii file");
  }
  if (magic != std::string_view("n+2\0\r\n\032\n", 8)) {
    return nifti_error("invalid_value", "magic", "NIfTI-2 magic is not \"n+2\\0\\r\\n\\032\\n\"");
  }
  header.version = 2;
  header.datatype = r.get<std::int16_t>(12);
  header.bitpix = r.get<std::int16_t>(14);
  for (int i = 0; i < 8; ++i) {
    header.dim[i] = r.get<std::int64_t>(16 + 8 * i);
    header.pixdim[i] = r.get<double>(104 + 8 * i);
  }
  header.vox_offset = double(r.get<std::int64_t>(168));
  header.scl_slope = r.get<double>(176);
  header.scl_inter = r.get<double>(184);
  return header;
}

// NIfTI datatype codes (nifti1.h DT_*) that are scalars.
std::optional<SampleType> sample_type(int datatype) {
  switch (datatype) {
    case 2:
      return SampleType::uint8;
    case 4:
      return SampleType::int16;
    case 8:
      return SampleType::int32;
    case 16:
      return SampleType::float32;
    case 64:
      return SampleType::float64;
    case 256:
      return SampleType::int8;
    case 512:
      return SampleType::uint16;
    case 768:
      return SampleType::uint32;
    case 1024:
      return SampleType::int64;
    case 1280:
      return SampleType::uint64;
  }
  return std::nullopt;
}

// The geometry a loaded header promises: checked dims, spacing, encoding and where the
// chosen volume's bytes lie.
struct Layout {
  std::array<int, 3> dims{};
  std::array<double, 3> spacing{1.0, 1.0, 1.0};
  SampleEncoding encoding;
  std::uint64_t offset = 0;  // of the chosen volume, from the start of the file
  std::size_t bytes = 0;     // of one volume
};

Result<Layout> layout_of(const Header& h, int volume_index, const LoadLimits& limits) {
  Layout layout;
  const auto type = sample_type(h.datatype);
  if (!type) {
    return nifti_error("unsupported", "datatype",
                       "datatype " + std::to_string(h.datatype) +
                           " is not a scalar type (uint8, int16, int32, float32, float64, int8, "
                           "uint16, uint32, int64, uint64)");
  }
  if (std::size_t(h.bitpix) != 8 * sample_bytes(*type)) {
    return nifti_error("invalid_value", "bitpix",
                       "bitpix " + std::to_string(h.bitpix) + " does not match datatype " +
                           std::to_string(h.datatype) + " (" +
                           std::to_string(8 * sample_bytes(*type)) + " bits)");
  }
  const std::int64_t rank = h.dim[0];
  if (rank < 1 || rank > 7) {
    return nifti_error("invalid_value", "dim",
                       "dim[0] is " + std::to_string(rank) + "; it must be 1..7 axes");
  }
  std::array<std::int64_t, 3> extent{1, 1, 1};
  std::int64_t volumes = 1;
  for (std::int64_t i = 1; i <= rank; ++i) {
    if (h.dim[i] < 1) {
      return nifti_error("out_of_range", "dim",
                         "dim[" + std::to_string(i) + "] is " + std::to_string(h.dim[i]) +
                             "; each axis needs at least 1 voxel");
    }
    if (i <= 3) extent[i - 1] = h.dim[i];
    if (i == 4) volumes = h.dim[i];
    if (i >= 5 && h.dim[i] != 1) {
      return nifti_error("unsupported", "dim",
                         "axis " + std::to_string(i) + " has " + std::to_string(h.dim[i]) +
                             " entries; only 3-D volumes and 4-D series of them are read");
    }
  }
  const auto count = checked_source_voxel_count(extent, limits, "dim");
  if (!count) return count.error();
  if (volume_index < 0 || volume_index >= volumes) {
    return nifti_error("out_of_range", "volume",
                       "volume " + std::to_string(volume_index) + " is not in the file's " +
                           std::to_string(volumes) + " (0.." + std::to_string(volumes - 1) + ")");
  }
  const std::size_t size = sample_bytes(*type);
  if (*count > limits.max_decoded_bytes / size) {
    return nifti_error("too_large", "dim",
                       "one volume needs more than the limit of " +
                           std::to_string(limits.max_decoded_bytes) + " bytes");
  }
  layout.bytes = std::size_t(*count) * size;
  const std::uint64_t header_bytes = h.version == 1 ? 352 : 544;  // with the extension flag
  if (!std::isfinite(h.vox_offset) || h.vox_offset < double(header_bytes) ||
      h.vox_offset > double(kMaxVoxOffset) || h.vox_offset != std::floor(h.vox_offset)) {
    return nifti_error("invalid_value", "vox_offset",
                       "vox_offset " + std::to_string(h.vox_offset) + " is not a whole number in " +
                           std::to_string(header_bytes) + ".." + std::to_string(kMaxVoxOffset));
  }
  // volume_index < 2^31 and one volume < 2^32 bytes (max_decoded_bytes, with SIZE_MAX on
  // 64 bits) keep the offset below 2^63.
  if (layout.bytes > (std::uint64_t(1) << 32)) {
    return nifti_error("too_large", "dim", "one volume needs more than 2^32 bytes");
  }
  layout.offset = std::uint64_t(h.vox_offset) + std::uint64_t(volume_index) * layout.bytes;
  for (int a = 0; a < 3; ++a) {
    layout.dims[a] = int(extent[a]);
    if (a + 1 > rank) continue;  // pixdim of an absent axis means nothing: 1
    const double s = std::abs(h.pixdim[a + 1]);
    if (!std::isfinite(s) || s <= 0.0) {
      return nifti_error("out_of_range", "pixdim",
                         "pixdim[" + std::to_string(a + 1) + "] is " +
                             std::to_string(h.pixdim[a + 1]) +
                             "; voxel sizes must be finite and non-zero");
    }
    layout.spacing[a] = s;
  }
  layout.encoding.type = *type;
  layout.encoding.big_endian = h.big_endian;
  // The standard: scl_slope 0 (or not finite) means the stored values are the values.
  if (std::isfinite(h.scl_slope) && h.scl_slope != 0.0) {
    layout.encoding.slope = h.scl_slope;
    layout.encoding.intercept = std::isfinite(h.scl_inter) ? h.scl_inter : 0.0;
  }
  return layout;
}

Result<Volume> finish(std::span<const std::uint8_t> samples, const Layout& layout,
                      const Header& header, const LoadLimits& limits, VolumeSink* sink) {
  auto volume =
      volume_from_encoded(samples, layout.encoding, layout.dims, layout.spacing, limits, sink);
  if (volume) volume->format = header.version == 1 ? "nifti-1" : "nifti-2";
  return volume;
}

}  // namespace

Result<Volume> load_nifti(std::span<const std::uint8_t> bytes, int volume_index,
                          const LoadLimits& limits, VolumeSink* sink) {
  const bool gzip = bytes.size() >= 2 && bytes[0] == 0x1f && bytes[1] == 0x8b;
  if (!gzip) {
    auto header = parse_header(bytes);
    if (!header) return header.error();
    auto layout = layout_of(*header, volume_index, limits);
    if (!layout) return layout.error();
    if (layout->offset > bytes.size() || bytes.size() - layout->offset < layout->bytes) {
      return nifti_error("size_mismatch", "body",
                         "file has " + std::to_string(bytes.size()) + " bytes but volume " +
                             std::to_string(volume_index) + " ends at byte " +
                             std::to_string(layout->offset + layout->bytes));
    }
    return finish(bytes.subspan(std::size_t(layout->offset), layout->bytes), *layout, *header,
                  limits, sink);
  }
  auto head = inflate_range(bytes, 0, kNifti2HeaderBytes, "NIfTI gzip data");
  if (!head) return head.error();
  auto header = parse_header(*head);
  if (!header) return header.error();
  auto layout = layout_of(*header, volume_index, limits);
  if (!layout) return layout.error();
  // Inflating up to a late volume of a 4-D file costs time, not memory; bound it all the same.
  if (layout->offset / 8 > limits.max_decoded_bytes) {
    return nifti_error("too_large", "volume",
                       "volume " + std::to_string(volume_index) +
                           " starts beyond 8 times the "
                           "decoded-bytes limit in the gzip stream");
  }
  auto samples = inflate_range(bytes, layout->offset, layout->bytes, "NIfTI gzip data");
  if (!samples) return samples.error();
  if (samples->size() != layout->bytes) {
    return nifti_error("size_mismatch", "body",
                       "gzip data ends before volume " + std::to_string(volume_index) +
                           " does (it needs " + std::to_string(layout->offset + layout->bytes) +
                           " decompressed bytes)");
  }
  return finish(*samples, *layout, *header, limits, sink);
}

}  // namespace penumbra::formats
