// SHA-256 through OpenSSL's EVP API, fed in pieces: the content hashes of volumes
// (formats::ContentHasher) and phase tables, and the store's payload checksums.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

namespace penumbra::formats {

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void update(const void* bytes, std::size_t count);
  std::string hex();  // 64 lowercase hex digits; call once, after the last update

 private:
  struct Context;
  std::unique_ptr<Context> context_;
};

}  // namespace penumbra::formats
