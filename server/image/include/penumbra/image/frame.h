// A rendered frame in memory and its encodings (DESIGN.md section 1, "EXR frames hold...").
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "penumbra/protocol/result.h"
#include "penumbra/protocol/scene.h"

namespace penumbra::image {

// Linear radiance, premultiplied alpha, float32 RGBA, row 0 at the top.
struct Frame {
  int width = 0;
  int height = 0;
  std::vector<float> rgba;  // width * height * 4
  float* pixel(int x, int y) { return rgba.data() + (std::size_t(y) * width + x) * 4; }
  const float* pixel(int x, int y) const { return rgba.data() + (std::size_t(y) * width + x) * 4; }
};

// Adds b's radiance (RGB) to a's, pixel by pixel, a's alpha kept: the frame of two lights from
// each light's (render/src/lights.cpp). The frames have the same size.
inline void add_radiance(Frame& a, const Frame& b) {
  for (std::size_t k = 0; k < a.rgba.size() && k < b.rgba.size(); k += 4)
    for (int c = 0; c < 3; ++c) a.rgba[k + c] += b.rgba[k + c];
}

// Text fields a frame file carries about what produced it (render::frame_provenance), in
// order: key -> value. Stored as "penumbra:<key>" PNG text chunks and EXR header attributes,
// and in JPEG (whose writer keeps no custom fields) as its ImageDescription, a JSON object of
// them; "Software" says "penumbra <version>" in all three.
using Provenance = std::vector<std::pair<std::string, std::string>>;
constexpr const char* kProvenancePrefix = "penumbra:";

// EXR: float32 linear premultiplied, no tone mapping. PNG: exposure * L, clamped, sRGB, straight
// alpha, 8 bits. JPEG: as PNG but without alpha (the premultiplied colour, i.e. over black),
// quality 90. All in memory through OpenImageIO.
Result<std::vector<std::uint8_t>> encode(const Frame& frame, protocol::ImageFormat format,
                                         double exposure, const Provenance& provenance = {});

// What a PNG, EXR or JPEG file says about itself: its format ("png", "exr", "jpeg"), size,
// and the provenance fields it carries, sorted by key (empty for a file Penumbra did not write).
struct ImageInfo {
  std::string format;
  int width = 0, height = 0, channels = 0;
  Provenance provenance;
};
Result<ImageInfo> read_info(const std::vector<std::uint8_t>& bytes);
// Whether the bytes begin with a PNG, EXR or JPEG signature.
bool is_image(const std::vector<std::uint8_t>& bytes);

// Decodes PNG/EXR/JPEG bytes (for tests and clients). PNG/JPEG come back as the stored 8-bit
// values / 255 (still sRGB-encoded, straight alpha); EXR as stored.
Result<Frame> decode(const std::vector<std::uint8_t>& bytes);

std::string_view mime_type(protocol::ImageFormat format);

}  // namespace penumbra::image
