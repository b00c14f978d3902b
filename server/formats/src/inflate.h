// Bounded gzip/zlib inflation for loaders whose sizes are known only after a header inside
// the compressed stream (.nii.gz). Internal to penumbra::scene.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "penumbra/protocol/result.h"

namespace penumbra::formats {

// Inflates `compressed` (gzip, zlib, or several gzip members), discards the first `skip`
// output bytes and returns the next `length` (fewer only where the stream ends first; a
// stream cut short of its trailer ends there too). Never stores more than `length` bytes or
// inflates more than skip + length, so a gzip bomb costs what an honest file would; the
// buffer grows with the output, so a short stream costs what it holds.
// `ended` (optional): whether the stream's last member reached its end (trailer included).
// Errors: corrupt data ("invalid_value", field "body"), naming `what` ("NIfTI gzip data").
Result<std::vector<std::uint8_t>> inflate_range(std::span<const std::uint8_t> compressed,
                                                std::uint64_t skip, std::size_t length,
                                                std::string_view what, bool* ended = nullptr);

}  // namespace penumbra::formats
