// A structural walk over a DICOM Part 10 file before GDCM reads it. Debian's GDCM is built
// with assertions, and some malformed files (an element length running past the end, a
// broken meta group) reach an assert in its fallback reader and abort the process; a daemon
// must answer 4xx instead. The walk checks only what keeps GDCM on its normal path: the
// meta group, then every element's tag order, VR and length, sequences and items included.
#include "dicom_check.h"

#include <cstring>
#include <string>

namespace penumbra::formats {
namespace {

// VRs with a 2-byte reserved field and a 32-bit length in explicit VR (PS3.5 7.1.2).
bool long_vr(char a, char b) {
  static constexpr const char* kLong[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                          "SV", "UC", "UN", "UR", "UT", "UV"};
  for (const char* vr : kLong) {
    if (vr[0] == a && vr[1] == b) return true;
  }
  return false;
}

struct Walker {
  std::span<const std::uint8_t> bytes;
  bool explicit_vr = true;
  bool little = true;
  std::string problem;
  int depth = 0;
  bool has_grid_offsets = false, has_frame_count = false;  // top level (3004,000C), (0028,0008)

  std::uint32_t u16(std::size_t at) const {
    return little ? std::uint32_t(bytes[at]) | std::uint32_t(bytes[at + 1]) << 8
                  : std::uint32_t(bytes[at + 1]) | std::uint32_t(bytes[at]) << 8;
  }
  std::uint32_t u32(std::size_t at) const {
    return little ? u16(at) | u16(at + 2) << 16 : u16(at + 2) | u16(at) << 16;
  }

  bool fail(std::size_t at, const std::string& why) {
    problem = "element at byte " + std::to_string(at) + " " + why;
    return false;
  }

  // Elements from `pos` to `end` (or to a delimiter when `until_delimiter`); `pos` advances.
  // `fragments`: the items are encapsulated pixel data, opaque bytes rather than data sets.
  bool elements(std::size_t& pos, std::size_t end, bool until_delimiter, bool fragments = false) {
    if (++depth > 32) return fail(pos, "is nested more than 32 sequences deep");
    while (pos < end) {
      if (end - pos < 8) return fail(pos, "is cut short (the file ends inside its header)");
      const std::uint32_t group = u16(pos), element = u16(pos + 2);
      if (group == 0xfffe) {  // item or delimiter: 4-byte tag, 4-byte length, no VR
        const std::uint32_t length = u32(pos + 4);
        pos += 8;
        if (element == 0xe0dd || element == 0xe00d) {
          if (!until_delimiter) return fail(pos - 8, "is a delimiter outside a sequence");
          --depth;
          return true;
        }
        if (element != 0xe000) return fail(pos - 8, "is not an item, in a sequence");
        if (length == 0xffffffffu) {
          if (fragments) return fail(pos - 8, "is a pixel data fragment of undefined length");
          if (!elements(pos, end, true)) return false;
        } else {
          if (length > end - pos) return fail(pos - 8, "(an item) runs past the end of the file");
          std::size_t item = pos;
          if (!fragments && !elements(item, pos + length, false)) return false;
          pos += length;
        }
        continue;
      }
      std::size_t header = 8;
      std::uint32_t length = 0;
      bool sequence = !explicit_vr;  // implicit VR: an undefined length means a sequence
      bool unknown = false;
      if (explicit_vr) {
        const char a = char(bytes[pos + 4]), b = char(bytes[pos + 5]);
        if (a < 'A' || a > 'Z' || b < 'A' || b > 'Z') return fail(pos, "has no valid VR");
        if (long_vr(a, b)) {
          if (end - pos < 12) return fail(pos, "is cut short (the file ends inside its header)");
          length = u32(pos + 8);
          header = 12;
          sequence = a == 'S' && b == 'Q';
          unknown = a == 'U' && b == 'N';
        } else {
          length = u16(pos + 6);
        }
      } else {
        length = u32(pos + 4);
      }
      const bool pixel_data = group == 0x7fe0 && element == 0x0010;
      if (depth == 1) {
        has_grid_offsets = has_grid_offsets || (group == 0x3004 && element == 0x000c);
        has_frame_count = has_frame_count || (group == 0x0028 && element == 0x0008);
      }
      pos += header;
      if (length == 0xffffffffu) {
        // Undefined length: a sequence, or encapsulated pixel data (items of fragments).
        if (!sequence && !pixel_data && !unknown) {
          return fail(pos - header, "has an undefined length");
        }
        // UN of undefined length holds a sequence in implicit VR little endian (PS3.5 6.2.2).
        const bool was_explicit = explicit_vr;
        if (unknown) explicit_vr = false;
        const bool ok = elements(pos, end, true, pixel_data);
        explicit_vr = was_explicit;
        if (!ok) return false;
        continue;
      }
      if (length > end - pos) {
        return fail(pos - header, "(" + std::to_string(group) + "," + std::to_string(element) +
                                      ") runs past the end of the file");
      }
      if (sequence && explicit_vr) {
        std::size_t inner = pos;
        if (!elements(inner, pos + length, false)) return false;
      }
      pos += length;
    }
    if (until_delimiter) return fail(pos, "(a sequence) has no delimiter before the file ends");
    --depth;
    return true;
  }
};

}  // namespace

std::string check_dicom_structure(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < 132 || std::memcmp(bytes.data() + 128, "DICM", 4) != 0) {
    return "file has no DICOM preamble (\"DICM\" at byte 128)";
  }
  // The meta group: explicit VR little endian, group 0002, first.
  Walker meta{bytes, true, true, {}, 0};
  std::size_t pos = 132;
  std::string transfer_syntax;
  while (pos + 8 <= bytes.size() && meta.u16(pos) == 0x0002) {
    const std::uint32_t element = meta.u16(pos + 2);
    const char a = char(bytes[pos + 4]), b = char(bytes[pos + 5]);
    if (a < 'A' || a > 'Z' || b < 'A' || b > 'Z') return "meta element has no valid VR";
    const bool is_long = long_vr(a, b);
    if (is_long && pos + 12 > bytes.size()) return "meta group is cut short";
    const std::uint32_t length = is_long ? meta.u32(pos + 8) : meta.u16(pos + 6);
    const std::size_t header = is_long ? 12 : 8;
    if (length == 0xffffffffu || length > bytes.size() - pos - header) {
      return "meta element runs past the end of the file";
    }
    const std::size_t end = pos + header + length;
    if (element == 0x0010) {
      transfer_syntax.assign(reinterpret_cast<const char*>(bytes.data()) + pos + header, length);
      while (!transfer_syntax.empty() &&
             (transfer_syntax.back() == '\0' || transfer_syntax.back() == ' ')) {
        transfer_syntax.pop_back();
      }
    }
    pos = end;
  }
  if (transfer_syntax.empty()) return "meta group has no transfer syntax (0002,0010)";
  if (transfer_syntax == "1.2.840.10008.1.2.1.99") return {};  // deflated: GDCM inflates it
  Walker data{bytes,
              transfer_syntax != "1.2.840.10008.1.2",
              transfer_syntax != "1.2.840.10008.1.2.2",
              {},
              0};
  if (!data.elements(pos, bytes.size(), false)) return data.problem;
  // GDCM asserts on an RT Dose grid without a frame count (Debian's build keeps asserts).
  if (data.has_grid_offsets && !data.has_frame_count) {
    return "has a Grid Frame Offset Vector (3004,000C) but no Number of Frames (0028,0008)";
  }
  return {};
}

}  // namespace penumbra::formats
