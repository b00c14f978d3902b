// Raw uploads, sample decoding, the content hash and the finiteness check. Each format has
// its own file (nrrd.cpp, nifti.cpp, dicom.cpp, vdb.cpp); format detection is detect.cpp,
// and every loader ends in volume_from_rows (downsample.cpp).
#include "penumbra/formats/loaders.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

namespace penumbra::formats {
namespace {

Error invalid(std::string field, std::string message) {
  return Error{"invalid_value", std::move(message), std::move(field)};
}

Error out_of_range(std::string field, std::string message) {
  return Error{"out_of_range", std::move(message), std::move(field)};
}

std::string_view trim(std::string_view text) {
  const auto first = text.find_first_not_of(" \t");
  if (first == std::string_view::npos) return {};
  const auto last = text.find_last_not_of(" \t");
  return text.substr(first, last - first + 1);
}

// Splits "a,b,c" into exactly three trimmed parts; false if the count is wrong.
bool split3(std::string_view text, std::array<std::string_view, 3>& parts) {
  for (int i = 0; i < 3; ++i) {
    const auto comma = text.find(',');
    if ((comma == std::string_view::npos) != (i == 2)) return false;
    parts[i] = trim(text.substr(0, comma));
    text = comma == std::string_view::npos ? std::string_view{} : text.substr(comma + 1);
  }
  return true;
}

// Reads one sample of type T stored in `big_endian` order at `bytes`.
template <class T>
float read_sample(const std::uint8_t* bytes, bool swap) {
  std::array<std::uint8_t, sizeof(T)> raw;
  std::memcpy(raw.data(), bytes, sizeof(T));
  if (swap) std::reverse(raw.begin(), raw.end());
  T value;
  std::memcpy(&value, raw.data(), sizeof(T));
  return static_cast<float>(value);
}

template <class T>
void decode_all(std::span<const std::uint8_t> samples, bool big_endian, std::span<float> out) {
  const bool swap = big_endian != (std::endian::native == std::endian::big);
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = read_sample<T>(samples.data() + i * sizeof(T), swap);
  }
}

std::optional<SampleType> raw_sample_type(std::string_view dtype) {
  if (dtype == "uint8") return SampleType::uint8;
  if (dtype == "uint16") return SampleType::uint16;
  if (dtype == "int16") return SampleType::int16;
  if (dtype == "float32") return SampleType::float32;
  return std::nullopt;
}

void append_le(std::vector<std::uint8_t>& out, const void* value, std::size_t size) {
  const auto* bytes = static_cast<const std::uint8_t*>(value);
  const std::size_t start = out.size();
  out.insert(out.end(), bytes, bytes + size);
  if constexpr (std::endian::native == std::endian::big) {
    std::reverse(out.begin() + std::ptrdiff_t(start), out.end());
  }
}

}  // namespace

std::size_t sample_bytes(SampleType type) {
  switch (type) {
    case SampleType::int8:
    case SampleType::uint8:
      return 1;
    case SampleType::int16:
    case SampleType::uint16:
      return 2;
    case SampleType::int32:
    case SampleType::uint32:
    case SampleType::float32:
      return 4;
    case SampleType::int64:
    case SampleType::uint64:
    case SampleType::float64:
      return 8;
  }
  return 1;
}

std::string_view to_string(SampleType type) {
  switch (type) {
    case SampleType::int8:
      return "int8";
    case SampleType::uint8:
      return "uint8";
    case SampleType::int16:
      return "int16";
    case SampleType::uint16:
      return "uint16";
    case SampleType::int32:
      return "int32";
    case SampleType::uint32:
      return "uint32";
    case SampleType::int64:
      return "int64";
    case SampleType::uint64:
      return "uint64";
    case SampleType::float32:
      return "float32";
    case SampleType::float64:
      return "float64";
  }
  return "unknown";
}

Result<std::uint64_t> checked_voxel_count(const std::array<std::int64_t, 3>& dims,
                                          const LoadLimits& limits, std::string_view field) {
  // Volume::dims is int, so no axis may exceed INT_MAX whatever the limits say.
  const std::int64_t max_dim = std::min<std::int64_t>(limits.max_dim, INT32_MAX);
  std::uint64_t count = 1;
  for (int axis = 0; axis < 3; ++axis) {
    const std::int64_t n = dims[axis];
    if (n < 1 || n > max_dim) {
      return out_of_range(std::string(field),
                          "axis " + std::to_string(axis) + " has " + std::to_string(n) +
                              " voxels; each axis needs 1.." + std::to_string(max_dim));
    }
    // count * n > max_voxels, tested by division so that it cannot wrap.
    if (count > limits.max_voxels / std::uint64_t(n)) {
      return out_of_range(std::string(field),
                          std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" +
                              std::to_string(dims[2]) + " voxels is more than the limit of " +
                              std::to_string(limits.max_voxels));
    }
    count *= std::uint64_t(n);
  }
  return count;
}

void decode_samples(std::span<const std::uint8_t> samples, SampleType type, bool big_endian,
                    std::span<float> out) {
  switch (type) {
    case SampleType::int8:
      return decode_all<std::int8_t>(samples, big_endian, out);
    case SampleType::uint8:
      return decode_all<std::uint8_t>(samples, big_endian, out);
    case SampleType::int16:
      return decode_all<std::int16_t>(samples, big_endian, out);
    case SampleType::uint16:
      return decode_all<std::uint16_t>(samples, big_endian, out);
    case SampleType::int32:
      return decode_all<std::int32_t>(samples, big_endian, out);
    case SampleType::uint32:
      return decode_all<std::uint32_t>(samples, big_endian, out);
    case SampleType::int64:
      return decode_all<std::int64_t>(samples, big_endian, out);
    case SampleType::uint64:
      return decode_all<std::uint64_t>(samples, big_endian, out);
    case SampleType::float32:
      return decode_all<float>(samples, big_endian, out);
    case SampleType::float64:
      return decode_all<double>(samples, big_endian, out);
  }
}

Dtype dtype_of(const SampleEncoding& encoding) {
  if (encoding.slope != 1.0 || encoding.intercept != 0.0) return Dtype::float32;
  return encoding.type == SampleType::uint8    ? Dtype::uint8
         : encoding.type == SampleType::uint16 ? Dtype::uint16
                                               : Dtype::float32;
}

Result<Volume> volume_from_encoded(std::span<const std::uint8_t> samples,
                                   const SampleEncoding& encoding, const std::array<int, 3>& dims,
                                   const std::array<double, 3>& spacing, const LoadLimits& limits,
                                   VolumeSink* sink) {
  const std::size_t size = sample_bytes(encoding.type);
  const std::size_t row_bytes = std::size_t(std::max(dims[0], 0)) * size;
  if (samples.size() !=
      std::size_t(std::max(dims[1], 0)) * std::size_t(std::max(dims[2], 0)) * row_bytes) {
    return Error{"internal", "volume_from_encoded called with the wrong number of bytes", ""};
  }
  const bool scaled = encoding.slope != 1.0 || encoding.intercept != 0.0;
  const auto read_row = [&](int y, int z, std::span<float> row) -> Status {
    const auto bytes = samples.subspan(
        (std::size_t(y) + std::size_t(dims[1]) * std::size_t(z)) * row_bytes, row_bytes);
    decode_samples(bytes, encoding.type, encoding.big_endian, row);
    if (scaled) {
      for (float& v : row) v = float(double(v) * encoding.slope + encoding.intercept);
    }
    return Ok{};
  };
  auto volume = volume_from_rows(dims, spacing, dtype_of(encoding), read_row, limits, sink);
  if (volume) volume->source_dtype = to_string(encoding.type);
  return volume;
}

Result<Volume> volume_from_samples(std::span<const std::uint8_t> samples, SampleType type,
                                   bool big_endian, const std::array<int, 3>& dims,
                                   const std::array<double, 3>& spacing) {
  Volume volume;
  volume.dims = dims;
  volume.spacing = spacing;
  if (samples.size() != volume.voxel_count() * sample_bytes(type)) {
    return Error{"internal", "volume_from_samples called with the wrong number of bytes", ""};
  }
  volume.dtype = type == SampleType::uint8    ? Dtype::uint8
                 : type == SampleType::uint16 ? Dtype::uint16
                                              : Dtype::float32;
  volume.values.resize(volume.voxel_count());
  switch (type) {
    case SampleType::int8:
      decode_all<std::int8_t>(samples, big_endian, volume.values);
      break;
    case SampleType::uint8:
      decode_all<std::uint8_t>(samples, big_endian, volume.values);
      break;
    case SampleType::int16:
      decode_all<std::int16_t>(samples, big_endian, volume.values);
      break;
    case SampleType::uint16:
      decode_all<std::uint16_t>(samples, big_endian, volume.values);
      break;
    case SampleType::int32:
      decode_all<std::int32_t>(samples, big_endian, volume.values);
      break;
    case SampleType::uint32:
      decode_all<std::uint32_t>(samples, big_endian, volume.values);
      break;
    case SampleType::int64:
      decode_all<std::int64_t>(samples, big_endian, volume.values);
      break;
    case SampleType::uint64:
      decode_all<std::uint64_t>(samples, big_endian, volume.values);
      break;
    case SampleType::float32:
      decode_all<float>(samples, big_endian, volume.values);
      break;
    case SampleType::float64:
      decode_all<double>(samples, big_endian, volume.values);
      break;
  }
  if (auto finite = check_finite(volume); !finite) return finite.error();
  update_range(volume);
  volume.id = content_hash(volume);
  return volume;
}

Result<RawParams> parse_raw_params(std::optional<std::string> dims,
                                   std::optional<std::string> dtype,
                                   std::optional<std::string> spacing,
                                   std::optional<std::string> endian, const LoadLimits& limits) {
  RawParams params;
  if (!dims) return Error{"missing_field", "raw volumes need dims=X,Y,Z (voxels per axis)", "dims"};
  if (!dtype) {
    return Error{"missing_field", "raw volumes need dtype=uint8|uint16|int16|float32", "dtype"};
  }

  std::array<std::string_view, 3> parts;
  if (!split3(*dims, parts)) {
    return invalid("dims", "dims \"" + *dims + "\" is not three integers X,Y,Z");
  }
  std::array<std::int64_t, 3> extent{};
  for (int axis = 0; axis < 3; ++axis) {
    const auto* end = parts[axis].data() + parts[axis].size();
    const auto [ptr, ec] = std::from_chars(parts[axis].data(), end, extent[axis]);
    if (ec == std::errc::result_out_of_range) {
      return out_of_range("dims", "dims \"" + *dims + "\" has an axis beyond 64-bit integers");
    }
    if (ec != std::errc{} || ptr != end) {
      return invalid("dims", "dims \"" + *dims + "\" is not three integers X,Y,Z");
    }
  }
  if (auto count = checked_source_voxel_count(extent, limits, "dims"); !count) {
    return count.error();
  }
  params.dims = {int(extent[0]), int(extent[1]), int(extent[2])};

  if (!raw_sample_type(*dtype)) {
    return invalid("dtype", "dtype \"" + *dtype + "\" is not one of uint8, uint16, int16, float32");
  }
  params.dtype = *dtype;

  if (spacing) {
    if (!split3(*spacing, parts)) {
      return invalid("spacing", "spacing \"" + *spacing + "\" is not three numbers a,b,c");
    }
    for (int axis = 0; axis < 3; ++axis) {
      const auto* end = parts[axis].data() + parts[axis].size();
      const auto [ptr, ec] = std::from_chars(parts[axis].data(), end, params.spacing[axis]);
      if ((ec != std::errc{} && ec != std::errc::result_out_of_range) || ptr != end) {
        return invalid("spacing", "spacing \"" + *spacing + "\" is not three numbers a,b,c");
      }
      if (ec == std::errc::result_out_of_range || !std::isfinite(params.spacing[axis]) ||
          params.spacing[axis] <= 0.0) {
        return out_of_range(
            "spacing", "spacing \"" + *spacing + "\" must be three finite numbers greater than 0");
      }
    }
  }

  if (endian) {
    if (*endian != "little" && *endian != "big") {
      return invalid("endian", "endian \"" + *endian + "\" is not little or big");
    }
    params.big_endian = *endian == "big";
  }
  return params;
}

Result<Volume> load_raw(std::span<const std::uint8_t> bytes, const RawParams& params,
                        const LoadLimits& limits, VolumeSink* sink) {
  const auto type = raw_sample_type(params.dtype);
  if (!type) {
    return invalid("dtype",
                   "dtype \"" + params.dtype + "\" is not one of uint8, uint16, int16, float32");
  }
  const std::array<std::int64_t, 3> extent{params.dims[0], params.dims[1], params.dims[2]};
  const auto count = checked_source_voxel_count(extent, limits, "dims");
  if (!count) return count.error();
  for (double s : params.spacing) {
    if (!std::isfinite(s) || s <= 0.0) {
      return out_of_range("spacing", "spacing must be three finite numbers greater than 0");
    }
  }
  // count <= max_voxels and sample_bytes <= 8: compare by division so that nothing can wrap.
  const std::uint64_t size = sample_bytes(*type);
  const std::string shape = std::to_string(extent[0]) + "x" + std::to_string(extent[1]) + "x" +
                            std::to_string(extent[2]) + " of " + params.dtype;
  if (*count > limits.max_decoded_bytes / size) {
    return Error{"too_large",
                 "dims " + shape + " need more than the limit of " +
                     std::to_string(limits.max_decoded_bytes) + " bytes",
                 "dims"};
  }
  const std::uint64_t needed = *count * size;
  if (bytes.size() != needed) {
    return Error{"size_mismatch",
                 "body has " + std::to_string(bytes.size()) + " bytes but dims " + shape +
                     " need " + std::to_string(needed),
                 "body"};
  }
  auto volume = volume_from_encoded(bytes, {*type, params.big_endian}, params.dims, params.spacing,
                                    limits, sink);
  if (volume) volume->format = "raw";
  return volume;
}

ContentHasher::ContentHasher(const std::array<int, 3>& dims, const std::array<double, 3>& spacing,
                             Dtype dtype) {
  std::vector<std::uint8_t> header;
  constexpr std::string_view prefix = "penumbra-volume-v1";
  header.insert(header.end(), prefix.begin(), prefix.end());
  for (int n : dims) {
    const auto n32 = static_cast<std::uint32_t>(n);
    append_le(header, &n32, sizeof n32);
  }
  for (double s : spacing) append_le(header, &s, sizeof s);
  const std::string_view name = to_string(dtype);
  header.insert(header.end(), name.begin(), name.end());
  sha_.update(header.data(), header.size());
}

ContentHasher::~ContentHasher() = default;

void ContentHasher::update(std::span<const float> values) {
  if constexpr (std::endian::native == std::endian::little) {
    sha_.update(values.data(), values.size() * sizeof(float));
  } else {
    std::vector<std::uint8_t> chunk;
    for (float v : values) append_le(chunk, &v, sizeof v);
    sha_.update(chunk.data(), chunk.size());
  }
}

std::string ContentHasher::finish() { return sha_.hex(); }

std::string content_hash(const Volume& volume) {
  ContentHasher hasher(volume.dims, volume.spacing, volume.dtype);
  hasher.update(volume.values);
  return hasher.finish();
}

Status check_finite(const Volume& volume) {
  const auto bad = std::find_if(volume.values.begin(), volume.values.end(),
                                [](float v) { return !std::isfinite(v); });
  if (bad == volume.values.end()) return Ok{};
  const std::size_t index = std::size_t(bad - volume.values.begin());
  const std::size_t nx = std::size_t(std::max(volume.dims[0], 1));
  const std::size_t ny = std::size_t(std::max(volume.dims[1], 1));
  const std::size_t x = index % nx, y = index / nx % ny, z = index / (nx * ny);
  const char* what = std::isnan(*bad) ? "NaN" : "infinite";
  return invalid("body", "the value at voxel (" + std::to_string(x) + "," + std::to_string(y) +
                             "," + std::to_string(z) + ") is " + what +
                             "; volumes must hold finite values");
}

}  // namespace penumbra::formats
