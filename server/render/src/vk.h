// Private to server/render: the Vulkan-Hpp RAII types and the context internals.
#pragma once

#include <functional>
#include <mutex>
#include <string>
#include <vector>
#include <vulkan/vulkan_raii.hpp>

#include "penumbra/render/context.h"

namespace penumbra::render {

class ContextImpl {
 public:
  vk::raii::Context loader;
  vk::raii::Instance instance{nullptr};
  vk::raii::DebugUtilsMessengerEXT messenger{nullptr};
  vk::raii::PhysicalDevice physical{nullptr};
  vk::raii::Device device{nullptr};
  vk::raii::Queue queue{nullptr};
  std::uint32_t queue_family = 0;
  vk::raii::CommandPool command_pool{nullptr};
  vk::PhysicalDeviceLimits limits;
  DeviceReport report;

  mutable std::mutex messages_mutex;
  std::vector<std::string> messages;

  // Records commands, submits them on the compute queue and waits for completion.
  Status submit_and_wait(const std::function<void(vk::raii::CommandBuffer&)>& record);
};

// Converts a Vulkan exception into an Error value at the module boundary.
Error vulkan_error(const std::string& what, const std::exception& e);

}  // namespace penumbra::render
