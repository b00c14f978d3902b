#include "device_memory.h"

#include <sstream>

namespace penumbra::render {

namespace {
std::string mib(std::uint64_t bytes) {
  std::ostringstream s;
  s.precision(1);
  s << std::fixed << double(bytes) / (1024.0 * 1024.0) << " MiB";
  return s.str();
}
}  // namespace

DeviceMemory::DeviceMemory(ContextImpl& context, std::uint64_t budget_bytes) : context_(context) {
  ledger_->budget = budget_bytes;
}

Result<Reservation> DeviceMemory::reserve(std::uint64_t bytes, const char* label) {
  std::uint64_t used = ledger_->used.fetch_add(bytes) + bytes;
  if (used > ledger_->budget) {
    ledger_->used -= bytes;
    return Error{"out_of_device_memory",
                 std::string(label) + " needs " + mib(bytes) + " but only " +
                     mib(ledger_->budget - std::min(ledger_->budget, used - bytes)) + " of the " +
                     mib(ledger_->budget) + " device-memory budget is free",
                 ""};
  }
  return Reservation(ledger_, bytes);
}

Result<std::uint32_t> DeviceMemory::memory_type(std::uint32_t bits, vk::MemoryPropertyFlags want,
                                                vk::MemoryPropertyFlags fallback) {
  auto props = context_.physical.getMemoryProperties();
  for (auto flags : {want, fallback})
    for (std::uint32_t i = 0; i < props.memoryTypeCount; ++i)
      if ((bits & (1u << i)) && (props.memoryTypes[i].propertyFlags & flags) == flags) return i;
  return Error{"device_error", "no memory type fits the request", ""};
}

Result<Buffer> DeviceMemory::create_buffer(std::uint64_t size, vk::BufferUsageFlags usage,
                                           MemoryDomain domain, const char* label) {
  try {
    Buffer out;
    out.size = size;
    out.buffer = vk::raii::Buffer(
        context_.device,
        vk::BufferCreateInfo{
            .size = size, .usage = usage, .sharingMode = vk::SharingMode::eExclusive});
    auto req = out.buffer.getMemoryRequirements();
    auto reservation = reserve(req.size, label);
    if (!reservation) return reservation.error();
    using M = vk::MemoryPropertyFlagBits;
    vk::MemoryPropertyFlags want = M::eDeviceLocal, fallback = M::eDeviceLocal;
    if (domain == MemoryDomain::upload) want = fallback = M::eHostVisible | M::eHostCoherent;
    if (domain == MemoryDomain::readback) {
      want = M::eHostVisible | M::eHostCoherent | M::eHostCached;
      fallback = M::eHostVisible | M::eHostCoherent;
    }
    auto type = memory_type(req.memoryTypeBits, want, fallback);
    if (!type) return type.error();
    out.memory = vk::raii::DeviceMemory(
        context_.device,
        vk::MemoryAllocateInfo{.allocationSize = req.size, .memoryTypeIndex = *type});
    out.buffer.bindMemory(*out.memory, 0);
    if (domain != MemoryDomain::device) out.mapped = out.memory.mapMemory(0, req.size);
    out.reservation = std::move(*reservation);
    return out;
  } catch (const std::exception& e) {
    return vulkan_error(std::string("creating ") + label, e);
  }
}

Result<Image> DeviceMemory::create_image(const ImageDesc& desc, const char* label) {
  try {
    Image out;
    out.desc = desc;
    out.image = vk::raii::Image(context_.device,
                                vk::ImageCreateInfo{.imageType = desc.type,
                                                    .format = desc.format,
                                                    .extent = desc.extent,
                                                    .mipLevels = 1,
                                                    .arrayLayers = desc.layers,
                                                    .samples = vk::SampleCountFlagBits::e1,
                                                    .tiling = vk::ImageTiling::eOptimal,
                                                    .usage = desc.usage,
                                                    .sharingMode = vk::SharingMode::eExclusive,
                                                    .initialLayout = vk::ImageLayout::eUndefined});
    auto req = out.image.getMemoryRequirements();
    auto reservation = reserve(req.size, label);
    if (!reservation) return reservation.error();
    auto type = memory_type(req.memoryTypeBits, vk::MemoryPropertyFlagBits::eDeviceLocal,
                            vk::MemoryPropertyFlags{});
    if (!type) return type.error();
    out.memory = vk::raii::DeviceMemory(
        context_.device,
        vk::MemoryAllocateInfo{.allocationSize = req.size, .memoryTypeIndex = *type});
    out.image.bindMemory(*out.memory, 0);
    out.view = vk::raii::ImageView(
        context_.device,
        vk::ImageViewCreateInfo{
            .image = *out.image,
            .viewType = desc.view_type,
            .format = desc.format,
            .subresourceRange = {vk::ImageAspectFlagBits::eColor, 0, 1, 0, desc.layers}});
    out.reservation = std::move(*reservation);
    return out;
  } catch (const std::exception& e) {
    return vulkan_error(std::string("creating ") + label, e);
  }
}

}  // namespace penumbra::render
