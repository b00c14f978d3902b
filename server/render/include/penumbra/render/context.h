// The headless Vulkan context: instance, the chosen physical device, one compute queue.
// Works with no display and no GPU (Mesa lavapipe); prefers a real GPU when one is present.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "penumbra/protocol/result.h"

namespace penumbra::render {

struct ContextOptions {
  // Khronos validation layer on, every message recorded (tests fail on any). Also turned on by
  // the environment variable PENUMBRA_VALIDATION=1.
  bool validation = false;
  // Take the CPU device (lavapipe) even when a GPU is present (reproducible tests).
  bool prefer_cpu = false;
};

struct DeviceReport {
  std::string chosen;                 // "llvmpipe (LLVM 15.0.6, 256 bits), cpu, Vulkan 1.3.230"
  std::string why;                    // why this one ("only suitable device", "discrete GPU")
  std::vector<std::string> rejected;  // "<name>: <reason>" for each device not taken
  bool validation = false;
  std::uint32_t max_image_dimension_3d = 0;  // maxImageDimension3D: voxels per axis of a volume
  std::uint64_t max_allocation_bytes = 0;    // maxMemoryAllocationSize: one volume's texels
};

class ContextImpl;

class Context {
 public:
  static Result<std::unique_ptr<Context>> create(const ContextOptions& options = {});
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const DeviceReport& report() const;
  // Validation messages (warnings and errors) seen so far; empty when validation is off.
  std::vector<std::string> validation_messages() const;

  ContextImpl& impl() { return *impl_; }

 private:
  explicit Context(std::unique_ptr<ContextImpl> impl);
  std::unique_ptr<ContextImpl> impl_;
};

}  // namespace penumbra::render
