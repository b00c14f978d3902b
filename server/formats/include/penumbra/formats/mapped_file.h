// A file read through a read-only memory mapping, for loaders that take bytes (a streamed
// upload's body on disk): the loaders read it as a span, and release_pages() drops the pages
// they have touched from this process (the kernel's page cache keeps them), so reading a
// file of any size adds little to the daemon's resident memory.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>

#include "penumbra/formats/loaders.h"

namespace penumbra::formats {

class MappedFile {
 public:
  // Errors "not_found" / "io_error", naming `field`.
  static Result<MappedFile> open(const std::filesystem::path& path, std::string_view field);
  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&& other) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile();

  std::span<const std::uint8_t> bytes() const { return {data_, size_}; }
  // madvise(MADV_DONTNEED) over the whole mapping: always safe for a read-only file mapping
  // (a page read again comes back from the page cache or the file, unchanged).
  void release_pages() const;

 private:
  MappedFile(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  const std::uint8_t* data_ = nullptr;
  std::size_t size_ = 0;
};

// A sink that passes every slice on to `inner`, and releases `file`'s pages after each
// `release_every` bytes of values, so that a load from a mapped file into a sink keeps at
// most about that much of the file resident.
class ReleasingSink : public VolumeSink {
 public:
  ReleasingSink(VolumeSink& inner, const MappedFile& file,
                std::uint64_t release_every = std::uint64_t(32) << 20)
      : inner_(inner), file_(file), release_every_(release_every) {}
  Status begin(const std::array<int, 3>& dims, const std::array<double, 3>& spacing,
               Dtype dtype) override {
    return inner_.begin(dims, spacing, dtype);
  }
  Status write(std::span<const float> slice) override {
    since_release_ += slice.size_bytes();
    if (since_release_ >= release_every_) {
      file_.release_pages();
      since_release_ = 0;
    }
    return inner_.write(slice);
  }

 private:
  VolumeSink& inner_;
  const MappedFile& file_;
  std::uint64_t release_every_;
  std::uint64_t since_release_ = 0;
};

}  // namespace penumbra::formats
