// NRRD (http://teem.sourceforge.net/nrrd/format.html): the header's field lines, then raw or
// gzip-compressed samples, attached or in a detached data file beside the header. Everything read
// from the header is checked against LoadLimits before anything is allocated; gzip inflates into a
// buffer of exactly the declared size, so a gzip bomb costs no more memory than an honest file of
// the same sizes.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <utility>
#include <vector>

#include "inflate.h"
#include "penumbra/formats/loaders.h"

namespace penumbra::formats {
namespace {

// A header longer than this is hostile or not NRRD; real ones are well under 4 KiB.
constexpr std::size_t kMaxHeaderBytes = 64 * 1024;

Error nrrd_error(std::string code, std::string field, std::string message) {
  return Error{std::move(code), "NRRD " + std::move(message), std::move(field)};
}

std::string_view trim(std::string_view text) {
  const auto first = text.find_first_not_of(" \t");
  if (first == std::string_view::npos) return {};
  const auto last = text.find_last_not_of(" \t");
  return text.substr(first, last - first + 1);
}

std::string lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return char(c >= 'A' && c <= 'Z' ? c + 32 : c); });
  return out;
}

std::vector<std::string_view> split_whitespace(std::string_view text) {
  std::vector<std::string_view> words;
  std::size_t pos = 0;
  while ((pos = text.find_first_not_of(" \t", pos)) != std::string_view::npos) {
    const auto end = std::min(text.find_first_of(" \t", pos), text.size());
    words.push_back(text.substr(pos, end - pos));
    pos = end;
  }
  return words;
}

template <class T>
bool parse_number(std::string_view text, T& value) {
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  return ec == std::errc{} && ptr == text.data() + text.size();
}

// NRRD type spellings: every name the format lists for each type, between '|'.
std::optional<SampleType> parse_type(const std::string& name) {
  static constexpr std::pair<SampleType, std::string_view> kSpellings[] = {
      {SampleType::int8, "|signed char|int8|int8_t|"},
      {SampleType::uint8, "|uchar|unsigned char|uint8|uint8_t|"},
      {SampleType::int16, "|short|short int|signed short|signed short int|int16|int16_t|"},
      {SampleType::uint16, "|ushort|unsigned short|unsigned short int|uint16|uint16_t|"},
      {SampleType::int32, "|int|signed int|int32|int32_t|"},
      {SampleType::uint32, "|uint|unsigned int|uint32|uint32_t|"},
      {SampleType::int64,
       "|longlong|long long|long long int|signed long long|signed long long int|int64|int64_t|"},
      {SampleType::uint64, "|ulonglong|unsigned long long|unsigned long long int|uint64|uint64_t|"},
      {SampleType::float32, "|float|"},
      {SampleType::float64, "|double|"},
  };
  if (name.empty() || name.find('|') != std::string::npos) return std::nullopt;
  for (const auto& [type, names] : kSpellings) {
    if (names.find("|" + name + "|") != std::string_view::npos) return type;
  }
  return std::nullopt;
}

using Fields = std::map<std::string, std::string, std::less<>>;

// Splits the header into fields (keys lower-cased) and finds where the data starts: after the
// first empty line.
Result<Fields> read_header(std::span<const std::uint8_t> bytes, std::size_t& data_offset) {
  const std::string_view text(reinterpret_cast<const char*>(bytes.data()),
                              std::min(bytes.size(), kMaxHeaderBytes));
  Fields fields;
  std::size_t pos = 0;
  for (int line_number = 1;; ++line_number) {
    if (pos >= text.size() && (fields.count("data file") || fields.count("datafile"))) {
      data_offset = bytes.size();  // a detached header may end with the file
      break;
    }
    if (pos >= text.size()) {
      return nrrd_error("invalid_value", "body",
                        bytes.size() > kMaxHeaderBytes
                            ? "header has no end within its first 65536 bytes (an empty line "
                              "must separate the header from the data)"
                            : "header has no end (an empty line must separate the header "
                              "from the data)");
    }
    // An unterminated last line is still read, so that a detached header (which may run to
    // the end of the body) gets its own error; it can never end the header.
    const auto newline = std::min(text.find('\n', pos), text.size());
    const bool terminated = newline < text.size();
    std::string_view line = text.substr(pos, newline - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = newline + 1;
    if (!terminated && line.empty()) continue;
    if (line_number == 1) {
      if (line.size() != 8 || line.substr(0, 7) != "NRRD000" || line[7] < '1' || line[7] > '5') {
        return nrrd_error(
            "unsupported", "body",
            "magic \"" + std::string(line.substr(0, 16)) + "\" is not NRRD0001..NRRD0005");
      }
      continue;
    }
    if (line.empty()) {
      data_offset = pos;
      break;
    }
    if (line.front() == '#') continue;
    if (line.find(":=") != std::string_view::npos && line.find(": ") > line.find(":=")) {
      continue;  // "key:=value" pairs carry no geometry
    }
    const auto colon = line.find(": ");
    if (colon == std::string_view::npos) {
      return nrrd_error("invalid_value", "body",
                        "header line " + std::to_string(line_number) + " (\"" +
                            std::string(line.substr(0, 60)) + "\") is not \"field: value\"");
    }
    std::string key = lower(trim(line.substr(0, colon)));
    if (!fields.emplace(key, std::string(trim(line.substr(colon + 2)))).second) {
      return nrrd_error("invalid_value", key, "field \"" + key + "\" appears twice");
    }
    if ((key == "data file" || key == "datafile") &&
        lower(trim(line.substr(colon + 2))).rfind("list", 0) == 0) {
      data_offset = pos;  // "data file: LIST": file names follow, one a line, not fields
      break;
    }
  }
  return fields;
}

// "(a,b,c)" or "none" per axis; the spacing of an axis is its direction's length (NaN: none).
Result<std::vector<double>> parse_space_directions(std::string_view text) {
  const auto bad = [&](std::string why) {
    return nrrd_error("invalid_value", "space directions",
                      "space directions \"" + std::string(text) + "\": " + why);
  };
  std::vector<double> lengths;
  std::size_t pos = 0;
  while ((pos = text.find_first_not_of(" \t", pos)) != std::string_view::npos) {
    if (text.substr(pos, 4) == "none") {
      lengths.push_back(std::nan(""));
      pos += 4;
      continue;
    }
    const auto close = text.find(')', pos);
    if (text[pos] != '(' || close == std::string_view::npos) {
      return bad("each axis needs \"(x,y,z)\" or \"none\"");
    }
    std::string_view inner = text.substr(pos + 1, close - pos - 1);
    double sum_squares = 0.0;
    for (;;) {
      const auto comma = inner.find(',');
      double component = 0.0;
      if (!parse_number(trim(inner.substr(0, comma)), component) || !std::isfinite(component)) {
        return bad("a component is not a finite number");
      }
      sum_squares += component * component;
      if (comma == std::string_view::npos) break;
      inner = inner.substr(comma + 1);
    }
    lengths.push_back(std::sqrt(sum_squares));
    pos = close + 1;
  }
  return lengths;
}

// Inflates a gzip or zlib stream (possibly several gzip members) into exactly `expected`
// bytes. Output beyond that is detected with a one-byte probe and rejected, never stored.
Result<std::vector<std::uint8_t>> inflate_exactly(std::span<const std::uint8_t> compressed,
                                                  std::size_t expected, const std::string& shape) {
  bool ended = false;
  auto out = inflate_range(compressed, 0, expected + 1, "NRRD gzip data", &ended);
  if (!out) return out.error();
  if (out->size() > expected) {
    return nrrd_error("size_mismatch", "body",
                      "gzip data decodes to more than the " + std::to_string(expected) +
                          " bytes that sizes " + shape + " need");
  }
  if (out->size() < expected) {
    return nrrd_error("size_mismatch", "body",
                      "gzip data decodes to " + std::to_string(out->size()) + " bytes but sizes " +
                          shape + " need " + std::to_string(expected));
  }
  if (!ended) {
    return nrrd_error("size_mismatch", "body", "gzip data is truncated before its trailer");
  }
  return out;
}

// The detached data file NAME, which must lie inside `data_dir` (no absolute path, no ".."),
// read from `skip` bytes in (-1: the last `needed` bytes, as the format allows for raw data).
// At most `max_bytes` are read; a raw file must hold at least `needed` bytes after the skip.
Result<std::vector<std::uint8_t>> read_data_file(const std::filesystem::path& data_dir,
                                                 const std::string& name, std::int64_t skip,
                                                 std::size_t needed, std::size_t max_bytes,
                                                 bool raw) {
  if (data_dir.empty()) {
    return Error{"unsupported",
                 "detached NRRD headers are not accepted over an upload; send the data inline",
                 "body"};
  }
  const std::filesystem::path relative(name);
  bool escapes = name.empty() || relative.is_absolute() || relative.has_root_name();
  for (const auto& part : relative) escapes = escapes || part == "..";
  if (name.find('%') != std::string::npos || lower(name).rfind("list", 0) == 0) {
    return nrrd_error("unsupported", "data file",
                      "data file \"" + name + "\": multi-file data (LIST, %d) is not supported");
  }
  if (escapes) {
    return nrrd_error("forbidden", "data file",
                      "data file \"" + name + "\" must name a file in the header's own folder");
  }
  const std::filesystem::path path = data_dir / relative;
  std::error_code ec;
  // A symbolic link inside the folder must not lead out of it either.
  const auto real = std::filesystem::weakly_canonical(path, ec);
  const auto base = std::filesystem::weakly_canonical(data_dir, ec);
  const auto inside = real.lexically_relative(base);
  if (ec || inside.empty() || *inside.begin() == "..") {
    return nrrd_error("forbidden", "data file",
                      "data file \"" + name + "\" leads outside the header's own folder");
  }
  const auto file_size = std::filesystem::file_size(path, ec);
  if (ec) {
    return nrrd_error("not_found", "data file",
                      "data file \"" + name + "\" cannot be read: " + ec.message());
  }
  std::uint64_t offset = skip < 0 ? 0 : std::uint64_t(skip);
  if (skip < 0) {
    if (!raw) return nrrd_error("unsupported", "byte skip", "byte skip -1 needs raw encoding");
    offset = file_size >= needed ? file_size - needed : 0;
  }
  const std::uint64_t available = file_size > offset ? file_size - offset : 0;
  if (raw && available < needed) {
    return nrrd_error("size_mismatch", "data file",
                      "data file \"" + name + "\" has " + std::to_string(available) +
                          " bytes after the skip but the sizes need " + std::to_string(needed));
  }
  const std::uint64_t to_read = raw ? needed : available;
  if (to_read > max_bytes) {
    return nrrd_error("too_large", "data file",
                      "data file \"" + name + "\" is larger than the limit of " +
                          std::to_string(max_bytes) + " bytes");
  }
  std::ifstream in(path, std::ios::binary);
  std::vector<std::uint8_t> data(to_read);
  in.seekg(std::streamoff(offset));
  in.read(reinterpret_cast<char*>(data.data()), std::streamsize(to_read));
  if (!in) return nrrd_error("io_error", "data file", "data file \"" + name + "\" is unreadable");
  return data;
}

}  // namespace

Result<Volume> load_nrrd(std::span<const std::uint8_t> bytes, const LoadLimits& limits,
                         const std::filesystem::path& data_dir, VolumeSink* sink) {
  std::size_t data_offset = 0;
  auto header = read_header(bytes, data_offset);
  if (!header) return header.error();
  const Fields& fields = *header;
  const auto field = [&](std::string_view key) -> const std::string* {
    const auto found = fields.find(key);
    return found == fields.end() ? nullptr : &found->second;
  };
  if ((field("data file") || field("datafile")) && data_dir.empty()) {
    return Error{"unsupported",
                 "detached NRRD headers are not accepted over an upload; send the data inline",
                 "body"};
  }
  for (const char* required : {"type", "dimension", "sizes", "encoding"}) {
    if (!field(required)) {
      return nrrd_error("missing_field", required,
                        "header has no \"" + std::string(required) + ":\" field");
    }
  }

  const std::string type_name = lower(*field("type"));
  if (type_name == "block") {
    return nrrd_error("unsupported", "type", "type \"block\" is not a scalar; volumes are scalar");
  }
  const auto type = parse_type(type_name);
  if (!type) {
    return nrrd_error("invalid_value", "type",
                      "type \"" + type_name +
                          "\" is not an NRRD type (uchar, short, ushort, "
                          "int, uint, float, double, ...)");
  }

  int dimension = 0;
  if (!parse_number(*field("dimension"), dimension)) {
    return nrrd_error("invalid_value", "dimension",
                      "dimension \"" + *field("dimension") + "\" is not an integer");
  }
  if (dimension != 3 && dimension != 4) {
    return nrrd_error("unsupported", "dimension",
                      "dimension " + std::to_string(dimension) +
                          " is not a volume: 3 axes are read, or 4 with a leading axis of size 1");
  }
  const std::size_t skip = dimension == 4 ? 1 : 0;  // the leading size-1 axis, if any

  const auto size_words = split_whitespace(*field("sizes"));
  std::vector<std::int64_t> sizes(size_words.size());
  for (std::size_t i = 0; i < sizes.size(); ++i) {
    const auto* end = size_words[i].data() + size_words[i].size();
    const auto [ptr, ec] = std::from_chars(size_words[i].data(), end, sizes[i]);
    if (ec == std::errc::result_out_of_range) {
      return nrrd_error("out_of_range", "sizes",
                        "sizes \"" + *field("sizes") + "\" has a size beyond 64-bit integers");
    }
    if (ec != std::errc{} || ptr != end) {
      return nrrd_error("invalid_value", "sizes",
                        "sizes \"" + *field("sizes") + "\" are not integers");
    }
  }
  if (sizes.size() != std::size_t(dimension)) {
    return nrrd_error("invalid_value", "sizes",
                      "sizes \"" + *field("sizes") + "\" do not give one size per axis of " +
                          std::to_string(dimension));
  }
  if (skip && sizes[0] != 1) {
    return nrrd_error("unsupported", "sizes",
                      "4-D sizes \"" + *field("sizes") +
                          "\" need a leading axis of size 1 "
                          "(vector and multi-channel volumes are not supported)");
  }
  const std::array<std::int64_t, 3> extent{sizes[skip], sizes[skip + 1], sizes[skip + 2]};
  const auto count = checked_source_voxel_count(extent, limits, "sizes");
  if (!count) return count.error();
  const std::array<int, 3> dims{int(extent[0]), int(extent[1]), int(extent[2])};
  const std::string shape = std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" +
                            std::to_string(dims[2]) + " of " + type_name;

  const std::string encoding = lower(*field("encoding"));
  const bool gzip = encoding == "gzip" || encoding == "gz";
  if (!gzip && encoding != "raw") {
    const bool known = encoding == "ascii" || encoding == "text" || encoding == "txt" ||
                       encoding == "hex" || encoding == "bzip2" || encoding == "bz2";
    return nrrd_error(known ? "unsupported" : "invalid_value", "encoding",
                      "encoding \"" + encoding + "\" is not supported; use raw or gzip");
  }

  bool big_endian = false;  // the format requires endian for multi-byte types; little if absent
  if (const auto* endian = field("endian")) {
    if (lower(*endian) != "little" && lower(*endian) != "big") {
      return nrrd_error("invalid_value", "endian",
                        "endian \"" + *endian + "\" is not little or big");
    }
    big_endian = lower(*endian) == "big";
  }
  const std::string* data_file = field("data file") ? field("data file") : field("datafile");
  std::int64_t byte_skip = 0;
  for (const char* skip_field : {"byte skip", "byteskip", "line skip", "lineskip"}) {
    const auto* value = field(skip_field);
    if (!value || trim(*value) == "0") continue;
    const bool bytes_field = skip_field[0] == 'b';
    if (!data_file || !bytes_field || !parse_number(trim(*value), byte_skip) || byte_skip < -1) {
      return nrrd_error("unsupported", skip_field,
                        std::string(skip_field) + " \"" + *value +
                            "\" is not supported (detached data files take a byte skip >= -1)");
    }
  }

  // Spacing: space directions (their lengths) take precedence over spacings; default 1.
  std::array<double, 3> spacing{1.0, 1.0, 1.0};
  std::vector<double> per_axis;
  std::string spacing_field;
  if (const auto* directions = field("space directions")) {
    auto lengths = parse_space_directions(*directions);
    if (!lengths) return lengths.error();
    per_axis = std::move(*lengths);
    spacing_field = "space directions";
  } else if (const auto* spacings = field("spacings")) {
    for (const auto word : split_whitespace(*spacings)) {
      double value = 0.0;
      if (!parse_number(word, value)) {
        return nrrd_error("invalid_value", "spacings",
                          "spacings \"" + *spacings + "\" are not numbers (or nan)");
      }
      per_axis.push_back(value);
    }
    spacing_field = "spacings";
  }
  if (!spacing_field.empty()) {
    if (per_axis.size() != std::size_t(dimension)) {
      return nrrd_error(
          "invalid_value", spacing_field,
          spacing_field + " do not give one entry per axis of " + std::to_string(dimension));
    }
    for (int axis = 0; axis < 3; ++axis) {
      const double s = per_axis[skip + std::size_t(axis)];
      if (!std::isfinite(s) || s <= 0.0) {
        return nrrd_error("out_of_range", spacing_field,
                          spacing_field + " of spatial axis " + std::to_string(axis) +
                              " must be finite and greater than 0");
      }
      spacing[axis] = s;
    }
  }

  // count <= max_voxels and sample_bytes <= 8; compare by division so that nothing can wrap.
  const std::size_t size = sample_bytes(*type);
  if (*count > limits.max_decoded_bytes / size) {
    return nrrd_error("too_large", "sizes",
                      "sizes " + shape + " need more than the limit of " +
                          std::to_string(limits.max_decoded_bytes) + " decoded bytes");
  }
  const std::size_t expected = std::size_t(*count) * size;
  std::vector<std::uint8_t> detached;
  auto data = bytes.subspan(data_offset);
  if (data_file) {
    // Compressed data may be a little larger than its output (stored blocks); 1 MiB of slack.
    auto read = read_data_file(
        data_dir, *data_file, byte_skip, expected,
        std::size_t(std::min<std::uint64_t>(limits.max_decoded_bytes, SIZE_MAX - (1u << 20))) +
            (1u << 20),
        !gzip);
    if (!read) return read.error();
    detached = std::move(*read);
    data = detached;
  }
  const auto finish = [&](std::span<const std::uint8_t> samples) {
    auto volume = volume_from_encoded(samples, {*type, big_endian}, dims, spacing, limits, sink);
    if (volume) volume->format = "nrrd";
    return volume;
  };
  if (!gzip) {
    if (data.size() != expected) {
      return nrrd_error("size_mismatch", "body",
                        "data has " + std::to_string(data.size()) + " bytes but sizes " + shape +
                            " need " + std::to_string(expected));
    }
    return finish(data);
  }
  auto decoded = inflate_exactly(data, expected, shape);
  if (!decoded) return decoded.error();
  return finish(*decoded);
}

}  // namespace penumbra::formats
