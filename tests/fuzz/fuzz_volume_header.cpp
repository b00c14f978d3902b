// Volume bodies as an upload or an allowlisted path delivers them: load_volume_bytes with
// LoadOptions, which detects NRRD (attached or detached header; raw and gzip encodings),
// NIfTI-1/2 (.nii and .nii.gz, through inflate_range) and falls back to raw samples described
// by parameters. DICOM, zip and OpenVDB answer "unsupported" (fuzz_stubs.cpp).
//
// Input layout: bytes are the body, except that a body starting with "raw " has a first line
//   raw DIMS DTYPE SPACING ENDIAN\n      (each word optional; "-" leaves it out)
// that goes through parse_raw_params (the daemon's query parameters) before the rest is loaded
// as raw samples. The NIfTI volume index is 0, except -1 for lengths 7 mod 8 and 1 for 6 mod 8.
//
// Limits are small (at most 1 Ki voxels and 32 per axis loaded, so sources beyond that are
// downsampled; 1 Mi source voxels, 1 MiB decoded) so a header declaring huge sizes costs an
// error, not gigabytes. On success the Volume must keep
// the loaders' promise: dims within the limits, values.size() == voxel count, values finite,
// range = [min, max], spacing finite and > 0. A detached NRRD may read files in its data
// folder only: a file beside that folder holds 0xA5 bytes, and a volume read from it aborts.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/formats/loaders.h"

namespace {
using namespace penumbra::formats;

LoadOptions g_options;
bool g_verbose = false;

[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "fuzz_volume_header: invariant broken: %s\n", what);
  std::abort();
}

void write_file(const std::filesystem::path& path, std::size_t n, std::uint8_t (*byte)(std::size_t)) {
  std::ofstream out(path, std::ios::binary);
  for (std::size_t i = 0; i < n; ++i) out.put(char(byte(i)));
}

std::optional<std::string> word(std::string_view& line) {
  while (!line.empty() && line.front() == ' ') line.remove_prefix(1);
  if (line.empty()) return std::nullopt;
  const std::size_t end = std::min(line.find(' '), line.size());
  std::string w(line.substr(0, end));
  line.remove_prefix(end);
  if (w == "-") return std::nullopt;
  return w;
}

void check(const Volume& v, const LoadLimits& limits, bool detached) {
  for (int d : v.dims)
    if (d < 1 || d > limits.max_dim) fail("a dimension outside 1..max_dim");
  if (v.voxel_count() > limits.max_voxels) fail("more voxels than max_voxels");
  if (v.values.size() != v.voxel_count()) fail("values.size() != voxel count");
  for (double s : v.spacing)
    if (!std::isfinite(s) || !(s > 0)) fail("spacing not finite and > 0");
  float lo = v.values.empty() ? 0.f : v.values[0], hi = lo;
  bool all_secret = !v.values.empty();
  for (float x : v.values) {
    if (!std::isfinite(x)) fail("a value is not finite");
    lo = std::min(lo, x);
    hi = std::max(hi, x);
    all_secret = all_secret && x == float(0xA5);
  }
  if (v.range[0] != lo || v.range[1] != hi) fail("range is not [min, max] of the values");
  if (detached && all_secret) fail("a detached header read a file outside its data folder");
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  g_verbose = std::getenv("PENUMBRA_FUZZ_VERBOSE") != nullptr;
  // Loaded volumes small enough that modest inputs already take the downsampling path.
  g_options.limits.max_voxels = 1024;
  g_options.limits.max_dim = 32;
  g_options.limits.max_decoded_bytes = 1u << 20;
  g_options.limits.max_source_voxels = 1u << 20;
  g_options.limits.max_source_dim = 4096;
  g_options.limits.max_files = 16;
  // A data folder for detached headers ("data file: d.raw"), and a file beside it that they
  // must not reach ("../secret.raw").
  const auto root = std::filesystem::temp_directory_path() /
                    ("penumbra-fuzz-" + std::to_string(::getpid()));
  std::filesystem::create_directories(root / "data");
  write_file(root / "data" / "d.raw", 4096, [](std::size_t i) { return std::uint8_t(i & 0x7f); });
  write_file(root / "secret.raw", 4096, [](std::size_t) { return std::uint8_t(0xA5); });
  g_options.data_dir = root / "data";
  static std::filesystem::path g_root = root;  // removed when the run ends normally
  std::atexit([] {
    std::error_code ec;
    std::filesystem::remove_all(g_root, ec);
  });
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::span<const std::uint8_t> body(data, size);
  LoadOptions options = g_options;
  options.volume_index = size % 8 == 7 ? -1 : size % 8 == 6 ? 1 : 0;

  const std::string_view text(reinterpret_cast<const char*>(data), size);
  if (text.starts_with("raw ")) {
    const std::size_t eol = std::min(text.find('\n'), text.size());
    std::string_view line = text.substr(4, eol - 4);
    const auto dims = word(line), dtype = word(line), spacing = word(line), endian = word(line);
    auto params = parse_raw_params(dims, dtype, spacing, endian, options.limits);
    if (!params) return 0;
    options.raw = *params;
    body = body.subspan(std::min(eol + 1, size));
  }

  const auto volume = load_volume_bytes(body, options);
  if (g_verbose) {  // PENUMBRA_FUZZ_VERBOSE=1: what each input gave (seeds, reproducing)
    if (volume)
      std::fprintf(stderr, "ok %s %dx%dx%d\n", volume->format.c_str(), volume->dims[0],
                   volume->dims[1], volume->dims[2]);
    else
      std::fprintf(stderr, "error %s: %s\n", volume.error().code.c_str(),
                   volume.error().message.c_str());
  }
  if (volume) {
    const bool detached = text.find("data file") != text.npos || text.find("datafile") != text.npos;
    check(*volume, options.limits, detached);
  }
  return 0;
}
