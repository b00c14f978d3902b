// The volume store's file format: writing with write(2) loops and fsync, reading with every
// check (see volume_file.h for the layout).
#include "volume_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <system_error>
#include <utility>
#include <vector>

#include "penumbra/formats/loaders.h"
#include "penumbra/formats/sha256.h"

namespace penumbra::store::volume_file {

using formats::Dtype;
using formats::Sha256;
using formats::Volume;
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Payloads are encoded, hashed and written this many values at a time (1-4 MiB), so a
// 512^3 volume never needs a second full-size buffer.
constexpr std::size_t kChunkValues = std::size_t(1) << 20;
constexpr double kMiB = 1024.0 * 1024.0;

// Owns a file descriptor.
class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  int release() { return std::exchange(fd_, -1); }

 private:
  int fd_;
};

std::string describe_errno(int err) {
  return std::error_code(err, std::generic_category()).message();
}

Error io_error(const std::string& what, const fs::path& path, int err) {
  return Error{"io_error", what + " " + path.string() + ": " + describe_errno(err), ""};
}

Error corrupt(const fs::path& path, const std::string& why) {
  return Error{"corrupt_volume", "the volume file " + path.string() + " is corrupt: " + why, ""};
}

Error write_error(int err, const std::string& what, const fs::path& path, std::uint64_t total) {
  if (err != ENOSPC && err != EDQUOT) return io_error(what, path, err);
  char needed[32];
  std::snprintf(needed, sizeof needed, "%.2f", double(total) / kMiB);
  return Error{"storage_full",
               std::string("the data directory has no space for ") + needed + " MiB (" + what +
                   " " + path.string() + ": " + describe_errno(err) + ")",
               ""};
}

// 0, or the errno of the failed write(2).
int write_all(int fd, const void* bytes, std::size_t count) {
  const auto* cursor = static_cast<const std::uint8_t*>(bytes);
  while (count > 0) {
    const ssize_t written = ::write(fd, cursor, count);
    if (written < 0 && errno == EINTR) continue;
    if (written < 0) return errno;
    if (written == 0) return EIO;  // cannot happen for a regular file; never loop forever
    cursor += written;
    count -= std::size_t(written);
  }
  return 0;
}

// 0, the errno of the failed read(2), or -1 at an early end of file.
int read_all(int fd, void* bytes, std::size_t count) {
  auto* cursor = static_cast<std::uint8_t*>(bytes);
  while (count > 0) {
    const ssize_t got = ::read(fd, cursor, count);
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) return errno;
    if (got == 0) return -1;
    cursor += got;
    count -= std::size_t(got);
  }
  return 0;
}

void encode(const float* values, std::size_t count, Dtype dtype, std::vector<std::uint8_t>& out) {
  out.resize(count * bytes_per_value(dtype));
  std::uint8_t* bytes = out.data();
  for (std::size_t i = 0; i < count; ++i) {
    if (dtype == Dtype::uint8) {
      bytes[i] = std::uint8_t(values[i]);
    } else if (dtype == Dtype::uint16) {
      const auto v = std::uint16_t(values[i]);
      bytes[2 * i] = std::uint8_t(v);
      bytes[2 * i + 1] = std::uint8_t(v >> 8);
    } else {
      std::uint32_t bits;
      std::memcpy(&bits, &values[i], 4);
      for (int b = 0; b < 4; ++b) bytes[4 * i + b] = std::uint8_t(bits >> (8 * b));
    }
  }
}

void decode(const std::uint8_t* bytes, std::size_t count, Dtype dtype, float* values) {
  for (std::size_t i = 0; i < count; ++i) {
    if (dtype == Dtype::uint8) {
      values[i] = float(bytes[i]);
    } else if (dtype == Dtype::uint16) {
      values[i] = float(std::uint16_t(bytes[2 * i] | (bytes[2 * i + 1] << 8)));
    } else {
      std::uint32_t bits = 0;
      for (int b = 0; b < 4; ++b) bits |= std::uint32_t(bytes[4 * i + b]) << (8 * b);
      std::memcpy(&values[i], &bits, 4);
    }
  }
}

// Values a file of `dtype` holds exactly: finite, and integers in range for uint8/uint16 (so
// nothing is lost when they are written in their own dtype). `first` numbers the voxels.
Status check_values(std::span<const float> values, Dtype dtype, std::uint64_t first) {
  const float max_integer = dtype == Dtype::uint8 ? 255.0f : 65535.0f;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const float v = values[i];
    const bool ok = dtype == Dtype::float32
                        ? std::isfinite(v)
                        : (v >= 0.0f && v <= max_integer && v == std::floor(v));
    if (!ok) {
      return Error{"invalid_value",
                   "value " + std::to_string(v) + " at voxel " + std::to_string(first + i) +
                       " cannot be stored as " + std::string(to_string(dtype)),
                   "values"};
    }
  }
  return Ok{};
}

std::string header_json(const VolumeInfo& info, std::uint64_t payload_bytes,
                        const std::string& payload_sha256) {
  return json{{"id", info.id},
              {"dims", info.dims},
              {"spacing", info.spacing},
              {"dtype", std::string(to_string(info.dtype))},
              {"range", info.range},
              {"histogram", info.histogram},
              {"voxels", info.voxels},
              {"payload_bytes", payload_bytes},
              {"payload_sha256", payload_sha256}}
      .dump();
}

std::optional<Dtype> parse_dtype(const std::string& name) {
  for (Dtype dtype : {Dtype::uint8, Dtype::uint16, Dtype::float32}) {
    if (to_string(dtype) == name) return dtype;
  }
  return std::nullopt;
}

Result<Header> parse_header(const std::string& text, const fs::path& path) {
  const json doc = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) return corrupt(path, "the header is not JSON");
  Header header;
  VolumeInfo& info = header.info;
  std::uint64_t payload_bytes = 0;
  try {
    info.id = doc.at("id").get<std::string>();
    info.dims = doc.at("dims").get<std::array<int, 3>>();
    info.spacing = doc.at("spacing").get<std::array<double, 3>>();
    const auto dtype = parse_dtype(doc.at("dtype").get<std::string>());
    if (!dtype) return corrupt(path, "unknown dtype in the header");
    info.dtype = *dtype;
    info.range = doc.at("range").get<std::array<float, 2>>();
    info.histogram = doc.at("histogram").get<std::vector<std::uint64_t>>();
    info.voxels = doc.at("voxels").get<std::uint64_t>();
    payload_bytes = doc.at("payload_bytes").get<std::uint64_t>();
    header.payload_sha256 = doc.at("payload_sha256").get<std::string>();
  } catch (const json::exception& e) {
    return corrupt(path, std::string("bad header field (") + e.what() + ")");
  }
  // A volume file is named by its id; a preview copy (<volume id>.preview) by its volume's.
  if (path.extension() == ".pvol" && info.id != path.stem().string())
    return corrupt(path, "the header's id is not the file's");
  if (!is_volume_id(info.id) || !is_volume_id(header.payload_sha256)) {
    return corrupt(path, "malformed id or checksum in the header");
  }
  std::uint64_t voxels = 1;
  for (int n : info.dims) {
    // 2^20 per axis keeps the product far from overflow; no loader accepts more than 8192.
    if (n < 1 || n > (1 << 20)) return corrupt(path, "dims out of range in the header");
    voxels *= std::uint64_t(n);
    if (voxels > (std::uint64_t(1) << 40)) return corrupt(path, "too many voxels in the header");
  }
  for (double s : info.spacing) {
    if (!std::isfinite(s) || s <= 0) return corrupt(path, "bad spacing in the header");
  }
  if (!std::isfinite(info.range[0]) || !std::isfinite(info.range[1]) ||
      info.range[0] > info.range[1] || info.histogram.size() != 256) {
    return corrupt(path, "bad range or histogram in the header");
  }
  if (voxels != info.voxels || payload_bytes != voxels * bytes_per_value(info.dtype)) {
    return corrupt(path, "the header's sizes disagree with its dims and dtype");
  }
  return header;
}

// Reads the preamble and header from the start of an open file of `size` bytes.
Result<Header> read_header_from(int fd, std::uint64_t size, const fs::path& path) {
  if (size < kPreambleBytes) return corrupt(path, "shorter than the file preamble");
  std::uint8_t preamble[kPreambleBytes];
  if (int err = read_all(fd, preamble, sizeof preamble); err != 0) {
    return err < 0 ? corrupt(path, "truncated") : io_error("cannot read", path, err);
  }
  if (std::memcmp(preamble, kMagic, kMagicBytes) != 0) return corrupt(path, "bad magic");
  std::uint32_t header_bytes = 0;
  for (int b = 0; b < 4; ++b) header_bytes |= std::uint32_t(preamble[kMagicBytes + b]) << (8 * b);
  if (header_bytes > kMaxHeaderBytes || kPreambleBytes + header_bytes > size) {
    return corrupt(path, "the header length runs past the end of the file");
  }
  std::string text(header_bytes, '\0');
  if (int err = read_all(fd, text.data(), text.size()); err != 0) {
    return err < 0 ? corrupt(path, "truncated") : io_error("cannot read", path, err);
  }
  auto header = parse_header(text, path);
  if (!header) return header;
  header->header_bytes = header_bytes;
  header->info.file_bytes = size;
  const std::uint64_t expected = file_bytes(header->info, header_bytes);
  if (size != expected) {
    return corrupt(path, "the file is " + std::to_string(size) + " bytes, its header says " +
                             std::to_string(expected));
  }
  return header;
}

Result<std::uint64_t> file_size(int fd, const fs::path& path) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) return io_error("cannot stat", path, errno);
  return std::uint64_t(st.st_size);
}

}  // namespace

std::size_t histogram_bin(float v, float lo, float hi) {
  const double width = double(hi) - double(lo);
  if (!(width > 0)) return 0;
  const double t = (double(v) - double(lo)) / width * 256.0;
  return !(t > 0) ? 0 : t >= 255 ? 255 : std::size_t(t);  // the maximum lands in bin 255
}

std::size_t bytes_per_value(Dtype dtype) {
  switch (dtype) {
    case Dtype::uint8:
      return 1;
    case Dtype::uint16:
      return 2;
    case Dtype::float32:
      return 4;
  }
  return 4;
}

std::uint64_t file_bytes(const VolumeInfo& info, std::size_t header_bytes) {
  return kPreambleBytes + header_bytes + info.voxels * bytes_per_value(info.dtype);
}

Status check_storable(const Volume& volume) {
  for (int n : volume.dims) {
    if (n < 1) return Error{"invalid_value", "every dimension of a volume must be >= 1", "dims"};
  }
  if (volume.values.size() != volume.voxel_count()) {
    return Error{"invalid_value",
                 "the volume has " + std::to_string(volume.values.size()) + " values for " +
                     std::to_string(volume.voxel_count()) + " voxels",
                 "values"};
  }
  for (double s : volume.spacing) {
    if (!std::isfinite(s) || s <= 0) {
      return Error{"invalid_value", "spacing must be finite and > 0", "spacing"};
    }
  }
  return check_values(volume.values, volume.dtype, 0);
}

Result<std::uint64_t> write(const fs::path& path, const Volume& volume, const VolumeInfo& info) {
  const std::size_t count = volume.values.size();
  std::vector<std::uint8_t> chunk;
  // First pass: the payload's checksum, which the header (written first) carries.
  Sha256 sha;
  for (std::size_t at = 0; at < count; at += kChunkValues) {
    encode(volume.values.data() + at, std::min(kChunkValues, count - at), volume.dtype, chunk);
    sha.update(chunk.data(), chunk.size());
  }
  const std::uint64_t payload_bytes = std::uint64_t(count) * bytes_per_value(volume.dtype);
  const std::string header = header_json(info, payload_bytes, sha.hex());
  const std::uint64_t total = kPreambleBytes + header.size() + payload_bytes;

  Fd file(::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644));
  if (file.get() < 0) return write_error(errno, "cannot create", path, total);
  const auto fail = [&](int err, const std::string& what) {
    ::unlink(path.c_str());
    return write_error(err, what, path, total);
  };
  // Reserving the whole file first turns a full disk into one clean error before any byte is
  // written, where the filesystem supports it (ext4, xfs, tmpfs); elsewhere write(2) reports it.
  const int reserved = ::posix_fallocate(file.get(), 0, off_t(total));
  if (reserved != 0 && reserved != EOPNOTSUPP && reserved != EINVAL) {
    return fail(reserved, "cannot reserve space for");
  }
  std::uint8_t preamble[kPreambleBytes];
  std::memcpy(preamble, kMagic, kMagicBytes);
  for (int b = 0; b < 4; ++b) preamble[kMagicBytes + b] = std::uint8_t(header.size() >> (8 * b));
  if (int err = write_all(file.get(), preamble, sizeof preamble); err != 0) {
    return fail(err, "cannot write");
  }
  if (int err = write_all(file.get(), header.data(), header.size()); err != 0) {
    return fail(err, "cannot write");
  }
  for (std::size_t at = 0; at < count; at += kChunkValues) {
    encode(volume.values.data() + at, std::min(kChunkValues, count - at), volume.dtype, chunk);
    if (int err = write_all(file.get(), chunk.data(), chunk.size()); err != 0) {
      return fail(err, "cannot write");
    }
  }
  if (::fsync(file.get()) != 0) return fail(errno, "cannot fsync");
  if (::close(file.release()) != 0) return fail(errno, "cannot close");
  return total;
}

struct Writer::State {
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> spacing{1, 1, 1};
  Dtype dtype = Dtype::float32;
  std::uint64_t voxels = 0;
  std::uint64_t written = 0;  // values so far
  std::uint64_t total = 0;    // bytes of the finished file
  float lo = std::numeric_limits<float>::infinity();
  float hi = -std::numeric_limits<float>::infinity();
  Sha256 payload_sha;
  std::optional<formats::ContentHasher> content;
  std::vector<std::uint8_t> chunk;
  bool begun = false;
};

Writer::Writer(fs::path path, int fd)
    : path_(std::move(path)), fd_(fd), state_(std::make_unique<State>()) {}

Writer::~Writer() {
  if (fd_ >= 0) ::close(fd_);
  if (!finished_) ::unlink(path_.c_str());
}

Result<std::unique_ptr<Writer>> Writer::create(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return write_error(errno, "cannot create", path, 0);
  return std::unique_ptr<Writer>(new Writer(path, fd));
}

Status Writer::begin(const std::array<int, 3>& dims, const std::array<double, 3>& spacing,
                     Dtype dtype) {
  State& st = *state_;
  if (st.begun) return Error{"internal", "volume_file::Writer::begin called twice", ""};
  st.begun = true;
  st.dims = dims;
  st.spacing = spacing;
  st.dtype = dtype;
  st.voxels = 1;
  for (int n : dims) {
    if (n < 1) return Error{"invalid_value", "every dimension of a volume must be >= 1", "dims"};
    st.voxels *= std::uint64_t(n);
  }
  for (double s : spacing) {
    if (!std::isfinite(s) || s <= 0) {
      return Error{"invalid_value", "spacing must be finite and > 0", "spacing"};
    }
  }
  st.content.emplace(dims, spacing, dtype);
  st.total = kPreambleBytes + kReservedHeaderBytes + st.voxels * bytes_per_value(dtype);
  const int reserved = ::posix_fallocate(fd_, 0, off_t(st.total));
  if (reserved != 0 && reserved != EOPNOTSUPP && reserved != EINVAL) {
    return write_error(reserved, "cannot reserve space for", path_, st.total);
  }
  if (::lseek(fd_, off_t(kPreambleBytes + kReservedHeaderBytes), SEEK_SET) < 0) {
    return io_error("cannot seek in", path_, errno);
  }
  return Ok{};
}

Status Writer::write(std::span<const float> values) {
  State& st = *state_;
  if (!st.begun) return Error{"internal", "volume_file::Writer::write before begin", ""};
  if (values.size() > st.voxels - st.written) {
    return Error{"invalid_value", "more values than the volume's dims hold", "values"};
  }
  if (auto storable = check_values(values, st.dtype, st.written); !storable) return storable;
  for (float v : values) {
    st.lo = std::min(st.lo, v);
    st.hi = std::max(st.hi, v);
  }
  st.content->update(values);
  for (std::size_t at = 0; at < values.size(); at += kChunkValues) {
    const std::size_t count = std::min(kChunkValues, values.size() - at);
    encode(values.data() + at, count, st.dtype, st.chunk);
    st.payload_sha.update(st.chunk.data(), st.chunk.size());
    if (int err = write_all(fd_, st.chunk.data(), st.chunk.size()); err != 0) {
      return write_error(err, "cannot write", path_, st.total);
    }
  }
  st.written += values.size();
  return Ok{};
}

Result<VolumeInfo> Writer::finish() {
  State& st = *state_;
  if (!st.begun || st.written != st.voxels) {
    return Error{"invalid_value",
                 "the volume got " + std::to_string(st.written) + " values for " +
                     std::to_string(st.voxels) + " voxels",
                 "values"};
  }
  VolumeInfo info;
  info.id = st.content->finish();
  info.dims = st.dims;
  info.spacing = st.spacing;
  info.dtype = st.dtype;
  info.range = {st.lo, st.hi};
  info.voxels = st.voxels;
  info.file_bytes = st.total;
  // The histogram bins over the final range, known only now: read the payload back (from the
  // page cache, in chunks), binned as describe() bins a Volume's values.
  info.histogram.assign(256, 0);
  const std::size_t value_bytes = bytes_per_value(st.dtype);
  std::vector<float> values;
  for (std::uint64_t at = 0; at < st.voxels; at += kChunkValues) {
    const std::size_t count = std::size_t(std::min<std::uint64_t>(kChunkValues, st.voxels - at));
    st.chunk.resize(count * value_bytes);
    const off_t offset = off_t(kPreambleBytes + kReservedHeaderBytes + at * value_bytes);
    std::size_t got = 0;
    while (got < st.chunk.size()) {
      const ssize_t n =
          ::pread(fd_, st.chunk.data() + got, st.chunk.size() - got, offset + off_t(got));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return io_error("cannot read back", path_, n < 0 ? errno : EIO);
      got += std::size_t(n);
    }
    values.resize(count);
    decode(st.chunk.data(), count, st.dtype, values.data());
    for (float v : values) ++info.histogram[histogram_bin(v, st.lo, st.hi)];
  }
  std::string header = header_json(info, st.voxels * value_bytes, st.payload_sha.hex());
  if (header.size() > kReservedHeaderBytes) {
    return Error{"internal", "a volume header outgrew its reserved area", ""};
  }
  header.resize(kReservedHeaderBytes, ' ');  // JSON allows trailing whitespace
  std::uint8_t preamble[kPreambleBytes];
  std::memcpy(preamble, kMagic, kMagicBytes);
  for (int b = 0; b < 4; ++b)
    preamble[kMagicBytes + b] = std::uint8_t(kReservedHeaderBytes >> (8 * b));
  if (::pwrite(fd_, preamble, sizeof preamble, 0) != off_t(sizeof preamble) ||
      ::pwrite(fd_, header.data(), header.size(), off_t(kPreambleBytes)) != off_t(header.size())) {
    return write_error(errno, "cannot write", path_, st.total);
  }
  if (::fsync(fd_) != 0) return write_error(errno, "cannot fsync", path_, st.total);
  if (::close(std::exchange(fd_, -1)) != 0)
    return write_error(errno, "cannot close", path_, st.total);
  finished_ = true;
  return info;
}

Result<Header> read_header(const fs::path& path) {
  Fd file(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (file.get() < 0) return io_error("cannot open", path, errno);
  const auto size = file_size(file.get(), path);
  if (!size) return size.error();
  return read_header_from(file.get(), *size, path);
}

Result<Volume> read(const fs::path& path, const std::function<bool()>& stop) {
  Fd file(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (file.get() < 0 && errno == ENOENT) {
    return Error{"not_found", "no volume with id " + path.stem().string(), "id"};
  }
  if (file.get() < 0) return io_error("cannot open", path, errno);
  const auto size = file_size(file.get(), path);
  if (!size) return size.error();
  const auto header = read_header_from(file.get(), *size, path);
  if (!header) return header.error();
  const VolumeInfo& info = header->info;

  Volume volume;
  volume.id = info.id;
  volume.dims = info.dims;
  volume.spacing = info.spacing;
  volume.dtype = info.dtype;
  volume.values.resize(info.voxels);
  std::vector<std::uint8_t> chunk;
  Sha256 sha;
  for (std::size_t at = 0; at < volume.values.size(); at += kChunkValues) {
    if (stop && stop())
      return Error{"cancelled", "the read of " + path.string() + " was stopped", ""};
    const std::size_t count = std::min(kChunkValues, volume.values.size() - at);
    chunk.resize(count * bytes_per_value(info.dtype));
    if (int err = read_all(file.get(), chunk.data(), chunk.size()); err != 0) {
      return err < 0 ? corrupt(path, "truncated") : io_error("cannot read", path, err);
    }
    sha.update(chunk.data(), chunk.size());
    decode(chunk.data(), count, info.dtype, volume.values.data() + at);
  }
  if (sha.hex() != header->payload_sha256) {
    return corrupt(path, "the payload does not match its SHA-256");
  }
  // The checksum covers only the payload; these catch a header that parses but has changed.
  update_range(volume);
  if (volume.range != info.range || describe(volume).histogram != info.histogram) {
    return corrupt(path, "the range or histogram in the header does not match the data");
  }
  if (content_hash(volume) != info.id) {
    return corrupt(path, "the dims, spacing, dtype or values do not hash to its id");
  }
  return volume;
}

Result<formats::RowReader> open_rows(const fs::path& path) {
  auto file = std::make_shared<Fd>(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (file->get() < 0) return io_error("cannot open", path, errno);
  const auto size = file_size(file->get(), path);
  if (!size) return size.error();
  const auto header = read_header_from(file->get(), *size, path);
  if (!header) return header.error();
  const VolumeInfo info = header->info;
  // The payload follows the header as long as the file says it is: padded for a streamed
  // volume (Writer), exact for one written whole (write()).
  const std::uint64_t payload_at = kPreambleBytes + header->header_bytes;
  const std::size_t value_bytes = bytes_per_value(info.dtype);
  auto bytes = std::make_shared<std::vector<std::uint8_t>>(std::size_t(info.dims[0]) * value_bytes);
  return formats::RowReader([=](int y, int z, std::span<float> row) -> Status {
    const std::uint64_t index =
        (std::uint64_t(z) * std::uint64_t(info.dims[1]) + std::uint64_t(y)) *
        std::uint64_t(info.dims[0]);
    const off_t offset = off_t(payload_at + index * value_bytes);
    for (std::size_t got = 0; got < bytes->size();) {
      const ssize_t n =
          ::pread(file->get(), bytes->data() + got, bytes->size() - got, offset + off_t(got));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return io_error("cannot read back", path, n < 0 ? errno : EIO);
      got += std::size_t(n);
    }
    decode(bytes->data(), row.size(), info.dtype, row.data());
    return Ok{};
  });
}

Status write_small_file(const fs::path& part, const fs::path& final_path, std::string_view bytes,
                        std::string_view what) {
  const auto failed = [&](int err, const char* step) -> Error {
    if (err == ENOSPC || err == EDQUOT)
      return Error{"storage_full",
                   "the disk is full: storing " + std::string(what) + " needs " +
                       std::to_string(bytes.size() / 1024 + 1) + " KiB",
                   ""};
    return io_error(step, part, err);
  };
  // A full disk may refuse even the file's creation (no inode, no room in the directory).
  const int fd = ::open(part.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return failed(errno, "cannot create");
  int err = write_all(fd, bytes.data(), bytes.size());
  if (err == 0 && ::fsync(fd) != 0) err = errno;
  if (::close(fd) != 0 && err == 0) err = errno;
  if (err != 0) {
    ::unlink(part.c_str());
    return failed(err, "cannot write");
  }
  if (::rename(part.c_str(), final_path.c_str()) != 0) {
    err = errno;
    ::unlink(part.c_str());
    return io_error("cannot rename " + part.string() + " to", final_path, err);
  }
  return fsync_dir(final_path.parent_path());
}

Status fsync_dir(const fs::path& dir) {
  Fd handle(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (handle.get() < 0) return io_error("cannot open the directory", dir, errno);
  if (::fsync(handle.get()) != 0) return io_error("cannot fsync the directory", dir, errno);
  return Ok{};
}

}  // namespace penumbra::store::volume_file
