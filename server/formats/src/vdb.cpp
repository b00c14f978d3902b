// OpenVDB grids through OpenImageIO's openvdb reader (the library OIIO links, Debian's
// libopenvdb), so the project needs no OpenVDB headers of its own. OIIO presents a grid as a
// volume image: the display window is the active voxel bounding box, the data window the
// leaf-aligned box around it, and "openvdb:indextoworld" the transform (row vectors, the
// translation in the last row). Sizes are checked against LoadLimits before reading pixels.
#include <OpenImageIO/imageio.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <fstream>

#include "penumbra/formats/loaders.h"

namespace penumbra::formats {
namespace {

Error vdb_error(std::string code, std::string message, std::string field = "body") {
  return Error{std::move(code), "OpenVDB " + std::move(message), std::move(field)};
}

// A private temporary file removed on scope exit (OpenVDB reads only from files).
struct TemporaryFile {
  std::string path;
  ~TemporaryFile() {
    if (!path.empty()) std::remove(path.c_str());
  }
};

Result<Volume> read_grid(OIIO::ImageInput& input, const LoadLimits& limits) {
  // The first scalar grid; vector grids (3 channels) are skipped.
  int subimage = 0;
  while (input.spec().nchannels != 1) {
    if (!input.seek_subimage(++subimage, 0)) {
      return vdb_error("unsupported", "file holds no scalar grid (only vector grids)");
    }
  }
  const OIIO::ImageSpec& spec = input.spec();
  const std::array<std::int64_t, 3> data_extent{spec.width, spec.height, spec.depth};
  const std::array<std::int64_t, 3> active{spec.full_width, spec.full_height, spec.full_depth};
  if (auto count = checked_source_voxel_count(active, limits, "dims"); !count) {
    return count.error();
  }
  // The data window is at most one leaf (8 voxels) wider per side than the active box, so it
  // is checked against the same limits and the decoded-bytes budget.
  const auto data_count = checked_source_voxel_count(data_extent, limits, "dims");
  if (!data_count) return data_count.error();
  if (*data_count > limits.max_decoded_bytes / sizeof(float)) {
    return vdb_error("too_large",
                     "grid's leaves need more than the limit of " +
                         std::to_string(limits.max_decoded_bytes) + " bytes",
                     "dims");
  }

  std::array<double, 3> spacing{1.0, 1.0, 1.0};
  // A 4x4 matrix of doubles (OIIO 2.4) or floats; the spacing of an index axis is the
  // length of its row's linear part.
  if (const OIIO::ParamValue* m = spec.find_attribute("openvdb:indextoworld");
      m && m->type().basevalues() == 16 &&
      (m->type().basetype == OIIO::TypeDesc::DOUBLE ||
       m->type().basetype == OIIO::TypeDesc::FLOAT)) {
    const bool is_double = m->type().basetype == OIIO::TypeDesc::DOUBLE;
    const auto element = [&](int i) {
      return is_double ? static_cast<const double*>(m->data())[i]
                       : double(static_cast<const float*>(m->data())[i]);
    };
    for (int row = 0; row < 3; ++row) {
      double sum = 0.0;
      for (int col = 0; col < 3; ++col) sum += element(row * 4 + col) * element(row * 4 + col);
      spacing[row] = std::sqrt(sum);
    }
  }
  for (double s : spacing) {
    if (!std::isfinite(s) || s <= 0.0) {
      return vdb_error("out_of_range", "voxel size must be finite and greater than 0", "spacing");
    }
  }

  std::vector<float> leaves(static_cast<std::size_t>(*data_count));
  if (!input.read_image(subimage, 0, 0, 1, OIIO::TypeDesc::FLOAT, leaves.data())) {
    return vdb_error("invalid_value", "grid cannot be read: " + input.geterror());
  }
  const std::array<int, 3> origin{spec.full_x - spec.x, spec.full_y - spec.y, spec.full_z - spec.z};
  const std::array<int, 3> dims{spec.full_width, spec.full_height, spec.full_depth};
  const auto read_row = [&](int y, int z, std::span<float> row) -> Status {
    // Outside the data window is the background, which OIIO reports as 0.
    const int sy = y + origin[1], sz = z + origin[2];
    for (int x = 0; x < dims[0]; ++x) {
      const int sx = x + origin[0];
      const bool inside =
          sx >= 0 && sy >= 0 && sz >= 0 && sx < spec.width && sy < spec.height && sz < spec.depth;
      row[std::size_t(x)] =
          inside ? leaves[std::size_t(sx) +
                          std::size_t(spec.width) *
                              (std::size_t(sy) + std::size_t(spec.height) * std::size_t(sz))]
                 : 0.0f;
    }
    return Ok{};
  };
  auto volume = volume_from_rows(dims, spacing, Dtype::float32, read_row, limits);
  if (volume) {
    volume->format = "vdb";
    volume->source_dtype = spec.format.basetype == OIIO::TypeDesc::HALF     ? "float16"
                           : spec.format.basetype == OIIO::TypeDesc::DOUBLE ? "float64"
                                                                            : "float32";
  }
  return volume;
}

}  // namespace

Result<Volume> load_vdb_file(const std::filesystem::path& path, const LoadLimits& limits) {
  try {
    auto input = OIIO::ImageInput::open(path.string());
    if (!input) {
      return vdb_error("invalid_value", "file cannot be opened: " + OIIO::geterror() +
                                            " (truncated, or not a VDB file OpenVDB can read)");
    }
    if (input->format_name() != std::string_view("openvdb")) {
      return vdb_error("invalid_value",
                       "file is read as " + std::string(input->format_name()) + ", not OpenVDB");
    }
    return read_grid(*input, limits);
  } catch (const std::exception& e) {
    // OpenVDB reports corrupt files with exceptions; OIIO does not always catch them.
    return vdb_error("invalid_value", std::string("file is corrupt: ") + e.what());
  }
}

Result<Volume> load_vdb(std::span<const std::uint8_t> bytes, const LoadLimits& limits) {
  const char* dir = std::getenv("TMPDIR");
  TemporaryFile file{std::string(dir && *dir ? dir : "/tmp") + "/penumbra-XXXXXX.vdb"};
  std::vector<char> name(file.path.begin(), file.path.end());
  name.push_back('\0');
  const int fd = mkstemps(name.data(), 4);  // keep ".vdb": OIIO picks its reader by name first
  if (fd < 0) {
    file.path.clear();
    return vdb_error("io_error", "cannot create a temporary file for the upload", "");
  }
  file.path = name.data();
  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n <= 0) break;
    written += std::size_t(n);
  }
  ::close(fd);
  if (written != bytes.size()) {
    return vdb_error("io_error", "cannot write the temporary file for the upload", "");
  }
  return load_vdb_file(file.path, limits);
}

}  // namespace penumbra::formats
