// The one owner of device memory: every buffer and image is created here, in a domain the
// caller names (device-local, upload, readback), and counted against one budget.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "vk.h"

namespace penumbra::render {

enum class MemoryDomain {
  device,    // sampled/storage on the device only
  upload,    // host-visible, coherent, mapped: staging and uniforms
  readback,  // host-visible, mapped, cached if possible: frames coming back
};

// Bytes in use, shared by every allocation so each can give its bytes back when it dies.
struct MemoryLedger {
  std::atomic<std::uint64_t> used{0};
  std::uint64_t budget = 0;
};

class Reservation {
 public:
  Reservation() = default;
  Reservation(std::shared_ptr<MemoryLedger> ledger, std::uint64_t bytes)
      : ledger_(std::move(ledger)), bytes_(bytes) {}
  Reservation(Reservation&& o) noexcept : ledger_(std::move(o.ledger_)), bytes_(o.bytes_) {
    o.bytes_ = 0;
  }
  Reservation& operator=(Reservation&& o) noexcept {
    release();
    ledger_ = std::move(o.ledger_);
    bytes_ = o.bytes_;
    o.bytes_ = 0;
    return *this;
  }
  ~Reservation() { release(); }
  std::uint64_t bytes() const { return bytes_; }

 private:
  void release() {
    if (ledger_ && bytes_) ledger_->used -= bytes_;
    bytes_ = 0;
  }
  std::shared_ptr<MemoryLedger> ledger_;
  std::uint64_t bytes_ = 0;
};

struct Buffer {
  vk::raii::Buffer buffer{nullptr};
  vk::raii::DeviceMemory memory{nullptr};
  void* mapped = nullptr;  // upload/readback domains only
  std::uint64_t size = 0;
  Reservation reservation;
};

struct ImageDesc {
  vk::ImageType type = vk::ImageType::e2D;
  vk::Format format = vk::Format::eR32Sfloat;
  vk::Extent3D extent{1, 1, 1};
  std::uint32_t layers = 1;
  vk::ImageUsageFlags usage;
  vk::ImageViewType view_type = vk::ImageViewType::e2D;
};

struct Image {
  vk::raii::Image image{nullptr};
  vk::raii::DeviceMemory memory{nullptr};
  vk::raii::ImageView view{nullptr};
  ImageDesc desc;
  Reservation reservation;
};

class DeviceMemory {
 public:
  DeviceMemory(ContextImpl& context, std::uint64_t budget_bytes);

  // Fails with "out_of_device_memory" (sizes in the message) when the budget would be exceeded.
  Result<Buffer> create_buffer(std::uint64_t size, vk::BufferUsageFlags usage, MemoryDomain domain,
                               const char* label);
  Result<Image> create_image(const ImageDesc& desc, const char* label);

  std::uint64_t used() const { return ledger_->used; }
  std::uint64_t budget() const { return ledger_->budget; }

 private:
  Result<Reservation> reserve(std::uint64_t bytes, const char* label);
  Result<std::uint32_t> memory_type(std::uint32_t bits, vk::MemoryPropertyFlags want,
                                    vk::MemoryPropertyFlags fallback);
  ContextImpl& context_;
  std::shared_ptr<MemoryLedger> ledger_ = std::make_shared<MemoryLedger>();
};

}  // namespace penumbra::render
