#include <cstdlib>
#include <cstring>
#include <sstream>

#include "vk.h"

namespace penumbra::render {
namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

VKAPI_ATTR VkBool32 VKAPI_CALL on_validation_message(
    VkDebugUtilsMessageSeverityFlagBitsEXT severity, VkDebugUtilsMessageTypeFlagsEXT,
    const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  auto* impl = static_cast<ContextImpl*>(user);
  std::string text =
      (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) ? "error: " : "warning: ";
  text += data->pMessage ? data->pMessage : "(no message)";
  std::lock_guard lock(impl->messages_mutex);
  impl->messages.push_back(std::move(text));
  return VK_FALSE;
}

bool has_layer(const vk::raii::Context& loader, const char* name) {
  for (const auto& layer : loader.enumerateInstanceLayerProperties())
    if (std::strcmp(layer.layerName, name) == 0) return true;
  return false;
}

std::string device_type_name(vk::PhysicalDeviceType type) {
  switch (type) {
    case vk::PhysicalDeviceType::eDiscreteGpu:
      return "discrete GPU";
    case vk::PhysicalDeviceType::eIntegratedGpu:
      return "integrated GPU";
    case vk::PhysicalDeviceType::eVirtualGpu:
      return "virtual GPU";
    case vk::PhysicalDeviceType::eCpu:
      return "cpu";
    default:
      return "other";
  }
}

int device_rank(vk::PhysicalDeviceType type, bool prefer_cpu) {
  if (prefer_cpu) return type == vk::PhysicalDeviceType::eCpu ? 4 : 1;
  switch (type) {
    case vk::PhysicalDeviceType::eDiscreteGpu:
      return 4;
    case vk::PhysicalDeviceType::eIntegratedGpu:
      return 3;
    case vk::PhysicalDeviceType::eVirtualGpu:
      return 2;
    default:
      return 1;
  }
}

// Why a device cannot run the slicer, or empty if it can.
std::string unsuitable_reason(const vk::raii::PhysicalDevice& device, std::uint32_t& family) {
  auto props = device.getProperties();
  if (props.apiVersion < VK_API_VERSION_1_1) return "needs Vulkan 1.1";
  auto families = device.getQueueFamilyProperties();
  family = UINT32_MAX;
  for (std::uint32_t i = 0; i < families.size(); ++i)
    if (families[i].queueFlags & vk::QueueFlagBits::eCompute) {
      family = i;
      break;
    }
  if (family == UINT32_MAX) return "no compute queue";
  auto features = device.getFeatures();
  if (!features.shaderStorageImageWriteWithoutFormat)
    return "no shaderStorageImageWriteWithoutFormat";
  struct Need {
    vk::Format format;
    vk::FormatFeatureFlags features;
    const char* what;
  };
  const Need needs[] = {
      {vk::Format::eR32Sfloat,
       vk::FormatFeatureFlagBits::eSampledImageFilterLinear |
           vk::FormatFeatureFlagBits::eStorageImage,
       "R32F filter+storage"},
      {vk::Format::eR16Sfloat,
       vk::FormatFeatureFlagBits::eSampledImageFilterLinear |
           vk::FormatFeatureFlagBits::eStorageImage,
       "R16F filter+storage"},
      {vk::Format::eR32G32B32A32Sfloat,
       vk::FormatFeatureFlagBits::eSampledImageFilterLinear |
           vk::FormatFeatureFlagBits::eStorageImage,
       "RGBA32F filter+storage"},
      {vk::Format::eR16G16B16A16Sfloat, vk::FormatFeatureFlagBits::eStorageImage,
       "RGBA16F storage"},
      {vk::Format::eR16Unorm, vk::FormatFeatureFlagBits::eSampledImageFilterLinear,
       "R16 unorm filter"},
  };
  for (const auto& need : needs) {
    auto fp = device.getFormatProperties(need.format);
    if ((fp.optimalTilingFeatures & need.features) != need.features)
      return std::string("format ") + need.what + " unsupported";
  }
  return {};
}

}  // namespace

Error vulkan_error(const std::string& what, const std::exception& e) {
  return Error{"device_error", what + ": " + e.what(), ""};
}

Status ContextImpl::submit_and_wait(const std::function<void(vk::raii::CommandBuffer&)>& record) {
  try {
    vk::CommandBufferAllocateInfo alloc{.commandPool = *command_pool,
                                        .level = vk::CommandBufferLevel::ePrimary,
                                        .commandBufferCount = 1};
    vk::raii::CommandBuffers buffers(device, alloc);
    vk::raii::CommandBuffer& cmd = buffers[0];
    cmd.begin(vk::CommandBufferBeginInfo{.flags = vk::CommandBufferUsageFlagBits::eOneTimeSubmit});
    record(cmd);
    cmd.end();
    vk::raii::Fence fence(device, vk::FenceCreateInfo{});
    vk::CommandBuffer raw = *cmd;
    queue.submit(vk::SubmitInfo{.commandBufferCount = 1, .pCommandBuffers = &raw}, *fence);
    // No timeout: a frame's work is bounded by the slice and pixel limits of the protocol.
    if (device.waitForFences(*fence, VK_TRUE, UINT64_MAX) != vk::Result::eSuccess)
      return Error{"device_error", "waiting for the GPU failed", ""};
    return Ok{};
  } catch (const std::exception& e) {
    return vulkan_error("GPU submission failed", e);
  }
}

Context::Context(std::unique_ptr<ContextImpl> impl) : impl_(std::move(impl)) {}
Context::~Context() = default;
const DeviceReport& Context::report() const { return impl_->report; }
std::vector<std::string> Context::validation_messages() const {
  std::lock_guard lock(impl_->messages_mutex);
  return impl_->messages;
}

Result<std::unique_ptr<Context>> Context::create(const ContextOptions& options) {
  auto impl = std::make_unique<ContextImpl>();
  try {
    const char* env = std::getenv("PENUMBRA_VALIDATION");
    bool validation = options.validation || (env && std::string(env) == "1");
    if (validation && !has_layer(impl->loader, kValidationLayer))
      return Error{"device_unavailable",
                   "validation requested but VK_LAYER_KHRONOS_validation is not installed "
                   "(Debian package vulkan-validationlayers)",
                   ""};

    vk::ApplicationInfo app{.pApplicationName = "penumbra", .apiVersion = VK_API_VERSION_1_1};
    std::vector<const char*> layers, extensions;
    if (validation) {
      layers.push_back(kValidationLayer);
      extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    }
    impl->instance = vk::raii::Instance(
        impl->loader,
        vk::InstanceCreateInfo{.pApplicationInfo = &app,
                               .enabledLayerCount = std::uint32_t(layers.size()),
                               .ppEnabledLayerNames = layers.data(),
                               .enabledExtensionCount = std::uint32_t(extensions.size()),
                               .ppEnabledExtensionNames = extensions.data()});
    if (validation) {
      using S = vk::DebugUtilsMessageSeverityFlagBitsEXT;
      using T = vk::DebugUtilsMessageTypeFlagBitsEXT;
      impl->messenger = vk::raii::DebugUtilsMessengerEXT(
          impl->instance, vk::DebugUtilsMessengerCreateInfoEXT{
                              .messageSeverity = S::eWarning | S::eError,
                              .messageType = T::eGeneral | T::eValidation | T::ePerformance,
                              .pfnUserCallback = on_validation_message,
                              .pUserData = impl.get()});
    }

    vk::raii::PhysicalDevices devices(impl->instance);
    int best_rank = -1;
    std::size_t best = 0;
    std::uint32_t best_family = 0;
    for (std::size_t i = 0; i < devices.size(); ++i) {
      auto props = devices[i].getProperties();
      std::uint32_t family = 0;
      std::string reason = unsuitable_reason(devices[i], family);
      std::string name = props.deviceName.data();
      if (!reason.empty()) {
        impl->report.rejected.push_back(name + ": " + reason);
        continue;
      }
      int rank = device_rank(props.deviceType, options.prefer_cpu);
      if (rank > best_rank) {
        if (best_rank >= 0)
          impl->report.rejected.push_back(
              std::string(devices[best].getProperties().deviceName.data()) +
              ": a preferred device is present");
        best_rank = rank;
        best = i;
        best_family = family;
      } else {
        impl->report.rejected.push_back(name + ": a preferred device is present");
      }
    }
    if (best_rank < 0) {
      std::ostringstream msg;
      msg << "no suitable Vulkan device";
      for (const auto& r : impl->report.rejected) msg << "; " << r;
      if (devices.empty()) msg << " (no devices: install mesa-vulkan-drivers for lavapipe)";
      return Error{"device_unavailable", msg.str(), ""};
    }
    impl->physical = std::move(devices[best]);
    impl->queue_family = best_family;
    auto props = impl->physical.getProperties();
    impl->limits = props.limits;
    std::ostringstream chosen;
    chosen << props.deviceName.data() << ", " << device_type_name(props.deviceType) << ", Vulkan "
           << VK_API_VERSION_MAJOR(props.apiVersion) << "."
           << VK_API_VERSION_MINOR(props.apiVersion) << "."
           << VK_API_VERSION_PATCH(props.apiVersion);
    impl->report.chosen = chosen.str();
    impl->report.why = options.prefer_cpu    ? "CPU device requested"
                       : devices.size() == 1 ? "the only device"
                                             : "highest-ranked suitable device (discrete > "
                                               "integrated > virtual > cpu)";
    impl->report.validation = validation;
    impl->report.max_image_dimension_3d = props.limits.maxImageDimension3D;
    const auto chain = impl->physical.getProperties2<vk::PhysicalDeviceProperties2,
                                                     vk::PhysicalDeviceMaintenance3Properties>();
    impl->report.max_allocation_bytes =
        chain.get<vk::PhysicalDeviceMaintenance3Properties>().maxMemoryAllocationSize;

    float priority = 1.0f;
    vk::DeviceQueueCreateInfo queue_info{
        .queueFamilyIndex = best_family, .queueCount = 1, .pQueuePriorities = &priority};
    vk::PhysicalDeviceFeatures features{.shaderStorageImageWriteWithoutFormat = VK_TRUE};
    impl->device =
        vk::raii::Device(impl->physical, vk::DeviceCreateInfo{.queueCreateInfoCount = 1,
                                                              .pQueueCreateInfos = &queue_info,
                                                              .pEnabledFeatures = &features});
    impl->queue = impl->device.getQueue(best_family, 0);
    impl->command_pool = vk::raii::CommandPool(
        impl->device,
        vk::CommandPoolCreateInfo{.flags = vk::CommandPoolCreateFlagBits::eResetCommandBuffer,
                                  .queueFamilyIndex = best_family});
  } catch (const std::exception& e) {
    return vulkan_error("creating the Vulkan context failed", e);
  }
  return std::unique_ptr<Context>(new Context(std::move(impl)));
}

}  // namespace penumbra::render
