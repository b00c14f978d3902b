// DICOM images through GDCM (Debian's libgdcm): one file, or a series of single-frame slices
// sorted along their normal. GDCM decodes every transfer syntax it ships codecs for (raw,
// RLE, JPEG, JPEG-LS, JPEG 2000); sizes are checked against LoadLimits before a slice's pixels
// are decoded. Geometry follows PS3.3 C.7.6.2: x along the row direction (between columns,
// PixelSpacing[1]), y along the column direction (PixelSpacing[0]), z along row x column.
#include <gdcmImageReader.h>
#include <gdcmTrace.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <numeric>

#include "dicom_check.h"
#include "dicom_common.h"
#include "penumbra/formats/loaders.h"

namespace penumbra::formats {
namespace {

// One decoded image: its pixels (native byte order) and what places it in a series.
struct Slice {
  std::vector<std::uint8_t> pixels;
  SampleType type = SampleType::uint16;
  double slope = 1.0, intercept = 0.0;
  int columns = 0, rows = 0, frames = 1;
  std::array<double, 3> spacing{1.0, 1.0, 1.0};  // x, y from PixelSpacing; z see below
  bool has_position = false;
  std::array<double, 3> position{};                     // ImagePositionPatient (mm)
  std::array<double, 6> orientation{1, 0, 0, 0, 1, 0};  // ImageOrientationPatient
  double slice_thickness = 0.0, spacing_between = 0.0;  // 0: absent
  int instance = 0;
  std::string series;
  std::string frame_of_reference;
};

std::optional<SampleType> sample_type(const gdcm::PixelFormat& format) {
  using S = gdcm::PixelFormat;
  switch (format.GetScalarType()) {
    case S::UINT8:
      return SampleType::uint8;
    case S::INT8:
      return SampleType::int8;
    case S::UINT12:
    case S::UINT16:
      return SampleType::uint16;
    case S::INT12:
    case S::INT16:
      return SampleType::int16;
    case S::UINT32:
      return SampleType::uint32;
    case S::INT32:
      return SampleType::int32;
    case S::FLOAT32:
      return SampleType::float32;
    case S::FLOAT64:
      return SampleType::float64;
    default:
      return std::nullopt;
  }
}

// Bytes of native pixel data the file holds after the (7FE0,0010) element header whose
// 32-bit length is `declared` (what GDCM read): explicit VR (tag, "OB"/"OW", 2 reserved,
// length) or implicit (tag, length), either byte order. The length must match, so a pattern
// inside other data is not taken for the header; not found: UINT64_MAX ("all there"), so this
// only ever finds truncation, never invents it.
std::uint64_t native_pixel_bytes_present(std::span<const std::uint8_t> bytes,
                                         std::uint32_t declared) {
  static constexpr std::uint8_t kLittle[] = {0xe0, 0x7f, 0x10, 0x00};
  static constexpr std::uint8_t kBig[] = {0x7f, 0xe0, 0x00, 0x10};
  const auto length_at = [&](std::size_t at, bool little) {
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) {
      v |= std::uint32_t(bytes[at + std::size_t(little ? k : 3 - k)]) << (8 * k);
    }
    return v;
  };
  for (std::size_t pos = 132; pos + 12 <= bytes.size(); ++pos) {
    const bool little = std::memcmp(bytes.data() + pos, kLittle, 4) == 0;
    if (!little && std::memcmp(bytes.data() + pos, kBig, 4) != 0) continue;
    const bool explicit_vr =
        bytes[pos + 4] == 'O' && (bytes[pos + 5] == 'B' || bytes[pos + 5] == 'W');
    const std::size_t start = pos + (explicit_vr ? 12 : 8);
    if (length_at(start - 4, little) == declared) return bytes.size() - start;
  }
  return UINT64_MAX;
}

// Reads and decodes one file; `budget` is what may still be decoded (bytes), and shrinks.
Result<Slice> read_slice(std::span<const std::uint8_t> bytes, const LoadLimits& limits,
                         std::uint64_t& budget) {
  if (const std::string problem = check_dicom_structure(bytes); !problem.empty()) {
    const bool short_file = problem.find("past the end") != std::string::npos ||
                            problem.find("cut short") != std::string::npos ||
                            problem.find("before the file ends") != std::string::npos;
    return dicom_error(short_file ? "size_mismatch" : "invalid_value",
                       problem + (short_file ? " (truncated file)" : " (corrupt file)"));
  }
  gdcm::Trace::SetError(false);  // errors come back as values; GDCM's own prints are noise
  gdcm::Trace::SetWarning(false);
  SpanBuffer buffer(bytes);
  std::istream stream(&buffer);
  gdcm::ImageReader reader;
  reader.SetStream(stream);
  if (!reader.Read()) {
    return dicom_error("invalid_value",
                       "file is not a DICOM image GDCM can read (truncated, not DICOM, or "
                       "without pixel data)");
  }
  const gdcm::Image& image = reader.GetImage();
  const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
  Slice slice;
  const gdcm::PixelFormat& format = image.GetPixelFormat();
  if (format.GetSamplesPerPixel() != 1) {
    return dicom_error("unsupported", "image has " + std::to_string(format.GetSamplesPerPixel()) +
                                          " samples per pixel (colour); volumes are scalar");
  }
  const auto type = sample_type(format);
  if (!type || format.GetBitsAllocated() < 8) {
    return dicom_error("unsupported", "pixel format (" + std::to_string(format.GetBitsAllocated()) +
                                          " bits allocated) is not 8, 16 or 32-bit scalar");
  }
  slice.type = *type;
  const unsigned dimensions = image.GetNumberOfDimensions();
  slice.columns = int(std::min<unsigned>(image.GetDimension(0), INT32_MAX));
  slice.rows = int(std::min<unsigned>(image.GetDimension(1), INT32_MAX));
  slice.frames = dimensions > 2 ? int(std::min<unsigned>(image.GetDimension(2), INT32_MAX)) : 1;
  const std::array<std::int64_t, 3> extent{slice.columns, slice.rows, slice.frames};
  const auto count = checked_source_voxel_count(extent, limits, "dims");
  if (!count) return count.error();
  const std::uint64_t needed = *count * sample_bytes(slice.type);
  const unsigned long length = image.GetBufferLength();
  if (length != needed) {
    return dicom_error("size_mismatch", "GDCM reports " + std::to_string(length) +
                                            " bytes of pixels but the image needs " +
                                            std::to_string(needed));
  }
  if (needed > budget) {
    return dicom_error("too_large", "pixels need more than the limit of " +
                                        std::to_string(limits.max_decoded_bytes) + " bytes");
  }
  // Native (not encapsulated) pixel data cut short: GDCM warns and pads it with zeros, so
  // the file's own end is checked against the length the element declares.
  if (ds.FindDataElement(gdcm::Tag(0x7fe0, 0x0010))) {
    const gdcm::DataElement& pixel_data = ds.GetDataElement(gdcm::Tag(0x7fe0, 0x0010));
    if (const gdcm::ByteValue* value = pixel_data.GetByteValue()) {
      const std::uint64_t declared = value->GetLength();
      const std::uint64_t present = native_pixel_bytes_present(bytes, value->GetLength());
      if (declared < needed || present < std::min(declared, needed)) {
        return dicom_error("size_mismatch",
                           "pixel data has " + std::to_string(std::min(declared, present)) +
                               " bytes but " + std::to_string(slice.columns) + "x" +
                               std::to_string(slice.rows) + "x" + std::to_string(slice.frames) +
                               " pixels need " + std::to_string(needed) + " (truncated file?)");
      }
    }
  }
  budget -= needed;
  slice.pixels.resize(std::size_t(needed));
  if (!image.GetBuffer(reinterpret_cast<char*>(slice.pixels.data()))) {
    return dicom_error("invalid_value",
                       "pixel data cannot be decoded (truncated or corrupt, or a codec GDCM "
                       "lacks)");
  }
  slice.slope = image.GetSlope();
  slice.intercept = image.GetIntercept();
  if (!std::isfinite(slice.slope) || !std::isfinite(slice.intercept) || slice.slope == 0.0) {
    return dicom_error("invalid_value", "rescale slope/intercept are not finite (slope " +
                                            std::to_string(slice.slope) + ")");
  }
  for (int a = 0; a < 3; ++a) slice.spacing[a] = image.GetSpacing(unsigned(a));
  gdcm::StringFilter filter;
  filter.SetFile(reader.GetFile());
  // PixelSpacing (row spacing \ column spacing), else ImagerPixelSpacing: GDCM takes
  // neither for some SOP classes (secondary capture), where the file still states them.
  for (const gdcm::Tag& tag : {gdcm::Tag(0x0028, 0x0030), gdcm::Tag(0x0018, 0x1164)}) {
    const auto pair = numbers_of(filter, ds, tag);
    if (pair.size() == 2 && pair[0] > 0.0 && pair[1] > 0.0) {
      slice.spacing[0] = pair[1];
      slice.spacing[1] = pair[0];
      break;
    }
  }
  slice.has_position = ds.FindDataElement(gdcm::Tag(0x0020, 0x0032));
  for (int a = 0; a < 3; ++a) slice.position[a] = image.GetOrigin(unsigned(a));
  for (int a = 0; a < 6; ++a) slice.orientation[a] = image.GetDirectionCosines(unsigned(a));
  slice.slice_thickness = number_of(filter, ds, gdcm::Tag(0x0018, 0x0050));
  slice.spacing_between = number_of(filter, ds, gdcm::Tag(0x0018, 0x0088));
  slice.instance = int(number_of(filter, ds, gdcm::Tag(0x0020, 0x0013)));
  if (ds.FindDataElement(gdcm::Tag(0x0020, 0x000e))) {
    slice.series = filter.ToString(gdcm::Tag(0x0020, 0x000e));
  }
  if (ds.FindDataElement(gdcm::Tag(0x0020, 0x0052))) {
    slice.frame_of_reference = filter.ToString(gdcm::Tag(0x0020, 0x0052));
    while (!slice.frame_of_reference.empty() &&
           (slice.frame_of_reference.back() == ' ' || slice.frame_of_reference.back() == '\0'))
      slice.frame_of_reference.pop_back();
  }
  for (int a = 0; a < 2; ++a) {
    if (!std::isfinite(slice.spacing[a]) || slice.spacing[a] <= 0.0) {
      return dicom_error("out_of_range", "pixel spacing must be finite and greater than 0",
                         "spacing");
    }
  }
  return slice;
}

// The z spacing a lone image declares: SpacingBetweenSlices, else SliceThickness, else 1.
double declared_z_spacing(const Slice& slice) {
  if (slice.spacing_between > 0.0) return slice.spacing_between;
  if (slice.slice_thickness > 0.0) return slice.slice_thickness;
  return 1.0;
}

// Where `first` (the lowest slice along `normal`) places the volume in the patient; nullopt
// for an image without ImagePositionPatient. A volume box-averaged on load has its voxel
// (0, 0, 0) at the centre of the source voxels it averages.
std::optional<protocol::PatientFrame> patient_frame(const Slice& first,
                                                    const std::array<double, 3>& normal,
                                                    const Volume& volume) {
  if (!first.has_position) return std::nullopt;
  protocol::PatientFrame frame;
  const auto& o = first.orientation;
  frame.axes = {{{o[0], o[1], o[2]}, {o[3], o[4], o[5]}, normal}};
  const std::array<int, 3> factor = volume.downsample;
  for (int c = 0; c < 3; ++c) {
    frame.origin[c] = first.position[c];
    for (int a = 0; a < 3; ++a) {
      const double source_spacing = volume.spacing[a] / double(factor[a]);
      frame.origin[c] += 0.5 * double(factor[a] - 1) * source_spacing * frame.axes[a][c];
    }
  }
  frame.frame_of_reference = first.frame_of_reference;
  return frame;
}

std::array<double, 3> normal_of(const std::array<double, 6>& o) {
  return {o[1] * o[5] - o[2] * o[4], o[2] * o[3] - o[0] * o[5], o[0] * o[4] - o[1] * o[3]};
}

// Rows of slices (each `frames` deep) as values, each slice with its own rescale.
Result<Volume> assemble(const std::vector<const Slice*>& slices, const std::array<int, 3>& dims,
                        const std::array<double, 3>& spacing, const LoadLimits& limits) {
  bool rescaled = false;
  for (const Slice* s : slices) rescaled = rescaled || s->slope != 1.0 || s->intercept != 0.0;
  const SampleEncoding plain{slices.front()->type};
  const Dtype dtype = rescaled ? Dtype::float32 : dtype_of(plain);
  const std::size_t size = sample_bytes(plain.type);
  const std::size_t row_bytes = std::size_t(dims[0]) * size;
  const auto read_row = [&](int y, int z, std::span<float> row) -> Status {
    const int frames = slices.front()->frames;
    const Slice& slice = *slices[std::size_t(z / frames)];
    const std::size_t offset =
        (std::size_t(z % frames) * std::size_t(dims[1]) + std::size_t(y)) * row_bytes;
    std::span<const std::uint8_t> bytes(slice.pixels.data() + offset, row_bytes);
    // GDCM hands pixels over in native byte order.
    decode_samples(bytes, slice.type, std::endian::native == std::endian::big, row);
    if (slice.slope != 1.0 || slice.intercept != 0.0) {
      for (float& v : row) v = float(double(v) * slice.slope + slice.intercept);
    }
    return Ok{};
  };
  auto volume = volume_from_rows(dims, spacing, dtype, read_row, limits);
  if (volume) {
    volume->format = "dicom";
    volume->source_dtype = to_string(plain.type);
  }
  return volume;
}

}  // namespace

Result<Volume> load_dicom(std::span<const std::uint8_t> bytes, const LoadLimits& limits) {
  std::uint64_t budget = limits.max_decoded_bytes;
  auto slice = read_slice(bytes, limits, budget);
  if (!slice) return slice.error();
  std::array<double, 3> spacing = slice->spacing;
  // A lone slice's depth is its thickness; GDCM's own z spacing (1 unless the frames say
  // otherwise) is for multi-frame images.
  if (slice->frames == 1) spacing[2] = declared_z_spacing(*slice);
  if (!std::isfinite(spacing[2]) || spacing[2] <= 0.0) spacing[2] = declared_z_spacing(*slice);
  auto volume = assemble({&*slice}, {slice->columns, slice->rows, slice->frames}, spacing, limits);
  if (volume) volume->meta.patient = patient_frame(*slice, normal_of(slice->orientation), *volume);
  return volume;
}

Result<Volume> load_dicom_series(const std::vector<std::vector<std::uint8_t>>& files,
                                 const LoadLimits& limits) {
  if (files.empty()) return dicom_error("invalid_value", "series holds no DICOM files");
  if (files.size() > limits.max_files) {
    return dicom_error("too_large", "series has " + std::to_string(files.size()) +
                                        " files, more than the limit of " +
                                        std::to_string(limits.max_files));
  }
  std::uint64_t budget = limits.max_decoded_bytes;
  std::vector<Slice> slices;
  slices.reserve(files.size());
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (files.size() > 1 && is_dicom_segmentation(files[i]))
      return dicom_error("invalid_value",
                         "file " + std::to_string(i + 1) +
                             " of the series is a DICOM SEG (a segmentation): upload the series "
                             "without it, then the SEG on its own with ?grid=<the series' id>");
    auto slice = read_slice(files[i], limits, budget);
    if (!slice) {
      Error e = slice.error();
      e.message = "file " + std::to_string(i + 1) + " of the series: " + e.message;
      return e;
    }
    slices.push_back(std::move(*slice));
  }
  if (slices.size() == 1) return load_dicom(files.front(), limits);

  const Slice& first = slices.front();
  for (const Slice& s : slices) {
    if (s.series != first.series) {
      return dicom_error("invalid_value",
                         "files belong to more than one series (SeriesInstanceUID " + first.series +
                             " and " + s.series + "); load one series at a time");
    }
    if (s.frames != 1) {
      return dicom_error("unsupported", "a series of multi-frame images is not supported");
    }
    if (s.columns != first.columns || s.rows != first.rows || s.type != first.type) {
      return dicom_error("invalid_value",
                         "slices differ in size or pixel format (" + std::to_string(first.columns) +
                             "x" + std::to_string(first.rows) + " and " +
                             std::to_string(s.columns) + "x" + std::to_string(s.rows) + ")");
    }
    for (int a = 0; a < 6; ++a) {
      if (std::abs(s.orientation[a] - first.orientation[a]) > 1e-4) {
        return dicom_error("invalid_value",
                           "slices have different orientations (ImageOrientationPatient)");
      }
    }
    for (int a = 0; a < 2; ++a) {
      if (std::abs(s.spacing[a] - first.spacing[a]) > 1e-4 * first.spacing[a]) {
        return dicom_error("invalid_value", "slices have different pixel spacings");
      }
    }
  }

  // Distance of each slice along the normal (row direction x column direction).
  const std::array<double, 3> normal = normal_of(first.orientation);
  const bool positioned =
      std::all_of(slices.begin(), slices.end(), [](const Slice& s) { return s.has_position; });
  std::vector<double> distance(slices.size());
  for (std::size_t i = 0; i < slices.size(); ++i) {
    const auto& p = slices[i].position;
    distance[i] = positioned ? p[0] * normal[0] + p[1] * normal[1] + p[2] * normal[2]
                             : double(slices[i].instance);
  }
  std::vector<std::size_t> order(slices.size());
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return distance[a] < distance[b]; });

  double z_spacing = declared_z_spacing(first);
  if (positioned) {
    z_spacing = (distance[order.back()] - distance[order.front()]) / double(slices.size() - 1);
    for (std::size_t i = 1; i < order.size(); ++i) {
      const double step = distance[order[i]] - distance[order[i - 1]];
      if (step < 1e-6 * std::max(1.0, z_spacing)) {
        return dicom_error("invalid_value",
                           "two slices share a position (ImagePositionPatient); is a slice "
                           "duplicated, or are two series mixed?");
      }
      if (std::abs(step - z_spacing) > 0.01 * z_spacing) {
        return dicom_error("unsupported", "slices are unevenly spaced (" + std::to_string(step) +
                                              " mm against a mean of " + std::to_string(z_spacing) +
                                              " mm)");
      }
    }
  }
  std::vector<const Slice*> sorted;
  for (std::size_t i : order) sorted.push_back(&slices[i]);
  const std::array<int, 3> dims{first.columns, first.rows, int(slices.size())};
  auto volume = assemble(sorted, dims, {first.spacing[0], first.spacing[1], z_spacing}, limits);
  // Sorted by instance number (no positions): not placed in the patient.
  if (volume && positioned) volume->meta.patient = patient_frame(*sorted.front(), normal, *volume);
  return volume;
}

}  // namespace penumbra::formats
