// Hostile and inconsistent headers for the NIfTI, DICOM, zip and OpenVDB loaders (sizes that
// overflow, negative dims, wrong byte counts, gzip bombs), and downsampling of volumes larger
// than the load limits: each gives a clear error or a reported factor, never a crash or an
// allocation beyond the limits.
#include <gtest/gtest.h>
#include <zlib.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <new>
#include <numeric>
#include <vector>

#include "penumbra/formats/loaders.h"

// The largest single allocation while `g_tracking` is set.
namespace {
std::atomic<bool> g_tracking{false};
std::atomic<std::size_t> g_largest{0};
}  // namespace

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

template <class T>
void put(Bytes& bytes, std::size_t offset, T value) {
  std::memcpy(bytes.data() + offset, &value, sizeof(T));  // little-endian hosts (x86, arm)
}

// A NIfTI-1 .nii: 348-byte header, 4 bytes of extension flag, then `data`.
struct Nifti1 {
  std::array<std::int16_t, 8> dim{3, 4, 3, 2, 1, 1, 1, 1};
  std::int16_t datatype = 2, bitpix = 8;
  std::array<float, 8> pixdim{1, 1, 1, 1, 1, 1, 1, 1};
  float vox_offset = 352, slope = 0, inter = 0;
  std::string magic = std::string("n+1\0", 4);

  Bytes bytes(const Bytes& data) const {
    Bytes out(352, 0);
    put<std::int32_t>(out, 0, 348);
    for (int i = 0; i < 8; ++i) put(out, 40 + 2 * i, dim[i]);
    put(out, 70, datatype);
    put(out, 72, bitpix);
    for (int i = 0; i < 8; ++i) put(out, 76 + 4 * i, pixdim[i]);
    put(out, 108, vox_offset);
    put(out, 112, slope);
    put(out, 116, inter);
    std::memcpy(out.data() + 344, magic.data(), 4);
    out.resize(352 + data.size());
    std::copy(data.begin(), data.end(), out.begin() + 352);
    return out;
  }
};

// A NIfTI-2 header with 64-bit dims.
Bytes nifti2(const std::array<std::int64_t, 8>& dim, std::int16_t datatype, std::int16_t bitpix,
             const Bytes& data) {
  Bytes out(544, 0);
  put<std::int32_t>(out, 0, 540);
  std::memcpy(out.data() + 4, "n+2\0\r\n\032\n", 8);
  put(out, 12, datatype);
  put(out, 14, bitpix);
  for (int i = 0; i < 8; ++i) put(out, 16 + 8 * i, dim[i]);
  for (int i = 0; i < 8; ++i) put(out, 104 + 8 * i, 1.0);
  put<std::int64_t>(out, 168, 544);
  out.resize(544 + data.size());
  std::copy(data.begin(), data.end(), out.begin() + 544);
  return out;
}

// gzip of `head` followed by `zeros` zero bytes, streamed (a bomb never exists uncompressed).
Bytes gzip_with_zeros(const Bytes& head, std::size_t zeros) {
  z_stream stream{};
  EXPECT_EQ(deflateInit2(&stream, 9, Z_DEFLATED, 31, 9, Z_DEFAULT_STRATEGY), Z_OK);
  Bytes out, chunk(1 << 16);
  const Bytes block(1 << 20, 0);
  const auto feed = [&](const std::uint8_t* data, std::size_t size, int flush) {
    stream.next_in = const_cast<Bytef*>(data);
    stream.avail_in = uInt(size);
    int status = Z_OK;
    do {
      stream.next_out = chunk.data();
      stream.avail_out = uInt(chunk.size());
      status = deflate(&stream, flush);
      out.insert(out.end(), chunk.data(), chunk.data() + (chunk.size() - stream.avail_out));
    } while (stream.avail_out == 0 || (flush == Z_FINISH && status != Z_STREAM_END));
  };
  feed(head.data(), head.size(), Z_NO_FLUSH);
  for (std::size_t left = zeros; left > 0;) {
    const std::size_t n = std::min(left, block.size());
    left -= n;
    feed(block.data(), n, left == 0 ? Z_FINISH : Z_NO_FLUSH);
  }
  if (zeros == 0) feed(nullptr, 0, Z_FINISH);
  deflateEnd(&stream);
  return out;
}

void expect_error(const Result<Volume>& result, const std::string& code,
                  const std::string& field = "") {
  ASSERT_FALSE(result.ok()) << "expected " << code;
  EXPECT_EQ(result.error().code, code) << result.error().message;
  if (!field.empty()) {
    EXPECT_EQ(result.error().field, field) << result.error().message;
  }
  EXPECT_FALSE(result.error().message.empty());
}

Bytes ramp(std::size_t n) {
  Bytes out(n);
  std::iota(out.begin(), out.end(), std::uint8_t(0));
  return out;
}

TEST(NiftiHeaders, GoodOneLoads) {
  Nifti1 header;
  header.pixdim = {1, 0.5f, 2, 3, 1, 1, 1, 1};
  auto volume = load_volume_bytes(header.bytes(ramp(24)), LoadOptions{});
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  EXPECT_EQ(volume->dims, (std::array<int, 3>{4, 3, 2}));
  EXPECT_EQ(volume->spacing, (std::array<double, 3>{0.5, 2, 3}));
  EXPECT_EQ(volume->dtype, Dtype::uint8);
  EXPECT_EQ(volume->at(3, 2, 1), 23.0f);
  header.slope = 2.0f;
  header.inter = -1.0f;
  auto scaled = load_nifti(header.bytes(ramp(24)));
  ASSERT_TRUE(scaled.ok()) << scaled.error().message;
  EXPECT_EQ(scaled->dtype, Dtype::float32);
  EXPECT_EQ(scaled->at(3, 2, 1), 45.0f);
  EXPECT_EQ(scaled->range, (std::array<float, 2>{-1.0f, 45.0f}));
}

TEST(NiftiHeaders, FieldsThatMakeNoSense) {
  const auto load = [](const Nifti1& header, const Bytes& data = ramp(24), int index = 0) {
    LoadOptions options;
    options.volume_index = index;
    return load_volume_bytes(header.bytes(data), options);
  };
  Nifti1 h;
  h.dim[0] = 0;
  expect_error(load(h), "invalid_value", "dim");
  h.dim[0] = 8;
  expect_error(load(h), "invalid_value", "dim");
  h = {};
  h.dim[1] = -4;
  expect_error(load(h), "out_of_range", "dim");
  h = {};
  h.dim[2] = 0;
  expect_error(load(h), "out_of_range", "dim");
  h = {};
  h.bitpix = 16;
  expect_error(load(h), "invalid_value", "bitpix");
  h = {};
  h.datatype = 128;  // RGB24
  h.bitpix = 24;
  expect_error(load(h), "unsupported", "datatype");
  h = {};
  h.datatype = 12345;
  expect_error(load(h), "unsupported", "datatype");
  for (float offset : {100.0f, 352.5f, NAN, 1e12f, -352.0f}) {
    SCOPED_TRACE(offset);
    h = {};
    h.vox_offset = offset;
    expect_error(load(h), "invalid_value", "vox_offset");
  }
  for (float size : {0.0f, NAN, INFINITY}) {
    h = {};
    h.pixdim[2] = size;
    expect_error(load(h), "out_of_range", "pixdim");
  }
  h = {};
  h.dim = {4, 4, 3, 2, 2, 1, 1, 1};  // two volumes of 24 voxels
  ASSERT_TRUE(load(h, ramp(48), 1).ok());
  EXPECT_EQ(load(h, ramp(48), 1)->at(0, 0, 0), 24.0f);
  expect_error(load(h, ramp(48), 2), "out_of_range", "volume");
  expect_error(load(h, ramp(48), -1), "out_of_range", "volume");
  h.dim = {5, 4, 3, 2, 1, 3, 1, 1};  // a 5th axis
  expect_error(load(h, ramp(72)), "unsupported", "dim");
  h = {};
  h.magic = std::string("ni1\0", 4);
  expect_error(load(h), "unsupported", "magic");
  h.magic = std::string(4, '\0');  // ANALYZE 7.5: not taken for NIfTI, so not claimed at all
  expect_error(load(h), "unsupported_media_type", "body");
  expect_error(load_nifti(h.bytes(ramp(24))), "unsupported", "magic");
}

TEST(NiftiHeaders, WrongByteCounts) {
  const Nifti1 h;
  expect_error(load_nifti(h.bytes(ramp(23))), "size_mismatch", "body");
  const Bytes whole = h.bytes(ramp(24));
  expect_error(load_nifti(Bytes(whole.begin(), whole.begin() + 200)), "size_mismatch", "body");
  expect_error(load_nifti(gzip_with_zeros(h.bytes(ramp(20)), 0)), "size_mismatch", "body");
  // Big-endian headers read the same.
  Bytes swapped = h.bytes(ramp(24));
  const auto swap_at = [&](std::size_t offset, std::size_t size) {
    std::reverse(swapped.begin() + std::ptrdiff_t(offset),
                 swapped.begin() + std::ptrdiff_t(offset + size));
  };
  swap_at(0, 4);
  for (int i = 0; i < 8; ++i) swap_at(40 + 2 * std::size_t(i), 2);
  swap_at(70, 2);
  swap_at(72, 2);
  for (int i = 0; i < 8; ++i) swap_at(76 + 4 * std::size_t(i), 4);
  swap_at(108, 4);
  auto big = load_volume_bytes(swapped, LoadOptions{});
  ASSERT_TRUE(big.ok()) << big.error().message;
  EXPECT_EQ(big->dims, (std::array<int, 3>{4, 3, 2}));
}

TEST(NiftiHeaders, SizesThatOverflowNeverAllocate) {
  g_largest = 0;
  g_tracking = true;
  // 2^40 per axis: 2^120 voxels must not wrap to something small.
  const std::int64_t huge = std::int64_t(1) << 40;
  expect_error(
      load_volume_bytes(nifti2({3, huge, huge, huge, 1, 1, 1, 1}, 2, 8, Bytes(64)), LoadOptions{}),
      "out_of_range", "dim");
  expect_error(load_nifti(nifti2({3, INT64_MAX, 2, 2, 1, 1, 1, 1}, 2, 8, Bytes(64))),
               "out_of_range", "dim");
  expect_error(load_nifti(nifti2({3, -1, 2, 2, 1, 1, 1, 1}, 2, 8, Bytes(64))), "out_of_range",
               "dim");
  // 2048^3 int16 is within the source voxel limit but 16 GiB of samples: refused by size.
  expect_error(load_nifti(nifti2({3, 2048, 2048, 2048, 1, 1, 1, 1}, 4, 16, Bytes(64))), "too_large",
               "dim");
  // A 4-D file with 2^40 volumes: only the chosen volume matters, and it is not there.
  expect_error(load_nifti(nifti2({4, 4, 3, 2, huge, 1, 1, 1}, 2, 8, Bytes(10))), "size_mismatch",
               "body");
  g_tracking = false;
  EXPECT_LT(g_largest.load(), std::size_t(1) << 20);
}

TEST(NiftiHeaders, GzipBombsStopAtTheVolume) {
  // The header promises 32^3 uint8; the stream then holds 256 MiB more zeros. Only the
  // volume is inflated, and nothing near the bomb's size is allocated.
  Nifti1 h;
  h.dim = {3, 32, 32, 32, 1, 1, 1, 1};
  const Bytes bomb = gzip_with_zeros(h.bytes(Bytes(32 * 32 * 32, 7)), 256u << 20);
  g_largest = 0;
  g_tracking = true;
  auto volume = load_volume_bytes(bomb, LoadOptions{});
  g_tracking = false;
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  EXPECT_EQ(volume->range, (std::array<float, 2>{7.0f, 7.0f}));
  EXPECT_LT(g_largest.load(), std::size_t(4) << 20);

  // A small stream claiming 512^3 float32 (512 MiB, within the limits): the buffer grows
  // with what actually arrives, so the error costs little.
  h.dim = {3, 512, 512, 512, 1, 1, 1, 1};
  h.datatype = 16;
  h.bitpix = 32;
  g_largest = 0;
  g_tracking = true;
  auto short_stream = load_volume_bytes(gzip_with_zeros(h.bytes({}), 1u << 20), LoadOptions{});
  g_tracking = false;
  expect_error(short_stream, "size_mismatch", "body");
  EXPECT_LT(g_largest.load(), std::size_t(8) << 20);
  // Corrupt deflate data.
  Bytes corrupt = gzip_with_zeros(h.bytes({}), 4096);
  for (std::size_t i = 20; i < corrupt.size() - 8; ++i) corrupt[i] ^= 0x5a;
  EXPECT_FALSE(load_volume_bytes(corrupt, LoadOptions{}).ok());
}

TEST(DicomHeaders, HostileFilesGiveErrors) {
  std::ifstream in("/usr/lib/python3/dist-packages/pydicom/data/test_files/CT_small.dcm",
                   std::ios::binary);
  const Bytes real((std::istreambuf_iterator<char>(in)), {});
  ASSERT_GT(real.size(), 1000u);
  // Rows (0028,0010) and Columns (0028,0011), explicit VR little endian "US", length 2.
  const auto patch = [&](std::uint16_t element, std::uint16_t value) {
    Bytes out = real;
    const std::uint8_t tag[] = {0x28, 0x00, std::uint8_t(element), 0x00, 'U', 'S', 2, 0};
    auto it = std::search(out.begin(), out.end(), std::begin(tag), std::end(tag));
    EXPECT_NE(it, out.end());
    if (it != out.end()) std::memcpy(&*(it + 8), &value, 2);
    return out;
  };
  g_largest = 0;
  g_tracking = true;
  auto huge = load_volume_bytes(patch(0x11, 65535), LoadOptions{});
  auto huger = load_dicom(patch(0x10, 65535));
  g_tracking = false;
  EXPECT_FALSE(huge.ok());
  EXPECT_FALSE(huger.ok());
  EXPECT_LT(g_largest.load(), std::size_t(64) << 20);  // never sized from the header
  EXPECT_FALSE(load_dicom(patch(0x10, 0)).ok());
  // The preamble and magic, then garbage.
  Bytes garbage(4096);
  for (std::size_t i = 0; i < garbage.size(); ++i) garbage[i] = std::uint8_t(i * 131 + 7);
  std::memcpy(garbage.data() + 128, "DICM", 4);
  EXPECT_FALSE(load_volume_bytes(garbage, LoadOptions{}).ok());
  // Random bytes flipped through the header.
  for (std::size_t at = 140; at < 1200; at += 37) {
    Bytes flipped = real;
    flipped[at] ^= 0xff;
    flipped[at + 1] ^= 0x55;
    auto volume = load_dicom(flipped);  // anything but a crash
    if (volume.ok()) {
      EXPECT_EQ(volume->voxel_count(), volume->values.size());
    }
  }
}

TEST(ZipAndVdb, HostileContainersGiveErrors) {
  Bytes zip = {'P', 'K', 3, 4};
  zip.resize(400, 0x41);
  expect_error(load_volume_bytes(zip, LoadOptions{}), "invalid_value", "body");
  Bytes vdb = {' ', 'B', 'D', 'V'};
  vdb.resize(300, 0x13);
  EXPECT_FALSE(load_volume_bytes(vdb, LoadOptions{}).ok());
  expect_error(load_volume_bytes(Bytes{' ', 'B', 'D', 'V'}, LoadOptions{}), "invalid_value");
}

// ---- downsampling ----

Volume ramp_volume(const std::array<int, 3>& dims, const LoadLimits& limits, Dtype* dtype_out) {
  RawParams params;
  params.dims = dims;
  params.dtype = "float32";
  params.spacing = {0.5, 1.0, 2.0};
  std::vector<float> values(static_cast<std::size_t>(dims[0]) * dims[1] * dims[2]);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = float(i % 97) * 0.25f;
  Bytes bytes(values.size() * 4);
  std::memcpy(bytes.data(), values.data(), bytes.size());
  auto volume = load_raw(bytes, params, limits);
  EXPECT_TRUE(volume.ok()) << volume.error().message;
  if (dtype_out) *dtype_out = volume->dtype;
  return volume.ok() ? *volume : Volume{};
}

TEST(Downsample, FactorsFitTheLimits) {
  LoadLimits limits;
  limits.max_dim = 4;
  EXPECT_EQ(downsample_factors({4, 4, 4}, limits), (std::array<int, 3>{1, 1, 1}));
  EXPECT_EQ(downsample_factors({9, 7, 5}, limits), (std::array<int, 3>{3, 2, 2}));
  limits = {};
  limits.max_voxels = 20;
  const auto f = downsample_factors({8, 8, 8}, limits);
  std::uint64_t product = 1;
  for (int a = 0; a < 3; ++a) product *= std::uint64_t((8 + f[a] - 1) / f[a]);
  EXPECT_LE(product, 20u);
  EXPECT_EQ(downsample_factors({1, 1, 1}, limits), (std::array<int, 3>{1, 1, 1}));
  limits.max_voxels = 512ull * 512 * 512;
  limits.max_dim = 2048;
  EXPECT_EQ(downsample_factors({4096, 100, 100}, limits), (std::array<int, 3>{2, 1, 1}));
  EXPECT_EQ(downsample_factors({1024, 1024, 1024}, limits), (std::array<int, 3>{2, 2, 2}));
}

TEST(Downsample, BoxAveragesAndKeepsTheExtent) {
  LoadLimits limits;
  limits.max_dim = 4;
  const std::array<int, 3> source{9, 7, 5};
  const Volume whole = ramp_volume(source, LoadLimits{}, nullptr);
  const Volume small = ramp_volume(source, limits, nullptr);
  EXPECT_EQ(small.downsample, (std::array<int, 3>{3, 2, 2}));
  EXPECT_EQ(small.source_dims, source);
  EXPECT_EQ(small.dims, (std::array<int, 3>{3, 4, 3}));
  for (int a = 0; a < 3; ++a) {
    EXPECT_DOUBLE_EQ(small.dims[a] * small.spacing[a], source[a] * whole.spacing[a]);
  }
  // Each voxel is the mean of its block of source voxels (partial blocks at the far faces).
  for (int z = 0; z < small.dims[2]; ++z)
    for (int y = 0; y < small.dims[1]; ++y)
      for (int x = 0; x < small.dims[0]; ++x) {
        double sum = 0.0;
        int count = 0;
        for (int sz = z * 2; sz < std::min(source[2], z * 2 + 2); ++sz)
          for (int sy = y * 2; sy < std::min(source[1], y * 2 + 2); ++sy)
            for (int sx = x * 3; sx < std::min(source[0], x * 3 + 3); ++sx, ++count)
              sum += whole.at(sx, sy, sz);
        EXPECT_NEAR(small.at(x, y, z), sum / count, 1e-5) << x << "," << y << "," << z;
      }
  EXPECT_GE(small.range[0], whole.range[0]);
  EXPECT_LE(small.range[1], whole.range[1]);
  EXPECT_EQ(small.id, content_hash(small));

  limits.downsample = false;
  RawParams params;
  params.dims = source;
  params.dtype = "uint8";
  expect_error(load_raw(ramp(9 * 7 * 5), params, limits), "out_of_range", "dims");
}

TEST(Downsample, IntegerVolumesStayIntegers) {
  LoadLimits limits;
  limits.max_voxels = 8;
  RawParams params;
  params.dims = {4, 4, 4};
  params.dtype = "uint8";
  auto volume = load_raw(ramp(64), params, limits);
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  EXPECT_EQ(volume->dtype, Dtype::uint8);
  EXPECT_EQ(volume->dims, (std::array<int, 3>{2, 2, 2}));
  for (float v : volume->values) EXPECT_EQ(v, std::round(v));
  EXPECT_EQ(volume->at(0, 0, 0), std::round((0 + 1 + 4 + 5 + 16 + 17 + 20 + 21) / 8.0f));
}

TEST(Downsample, RealNiftiBeyondTheBudget) {
  LoadOptions options;
  options.limits.max_voxels = 4096;
  auto volume =
      load_volume_file("/usr/lib/python3/dist-packages/nibabel/tests/data/anatomical.nii", options);
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  EXPECT_EQ(volume->source_dims, (std::array<int, 3>{33, 41, 25}));
  EXPECT_LE(volume->voxel_count(), 4096u);
  EXPECT_NE(volume->downsample, (std::array<int, 3>{1, 1, 1}));
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(volume->dims[a] * volume->spacing[a], volume->source_dims[a] * 2.0, 1e-9);
  }
}

}  // namespace
}  // namespace penumbra::formats
