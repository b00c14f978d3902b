// A rendered frame in memory and its encodings (DESIGN.md section 1, "EXR frames hold...").
#pragma once

#include <cstdint>
#include <string>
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

// EXR: float32 linear premultiplied, no tone mapping. PNG: exposure * L, clamped, sRGB, straight
// alpha, 8 bits. JPEG: as PNG but without alpha (the premultiplied colour, i.e. over black),
// quality 90. All in memory through OpenImageIO.
Result<std::vector<std::uint8_t>> encode(const Frame& frame, protocol::ImageFormat format,
                                         double exposure);

// Decodes PNG/EXR/JPEG bytes (for tests and clients). PNG/JPEG come back as the stored 8-bit
// values / 255 (still sRGB-encoded, straight alpha); EXR as stored.
Result<Frame> decode(const std::vector<std::uint8_t>& bytes);

std::string_view mime_type(protocol::ImageFormat format);

}  // namespace penumbra::image
