// Bounded inflation through zlib (inflate.h says what it promises).
#include "inflate.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <string>

namespace penumbra::formats {

Result<std::vector<std::uint8_t>> inflate_range(std::span<const std::uint8_t> compressed,
                                                std::uint64_t skip, std::size_t length,
                                                std::string_view what, bool* ended) {
  if (ended) *ended = false;
  // Grown as output arrives, so a short stream that claims a large volume costs what it holds.
  std::vector<std::uint8_t> out(std::min<std::size_t>(length, 1u << 20));
  z_stream stream{};
  if (inflateInit2(&stream, 15 + 32) != Z_OK) {  // 15: largest window; +32: gzip or zlib header
    return Error{"internal", "zlib could not be initialised", ""};
  }
  struct End {
    z_stream* stream;
    ~End() { inflateEnd(stream); }
  } end{&stream};

  constexpr std::size_t kChunk = 1u << 30;    // zlib counts in 32-bit uInt
  std::array<std::uint8_t, 1 << 16> discard;  // the skipped bytes land here, 64 KiB at a time
  std::size_t in_pos = 0, out_pos = 0;
  std::uint64_t skipped = 0;
  while (out_pos < length) {
    if (stream.avail_in == 0 && in_pos < compressed.size()) {
      stream.next_in = const_cast<Bytef*>(compressed.data() + in_pos);
      stream.avail_in = uInt(std::min(kChunk, compressed.size() - in_pos));
      in_pos += stream.avail_in;
    }
    const bool skipping = skipped < skip;
    if (!skipping && out_pos == out.size()) out.resize(std::min(length, 2 * out.size()));
    stream.next_out = skipping ? discard.data() : out.data() + out_pos;
    stream.avail_out = skipping ? uInt(std::min<std::uint64_t>(discard.size(), skip - skipped))
                                : uInt(std::min(kChunk, out.size() - out_pos));
    const uInt room = stream.avail_out;
    const int status = inflate(&stream, Z_NO_FLUSH);
    const std::size_t produced = room - stream.avail_out;
    if (skipping) {
      skipped += produced;
    } else {
      out_pos += produced;
    }
    const bool input_left = stream.avail_in > 0 || in_pos < compressed.size();
    if (status == Z_STREAM_END) {
      if (!input_left) {
        if (ended) *ended = true;
        break;
      }
      inflateReset(&stream);  // another gzip member follows
      continue;
    }
    if (status == Z_BUF_ERROR && !input_left) break;  // truncated: no input left to progress
    if (status != Z_OK) {
      return Error{"invalid_value",
                   std::string(what) + " is corrupt: " +
                       (stream.msg ? stream.msg : "zlib error " + std::to_string(status)),
                   "body"};
    }
  }
  out.resize(out_pos);
  return out;
}

}  // namespace penumbra::formats
