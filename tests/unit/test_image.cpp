// Frame encodings: EXR bit-exact, PNG sRGB with straight alpha, JPEG over black, and errors.
#include <OpenImageIO/ustring.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <thread>

#include "penumbra/image/frame.h"
#include "text_fields.h"

namespace penumbra::image {
namespace {

using protocol::ImageFormat;

Frame uniform_frame(int width, int height, std::array<float, 4> rgba) {
  Frame frame;
  frame.width = width;
  frame.height = height;
  for (int i = 0; i < width * height; ++i)
    frame.rgba.insert(frame.rgba.end(), rgba.begin(), rgba.end());
  return frame;
}

// IEC 61966-2-1, written out here independently of the shared shader math.
int srgb_byte(double linear) {
  linear = std::clamp(linear, 0.0, 1.0);
  const double encoded =
      linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
  return int(std::lround(encoded * 255.0));
}

int stored_byte(float decoded) { return int(std::lround(decoded * 255.0f)); }

Frame round_trip(const Frame& frame, ImageFormat format, double exposure = 1.0) {
  auto bytes = encode(frame, format, exposure);
  EXPECT_TRUE(bytes.ok()) << bytes.error().message;
  if (!bytes.ok()) return {};
  auto decoded = decode(*bytes);
  EXPECT_TRUE(decoded.ok()) << decoded.error().message;
  if (!decoded.ok()) return {};
  EXPECT_EQ(decoded->width, frame.width);
  EXPECT_EQ(decoded->height, frame.height);
  EXPECT_EQ(decoded->rgba.size(), frame.rgba.size());
  return std::move(decoded).value();
}

TEST(Exr, RoundTripIsBitExactFloat32) {
  Frame frame;
  frame.width = 4;
  frame.height = 3;
  // Beyond float16 (65504 max, 2^-24 min subnormal) and values float16 would round.
  const float values[] = {0.0f, 1.0f,        65504.0f,    65520.0f, 1.0e6f,  3.0e37f, 1.0e-30f,
                          0.1f, 1.0f / 3.0f, 123456.789f, 0.5f,     2.0e-8f, -0.25f};
  for (int i = 0; i < frame.width * frame.height * 4; ++i)
    frame.rgba.push_back(values[i % 13] * float(1 + i % 5));
  const Frame decoded = round_trip(frame, ImageFormat::exr);
  ASSERT_EQ(decoded.rgba.size(), frame.rgba.size());
  EXPECT_EQ(std::memcmp(decoded.rgba.data(), frame.rgba.data(), frame.rgba.size() * sizeof(float)),
            0);
}

TEST(Exr, KeepsNonFiniteValuesAndIgnoresExposure) {
  const float inf = std::numeric_limits<float>::infinity();
  Frame frame = uniform_frame(2, 1, {std::nanf(""), inf, -inf, 0.5f});
  frame.pixel(1, 0)[0] = 7.0f;
  const Frame decoded = round_trip(frame, ImageFormat::exr, 4.0);
  ASSERT_EQ(decoded.rgba.size(), 8u);
  EXPECT_TRUE(std::isnan(decoded.rgba[0]));
  EXPECT_EQ(decoded.rgba[1], inf);
  EXPECT_EQ(decoded.rgba[2], -inf);
  EXPECT_EQ(decoded.rgba[3], 0.5f);
  EXPECT_EQ(decoded.pixel(1, 0)[0], 7.0f);
}

TEST(Exr, RowZeroIsTheTop) {
  Frame frame = uniform_frame(1, 2, {0, 0, 0, 1});
  frame.pixel(0, 0)[0] = 1.0f;
  const Frame decoded = round_trip(frame, ImageFormat::exr);
  EXPECT_EQ(decoded.pixel(0, 0)[0], 1.0f);
  EXPECT_EQ(decoded.pixel(0, 1)[0], 0.0f);
}

TEST(Png, OpaqueLinearToSrgbBytes) {
  const Frame frame = uniform_frame(3, 2, {0.5f, 0.0f, 1.0f, 1.0f});
  const Frame decoded = round_trip(frame, ImageFormat::png);
  ASSERT_EQ(decoded.rgba.size(), 24u);
  EXPECT_EQ(stored_byte(decoded.rgba[0]), 188);
  EXPECT_EQ(stored_byte(decoded.rgba[1]), 0);
  EXPECT_EQ(stored_byte(decoded.rgba[2]), 255);
  EXPECT_EQ(stored_byte(decoded.rgba[3]), 255);
  // The decoder returns stored / 255 exactly.
  EXPECT_EQ(decoded.rgba[0], 188.0f / 255.0f);
}

TEST(Png, SrgbCurveAcrossValues) {
  Frame frame = uniform_frame(64, 1, {0, 0, 0, 1});
  for (int x = 0; x < 64; ++x) frame.pixel(x, 0)[1] = float(x) / 63.0f * float(x) / 63.0f;
  const Frame decoded = round_trip(frame, ImageFormat::png);
  for (int x = 0; x < 64; ++x) {
    EXPECT_EQ(stored_byte(decoded.pixel(x, 0)[1]), srgb_byte(frame.pixel(x, 0)[1])) << "x = " << x;
  }
}

TEST(Png, StraightAlpha) {
  // Premultiplied 0.25 at alpha 0.5 is straight 0.5: sRGB 188; alpha stays linear (127.5 -> 128).
  const Frame frame = uniform_frame(1, 1, {0.25f, 0.0f, 0.125f, 0.5f});
  const Frame decoded = round_trip(frame, ImageFormat::png);
  ASSERT_EQ(decoded.rgba.size(), 4u);
  EXPECT_EQ(stored_byte(decoded.rgba[0]), 188);
  EXPECT_EQ(stored_byte(decoded.rgba[1]), 0);
  EXPECT_EQ(stored_byte(decoded.rgba[2]), srgb_byte(0.25));
  EXPECT_EQ(stored_byte(decoded.rgba[3]), 128);
}

TEST(Png, ExposureScalesLinearRadiance) {
  const Frame frame = uniform_frame(1, 1, {0.25f, 0.1f, 0.6f, 1.0f});
  const Frame decoded = round_trip(frame, ImageFormat::png, 2.0);
  EXPECT_EQ(stored_byte(decoded.rgba[0]), 188);
  EXPECT_EQ(stored_byte(decoded.rgba[1]), srgb_byte(0.2));
  EXPECT_EQ(stored_byte(decoded.rgba[2]), 255);  // 1.2 clamps
  EXPECT_EQ(stored_byte(decoded.rgba[3]), 255);  // alpha is not exposed
}

TEST(Png, TransparentPixelsHaveNoColour) {
  const Frame frame = uniform_frame(2, 2, {0.7f, 0.3f, 0.9f, 0.0f});
  const Frame decoded = round_trip(frame, ImageFormat::png);
  for (float v : decoded.rgba) EXPECT_EQ(v, 0.0f);
}

TEST(Png, NonFiniteValuesDoNotCrash) {
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::nanf("");
  Frame frame = uniform_frame(4, 1, {0, 0, 0, 1});
  const std::array<float, 4> pixels[] = {
      {nan, inf, -inf, 1.0f}, {0.5f, 0.5f, 0.5f, nan}, {inf, 0.1f, nan, inf}, {nan, nan, nan, nan}};
  for (int x = 0; x < 4; ++x) std::copy(pixels[x].begin(), pixels[x].end(), frame.pixel(x, 0));
  const Frame decoded = round_trip(frame, ImageFormat::png);
  ASSERT_EQ(decoded.rgba.size(), 16u);
  const int expected[16] = {0, 255, 0, 255, 0, 0, 0, 0, 255, srgb_byte(0.1), 0, 255, 0, 0, 0, 0};
  for (int i = 0; i < 16; ++i) EXPECT_EQ(stored_byte(decoded.rgba[i]), expected[i]) << "i = " << i;
  EXPECT_TRUE(encode(frame, ImageFormat::jpeg, 1.0).ok());
}

TEST(Jpeg, PremultipliedColourOverBlack) {
  // A flat image survives JPEG nearly exactly; alpha is dropped (decodes as 1).
  const Frame frame = uniform_frame(16, 16, {0.2f, 0.1f, 0.05f, 0.5f});
  const Frame decoded = round_trip(frame, ImageFormat::jpeg, 1.0);
  ASSERT_EQ(decoded.rgba.size(), frame.rgba.size());
  const int expected[3] = {srgb_byte(0.2), srgb_byte(0.1), srgb_byte(0.05)};
  for (int p = 0; p < 16 * 16; ++p) {
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(stored_byte(decoded.rgba[p * 4 + c]), expected[c], 3);
    EXPECT_EQ(decoded.rgba[p * 4 + 3], 1.0f);
  }
}

TEST(Jpeg, ExposureApplies) {
  const Frame frame = uniform_frame(8, 8, {0.1f, 0.1f, 0.1f, 1.0f});
  const Frame decoded = round_trip(frame, ImageFormat::jpeg, 5.0);
  EXPECT_NEAR(stored_byte(decoded.rgba[0]), srgb_byte(0.5), 3);
}

TEST(Decode, GarbageIsAnError) {
  const std::vector<std::vector<std::uint8_t>> inputs = {
      {},
      {1, 2, 3, 4, 5, 6, 7, 8, 9, 10},
      {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R', 1, 2},
      {0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0, 9, 9},
      {0xff, 0xd8, 0xff, 0xe0, 0, 0x10, 'J', 'F'}};
  for (const auto& bytes : inputs) {
    auto frame = decode(bytes);
    ASSERT_FALSE(frame.ok()) << "accepted " << bytes.size() << " garbage bytes";
    EXPECT_EQ(frame.error().code, "decode_failed");
    EXPECT_FALSE(frame.error().message.empty());
  }
}

TEST(Encode, MalformedFrameIsAnError) {
  Frame frame = uniform_frame(4, 4, {0, 0, 0, 0});
  frame.rgba.pop_back();
  auto bytes = encode(frame, ImageFormat::png, 1.0);
  ASSERT_FALSE(bytes.ok());
  EXPECT_EQ(bytes.error().code, "encode_failed");
  EXPECT_FALSE(encode(Frame{}, ImageFormat::exr, 1.0).ok());
}

TEST(Encode, SignaturesAndMimeTypes) {
  const Frame frame = uniform_frame(2, 2, {0.1f, 0.2f, 0.3f, 1.0f});
  auto png = encode(frame, ImageFormat::png, 1.0);
  auto exr = encode(frame, ImageFormat::exr, 1.0);
  auto jpeg = encode(frame, ImageFormat::jpeg, 1.0);
  ASSERT_TRUE(png.ok() && exr.ok() && jpeg.ok());
  EXPECT_EQ((*png)[1], 'P');
  EXPECT_EQ((*exr)[0], 0x76);
  EXPECT_EQ((*jpeg)[0], 0xff);
  EXPECT_EQ(mime_type(ImageFormat::png), "image/png");
  EXPECT_EQ(mime_type(ImageFormat::exr), "image/x-exr");
  EXPECT_EQ(mime_type(ImageFormat::jpeg), "image/jpeg");
}

// Provenance (issue 16): every field comes back from each format as it was written, in
// key order, with the pixels exactly as without it; a file nobody annotated has none.
TEST(Provenance, RoundTripsThroughEachFormatWithoutTouchingPixels) {
  const Frame frame = uniform_frame(5, 3, {0.2f, 0.1f, 0.05f, 0.5f});
  const Provenance provenance = {
      {"version", "0.1.0"},
      {"scene_hash", "00ff00ff00ff00ff"},
      {"plan", R"({"slices":57,"light_resolution":94})"},
      {"scene", R"({"volume":{"builtin":"cloud"},"note":"caf\u00e9 \"quoted\" \\"})"},
      {"predicted_error", "not_estimated"}};
  for (ImageFormat format : {ImageFormat::png, ImageFormat::exr, ImageFormat::jpeg}) {
    SCOPED_TRACE(int(format));
    auto plain = encode(frame, format, 1.0);
    auto tagged = encode(frame, format, 1.0, provenance);
    ASSERT_TRUE(plain.ok() && tagged.ok());
    auto info = read_info(*tagged);
    ASSERT_TRUE(info.ok()) << info.error().message;
    EXPECT_EQ(info->width, 5);
    EXPECT_EQ(info->height, 3);
    EXPECT_EQ(info->format, format == ImageFormat::png   ? "png"
                            : format == ImageFormat::exr ? "exr"
                                                         : "jpeg");
    Provenance by_key = provenance;
    std::sort(by_key.begin(), by_key.end());
    EXPECT_EQ(info->provenance, by_key);
    auto none = read_info(*plain);
    ASSERT_TRUE(none.ok());
    EXPECT_TRUE(none->provenance.empty());
    auto a = decode(*plain), b = decode(*tagged);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->rgba, b->rgba);
  }
  EXPECT_FALSE(is_image({'{', '"'}));
  EXPECT_FALSE(read_info({1, 2, 3}).ok());
}

// A value that is not ASCII (a PNG iTXt chunk, UTF-8) comes back byte for byte from each format.
TEST(Provenance, UnicodeValuesRoundTrip) {
  const Frame frame = uniform_frame(4, 4, {0.2f, 0.1f, 0.05f, 0.5f});
  const Provenance provenance = {{"scene", "{\"note\":\"caf\xc3\xa9 \xe2\x80\x94 \xce\xbb\"}"},
                                 {"version", "0.1.0"}};
  for (ImageFormat format : {ImageFormat::png, ImageFormat::exr, ImageFormat::jpeg}) {
    SCOPED_TRACE(int(format));
    auto tagged = encode(frame, format, 1.0, provenance);
    ASSERT_TRUE(tagged.ok()) << tagged.error().message;
    auto info = read_info(*tagged);
    ASSERT_TRUE(info.ok()) << info.error().message;
    EXPECT_EQ(info->provenance, provenance);
  }
}

// The daemon encodes every frame with its own provenance (hash, plan, scene document): none of
// it may stay behind in OpenImageIO's string table, which never frees what it holds. Before
// text_fields, each frame of a new scene added its ~10 fields there for the process's life.
TEST(Provenance, FramesOfNewScenesLeaveNothingInOiiosStringTable) {
  const Frame frame = uniform_frame(8, 8, {0.2f, 0.1f, 0.05f, 0.5f});
  const auto provenance = [](int i) {
    return Provenance{{"version", "0.1.0"},
                      {"scene_hash", "hash-" + std::to_string(i)},
                      {"plan", "{\"slices\":" + std::to_string(100 + i) + "}"},
                      {"scene", "{\"frame\":" + std::to_string(i) + "}"}};
  };
  const ImageFormat formats[] = {ImageFormat::png, ImageFormat::exr, ImageFormat::jpeg};
  for (ImageFormat format : formats) ASSERT_TRUE(encode(frame, format, 1.0, provenance(0)).ok());
  const std::size_t interned = OIIO::ustring::total_ustrings();
  for (int i = 1; i <= 20; ++i)
    for (ImageFormat format : formats) ASSERT_TRUE(encode(frame, format, 1.0, provenance(i)).ok());
  EXPECT_EQ(OIIO::ustring::total_ustrings(), interned);
  // Nor the time of writing: OIIO's EXR writer would intern each new second's capDate. Wait for
  // the clock's second to turn, then encode again.
  const std::time_t second = std::time(nullptr);
  while (std::time(nullptr) == second) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  for (ImageFormat format : formats) ASSERT_TRUE(encode(frame, format, 1.0, provenance(21)).ok());
  EXPECT_EQ(OIIO::ustring::total_ustrings(), interned);
}

// The same frame and provenance give the same bytes, whenever encoded: the EXR header carries
// no capDate (OIIO stamps the wall-clock second of writing there).
TEST(Provenance, ExrHeaderHasNoCaptureDate) {
  const Frame frame = uniform_frame(3, 40, {0.2f, 0.1f, 0.05f, 0.5f});  // 3 chunks of 16 rows
  auto exr = encode(frame, ImageFormat::exr, 1.0, {{"version", "0.1.0"}});
  ASSERT_TRUE(exr.ok());
  const std::string bytes(exr->begin(), exr->end());
  EXPECT_EQ(bytes.find("capDate"), std::string::npos);
  EXPECT_NE(bytes.find("penumbra:version"), std::string::npos);
  auto back = decode(*exr);
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->rgba, frame.rgba);
}

// Text fields into bytes that are not what they should be: a clear error, the bytes untouched.
TEST(TextFields, RefuseWhatTheyCannotPlace) {
  const text_fields::Fields fields = {{"penumbra:a", "b"}};
  const Frame frame = uniform_frame(2, 2, {0.2f, 0.1f, 0.05f, 0.5f});
  auto png = encode(frame, ImageFormat::png, 1.0);
  auto exr = encode(frame, ImageFormat::exr, 1.0);
  auto jpeg = encode(frame, ImageFormat::jpeg, 1.0);
  ASSERT_TRUE(png.ok() && exr.ok() && jpeg.ok());
  const auto refuses = [](std::vector<std::uint8_t> bytes, auto add, const std::string& what) {
    const auto before = bytes;
    auto status = add(bytes);
    EXPECT_FALSE(status.ok()) << what;
    if (!status.ok()) {
      EXPECT_EQ(status.error().code, "encode_failed") << what;
      EXPECT_NE(status.error().message.find(what), std::string::npos) << status.error().message;
    }
    EXPECT_EQ(bytes, before) << what;
  };
  const auto to_png = [&](const text_fields::Fields& f) {
    return [f](std::vector<std::uint8_t>& b) { return text_fields::add_to_png(b, f); };
  };
  const auto to_exr = [&](const text_fields::Fields& f) {
    return [f](std::vector<std::uint8_t>& b) { return text_fields::add_to_exr(b, f); };
  };
  // PNG: cut before its IDAT, a bad keyword, a NUL in a value, not a PNG.
  refuses(std::vector<std::uint8_t>(png->begin(), png->begin() + 40), to_png(fields), "IDAT");
  refuses(*png, to_png({{"", "b"}}), "keyword");
  refuses(*png, to_png({{"penumbra:a", std::string("b\0c", 3)}}), "NUL");
  refuses(*exr, to_png(fields), "signature");
  // EXR: tiled, cut inside its header, cut inside its offset table, an offset outside the file.
  auto tiled = *exr;
  tiled[5] |= 0x02;
  refuses(tiled, to_exr(fields), "scanline");
  refuses(std::vector<std::uint8_t>(exr->begin(), exr->begin() + 60), to_exr(fields), "header");
  // OIIO's header ends with screenWindowWidth (name, type, size, a float): the offset table
  // of the one chunk follows the header's NUL.
  const std::string text(exr->begin(), exr->end());
  const std::size_t last = text.rfind("screenWindowWidth");
  ASSERT_NE(last, std::string::npos);
  const std::size_t table = last + 18 + 6 + 4 + 4 + 1;
  ASSERT_EQ(text[table - 1], '\0');
  refuses(std::vector<std::uint8_t>(exr->begin(), exr->begin() + std::ptrdiff_t(table + 4)),
          to_exr(fields), "offset table");
  auto far = *exr;
  far[table + 7] = 0x7f;
  refuses(far, to_exr(fields), "outside the file");
  refuses(*png, to_exr(fields), "magic");
  // JPEG: too long a comment, not a JPEG.
  refuses(
      *jpeg,
      [](std::vector<std::uint8_t>& b) {
        return text_fields::add_to_jpeg(b, std::string(text_fields::kMaxJpegComment + 1, 'x'));
      },
      "65533");
  refuses(
      *png, [](std::vector<std::uint8_t>& b) { return text_fields::add_to_jpeg(b, "x"); }, "SOI");
}

}  // namespace
}  // namespace penumbra::image
