// DICOM Segmentation objects (PS3.3 A.51, C.8.20) into label maps. A SEG is one multi-frame
// file: each frame is one plane of one segment (Segment Identification Sequence), placed by
// its Plane Position (ImagePositionPatient) and oriented by its Plane Orientation, found in
// the frame's own functional groups or the shared ones. BINARY segmentations pack one bit per
// pixel, least significant bit first, continuously across frames (a frame need not start on
// a byte); FRACTIONAL ones store 8 bits, and a pixel belongs to its segment where the value is
// at least half of MaximumFractionalValue. GDCM reads the file and decodes its transfer
// syntax; the geometry and the segments are read here.
//
// The label map's voxels hold segment numbers. A voxel two segments claim holds the higher
// number, and the lower one's Segment::hidden_voxels counts it. The grid is either the
// volume named by ?grid= (the CT the SEG was drawn on: every frame must lie on one of its
// slices, in-plane offsets whole pixels, same orientation and pixel spacing), or the SEG's
// own: its frames stacked along their normal from the lowest to the highest, every gap a
// whole number of slice spacings (planes no frame names are 0, as writers leave empty frames
// out).
#include <gdcmImageReader.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmTrace.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "dicom_check.h"
#include "dicom_common.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/mie/optics_data.h"
#include "penumbra/protocol/scene.h"  // kMaxLabelNameLength

namespace penumbra::formats {
namespace {

constexpr const char* kSegmentationStorage = "1.2.840.10008.5.1.4.1.1.66.4";
// How far from a whole voxel a frame's position may be (DS strings carry ~7 digits).
constexpr double kPositionTolerance = 0.02;

Error seg_error(std::string code, std::string message, std::string field = "body") {
  return Error{std::move(code), "DICOM SEG " + std::move(message), std::move(field)};
}

std::string trimmed(std::string text) {
  while (!text.empty() && (text.back() == ' ' || text.back() == '\0')) text.pop_back();
  while (!text.empty() && text.front() == ' ') text.erase(text.begin());
  return text;
}

std::string string_of(const gdcm::StringFilter& filter, const gdcm::DataSet& ds, gdcm::Tag tag) {
  if (!ds.FindDataElement(tag)) return {};
  return trimmed(filter.ToString(ds.GetDataElement(tag)));
}

// The first item's data set of sequence `tag` in `ds`, or nullptr.
const gdcm::DataSet* first_item(const gdcm::DataSet& ds, gdcm::Tag tag) {
  if (!ds.FindDataElement(tag)) return nullptr;
  const gdcm::SmartPointer<gdcm::SequenceOfItems> items = ds.GetDataElement(tag).GetValueAsSQ();
  if (!items || items->GetNumberOfItems() == 0) return nullptr;
  return &items->GetItem(1).GetNestedDataSet();
}

// A functional group macro's item: the frame's own, else the shared one.
const gdcm::DataSet* group(const gdcm::DataSet* frame, const gdcm::DataSet* shared,
                           gdcm::Tag macro) {
  if (frame)
    if (const gdcm::DataSet* item = first_item(*frame, macro)) return item;
  return shared ? first_item(*shared, macro) : nullptr;
}

double dot(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// RecommendedDisplayCIELabValue (PS3.3 C.10.7.1.1: L* 0..100 and a*, b* -128..127 scaled to
// 0..65535) as linear sRGB: CIELab -> XYZ under D65 (CIE 15:2004), then IEC 61966-2-1's
// matrix; clamped to [0, 1].
std::array<double, 3> lab_to_linear_srgb(const std::vector<double>& lab) {
  const double l = lab[0] * 100.0 / 65535.0;
  const double a = lab[1] * 255.0 / 65535.0 - 128.0;
  const double b = lab[2] * 255.0 / 65535.0 - 128.0;
  const auto finv = [](double t) {
    constexpr double d = 6.0 / 29.0;
    return t > d ? t * t * t : 3.0 * d * d * (t - 4.0 / 29.0);
  };
  const double fy = (l + 16.0) / 116.0;
  const std::array<double, 3> xyz{0.95047 * finv(fy + a / 500.0), finv(fy),
                                  1.08883 * finv(fy - b / 200.0)};
  std::array<double, 3> rgb = mie::xyz_to_linear_srgb(xyz);
  for (double& c : rgb) c = std::clamp(c, 0.0, 1.0);
  return rgb;
}

// A name cut to the label table's limit, at a UTF-8 character boundary.
std::string label_name(std::string name) {
  if (name.size() <= protocol::kMaxLabelNameLength) return name;
  std::size_t end = protocol::kMaxLabelNameLength;
  while (end > 0 && (static_cast<unsigned char>(name[end]) & 0xc0) == 0x80) --end;
  name.resize(end);
  return name;
}

struct FramePlane {
  int segment = 0;
  std::array<double, 3> position{};
  std::array<double, 6> orientation{};
  std::array<double, 2> pixel_spacing{};  // between rows, between columns
  double spacing_between = 0.0, thickness = 0.0;
};

std::string frame_text(std::size_t f) { return "frame " + std::to_string(f + 1); }

}  // namespace

bool is_dicom_segmentation(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < 132 ||
      std::string_view(reinterpret_cast<const char*>(bytes.data()) + 128, 4) != "DICM")
    return false;
  if (!check_dicom_structure(bytes).empty()) return false;
  gdcm::Trace::SetError(false);
  gdcm::Trace::SetWarning(false);
  SpanBuffer buffer(bytes);
  std::istream stream(&buffer);
  gdcm::Reader reader;
  reader.SetStream(stream);
  // The file meta group names the SOP class (MediaStorageSOPClassUID); nothing else is read.
  if (!reader.ReadUpToTag(gdcm::Tag(0x0008, 0x0005))) return false;
  gdcm::StringFilter filter;
  filter.SetFile(reader.GetFile());
  const gdcm::FileMetaInformation& meta = reader.GetFile().GetHeader();
  if (!meta.FindDataElement(gdcm::Tag(0x0002, 0x0002))) return false;
  return trimmed(filter.ToString(meta.GetDataElement(gdcm::Tag(0x0002, 0x0002)))) ==
         kSegmentationStorage;
}

Result<Volume> load_dicom_seg(std::span<const std::uint8_t> bytes, const LoadLimits& limits,
                              const SegmentationGrid* grid) {
  if (const std::string problem = check_dicom_structure(bytes); !problem.empty())
    return seg_error("invalid_value", problem + " (truncated or corrupt file)");
  gdcm::Trace::SetError(false);
  gdcm::Trace::SetWarning(false);
  SpanBuffer buffer(bytes);
  std::istream stream(&buffer);
  gdcm::ImageReader reader;
  reader.SetStream(stream);
  if (!reader.Read())
    return seg_error("invalid_value", "file cannot be read (truncated, or without pixel data)");
  const gdcm::Image& image = reader.GetImage();
  const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
  gdcm::StringFilter filter;
  filter.SetFile(reader.GetFile());
  if (string_of(filter, ds, gdcm::Tag(0x0008, 0x0016)) != kSegmentationStorage)
    return seg_error("invalid_value", "file is not a Segmentation (SOPClassUID is not " +
                                          std::string(kSegmentationStorage) + ")");

  // Pixels: BINARY (1 bit) or FRACTIONAL (8 bits).
  const std::string type = string_of(filter, ds, gdcm::Tag(0x0062, 0x0001));
  const unsigned bits = image.GetPixelFormat().GetBitsAllocated();
  if (!((type == "BINARY" && bits == 1) || (type == "FRACTIONAL" && bits == 8)))
    return seg_error("unsupported", "SegmentationType \"" + type + "\" with " +
                                        std::to_string(bits) +
                                        " bits allocated (BINARY has 1, FRACTIONAL 8)");
  int threshold = 1;  // a FRACTIONAL pixel's least value inside its segment
  if (type == "FRACTIONAL") {
    const double max_value = number_of(filter, ds, gdcm::Tag(0x0062, 0x000e));
    if (!(max_value >= 1.0 && max_value <= 255.0))
      return seg_error("invalid_value", "MaximumFractionalValue must be 1 to 255");
    threshold = int(std::ceil(max_value / 2.0));
  }
  const int columns = int(std::min<unsigned>(image.GetDimension(0), INT32_MAX));
  const int rows = int(std::min<unsigned>(image.GetDimension(1), INT32_MAX));
  const int frames = image.GetNumberOfDimensions() > 2
                         ? int(std::min<unsigned>(image.GetDimension(2), INT32_MAX))
                         : 1;
  // Frames are checked by their bytes, not as voxels: a SEG of many segments holds a frame per
  // segment and slice (thousands), far more pixels than the label map they make. Rows and
  // columns are DICOM US (at most 65535), so the product cannot overflow.
  if (columns < 1 || rows < 1 || frames < 1)
    return seg_error("invalid_value", "has no pixels (Rows, Columns or NumberOfFrames is 0)");
  const std::uint64_t pixel_count =
      std::uint64_t(columns) * std::uint64_t(rows) * std::uint64_t(frames);
  const std::uint64_t pixel_bytes = bits == 1 ? (pixel_count + 7) / 8 : pixel_count;
  if (pixel_bytes > limits.max_decoded_bytes)
    return seg_error("too_large", "pixels need more than the limit of " +
                                      std::to_string(limits.max_decoded_bytes) + " bytes");
  // GDCM pads each row of 1-bit pixels to a byte, where DICOM packs them continuously: its
  // buffer is the file's bits only where a row fills whole bytes (or there is one row). Other
  // sizes are read from the native little-endian pixel data itself (where the bits lie as the
  // standard packs them); big-endian or compressed, they are refused.
  std::vector<std::uint8_t> pixels(static_cast<std::size_t>(pixel_bytes));
  const std::string syntax = reader.GetFile().GetHeader().GetDataSetTransferSyntax().GetString();
  const bool little_native = syntax == "1.2.840.10008.1.2" || syntax == "1.2.840.10008.1.2.1";
  if (image.GetBufferLength() == pixel_bytes) {
    if (!image.GetBuffer(reinterpret_cast<char*>(pixels.data())))
      return seg_error("invalid_value", "pixel data cannot be decoded (truncated or corrupt)");
  } else if (bits == 1 && little_native && ds.FindDataElement(gdcm::Tag(0x7fe0, 0x0010)) &&
             ds.GetDataElement(gdcm::Tag(0x7fe0, 0x0010)).GetByteValue()) {
    const gdcm::ByteValue* value = ds.GetDataElement(gdcm::Tag(0x7fe0, 0x0010)).GetByteValue();
    if (value->GetLength() < pixel_bytes)
      return seg_error("size_mismatch", "pixel data has " + std::to_string(value->GetLength()) +
                                            " bytes but " + std::to_string(columns) + "x" +
                                            std::to_string(rows) + "x" + std::to_string(frames) +
                                            " bits need " + std::to_string(pixel_bytes));
    std::copy_n(reinterpret_cast<const std::uint8_t*>(value->GetPointer()), pixels.size(),
                pixels.begin());
  } else {
    return seg_error(bits == 1 ? "unsupported" : "size_mismatch",
                     "pixels of " + std::to_string(columns) + "x" + std::to_string(rows) + "x" +
                         std::to_string(frames) + " need " + std::to_string(pixel_bytes) +
                         " bytes and GDCM decodes " + std::to_string(image.GetBufferLength()) +
                         (bits == 1 ? " (1-bit rows that do not fill whole bytes are read only "
                                      "from uncompressed little-endian files)"
                                    : ""));
  }

  // Segments.
  std::vector<protocol::Segment> segments;
  if (first_item(ds, gdcm::Tag(0x0062, 0x0002))) {
    const auto items = ds.GetDataElement(gdcm::Tag(0x0062, 0x0002)).GetValueAsSQ();
    if (items->GetNumberOfItems() > std::size_t(protocol::kMaxSegments))
      return seg_error("too_large", "has " + std::to_string(items->GetNumberOfItems()) +
                                        " segments, more than the limit of " +
                                        std::to_string(protocol::kMaxSegments));
    for (std::size_t i = 1; i <= items->GetNumberOfItems(); ++i) {
      const gdcm::DataSet& item = items->GetItem(i).GetNestedDataSet();
      const auto number = numbers_of(filter, item, gdcm::Tag(0x0062, 0x0004));
      if (number.size() != 1 || number[0] < 1 || number[0] > protocol::kMaxLabelValue ||
          number[0] != std::floor(number[0]))
        return seg_error("invalid_value", "segment " + std::to_string(i) +
                                              " has no SegmentNumber from 1 to " +
                                              std::to_string(protocol::kMaxLabelValue));
      protocol::Segment segment;
      segment.label = int(number[0]);
      segment.name = label_name(string_of(filter, item, gdcm::Tag(0x0062, 0x0005)));
      const auto lab = numbers_of(filter, item, gdcm::Tag(0x0062, 0x000d));
      if (lab.size() == 3) segment.color = lab_to_linear_srgb(lab);
      segments.push_back(std::move(segment));
    }
  }
  if (segments.empty()) return seg_error("invalid_value", "has no SegmentSequence");
  std::sort(segments.begin(), segments.end(),
            [](const auto& a, const auto& b) { return a.label < b.label; });
  for (std::size_t i = 1; i < segments.size(); ++i)
    if (segments[i].label == segments[i - 1].label)
      return seg_error("invalid_value",
                       "lists segment number " + std::to_string(segments[i].label) + " twice");

  // Each frame's segment and plane.
  const gdcm::DataSet* shared = first_item(ds, gdcm::Tag(0x5200, 0x9229));
  gdcm::SmartPointer<gdcm::SequenceOfItems> per_frame;
  if (ds.FindDataElement(gdcm::Tag(0x5200, 0x9230)))
    per_frame = ds.GetDataElement(gdcm::Tag(0x5200, 0x9230)).GetValueAsSQ();
  // The standard has one item per frame; more are tolerated (files cut down to fewer frames
  // keep them), fewer are not.
  if (!per_frame || per_frame->GetNumberOfItems() < std::size_t(frames))
    return seg_error("invalid_value",
                     "has " + std::to_string(per_frame ? per_frame->GetNumberOfItems() : 0) +
                         " PerFrameFunctionalGroupsSequence items for " + std::to_string(frames) +
                         " frames");
  std::vector<FramePlane> planes(static_cast<std::size_t>(frames));
  for (std::size_t f = 0; f < planes.size(); ++f) {
    const gdcm::DataSet* mine = &per_frame->GetItem(f + 1).GetNestedDataSet();
    FramePlane& plane = planes[f];
    const gdcm::DataSet* id = group(mine, shared, gdcm::Tag(0x0062, 0x000a));
    const auto number =
        id ? numbers_of(filter, *id, gdcm::Tag(0x0062, 0x000b)) : std::vector<double>{};
    if (number.size() != 1)
      return seg_error("invalid_value",
                       frame_text(f) + " names no segment (ReferencedSegmentNumber)");
    plane.segment = int(number[0]);
    if (std::none_of(segments.begin(), segments.end(),
                     [&](const protocol::Segment& s) { return s.label == plane.segment; }))
      return seg_error("invalid_value", frame_text(f) + " names segment " +
                                            std::to_string(plane.segment) +
                                            ", which SegmentSequence does not list");
    const gdcm::DataSet* position = group(mine, shared, gdcm::Tag(0x0020, 0x9113));
    const auto p =
        position ? numbers_of(filter, *position, gdcm::Tag(0x0020, 0x0032)) : std::vector<double>{};
    const gdcm::DataSet* orientation = group(mine, shared, gdcm::Tag(0x0020, 0x9116));
    const auto o = orientation ? numbers_of(filter, *orientation, gdcm::Tag(0x0020, 0x0037))
                               : std::vector<double>{};
    const gdcm::DataSet* measures = group(mine, shared, gdcm::Tag(0x0028, 0x9110));
    const auto s =
        measures ? numbers_of(filter, *measures, gdcm::Tag(0x0028, 0x0030)) : std::vector<double>{};
    if (p.size() != 3 || o.size() != 6 || s.size() != 2 || !(s[0] > 0.0) || !(s[1] > 0.0))
      return seg_error("invalid_value",
                       frame_text(f) +
                           " lacks its plane (ImagePositionPatient, ImageOrientationPatient and "
                           "PixelSpacing in the per-frame or shared functional groups)");
    std::copy(p.begin(), p.end(), plane.position.begin());
    std::copy(o.begin(), o.end(), plane.orientation.begin());
    plane.pixel_spacing = {s[0], s[1]};
    plane.spacing_between = number_of(filter, *measures, gdcm::Tag(0x0018, 0x0088));
    plane.thickness = number_of(filter, *measures, gdcm::Tag(0x0018, 0x0050));
    for (int a = 0; a < 6; ++a)
      if (std::abs(plane.orientation[a] - planes[0].orientation[a]) > 1e-4)
        return seg_error("unsupported", frame_text(f) + " is oriented unlike frame 1");
    for (int a = 0; a < 2; ++a)
      if (std::abs(plane.pixel_spacing[a] - planes[0].pixel_spacing[a]) >
          1e-4 * planes[0].pixel_spacing[a])
        return seg_error("unsupported", frame_text(f) + " has another pixel spacing than frame 1");
  }

  const auto& o = planes[0].orientation;
  const std::array<double, 3> row_dir{o[0], o[1], o[2]}, column_dir{o[3], o[4], o[5]};
  const std::array<double, 3> normal{o[1] * o[5] - o[2] * o[4], o[2] * o[3] - o[0] * o[5],
                                     o[0] * o[4] - o[1] * o[3]};
  const std::array<double, 2> in_plane{planes[0].pixel_spacing[1], planes[0].pixel_spacing[0]};
  const std::string frame_of_reference = string_of(filter, ds, gdcm::Tag(0x0020, 0x0052));

  // The grid: its dims, spacing and patient frame, and where each frame's first pixel lies.
  Volume volume;
  protocol::PatientFrame frame;
  std::vector<std::array<int, 3>> corner(planes.size());
  const auto whole = [](double v, int& out) {
    const double r = std::round(v);
    if (std::abs(v - r) > kPositionTolerance || std::abs(r) > 1e9) return false;
    out = int(r);
    return true;
  };
  if (grid) {
    frame = grid->patient;
    volume.dims = grid->dims;
    volume.spacing = grid->spacing;
    if (!frame_of_reference.empty() && !frame.frame_of_reference.empty() &&
        frame_of_reference != frame.frame_of_reference)
      return seg_error("invalid_value",
                       "FrameOfReferenceUID " + frame_of_reference + " is not the grid volume's (" +
                           frame.frame_of_reference + "): it was drawn on another scan",
                       "grid");
    for (int c = 0; c < 3; ++c)
      if (std::abs(row_dir[c] - frame.axes[0][c]) > 1e-4 ||
          std::abs(column_dir[c] - frame.axes[1][c]) > 1e-4)
        return seg_error("invalid_value",
                         "frames are oriented unlike the grid volume's slices "
                         "(ImageOrientationPatient differs); it must be drawn on that volume",
                         "grid");
    for (int a = 0; a < 2; ++a)
      if (std::abs(in_plane[a] - volume.spacing[a]) > 1e-4 * volume.spacing[a])
        return seg_error("invalid_value",
                         "pixel spacing " + std::to_string(in_plane[a]) + " mm differs from the " +
                             "grid volume's " + std::to_string(volume.spacing[a]) + " mm",
                         "grid");
    for (std::size_t f = 0; f < planes.size(); ++f) {
      std::array<double, 3> d{};
      for (int c = 0; c < 3; ++c) d[c] = planes[f].position[c] - frame.origin[c];
      std::array<int, 3>& at = corner[f];
      for (int a = 0; a < 3; ++a) {
        const double voxels = dot(d, frame.axes[a]) / volume.spacing[a];
        if (!whole(voxels, at[a]))
          return seg_error("invalid_value",
                           frame_text(f) + " lies " + std::to_string(voxels) +
                               " voxels along axis " + std::string(1, char('x' + a)) +
                               " of the grid volume, not on one of its voxels",
                           "grid");
      }
      if (at[0] < 0 || at[1] < 0 || at[2] < 0 || at[0] + columns > volume.dims[0] ||
          at[1] + rows > volume.dims[1] || at[2] >= volume.dims[2])
        return seg_error("invalid_value",
                         frame_text(f) + " (" + std::to_string(columns) + "x" +
                             std::to_string(rows) + " at voxel " + std::to_string(at[0]) + ", " +
                             std::to_string(at[1]) + ", " + std::to_string(at[2]) +
                             ") lies outside the grid volume's voxels",
                         "grid");
    }
  } else {
    // Stacked along the normal: every frame at the same in-plane position.
    double lowest = dot(planes[0].position, normal);
    std::vector<double> depth(planes.size());
    for (std::size_t f = 0; f < planes.size(); ++f) {
      depth[f] = dot(planes[f].position, normal);
      lowest = std::min(lowest, depth[f]);
      std::array<double, 3> d{};
      for (int c = 0; c < 3; ++c) d[c] = planes[f].position[c] - planes[0].position[c];
      if (std::abs(dot(d, row_dir)) > kPositionTolerance * in_plane[0] ||
          std::abs(dot(d, column_dir)) > kPositionTolerance * in_plane[1])
        return seg_error("unsupported",
                         frame_text(f) +
                             " is shifted in its plane against frame 1; place the SEG into the "
                             "grid of the volume it was drawn on (grid=<volume id>)");
    }
    std::vector<double> sorted = depth;
    std::sort(sorted.begin(), sorted.end());
    double dz = planes[0].spacing_between;
    if (!(dz > 0.0)) {
      dz = 0.0;
      for (std::size_t i = 1; i < sorted.size(); ++i) {
        const double gap = sorted[i] - sorted[i - 1];
        if (gap > 1e-3 * in_plane[0] && (dz == 0.0 || gap < dz)) dz = gap;
      }
      if (dz == 0.0) dz = planes[0].thickness > 0.0 ? planes[0].thickness : 1.0;
    }
    int top = 0;
    for (std::size_t f = 0; f < planes.size(); ++f) {
      corner[f] = {0, 0, 0};
      if (!whole((depth[f] - lowest) / dz, corner[f][2]))
        return seg_error("unsupported",
                         frame_text(f) + " lies between slices " + std::to_string(dz) +
                             " mm apart; place the SEG into the grid of the volume it was drawn "
                             "on (grid=<volume id>)");
      top = std::max(top, corner[f][2]);
    }
    volume.dims = {columns, rows, top + 1};
    volume.spacing = {in_plane[0], in_plane[1], dz};
    frame.axes = {row_dir, column_dir, normal};
    for (int c = 0; c < 3; ++c)
      frame.origin[c] = planes[0].position[c] + (lowest - depth[0]) * normal[c];
    frame.frame_of_reference = frame_of_reference;
  }
  LoadLimits no_downsampling = limits;
  no_downsampling.downsample = false;  // a label map is never averaged
  const auto voxels = checked_voxel_count({volume.dims[0], volume.dims[1], volume.dims[2]},
                                          no_downsampling, "dims");
  if (!voxels) return voxels.error();

  // The label map: each frame's pixels set to its segment's number, the higher winning.
  std::vector<std::uint16_t> labels(static_cast<std::size_t>(*voxels), 0);
  std::map<int, std::uint64_t> hidden;
  const std::size_t plane_pixels = std::size_t(columns) * std::size_t(rows);
  for (std::size_t f = 0; f < planes.size(); ++f) {
    const auto label = std::uint16_t(planes[f].segment);
    const auto [x0, y0, z] = corner[f];
    for (int y = 0; y < rows; ++y) {
      const std::size_t row_start =
          std::size_t(x0) +
          std::size_t(volume.dims[0]) *
              (std::size_t(y0 + y) + std::size_t(volume.dims[1]) * std::size_t(z));
      for (int x = 0; x < columns; ++x) {
        const std::size_t pixel =
            f * plane_pixels + std::size_t(y) * std::size_t(columns) + std::size_t(x);
        const bool inside =
            bits == 1 ? (pixels[pixel >> 3] >> (pixel & 7)) & 1 : pixels[pixel] >= threshold;
        if (!inside) continue;
        std::uint16_t& voxel = labels[row_start + std::size_t(x)];
        if (voxel != 0 && voxel != label) ++hidden[std::min(voxel, label)];
        voxel = std::max(voxel, label);
      }
    }
  }
  for (protocol::Segment& segment : segments) segment.hidden_voxels = hidden[segment.label];

  volume.dtype = segments.back().label <= 255 ? Dtype::uint8 : Dtype::uint16;
  volume.values.assign(labels.begin(), labels.end());
  update_range(volume);
  volume.id = content_hash(volume);
  volume.format = "dicom-seg";
  volume.source_dtype = bits == 1 ? "bit" : "uint8";
  volume.meta.patient = frame;
  volume.meta.segments = std::move(segments);
  return volume;
}

}  // namespace penumbra::formats
