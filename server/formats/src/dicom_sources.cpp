// Where a DICOM series comes from: a zip (libzip, read from memory) or a folder. Both stop
// at LoadLimits::max_files entries and max_decoded_bytes in all before reading further, and a
// zip entry that inflates beyond the size its directory declares is refused (zip bombs).
#include <zip.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <memory>

#include "penumbra/formats/loaders.h"

namespace penumbra::formats {
namespace {

Error series_error(std::string code, std::string message, std::string field = "body") {
  return Error{std::move(code), "DICOM series " + std::move(message), std::move(field)};
}

// Part 10 files start with a 128-byte preamble and "DICM".
bool has_preamble(std::span<const std::uint8_t> bytes) {
  return bytes.size() >= 132 && std::memcmp(bytes.data() + 128, "DICM", 4) == 0;
}

bool is_dicomdir(std::string_view name) {
  const auto slash = name.find_last_of('/');
  const auto base = slash == std::string_view::npos ? name : name.substr(slash + 1);
  return base == "DICOMDIR";
}

}  // namespace

Result<Volume> load_dicom_zip(std::span<const std::uint8_t> bytes, const LoadLimits& limits) {
  zip_error_t error;
  zip_error_init(&error);
  zip_source_t* source = zip_source_buffer_create(bytes.data(), bytes.size(), 0, &error);
  if (!source)
    return series_error("internal", "zip source: " + std::string(zip_error_strerror(&error)));
  zip_t* archive = zip_open_from_source(source, ZIP_RDONLY, &error);
  if (!archive) {
    zip_source_free(source);
    const std::string why = zip_error_strerror(&error);
    zip_error_fini(&error);
    return series_error("invalid_value", "zip cannot be opened: " + why);
  }
  zip_error_fini(&error);
  const std::unique_ptr<zip_t, decltype(&zip_discard)> closer(archive, &zip_discard);

  const zip_int64_t entries = zip_get_num_entries(archive, 0);
  std::vector<std::vector<std::uint8_t>> files;
  std::uint64_t total = 0;
  for (zip_int64_t i = 0; i < entries; ++i) {
    zip_stat_t stat;
    zip_stat_init(&stat);
    if (zip_stat_index(archive, zip_uint64_t(i), 0, &stat) != 0 || !(stat.valid & ZIP_STAT_SIZE) ||
        !(stat.valid & ZIP_STAT_NAME)) {
      return series_error("invalid_value", "zip entry " + std::to_string(i) + " is unreadable");
    }
    const std::string_view name(stat.name);
    if (name.empty() || name.back() == '/' || is_dicomdir(name) || stat.size < 132) continue;
    if (files.size() >= limits.max_files) {
      return series_error("too_large", "zip holds more than the limit of " +
                                           std::to_string(limits.max_files) + " files");
    }
    if (stat.size > limits.max_decoded_bytes - total) {
      return series_error("too_large", "zip entries add up to more than the limit of " +
                                           std::to_string(limits.max_decoded_bytes) + " bytes");
    }
    zip_file_t* file = zip_fopen_index(archive, zip_uint64_t(i), 0);
    if (!file) {
      return series_error("invalid_value", "zip entry \"" + std::string(name) +
                                               "\" cannot be opened: " + zip_strerror(archive));
    }
    const std::unique_ptr<zip_file_t, decltype(&zip_fclose)> file_closer(file, &zip_fclose);
    std::vector<std::uint8_t> data(std::size_t(stat.size));
    const zip_int64_t read = zip_fread(file, data.data(), data.size());
    std::uint8_t probe = 0;
    if (read != zip_int64_t(data.size()) || zip_fread(file, &probe, 1) != 0) {
      return series_error("size_mismatch", "zip entry \"" + std::string(name) +
                                               "\" does not hold the " + std::to_string(stat.size) +
                                               " bytes its directory declares");
    }
    total += stat.size;
    if (has_preamble(data)) files.push_back(std::move(data));
  }
  if (files.empty()) {
    return series_error("invalid_value", "zip holds no DICOM files (none with the DICM preamble)");
  }
  return load_dicom_series(files, limits);
}

Result<Volume> load_dicom_folder(const std::filesystem::path& folder, const LoadLimits& limits) {
  std::error_code ec;
  std::filesystem::directory_iterator it(folder, ec);
  if (ec) return series_error("not_found", "folder cannot be read: " + ec.message(), "path");
  std::vector<std::pair<std::filesystem::path, std::uint64_t>> paths;
  std::uint64_t total = 0;
  for (const auto& entry : it) {
    if (!entry.is_regular_file(ec) || entry.path().filename() == "DICOMDIR") continue;
    if (paths.size() >= limits.max_files) {
      return series_error(
          "too_large",
          "folder holds more than the limit of " + std::to_string(limits.max_files) + " files",
          "path");
    }
    const auto size = entry.file_size(ec);
    if (ec || size < 132) continue;
    if (size > limits.max_decoded_bytes - total) {
      return series_error("too_large",
                          "files add up to more than the limit of " +
                              std::to_string(limits.max_decoded_bytes) + " bytes",
                          "path");
    }
    total += size;
    paths.emplace_back(entry.path(), size);
  }
  std::sort(paths.begin(), paths.end());  // a stable order for equal positions' messages
  std::vector<std::vector<std::uint8_t>> files;
  for (const auto& [path, size] : paths) {
    // Exactly the size seen above: a file that grew since cannot exceed the budget.
    std::ifstream in(path, std::ios::binary);
    std::vector<std::uint8_t> data(static_cast<std::size_t>(size));
    in.read(reinterpret_cast<char*>(data.data()), std::streamsize(size));
    data.resize(std::size_t(in.gcount()));
    if (has_preamble(data)) files.push_back(std::move(data));
  }
  if (files.empty()) {
    return series_error("invalid_value",
                        "folder " + folder.string() +
                            " holds no DICOM files (none with the DICM "
                            "preamble)",
                        "path");
  }
  return load_dicom_series(files, limits);
}

}  // namespace penumbra::formats
