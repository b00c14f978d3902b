// Text fields into encoded frames (text_fields.h), by the containers' own specifications:
// PNG 1.2 section 4.2.3 (tEXt, iTXt), the OpenEXR file layout (header attributes, then the
// offset table of a single-part scanline file), JPEG's COM segment (ITU T.81 B.2.4.5).
#include "text_fields.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <optional>

namespace penumbra::image::text_fields {
namespace {

Error bad(std::string_view container, const std::string& detail) {
  return Error{"encode_failed",
               "could not add text fields to the " + std::string(container) + ": " + detail, ""};
}

bool has_nul(std::string_view s) { return s.find('\0') != std::string_view::npos; }

// ---- PNG ------------------------------------------------------------------------------------

std::uint32_t be32(const std::uint8_t* p) {
  return std::uint32_t(p[0]) << 24 | std::uint32_t(p[1]) << 16 | std::uint32_t(p[2]) << 8 | p[3];
}

void put_be32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int shift : {24, 16, 8, 0}) out.push_back(std::uint8_t(v >> shift));
}

// A chunk: length, type, data, CRC-32 of type and data.
void put_chunk(std::vector<std::uint8_t>& out, const char (&type)[5],
               const std::vector<std::uint8_t>& data) {
  put_be32(out, std::uint32_t(data.size()));
  const std::size_t type_at = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, out.data() + type_at, uInt(4 + data.size()));
  put_be32(out, std::uint32_t(crc));
}

bool png_keyword(std::string_view name) {
  return !name.empty() && name.size() <= 79 && name.front() != ' ' && name.back() != ' ' &&
         std::all_of(name.begin(), name.end(), [](char c) { return c >= 0x20 && c <= 0x7e; });
}

bool ascii(std::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return (unsigned char)c < 0x80; });
}

// ---- EXR ------------------------------------------------------------------------------------

constexpr std::uint32_t kExrTiled = 0x200, kExrLongNames = 0x400, kExrDeep = 0x800,
                        kExrMultipart = 0x1000;

std::int32_t le32(const std::uint8_t* p) {
  return std::int32_t(std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 |
                      std::uint32_t(p[3]) << 24);
}

void put_le32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int shift : {0, 8, 16, 24}) out.push_back(std::uint8_t(v >> shift));
}

std::uint64_t le64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = v << 8 | p[i];
  return v;
}

void put_le64(std::vector<std::uint8_t>& out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(std::uint8_t(v >> (8 * i)));
}

// Scanlines per chunk of each compression (OpenEXR's Compression enum, in order).
std::optional<int> lines_per_chunk(int compression) {
  constexpr std::array<int, 10> kLines = {1, 1, 1, 16, 32, 16, 32, 32, 32, 256};
  if (compression < 0 || compression >= int(kLines.size())) return std::nullopt;
  return kLines[compression];
}

}  // namespace

Status add_to_png(std::vector<std::uint8_t>& png, const Fields& fields) {
  constexpr std::array<std::uint8_t, 8> kSignature = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (png.size() < kSignature.size() ||
      !std::equal(kSignature.begin(), kSignature.end(), png.begin()))
    return bad("PNG", "no PNG signature");
  // The first IDAT: text chunks before it are read with the image's header by every reader.
  std::size_t at = kSignature.size();
  while (true) {
    if (at + 12 > png.size()) return bad("PNG", "no IDAT chunk");
    const std::uint32_t length = be32(png.data() + at);
    if (length > png.size() - at - 12) return bad("PNG", "a chunk runs past the end");
    if (std::memcmp(png.data() + at + 4, "IDAT", 4) == 0) break;
    at += 12 + std::size_t(length);
  }
  std::vector<std::uint8_t> chunks;
  for (const auto& [name, value] : fields) {
    if (!png_keyword(name)) return bad("PNG", "the name \"" + name + "\" is not a PNG keyword");
    if (has_nul(value)) return bad("PNG", "the value of " + name + " holds a NUL");
    std::vector<std::uint8_t> data(name.begin(), name.end());
    data.push_back(0);
    if (ascii(value)) {
      data.insert(data.end(), value.begin(), value.end());
      put_chunk(chunks, "tEXt", data);
    } else {
      // Uncompressed, no language tag, no translated keyword; the text is UTF-8.
      data.insert(data.end(), {0, 0, 0, 0});
      data.insert(data.end(), value.begin(), value.end());
      put_chunk(chunks, "iTXt", data);
    }
  }
  png.insert(png.begin() + std::ptrdiff_t(at), chunks.begin(), chunks.end());
  return Ok{};
}

Status add_to_exr(std::vector<std::uint8_t>& exr, const Fields& fields) {
  if (exr.size() < 8 || le32(exr.data()) != 20000630) return bad("EXR", "no EXR magic number");
  std::uint32_t version = std::uint32_t(le32(exr.data() + 4));
  if ((version & 0xff) != 2 || (version & (kExrTiled | kExrDeep | kExrMultipart)) != 0)
    return bad("EXR", "not a single-part scanline file of version 2");
  const std::size_t name_limit = (version & kExrLongNames) ? 255 : 31;

  // The header's attributes, kept but for capDate; the compression and data window.
  std::vector<std::uint8_t> kept;
  int compression = -1;
  std::optional<std::array<std::int32_t, 4>> window;  // xMin, yMin, xMax, yMax
  std::size_t at = 8;
  const auto nul_after = [&](std::size_t from) -> std::optional<std::size_t> {  // names < 256
    for (std::size_t i = from; i < std::min(exr.size(), from + 256); ++i)
      if (exr[i] == 0) return i;
    return std::nullopt;
  };
  while (true) {
    if (at >= exr.size()) return bad("EXR", "the header has no end");
    if (exr[at] == 0) break;
    const auto name_end = nul_after(at);
    const auto type_end = name_end ? nul_after(*name_end + 1) : std::nullopt;
    if (!type_end || *type_end + 5 > exr.size()) return bad("EXR", "a header attribute is cut off");
    const std::int32_t size = le32(exr.data() + *type_end + 1);
    const std::size_t value_at = *type_end + 5;
    if (size < 0 || std::size_t(size) > exr.size() - value_at)
      return bad("EXR", "a header attribute runs past the end");
    const std::string name(exr.begin() + std::ptrdiff_t(at),
                           exr.begin() + std::ptrdiff_t(*name_end));
    const std::string type(exr.begin() + std::ptrdiff_t(*name_end + 1),
                           exr.begin() + std::ptrdiff_t(*type_end));
    if (name == "compression" && type == "compression" && size == 1) compression = exr[value_at];
    if (name == "dataWindow" && type == "box2i" && size == 16) {
      window = std::array<std::int32_t, 4>{};
      for (int i = 0; i < 4; ++i) (*window)[i] = le32(exr.data() + value_at + 4 * i);
    }
    const std::size_t next = value_at + std::size_t(size);
    if (name != "capDate")
      kept.insert(kept.end(), exr.begin() + std::ptrdiff_t(at), exr.begin() + std::ptrdiff_t(next));
    at = next;
  }
  const std::size_t header_end = at + 1;  // past the header's terminating NUL
  const auto lines = lines_per_chunk(compression);
  if (!lines || !window || (*window)[3] < (*window)[1])
    return bad("EXR", "the header has no compression or data window");
  const std::size_t height = std::size_t(std::int64_t((*window)[3]) - (*window)[1] + 1);
  const std::size_t chunks = (height + std::size_t(*lines) - 1) / std::size_t(*lines);
  if (chunks > (exr.size() - header_end) / 8) return bad("EXR", "the offset table is cut off");
  const std::size_t table_end = header_end + 8 * chunks;

  for (const auto& [name, value] : fields) {
    if (name.empty() || has_nul(name))
      return bad("EXR", "an attribute name is empty or holds a NUL");
    if (name.size() > 255) return bad("EXR", "the name " + name + " is longer than 255 bytes");
    if (name.size() > name_limit) version |= kExrLongNames;
    if (value.size() > std::size_t(INT32_MAX))
      return bad("EXR", "the value of " + name + " is too long");
    kept.insert(kept.end(), name.begin(), name.end());
    kept.push_back(0);
    for (char c : std::string_view("string")) kept.push_back(std::uint8_t(c));
    kept.push_back(0);
    put_le32(kept, std::uint32_t(value.size()));
    kept.insert(kept.end(), value.begin(), value.end());
  }

  std::vector<std::uint8_t> out(exr.begin(), exr.begin() + 4);
  out.reserve(exr.size() + kept.size());
  put_le32(out, version);
  out.insert(out.end(), kept.begin(), kept.end());
  out.push_back(0);
  // Each chunk's offset is from the file's start: it moves by what the header grew.
  const std::int64_t moved = std::int64_t(out.size()) - std::int64_t(header_end);
  for (std::size_t c = 0; c < chunks; ++c) {
    const std::uint64_t offset = le64(exr.data() + header_end + 8 * c);
    if (offset < table_end || offset >= exr.size())
      return bad("EXR", "chunk " + std::to_string(c) + "'s offset is outside the file");
    put_le64(out, std::uint64_t(std::int64_t(offset) + moved));
  }
  out.insert(out.end(), exr.begin() + std::ptrdiff_t(table_end), exr.end());
  exr = std::move(out);
  return Ok{};
}

Status add_to_jpeg(std::vector<std::uint8_t>& jpeg, std::string_view text) {
  if (jpeg.size() < 4 || jpeg[0] != 0xff || jpeg[1] != 0xd8) return bad("JPEG", "no SOI marker");
  if (text.size() > kMaxJpegComment)
    return bad("JPEG", "the comment is " + std::to_string(text.size()) + " bytes, more than " +
                           std::to_string(kMaxJpegComment));
  std::size_t at = 2;
  // After the JFIF APP0 segment, which must come first.
  if (jpeg[2] == 0xff && jpeg[3] == 0xe0) {
    if (jpeg.size() < 6) return bad("JPEG", "the APP0 segment is cut off");
    const std::size_t length = std::size_t(jpeg[4]) << 8 | jpeg[5];
    if (length < 2 || 2 + length > jpeg.size() - 2)
      return bad("JPEG", "the APP0 segment is cut off");
    at += 2 + length;
  }
  std::vector<std::uint8_t> segment = {0xff, 0xfe, std::uint8_t((text.size() + 2) >> 8),
                                       std::uint8_t((text.size() + 2) & 0xff)};
  segment.insert(segment.end(), text.begin(), text.end());
  jpeg.insert(jpeg.begin() + std::ptrdiff_t(at), segment.begin(), segment.end());
  return Ok{};
}

}  // namespace penumbra::image::text_fields
