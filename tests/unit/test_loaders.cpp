// Volume loaders: raw parameters, raw bodies, NRRD (raw and gzip, both endians, every type
// spelling), hostile input (truncation, overflowing sizes, gzip bombs, NaN), content hashes.
#include <gtest/gtest.h>
#include <zlib.h>

#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <string>
#include <vector>

#include "penumbra/formats/loaders.h"

// The largest single allocation while `g_tracking` is set: the gzip bomb test proves that the
// loader never sizes a buffer from what the stream produces.
namespace {
std::atomic<bool> g_tracking{false};
std::atomic<std::size_t> g_largest{0};
}  // namespace

// GCC pairs inlined new/delete calls with the malloc/free inside and warns; they do match.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  if (g_tracking.load() && size > g_largest.load()) g_largest.store(size);
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace penumbra::formats {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes bytes_of(std::string_view text) { return Bytes(text.begin(), text.end()); }

Bytes operator+(Bytes a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

template <class T>
Bytes pack(const std::vector<T>& values, bool big_endian) {
  Bytes out;
  for (T v : values) {
    std::uint8_t raw[sizeof(T)];
    std::memcpy(raw, &v, sizeof(T));
    if (big_endian != (std::endian::native == std::endian::big)) std::reverse(raw, raw + sizeof(T));
    out.insert(out.end(), raw, raw + sizeof(T));
  }
  return out;
}

// gzip (window bits 15 + 16) of `repeat` copies of `plain`, streamed so that a bomb of many
// megabytes never exists uncompressed.
Bytes gzip(const Bytes& plain, int repeat = 1) {
  z_stream stream{};
  EXPECT_EQ(deflateInit2(&stream, 9, Z_DEFLATED, 31, 9, Z_DEFAULT_STRATEGY), Z_OK);
  Bytes out;
  std::uint8_t chunk[1 << 16];
  for (int i = 0; i < repeat; ++i) {
    stream.next_in = const_cast<Bytef*>(plain.data());
    stream.avail_in = uInt(plain.size());
    const int flush = i + 1 == repeat ? Z_FINISH : Z_NO_FLUSH;
    int status = Z_OK;
    do {
      stream.next_out = chunk;
      stream.avail_out = sizeof chunk;
      status = deflate(&stream, flush);
      out.insert(out.end(), chunk, chunk + (sizeof chunk - stream.avail_out));
    } while (stream.avail_out == 0 || (flush == Z_FINISH && status != Z_STREAM_END));
  }
  deflateEnd(&stream);
  return out;
}

Bytes zlib_compress(const Bytes& plain) {
  uLongf size = compressBound(uLong(plain.size()));
  Bytes out(size);
  EXPECT_EQ(compress2(out.data(), &size, plain.data(), uLong(plain.size()), 6), Z_OK);
  out.resize(size);
  return out;
}

// An attached-header NRRD: magic, field lines, the empty line, then the data.
Bytes nrrd(const std::string& fields, const Bytes& data, const std::string& magic = "NRRD0004") {
  return bytes_of(magic + "\n" + fields + "\n") + data;
}

std::string fields_for(const std::string& type, const std::string& encoding, bool big_endian,
                       const std::string& sizes = "4 3 2") {
  return "type: " + type + "\ndimension: 3\nsizes: " + sizes + "\nencoding: " + encoding +
         "\nendian: " + (big_endian ? "big" : "little") + "\n";
}

void expect_error(const Error& error, const std::string& code, const std::string& field) {
  EXPECT_EQ(error.code, code) << error.message;
  EXPECT_EQ(error.field, field) << error.message;
  EXPECT_FALSE(error.message.empty());
}

#define EXPECT_ERROR(result, code, field)           \
  do {                                              \
    const auto& r_ = (result);                      \
    ASSERT_FALSE(r_.ok()) << "expected " << (code); \
    expect_error(r_.error(), (code), (field));      \
  } while (0)

LoadLimits relaxed() {
  LoadLimits limits;
  limits.max_dim = std::numeric_limits<int>::max();
  limits.max_voxels = std::numeric_limits<std::uint64_t>::max();
  limits.max_decoded_bytes = std::numeric_limits<std::uint64_t>::max();
  limits.max_source_dim = std::numeric_limits<int>::max();
  limits.max_source_voxels = std::numeric_limits<std::uint64_t>::max();
  return limits;
}

// ---- raw parameters ----

TEST(RawParams, ParsesEveryField) {
  auto params = parse_raw_params("64,64,32", "uint16", "1, 1, 2.5", "big");
  ASSERT_TRUE(params.ok()) << params.error().message;
  EXPECT_EQ(params->dims, (std::array<int, 3>{64, 64, 32}));
  EXPECT_EQ(params->dtype, "uint16");
  EXPECT_EQ(params->spacing, (std::array<double, 3>{1.0, 1.0, 2.5}));
  EXPECT_TRUE(params->big_endian);
}

TEST(RawParams, Defaults) {
  auto params = parse_raw_params("2,3,4", "float32", std::nullopt, std::nullopt);
  ASSERT_TRUE(params.ok()) << params.error().message;
  EXPECT_EQ(params->spacing, (std::array<double, 3>{1.0, 1.0, 1.0}));
  EXPECT_FALSE(params->big_endian);
  EXPECT_TRUE(parse_raw_params("2,3,4", "int16", std::nullopt, "little").ok());
}

TEST(RawParams, MissingFields) {
  EXPECT_ERROR(parse_raw_params(std::nullopt, "uint8", std::nullopt, std::nullopt), "missing_field",
               "dims");
  EXPECT_ERROR(parse_raw_params("2,2,2", std::nullopt, std::nullopt, std::nullopt), "missing_field",
               "dtype");
}

TEST(RawParams, BadValuesNameTheParameter) {
  const auto dims = [](const char* text, const LoadLimits& limits = {}) {
    return parse_raw_params(text, "uint8", std::nullopt, std::nullopt, limits);
  };
  for (const char* text : {"64,64", "64,64,32,1", "a,b,c", "1.5,2,3", "", "4,,4", "4x4x4"}) {
    SCOPED_TRACE(text);
    EXPECT_ERROR(dims(text), "invalid_value", "dims");
  }
  for (const char* text : {"0,4,4", "-1,4,4", "4,4,-7", "70000,1,1", "65536,65536,65536",
                           "99999999999999999999,1,1"}) {
    SCOPED_TRACE(text);
    EXPECT_ERROR(dims(text), "out_of_range", "dims");
  }
  // Beyond the loaded-volume limits but within the source limits: downsampled, so accepted;
  // with downsampling off, refused.
  LoadLimits strict;
  strict.downsample = false;
  for (const char* text : {"9000,1,1", "1024,1024,1024"}) {
    SCOPED_TRACE(text);
    EXPECT_TRUE(dims(text).ok());
    EXPECT_ERROR(dims(text, strict), "out_of_range", "dims");
  }
  // Beyond 64 bits: (2^31 - 1)^3 must be rejected, not wrap to something small.
  EXPECT_ERROR(dims("2147483647,2147483647,2147483647", relaxed()), "out_of_range", "dims");
  EXPECT_TRUE(dims("65536,65536,65536", relaxed()).ok());

  EXPECT_ERROR(parse_raw_params("2,2,2", "int32", std::nullopt, std::nullopt), "invalid_value",
               "dtype");
  for (const char* text : {"1,1", "a,1,1", "1,1,1,1"}) {
    EXPECT_ERROR(parse_raw_params("2,2,2", "uint8", text, std::nullopt), "invalid_value",
                 "spacing");
  }
  for (const char* text : {"0,1,1", "-1,1,1", "nan,1,1", "1,inf,1", "1,1,1e999"}) {
    SCOPED_TRACE(text);
    EXPECT_ERROR(parse_raw_params("2,2,2", "uint8", text, std::nullopt), "out_of_range", "spacing");
  }
  EXPECT_ERROR(parse_raw_params("2,2,2", "uint8", std::nullopt, "middle"), "invalid_value",
               "endian");
}

// ---- raw bodies ----

RawParams raw(std::array<int, 3> dims, std::string dtype, bool big_endian = false) {
  RawParams params;
  params.dims = dims;
  params.dtype = std::move(dtype);
  params.big_endian = big_endian;
  return params;
}

TEST(LoadRaw, Uint8) {
  auto volume = load_raw(Bytes{0, 1, 2, 255}, raw({2, 2, 1}, "uint8"));
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  EXPECT_EQ(volume->dtype, Dtype::uint8);
  EXPECT_EQ(volume->values, (std::vector<float>{0, 1, 2, 255}));
  EXPECT_EQ(volume->range, (std::array<float, 2>{0, 255}));
  EXPECT_EQ(volume->at(1, 1, 0), 255.0f);
  EXPECT_EQ(volume->id, content_hash(*volume));
}

TEST(LoadRaw, EndiansAndTypes) {
  const std::vector<std::uint16_t> u16{1, 300, 65535, 0};
  const std::vector<std::int16_t> i16{-32768, -1, 0, 32767};
  const std::vector<float> f32{-1.5f, 0.0f, 3.25f, 1e30f};
  for (bool big : {false, true}) {
    SCOPED_TRACE(big ? "big" : "little");
    auto a = load_raw(pack(u16, big), raw({4, 1, 1}, "uint16", big));
    ASSERT_TRUE(a.ok()) << a.error().message;
    EXPECT_EQ(a->dtype, Dtype::uint16);
    EXPECT_EQ(a->values, (std::vector<float>{1, 300, 65535, 0}));
    auto b = load_raw(pack(i16, big), raw({1, 4, 1}, "int16", big));
    ASSERT_TRUE(b.ok()) << b.error().message;
    EXPECT_EQ(b->dtype, Dtype::float32);  // int16 arrives as float32 values
    EXPECT_EQ(b->values, (std::vector<float>{-32768, -1, 0, 32767}));
    EXPECT_EQ(b->range, (std::array<float, 2>{-32768, 32767}));
    auto c = load_raw(pack(f32, big), raw({1, 1, 4}, "float32", big));
    ASSERT_TRUE(c.ok()) << c.error().message;
    EXPECT_EQ(c->values, f32);
  }
}

TEST(LoadRaw, ByteCountMustMatch) {
  auto wrong = load_raw(Bytes(10), raw({64, 64, 32}, "uint16"));
  EXPECT_ERROR(wrong, "size_mismatch", "body");
  EXPECT_EQ(wrong.error().message, "body has 10 bytes but dims 64x64x32 of uint16 need 262144");
  EXPECT_ERROR(load_raw(Bytes(7), raw({2, 2, 2}, "uint8")), "size_mismatch", "body");  // short
  EXPECT_ERROR(load_raw(Bytes(9), raw({2, 2, 2}, "uint8")), "size_mismatch", "body");  // long
  EXPECT_ERROR(load_raw(Bytes(8), raw({2, 2, 2}, "float32")), "size_mismatch", "body");
}

TEST(LoadRaw, HugeAndInvalidDimsNeverWrapOrAllocate) {
  EXPECT_ERROR(load_raw(Bytes(64), raw({65536, 65536, 65536}, "float32")), "out_of_range", "dims");
  EXPECT_ERROR(load_raw(Bytes(0), raw({0, 4, 4}, "uint8")), "out_of_range", "dims");
  EXPECT_ERROR(load_raw(Bytes(16), raw({-4, -4, 1}, "uint8")), "out_of_range", "dims");
  EXPECT_ERROR(load_raw(Bytes(4), raw({1, 1, 1}, "int32")), "invalid_value", "dtype");
  // With every limit lifted, 2^48 float32 voxels need 2^50 bytes: a size mismatch, computed
  // exactly, before anything is allocated.
  auto huge = load_raw(Bytes(64), raw({65536, 65536, 65536}, "float32"), relaxed());
  EXPECT_ERROR(huge, "size_mismatch", "body");
  EXPECT_NE(huge.error().message.find("1125899906842624"), std::string::npos);
  LoadLimits tight;
  tight.max_decoded_bytes = 100;
  EXPECT_ERROR(load_raw(Bytes(128), raw({4, 4, 2}, "float32"), tight), "too_large", "dims");
}

TEST(LoadRaw, RejectsNaNAndInfinityNamingTheVoxel) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  auto bad = load_raw(pack(std::vector<float>{0, 0, 0, nan}, false), raw({2, 1, 2}, "float32"));
  EXPECT_ERROR(bad, "invalid_value", "body");
  EXPECT_NE(bad.error().message.find("(1,0,1)"), std::string::npos) << bad.error().message;
  const float inf = std::numeric_limits<float>::infinity();
  EXPECT_ERROR(load_raw(pack(std::vector<float>{-inf}, true), raw({1, 1, 1}, "float32", true)),
               "invalid_value", "body");
}

TEST(CheckFinite, NamesTheVoxel) {
  Volume volume;
  volume.dims = {2, 3, 1};
  volume.values = {0, 1, 2, 3, 4, 5};
  EXPECT_TRUE(check_finite(volume).ok());
  volume.values[5] = std::numeric_limits<float>::infinity();
  auto status = check_finite(volume);
  EXPECT_ERROR(status, "invalid_value", "body");
  EXPECT_NE(status.error().message.find("(1,2,0)"), std::string::npos) << status.error().message;
}

// ---- NRRD ----

template <class T>
void expect_round_trip(const std::string& type, Dtype dtype, double scale, double offset) {
  std::vector<T> samples;
  std::vector<float> expected;
  for (int i = 0; i < 24; ++i) {
    samples.push_back(T(i * scale + offset));
    expected.push_back(float(T(i * scale + offset)));
  }
  for (bool big : {false, true}) {
    for (const std::string encoding : {"raw", "gzip", "gz"}) {
      SCOPED_TRACE(type + " " + encoding + (big ? " big" : " little"));
      const Bytes data = pack(samples, big);
      auto volume =
          load_nrrd(nrrd(fields_for(type, encoding, big), encoding == "raw" ? data : gzip(data)));
      ASSERT_TRUE(volume.ok()) << volume.error().message;
      EXPECT_EQ(volume->dims, (std::array<int, 3>{4, 3, 2}));
      EXPECT_EQ(volume->dtype, dtype);
      EXPECT_EQ(volume->values, expected);
      EXPECT_EQ(volume->at(3, 2, 1), expected[23]);
      EXPECT_EQ(volume->id.size(), 64u);
    }
  }
}

TEST(LoadNrrd, TypesEndiansAndEncodings) {
  expect_round_trip<std::uint8_t>("uchar", Dtype::uint8, 10, 0);
  expect_round_trip<std::uint16_t>("ushort", Dtype::uint16, 2800, 1);
  expect_round_trip<std::int16_t>("short", Dtype::float32, 1000, -12000);
  expect_round_trip<std::int8_t>("signed char", Dtype::float32, 5, -60);
  expect_round_trip<std::int32_t>("int", Dtype::float32, 100000, -1000000);
  expect_round_trip<std::uint32_t>("uint32", Dtype::float32, 7, 3);
  expect_round_trip<float>("float", Dtype::float32, 0.25, -2);
  expect_round_trip<double>("double", Dtype::float32, 0.5, -3);
}

TEST(LoadNrrd, EveryTypeSpelling) {
  const std::vector<std::pair<std::vector<std::string>, int>> spellings = {
      {{"uchar", "unsigned char", "uint8", "uint8_t"}, 1},
      {{"signed char", "int8", "int8_t"}, 1},
      {{"short", "short int", "signed short", "signed short int", "int16", "int16_t"}, 2},
      {{"ushort", "unsigned short", "unsigned short int", "uint16", "uint16_t"}, 2},
      {{"int", "signed int", "int32", "int32_t", "uint", "unsigned int", "uint32", "uint32_t",
        "float"},
       4},
      {{"longlong", "long long", "int64", "uint64", "unsigned long long", "double"}, 8},
  };
  for (const auto& [names, size] : spellings) {
    for (const auto& name : names) {
      SCOPED_TRACE(name);
      auto volume = load_nrrd(nrrd(fields_for(name, "raw", false, "2 1 1"), Bytes(2 * size)));
      ASSERT_TRUE(volume.ok()) << volume.error().message;
      EXPECT_EQ(volume->values, (std::vector<float>{0, 0}));
    }
  }
}

TEST(LoadNrrd, SpacingsAndSpaceDirections) {
  const Bytes data(24);
  auto a = load_nrrd(nrrd(fields_for("uchar", "raw", false) + "spacings: 1 2 3.5\n", data));
  ASSERT_TRUE(a.ok()) << a.error().message;
  EXPECT_EQ(a->spacing, (std::array<double, 3>{1, 2, 3.5}));
  auto b = load_nrrd(nrrd(fields_for("uchar", "raw", false) +
                              "space: left-posterior-superior\nspace directions: (0.6,0.8,0) "
                              "( 0, 2, 0 ) (0,0,-4)\nspace origin: (1,2,3)\n",
                          data));
  ASSERT_TRUE(b.ok()) << b.error().message;
  EXPECT_NEAR(b->spacing[0], 1.0, 1e-12);
  EXPECT_EQ(b->spacing[1], 2.0);
  EXPECT_EQ(b->spacing[2], 4.0);
}

TEST(LoadNrrd, FourAxesWithLeadingOne) {
  const std::string fields = "type: uchar\ndimension: 4\nsizes: 1 4 3 2\nencoding: raw\n";
  auto a = load_nrrd(nrrd(fields + "space dimension: 3\nspace directions: none (1,0,0) (0,1,0) "
                                   "(0,0,2)\nkinds: scalar domain domain domain\n",
                          Bytes(24, 7)));
  ASSERT_TRUE(a.ok()) << a.error().message;
  EXPECT_EQ(a->dims, (std::array<int, 3>{4, 3, 2}));
  EXPECT_EQ(a->spacing, (std::array<double, 3>{1, 1, 2}));
  auto b = load_nrrd(nrrd(fields + "spacings: nan 1 1 2\n", Bytes(24)));
  ASSERT_TRUE(b.ok()) << b.error().message;
  EXPECT_EQ(b->spacing, (std::array<double, 3>{1, 1, 2}));
  EXPECT_ERROR(
      load_nrrd(nrrd("type: uchar\ndimension: 4\nsizes: 3 4 3 2\nencoding: raw\n", Bytes(72))),
      "unsupported", "sizes");
}

TEST(LoadNrrd, CrlfCommentsKeyValuesAndIgnoredFields) {
  const std::string text =
      "NRRD0005\r\n# a comment\r\ncontent: test\r\nType: uchar\r\ndimension: 3\r\n"
      "sizes: 2 1 1\r\nencoding: raw\r\nmodality:=CT\r\nmin: 0\r\nunits: \"mm\" \"mm\" \"mm\"\r\n"
      "\r\n";
  auto volume = load_nrrd(bytes_of(text) + Bytes{5, 6});
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  EXPECT_EQ(volume->values, (std::vector<float>{5, 6}));
}

TEST(LoadNrrd, ZlibAndMultiMemberGzip) {
  const Bytes data = pack(std::vector<std::uint16_t>(24, 513), true);
  auto a = load_nrrd(nrrd(fields_for("ushort", "gzip", true), zlib_compress(data)));
  ASSERT_TRUE(a.ok()) << a.error().message;
  EXPECT_EQ(a->values, std::vector<float>(24, 513));
  const Bytes half(data.begin(), data.begin() + 20), rest(data.begin() + 20, data.end());
  auto b = load_nrrd(nrrd(fields_for("ushort", "gzip", true), gzip(half) + gzip(rest)));
  ASSERT_TRUE(b.ok()) << b.error().message;
  EXPECT_EQ(b->values, a->values);
}

TEST(LoadNrrd, MalformedHeaders) {
  const std::string good = fields_for("uchar", "raw", false);
  EXPECT_ERROR(load_nrrd(bytes_of("NRRD0004\n" + good)), "invalid_value", "body");  // no end
  EXPECT_ERROR(load_nrrd(bytes_of("NRRD0004\n" + good + "# " + std::string(70000, 'x'))),
               "invalid_value", "body");
  EXPECT_ERROR(load_nrrd(nrrd(good, Bytes(24), "NRRD0009")), "unsupported", "body");
  EXPECT_ERROR(load_nrrd(nrrd(good, Bytes(24), "NRRD0004 extra")), "unsupported", "body");
  EXPECT_ERROR(load_nrrd(nrrd(good + "this line has no colon\n", Bytes(24))), "invalid_value",
               "body");
  EXPECT_ERROR(load_nrrd(nrrd(good + "type: uchar\n", Bytes(24))), "invalid_value", "type");
  const std::string detached =
      "detached NRRD headers are not accepted over an upload; send the data inline";
  for (const std::string& text :
       {"NRRD0004\n" + good + "data file: volume.raw\n\n", "NRRD0004\n" + good + "datafile: a.raw",
        std::string("NRRD0004\ndata file: LIST\nslice0.raw\n")}) {
    auto volume = load_nrrd(bytes_of(text));
    EXPECT_ERROR(volume, "unsupported", "body");
    EXPECT_EQ(volume.error().message, detached);
  }
}

TEST(LoadNrrd, FieldsThatMakeNoSense) {
  const auto load = [](const std::string& type, const std::string& dimension,
                       const std::string& sizes, const std::string& encoding,
                       const std::string& extra = "", const LoadLimits& limits = {}) {
    return load_nrrd(nrrd("type: " + type + "\ndimension: " + dimension + "\nsizes: " + sizes +
                              "\nencoding: " + encoding + "\n" + extra,
                          Bytes(24)),
                     limits);
  };
  EXPECT_ERROR(load("quaternion", "3", "4 3 2", "raw"), "invalid_value", "type");
  EXPECT_ERROR(load("block", "3", "4 3 2", "raw"), "unsupported", "type");
  EXPECT_ERROR(load("uchar", "2", "4 6", "raw"), "unsupported", "dimension");
  EXPECT_ERROR(load("uchar", "three", "4 3 2", "raw"), "invalid_value", "dimension");
  EXPECT_ERROR(load("uchar", "3", "4 -3 2", "raw"), "out_of_range", "sizes");
  EXPECT_ERROR(load("uchar", "3", "4 0 2", "raw"), "out_of_range", "sizes");
  EXPECT_ERROR(load("uchar", "3", "4 3", "raw"), "invalid_value", "sizes");
  EXPECT_ERROR(load("uchar", "3", "4 3 x", "raw"), "invalid_value", "sizes");
  EXPECT_ERROR(load("uchar", "3", "4 3 99999999999999999999", "raw"), "out_of_range", "sizes");
  EXPECT_ERROR(load("float", "3", "65536 65536 65536", "raw"), "out_of_range", "sizes");
  LoadLimits many_voxels = relaxed();
  many_voxels.max_decoded_bytes = LoadLimits{}.max_decoded_bytes;
  EXPECT_ERROR(load("float", "3", "65536 65536 65536", "raw", "", many_voxels), "too_large",
               "sizes");
  EXPECT_ERROR(load("float", "3", "65536 65536 65536", "raw", "", relaxed()), "size_mismatch",
               "body");
  EXPECT_ERROR(load("uchar", "3", "4 3 2", "foo"), "invalid_value", "encoding");
  for (const char* encoding : {"ascii", "hex", "bzip2"}) {
    EXPECT_ERROR(load("uchar", "3", "4 3 2", encoding), "unsupported", "encoding");
  }
  EXPECT_ERROR(load("short", "3", "4 3 1", "raw", "endian: middle\n"), "invalid_value", "endian");
  EXPECT_ERROR(load("uchar", "3", "4 3 2", "raw", "byte skip: 16\n"), "unsupported", "byte skip");
  EXPECT_TRUE(load("uchar", "3", "4 3 2", "raw", "byte skip: 0\n").ok());
  EXPECT_ERROR(load("uchar", "3", "4 3 2", "raw", "spacings: 1 0 1\n"), "out_of_range", "spacings");
  EXPECT_ERROR(load("uchar", "3", "4 3 2", "raw", "spacings: 1 1\n"), "invalid_value", "spacings");
  EXPECT_ERROR(load("uchar", "3", "4 3 2", "raw", "space directions: (1,0,0) (0,1,0)\n"),
               "invalid_value", "space directions");
  EXPECT_ERROR(load("uchar", "3", "4 3 2", "raw", "space directions: (1,0,0) (0,1,0) (0,0,0)\n"),
               "out_of_range", "space directions");
  EXPECT_ERROR(load("uchar", "3", "4 3 2", "raw", "space directions: (1,0,0) (0,a,0) (0,0,1)\n"),
               "invalid_value", "space directions");
  for (const char* missing : {"type", "dimension", "sizes", "encoding"}) {
    std::string fields = fields_for("uchar", "raw", false);
    const auto at = fields.find(std::string(missing) + ":");
    fields.erase(at, fields.find('\n', at) + 1 - at);
    EXPECT_ERROR(load_nrrd(nrrd(fields, Bytes(24))), "missing_field", missing);
  }
}

TEST(LoadNrrd, TruncatedAndCorruptData) {
  auto short_raw = load_nrrd(nrrd(fields_for("ushort", "raw", false), Bytes(47)));
  EXPECT_ERROR(short_raw, "size_mismatch", "body");
  EXPECT_NE(short_raw.error().message.find("47"), std::string::npos);
  EXPECT_NE(short_raw.error().message.find("48"), std::string::npos);
  EXPECT_ERROR(load_nrrd(nrrd(fields_for("ushort", "raw", false), Bytes(49))), "size_mismatch",
               "body");
  const Bytes packed = gzip(Bytes(48, 3));
  EXPECT_ERROR(load_nrrd(nrrd(fields_for("ushort", "gzip", false),
                              Bytes(packed.begin(), packed.begin() + packed.size() / 2))),
               "size_mismatch", "body");
  EXPECT_ERROR(
      load_nrrd(nrrd(fields_for("ushort", "gzip", false), Bytes(packed.begin(), packed.end() - 4))),
      "size_mismatch", "body");  // all samples, no trailer
  auto short_gzip = load_nrrd(nrrd(fields_for("ushort", "gzip", false), gzip(Bytes(40))));
  EXPECT_ERROR(short_gzip, "size_mismatch", "body");
  EXPECT_NE(short_gzip.error().message.find("decodes to 40 bytes"), std::string::npos)
      << short_gzip.error().message;
  EXPECT_ERROR(load_nrrd(nrrd(fields_for("ushort", "gzip", false), Bytes(48, 0x55))),
               "invalid_value", "body");
}

TEST(LoadNrrd, GzipBombStopsAtTheDeclaredSize) {
  // 64 MiB of zeros (about 64 KiB compressed) declared as 16^3 uchar: inflation stops after
  // 4096 bytes and one probe byte; no buffer is sized by what the stream would produce.
  const Bytes bomb =
      nrrd(fields_for("uchar", "gzip", false, "16 16 16"), gzip(Bytes(1 << 16), 1024));
  g_largest = 0;
  g_tracking = true;
  const auto start = std::chrono::steady_clock::now();
  auto volume = load_nrrd(bomb);
  const auto elapsed = std::chrono::steady_clock::now() - start;
  g_tracking = false;
  EXPECT_ERROR(volume, "size_mismatch", "body");
  EXPECT_NE(volume.error().message.find("more than the 4096 bytes"), std::string::npos);
  EXPECT_GE(g_largest.load(), 4096u);  // the tracker saw the declared-size buffer
  EXPECT_LT(g_largest.load(), std::size_t(1) << 20);
  EXPECT_LT(elapsed, std::chrono::seconds(1));
  // A declared size beyond max_decoded_bytes is refused before anything is inflated.
  LoadLimits limits;
  limits.max_decoded_bytes = 1 << 20;
  EXPECT_ERROR(
      load_nrrd(nrrd(fields_for("float", "gzip", false, "128 128 128"), gzip(Bytes(16))), limits),
      "too_large", "sizes");
}

TEST(LoadNrrd, RejectsNonFiniteValues) {
  std::vector<float> values(24, 1.0f);
  values[4 + 4 * 2] = std::numeric_limits<float>::quiet_NaN();  // voxel (0, 0, 1)
  auto bad = load_nrrd(nrrd(fields_for("float", "gzip", true), gzip(pack(values, true))));
  EXPECT_ERROR(bad, "invalid_value", "body");
  EXPECT_NE(bad.error().message.find("(0,0,1)"), std::string::npos) << bad.error().message;
  // A double beyond float32's range would become infinite.
  EXPECT_ERROR(load_nrrd(nrrd(fields_for("double", "raw", false, "1 1 1"),
                              pack(std::vector<double>{1e300}, false))),
               "invalid_value", "body");
}

// ---- detection and content hashes ----

TEST(LoadVolumeBytes, DetectsTheFormat) {
  const Bytes file = nrrd(fields_for("uchar", "raw", false), Bytes(24, 9));
  auto a = load_volume_bytes(file, std::nullopt);
  ASSERT_TRUE(a.ok()) << a.error().message;
  EXPECT_EQ(a->dims, (std::array<int, 3>{4, 3, 2}));
  auto b = load_volume_bytes(file, raw({1, 1, 1}, "uint8"));  // content wins over parameters
  ASSERT_TRUE(b.ok()) << b.error().message;
  EXPECT_EQ(b->id, a->id);
  auto c = load_volume_bytes(Bytes(24, 9), raw({4, 3, 2}, "uint8"));
  ASSERT_TRUE(c.ok()) << c.error().message;
  auto d = load_volume_bytes(Bytes(24, 9), std::nullopt);
  EXPECT_ERROR(d, "unsupported_media_type", "body");
  EXPECT_NE(d.error().message.find("raw volumes need the dims and dtype query parameters"),
            std::string::npos)
      << d.error().message;
}

TEST(ContentHash, PinnedSerialization) {
  RawParams params = raw({2, 2, 1}, "uint8");
  params.spacing = {1, 1, 2.5};
  auto volume = load_raw(Bytes{0, 1, 2, 255}, params);
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  // sha256("penumbra-volume-v1" + u32le(2,2,1) + f64le(1,1,2.5) + "uint8" + f32le(0,1,2,255)).
  EXPECT_EQ(volume->id, "1ea1df2bc2603e3663137415a06aaad7918c54772dd251d23c8cb1a5445ad77c");
}

TEST(ContentHash, SameDataSameIdInAnyFormat) {
  Bytes samples;
  for (int i = 0; i < 24; ++i) samples.push_back(std::uint8_t(i * 11));
  RawParams params = raw({4, 3, 2}, "uint8");
  params.spacing = {1, 1, 2};
  auto from_raw = load_raw(samples, params);
  auto from_nrrd = load_nrrd(nrrd(
      fields_for("unsigned char", "gzip", false) + "space directions: (1,0,0) (0,1,0) (0,0,2)\n",
      gzip(samples)));
  ASSERT_TRUE(from_raw.ok() && from_nrrd.ok());
  EXPECT_EQ(from_raw->id, from_nrrd->id);

  const std::vector<std::uint16_t> wide(24, 40000);
  auto raw16 = load_raw(pack(wide, true), raw({4, 3, 2}, "uint16", true));
  auto nrrd16 = load_nrrd(nrrd(fields_for("ushort", "raw", false), pack(wide, false)));
  ASSERT_TRUE(raw16.ok() && nrrd16.ok());
  EXPECT_EQ(raw16->id, nrrd16->id);

  params.spacing = {1, 1, 2.5};  // spacing differs
  EXPECT_NE(load_raw(samples, params)->id, from_raw->id);
  EXPECT_NE(load_raw(samples, raw({2, 3, 4}, "uint8"))->id,  // dims differ
            load_raw(samples, raw({4, 3, 2}, "uint8"))->id);
  const std::vector<float> as_float(samples.begin(), samples.end());  // dtype differs
  EXPECT_NE(load_raw(pack(as_float, false), raw({4, 3, 2}, "float32"))->id,
            load_raw(samples, raw({4, 3, 2}, "uint8"))->id);
}

// Collects what a streaming load hands its sink.
struct CollectingSink : VolumeSink {
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> spacing{0, 0, 0};
  Dtype dtype = Dtype::float32;
  int begins = 0;
  std::vector<std::size_t> slice_sizes;
  std::vector<float> values;
  Status begin(const std::array<int, 3>& d, const std::array<double, 3>& s, Dtype t) override {
    ++begins;
    dims = d;
    spacing = s;
    dtype = t;
    return Ok{};
  }
  Status write(std::span<const float> slice) override {
    slice_sizes.push_back(slice.size());
    values.insert(values.end(), slice.begin(), slice.end());
    return Ok{};
  }
};

// A load into a sink hands it, one z-slice at a time, exactly the values the same load puts in
// memory, and returns that load's volume without them: the same dims, spacing, range and id,
// whole or box-averaged, raw or NRRD.
TEST(LoadIntoASink, GivesTheValuesOfTheLoadInMemoryOneSliceAtATime) {
  Bytes samples;
  for (int i = 0; i < 10 * 7 * 5; ++i) samples.push_back(std::uint8_t((i * 37) % 251));
  for (bool shrink : {false, true}) {
    SCOPED_TRACE(shrink ? "downsampled" : "whole");
    LoadOptions options;
    options.raw = raw({10, 7, 5}, "uint8");
    if (shrink) options.limits.max_voxels = 60;
    const Bytes file = nrrd("type: uchar\ndimension: 3\nsizes: 10 7 5\nencoding: raw\n", samples);
    for (const Bytes* body : {static_cast<const Bytes*>(&samples), &file}) {
      auto in_memory = load_volume_bytes(*body, options);
      ASSERT_TRUE(in_memory.ok()) << in_memory.error().message;
      CollectingSink sink;
      LoadOptions streamed = options;
      streamed.sink = &sink;
      auto volume = load_volume_bytes(*body, streamed);
      ASSERT_TRUE(volume.ok()) << volume.error().message;
      EXPECT_TRUE(volume->values.empty());
      EXPECT_EQ(sink.begins, 1);
      EXPECT_EQ(sink.dims, in_memory->dims);
      EXPECT_EQ(sink.spacing, in_memory->spacing);
      EXPECT_EQ(sink.dtype, in_memory->dtype);
      EXPECT_EQ(sink.values, in_memory->values);
      EXPECT_EQ(sink.slice_sizes.size(), std::size_t(in_memory->dims[2]));
      for (std::size_t n : sink.slice_sizes)
        EXPECT_EQ(n, std::size_t(in_memory->dims[0]) * std::size_t(in_memory->dims[1]));
      EXPECT_EQ(volume->dims, in_memory->dims);
      EXPECT_EQ(volume->downsample, in_memory->downsample);
      EXPECT_EQ(volume->range, in_memory->range);
      EXPECT_EQ(volume->id, in_memory->id);
      EXPECT_EQ(volume->format, in_memory->format);
    }
  }
}

// A sink's error stops the load and is what the load returns.
TEST(LoadIntoASink, ASinkErrorStopsTheLoad) {
  struct Refusing : CollectingSink {
    Status write(std::span<const float> slice) override {
      (void)CollectingSink::write(slice);
      if (slice_sizes.size() == 2) return Error{"storage_full", "no room", ""};
      return Ok{};
    }
  } sink;
  LoadOptions options;
  options.raw = raw({4, 3, 6}, "uint8");
  options.sink = &sink;
  auto volume = load_volume_bytes(Bytes(72, 1), options);
  ASSERT_FALSE(volume.ok());
  EXPECT_EQ(volume.error().code, "storage_full");
  EXPECT_EQ(sink.slice_sizes.size(), 2u);
}

}  // namespace
}  // namespace penumbra::formats
