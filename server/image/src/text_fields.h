// Text fields written into an encoded PNG, EXR or JPEG by Penumbra itself, after OpenImageIO
// has written the pixels. Not through OIIO's ImageSpec: OIIO keeps every string attribute's
// value in its ustring table for the life of the process, so a daemon writing each frame's
// provenance (its scene document, hash and plan) through it grows by every distinct frame's
// fields, about 1.5 KB a frame, without bound.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "penumbra/protocol/result.h"

namespace penumbra::image::text_fields {

using Fields = std::vector<std::pair<std::string, std::string>>;  // name -> value, in order

// PNG: one text chunk per field before the first IDAT (tEXt; iTXt, UTF-8, where the value is
// not ASCII). Names are 1 to 79 printable ASCII characters; no value holds a NUL.
Status add_to_png(std::vector<std::uint8_t>& png, const Fields& fields);

// EXR, single-part scanline as OIIO writes it: one string attribute per field appended to the
// header, the chunk offsets moved by what the header grew, and the header's capDate (which
// OIIO stamps with the wall-clock time of writing) dropped, so that the same frame always
// gives the same bytes. Names of up to 31 characters, or 255 with the long-names flag set.
Status add_to_exr(std::vector<std::uint8_t>& exr, const Fields& fields);

// JPEG: `text` as one comment segment (COM) after the JFIF header.
constexpr std::size_t kMaxJpegComment = 65533;  // a segment's length field is 16 bits
Status add_to_jpeg(std::vector<std::uint8_t>& jpeg, std::string_view text);

}  // namespace penumbra::image::text_fields
