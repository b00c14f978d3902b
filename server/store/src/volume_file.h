// The volume store's file format (private to server/scene). One file per volume:
//
//   "PENVOL1\n"                 8 bytes of magic (the 1 is the format version)
//   header_bytes                uint32 little-endian, the length of the JSON header
//   header                      JSON: id, dims, spacing, dtype, range, histogram, voxels,
//                               payload_bytes, payload_sha256
//   payload                     the values in the volume's own dtype, x fastest: uint8 1 byte,
//                               uint16 2 bytes LE, float32 4 bytes LE (so disk use is what the
//                               data needs, and uint8/uint16 round-trip exactly)
//
// The header is checked when the store opens (cheap: magic, JSON, sizes against the file
// length); the payload checksum and the content hash only when a volume is loaded.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "penumbra/store/volume_store.h"

namespace penumbra::store::volume_file {

inline constexpr char kMagic[] = "PENVOL1\n";
inline constexpr std::size_t kMagicBytes = 8;
inline constexpr std::size_t kPreambleBytes = kMagicBytes + 4;  // magic + header length
// A real header is ~3 KiB (the histogram dominates); anything far larger is garbage.
inline constexpr std::uint32_t kMaxHeaderBytes = 1u << 20;

std::size_t bytes_per_value(formats::Dtype dtype);

// The header's histogram: 256 bins evenly over [lo, hi], the maximum in bin 255 (a constant
// volume: all in bin 0).
std::size_t histogram_bin(float v, float lo, float hi);

// The size of the file that holds a volume of this shape and header.
std::uint64_t file_bytes(const VolumeInfo& info, std::size_t header_bytes);

// A volume that can be stored as given: dims >= 1, values.size() matching, spacing finite and
// positive, values finite, and integers within range for uint8/uint16 (so nothing is lost
// when they are written in their own dtype). Errors are "invalid_value".
Status check_storable(const formats::Volume& volume);

struct Header {
  VolumeInfo info;  // file_bytes is the file's length
  std::string payload_sha256;
  std::uint64_t header_bytes = 0;
};

// Writes a new file at `path` (which must not exist) holding `volume` described by `info`,
// and fsyncs it. On failure the partial file is removed. Errors: "storage_full" (ENOSPC or
// EDQUOT; the message says how many MiB were needed), "io_error" (the cause and the path).
// Returns the file's size in bytes.
Result<std::uint64_t> write(const std::filesystem::path& path, const formats::Volume& volume,
                            const VolumeInfo& info);

// A volume file written as its values arrive (store::PendingVolume), for volumes never whole in
// memory: the preamble and a header area of kReservedHeaderBytes first, then the payload, then
// the header (JSON padded with spaces to fill its area) once the id, range and histogram are
// known. The file is the same format as write()'s. The destructor removes an unfinished file.
inline constexpr std::uint32_t kReservedHeaderBytes = 16384;
class Writer {
 public:
  // Creates `path` (which must not exist). Errors as write()'s.
  static Result<std::unique_ptr<Writer>> create(const std::filesystem::path& path);
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Once, before the values: reserves the whole file (a full disk fails here, cleanly).
  Status begin(const std::array<int, 3>& dims, const std::array<double, 3>& spacing,
               formats::Dtype dtype);
  // The next values, x fastest. Errors "invalid_value" (a value the dtype cannot hold, or more
  // values than the dims), "storage_full", "io_error".
  Status write(std::span<const float> values);
  // After the last value: the histogram (a second pass over the payload, read back from the
  // file), the header, fsync. Returns the volume's info (file_bytes set). Errors as above,
  // and "invalid_value" if fewer values came than the dims need.
  Result<VolumeInfo> finish();
  const std::filesystem::path& path() const { return path_; }

 private:
  Writer(std::filesystem::path path, int fd);
  struct State;
  std::filesystem::path path_;
  int fd_;
  bool finished_ = false;
  std::unique_ptr<State> state_;
};

// Reads and checks the header: magic, JSON fields, the id matching the file name, and the
// sizes adding up to the file's length. Errors: "corrupt_volume", "io_error".
Result<Header> read_header(const std::filesystem::path& path);

// Reads the whole volume and checks everything: the header as above, the payload's SHA-256,
// the range and histogram, and content_hash(volume) == id (so a flipped digit in the spacing
// is caught too). Errors: "corrupt_volume", "not_found" (the file vanished), "io_error".
// `stop`, asked between chunks, stops the read: "cancelled".
Result<formats::Volume> read(const std::filesystem::path& path,
                             const std::function<bool()>& stop = {});

// Rows of a stored volume's payload (formats::RowReader: row y of slice z), read from the file
// as they are asked for, whichever way it was written; the header is checked as read_header
// does, the payload is not (a file just written, or one a frame has read whole). Errors: those
// of read_header.
Result<formats::RowReader> open_rows(const std::filesystem::path& path);

// fsyncs a directory so that renames and unlinks in it survive a crash.
Status fsync_dir(const std::filesystem::path& dir);

// The store's protocol for a small file (a volume's metadata sidecar, a phase table): `bytes`
// written to `part` (a new file, never one that exists), fsynced, renamed to `final_path`, and
// `final_path`'s directory fsynced, so that a reader sees the old file or the whole new one.
// On an error `part` is removed and `final_path` untouched. Errors: "storage_full" (the
// message names `what` and the size), "io_error".
Status write_small_file(const std::filesystem::path& part, const std::filesystem::path& final_path,
                        std::string_view bytes, std::string_view what);

}  // namespace penumbra::store::volume_file
