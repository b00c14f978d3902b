#include "penumbra/render/renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <glm/gtc/packing.hpp>
#include <map>
#include <optional>
#include <tuple>

#include "bricks.h"
#include "device_memory.h"
#include "error_estimate.h"
#include "gpu_structs.h"
#include "shared_math.h"
#include "tf_tables.h"
#include "vk.h"

namespace penumbra::shaders {
extern const std::uint32_t light_pass_spv[];
extern const std::size_t light_pass_spv_words;
extern const std::uint32_t eye_pass_spv[];
extern const std::size_t eye_pass_spv_words;
}  // namespace penumbra::shaders

namespace penumbra::render {
namespace {

// Cost of a pre-integrated slab in midpoint slabs (four table fetches instead of one filtered
// fetch; measured 1.7x on lavapipe, cloud 128^3 at 256^2).
constexpr double kPreintegrationCost = 1.7;

// Empty-space skipping (eye pass) pays once this share of the clip box's bricks is empty: on
// the hollow shell (most bricks empty) the eye pass is 1.2-1.5x faster at 174-348 slices; where
// a third of the bricks are empty (the cloud's corners, the air around the MRI) the lookups
// cost about what they save (bench report, skip on/off rows).
constexpr double kSkippingMinEmptyFraction = 0.5;

// Transfer-function staging per entry: colour + od (4), g (1), two pre-integration texels (8).
constexpr int kTfStagingFloats = 13;

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

glm::vec4 v4(glm::dvec3 v, double w) { return glm::vec4(glm::vec3(v), float(w)); }

void image_barrier(vk::raii::CommandBuffer& cmd, vk::Image image, vk::ImageLayout from,
                   vk::ImageLayout to, vk::PipelineStageFlags src_stage, vk::AccessFlags src,
                   vk::PipelineStageFlags dst_stage, vk::AccessFlags dst) {
  vk::ImageMemoryBarrier barrier{
      .srcAccessMask = src,
      .dstAccessMask = dst,
      .oldLayout = from,
      .newLayout = to,
      .srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED,
      .dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED,
      .image = image,
      .subresourceRange = {vk::ImageAspectFlagBits::eColor, 0, 1, 0, VK_REMAINING_ARRAY_LAYERS}};
  cmd.pipelineBarrier(src_stage, dst_stage, {}, {}, {}, barrier);
}

void memory_barrier(vk::raii::CommandBuffer& cmd, vk::PipelineStageFlags src_stage,
                    vk::AccessFlags src, vk::PipelineStageFlags dst_stage, vk::AccessFlags dst) {
  vk::MemoryBarrier barrier{.srcAccessMask = src, .dstAccessMask = dst};
  cmd.pipelineBarrier(src_stage, dst_stage, {}, barrier, {}, {});
}

// Copies a staging buffer into a whole image and leaves it ready for sampling.
void upload_image(vk::raii::CommandBuffer& cmd, const Buffer& staging, const Image& image) {
  using S = vk::PipelineStageFlagBits;
  using A = vk::AccessFlagBits;
  image_barrier(cmd, *image.image, vk::ImageLayout::eUndefined,
                vk::ImageLayout::eTransferDstOptimal, S::eTopOfPipe, {}, S::eTransfer,
                A::eTransferWrite);
  vk::BufferImageCopy region{.imageSubresource = {vk::ImageAspectFlagBits::eColor, 0, 0, 1},
                             .imageExtent = image.desc.extent};
  cmd.copyBufferToImage(*staging.buffer, *image.image, vk::ImageLayout::eTransferDstOptimal,
                        region);
  image_barrier(cmd, *image.image, vk::ImageLayout::eTransferDstOptimal,
                vk::ImageLayout::eShaderReadOnlyOptimal, S::eTransfer, A::eTransferWrite,
                S::eComputeShader, A::eShaderRead);
}

struct ResidentVolume {
  std::string id;
  Image image;
  BrickGrid bricks;
  Image occupancy;  // one byte per brick, rewritten each frame for its transfer function
  Buffer occupancy_staging;
  double value_scale = 1.0;  // volume value = sampled texel * value_scale
  std::uint64_t last_used = 0;
};

// Images and buffers of one frame size, kept between frames of the same size.
struct FrameResources {
  std::tuple<int, int, int, int, bool, bool> key;  // w, h, light side, layers, fp16, chunked
  Image light_buffers, light_carry, eye_state, frame_out;
  Buffer readback;
};

}  // namespace

class RendererImpl {
 public:
  RendererImpl(Context& context, const RendererOptions& options)
      : ctx(context.impl()), options(options), memory(ctx, options.memory_budget) {}

  Status init();
  Result<RenderOutput> render(const scene::FrameSetup& setup, const scene::Volume& volume);

  // The frame being rendered may be abandoned (Renderer::render's `cancelled`): asked before
  // each device submission.
  const std::function<bool()>* cancel = nullptr;
  bool cancelled() const { return cancel && *cancel && (*cancel)(); }
  static Error cancelled_error() {
    return Error{"cancelled", "the frame was abandoned before it was finished", ""};
  }

  ContextImpl& ctx;
  RendererOptions options;
  DeviceMemory memory;
  vk::raii::Sampler sampler{nullptr};
  vk::raii::Sampler nearest{nullptr};  // integer textures (occupancy) cannot be filtered
  vk::raii::DescriptorSetLayout light_set_layout{nullptr}, eye_set_layout{nullptr};
  vk::raii::PipelineLayout light_layout{nullptr}, eye_layout{nullptr};
  vk::raii::ShaderModule light_module{nullptr}, eye_module{nullptr};
  vk::raii::DescriptorPool pool{nullptr};
  // Timestamps around the light and eye passes: [0] start, [1] after light passes of chunk 0..,
  // written as light/eye pairs per chunk; only the totals are reported.
  vk::raii::QueryPool timestamps{nullptr};
  static constexpr std::uint32_t kMaxTimestamps = 2 * 64 + 2;
  std::map<std::tuple<int, int, int, int, int, int, int, int>, vk::raii::Pipeline> pipelines;
  Image tf_color, tf_anisotropy, tf_integral_a, tf_integral_b, phase_table;
  // The RGB phase table of the last Mie scene (by GpuPhaseTable::key); a 2-texel white table
  // until then keeps the descriptor valid.
  Image rgb_table;
  std::string rgb_table_key;
  Buffer params_buffer, tf_staging;
  std::map<std::string, ResidentVolume> volumes;
  std::uint64_t use_counter = 0;
  std::optional<FrameResources> frame;

 private:
  Result<ResidentVolume*> resident(const scene::Volume& volume, double& upload_ms);
  Status ensure_frame(int width, int height, const SlicingPlan& plan, bool fp16);
  struct PipelineKey {
    int light, phase_path, normalization, g_source, preintegration, skipping, surfaces;
  };
  vk::Pipeline pipeline(int pass, const PipelineKey& key);
  Status ensure_rgb_table(const mie::GpuPhaseTable& table);
  bool choose_preintegration(const scene::FrameSetup& setup, const ResidentVolume& vol,
                             const SlicingPlan& plan) const;

  // What one frame needs besides its plan, shared by the frame and its error estimate.
  struct FrameInputs {
    const scene::FrameSetup& setup;
    ResidentVolume& vol;
    TfTables tables;
    std::vector<std::uint8_t> occupancy;
    glm::dvec3 clip_lo{0.0}, clip_hi{0.0};
    // The frame's RMS volume radiance (the estimate's), early termination's floor; 0: unknown.
    double radiance_floor = 0.0;
  };
  struct FrameChoice {
    bool fp16 = false, light_on = false, preint = false, skipping = false, surfaces = false;
    int phase_path = 0;
  };

  using PlanFor = std::function<SlicingPlan(double spacing_scale, double light_scale)>;
  // Renders the frame, or with `window` a preview of that part of it (at width x height, on
  // a transparent black background).
  Result<image::Frame> dispatch(const FrameInputs& in, const FrameChoice& choice,
                                const SlicingPlan& plan, int width, int height, FrameStats& stats,
                                const PreviewWindow* window = nullptr);
  // The error estimate and the plan it chooses, with whether the frame is pre-integrated.
  struct Planned {
    Estimate estimate;
    bool preint = false;
  };
  Result<Planned> plan_frame(const FrameInputs& in, const FrameChoice& choice,
                             const PlanFor& plan_for);
  std::map<std::string, Planned> estimates;  // by estimate_key, see plan_frame
};

Status RendererImpl::init() {
  try {
    auto& device = ctx.device;
    sampler = vk::raii::Sampler(
        device, vk::SamplerCreateInfo{.magFilter = vk::Filter::eLinear,
                                      .minFilter = vk::Filter::eLinear,
                                      .mipmapMode = vk::SamplerMipmapMode::eNearest,
                                      .addressModeU = vk::SamplerAddressMode::eClampToEdge,
                                      .addressModeV = vk::SamplerAddressMode::eClampToEdge,
                                      .addressModeW = vk::SamplerAddressMode::eClampToEdge,
                                      .maxLod = 0.0f});
    nearest = vk::raii::Sampler(
        device, vk::SamplerCreateInfo{.magFilter = vk::Filter::eNearest,
                                      .minFilter = vk::Filter::eNearest,
                                      .mipmapMode = vk::SamplerMipmapMode::eNearest,
                                      .addressModeU = vk::SamplerAddressMode::eClampToEdge,
                                      .addressModeV = vk::SamplerAddressMode::eClampToEdge,
                                      .addressModeW = vk::SamplerAddressMode::eClampToEdge,
                                      .maxLod = 0.0f});
    using T = vk::DescriptorType;
    // Bindings 0..n-1 as listed, then 8 .. last_shared of pass_common.glsl: 8, 9 the
    // pre-integration tables (both passes), 10 the brick occupancy and 11 the RGB phase table
    // (Mie), which only the eye pass reads.
    auto layout_of = [&](std::initializer_list<T> types, std::uint32_t last_shared) {
      std::vector<vk::DescriptorSetLayoutBinding> bindings;
      std::uint32_t i = 0;
      for (T t : types)
        bindings.push_back({.binding = i++,
                            .descriptorType = t,
                            .descriptorCount = 1,
                            .stageFlags = vk::ShaderStageFlagBits::eCompute});
      for (std::uint32_t b = 8; b <= last_shared; ++b)
        bindings.push_back({.binding = b,
                            .descriptorType = T::eCombinedImageSampler,
                            .descriptorCount = 1,
                            .stageFlags = vk::ShaderStageFlagBits::eCompute});
      return vk::raii::DescriptorSetLayout(
          device, vk::DescriptorSetLayoutCreateInfo{.bindingCount = std::uint32_t(bindings.size()),
                                                    .pBindings = bindings.data()});
    };
    light_set_layout =
        layout_of({T::eUniformBuffer, T::eCombinedImageSampler, T::eCombinedImageSampler,
                   T::eCombinedImageSampler, T::eStorageImage, T::eStorageImage},
                  9);  // the light pass reads the pre-integration tables, not the occupancy
    eye_set_layout =
        layout_of({T::eUniformBuffer, T::eCombinedImageSampler, T::eCombinedImageSampler,
                   T::eCombinedImageSampler, T::eCombinedImageSampler, T::eCombinedImageSampler,
                   T::eStorageImage, T::eStorageImage},
                  11);
    vk::PushConstantRange push{.stageFlags = vk::ShaderStageFlagBits::eCompute,
                               .offset = 0,
                               .size = sizeof(gpu::PenChunk)};
    auto pipeline_layout = [&](const vk::raii::DescriptorSetLayout& set) {
      vk::DescriptorSetLayout raw = *set;
      return vk::raii::PipelineLayout(device,
                                      vk::PipelineLayoutCreateInfo{.setLayoutCount = 1,
                                                                   .pSetLayouts = &raw,
                                                                   .pushConstantRangeCount = 1,
                                                                   .pPushConstantRanges = &push});
    };
    light_layout = pipeline_layout(light_set_layout);
    eye_layout = pipeline_layout(eye_set_layout);
    light_module = vk::raii::ShaderModule(
        device, vk::ShaderModuleCreateInfo{.codeSize = shaders::light_pass_spv_words * 4,
                                           .pCode = shaders::light_pass_spv});
    eye_module = vk::raii::ShaderModule(
        device, vk::ShaderModuleCreateInfo{.codeSize = shaders::eye_pass_spv_words * 4,
                                           .pCode = shaders::eye_pass_spv});
    vk::DescriptorPoolSize sizes[] = {
        {T::eUniformBuffer, 2}, {T::eCombinedImageSampler, 14}, {T::eStorageImage, 4}};
    pool = vk::raii::DescriptorPool(
        device,
        vk::DescriptorPoolCreateInfo{.flags = vk::DescriptorPoolCreateFlagBits::eFreeDescriptorSet,
                                     .maxSets = 2,
                                     .poolSizeCount = 3,
                                     .pPoolSizes = sizes});
    timestamps =
        vk::raii::QueryPool(device, vk::QueryPoolCreateInfo{.queryType = vk::QueryType::eTimestamp,
                                                            .queryCount = kMaxTimestamps});
  } catch (const std::exception& e) {
    return vulkan_error("creating the slicer pipelines", e);
  }

  using U = vk::ImageUsageFlagBits;
  auto make = [&](Image& out, ImageDesc desc, const char* label) -> Status {
    auto image = memory.create_image(desc, label);
    if (!image) return image.error();
    out = std::move(*image);
    return Ok{};
  };
  const int nu = options.phase_table_theta, nv = options.phase_table_g;
  Status st = make(tf_color,
                   {vk::ImageType::e1D,
                    vk::Format::eR32G32B32A32Sfloat,
                    {kTfEntries, 1, 1},
                    1,
                    U::eSampled | U::eTransferDst,
                    vk::ImageViewType::e1D},
                   "transfer-function table");
  if (st)
    st = make(tf_anisotropy,
              {vk::ImageType::e1D,
               vk::Format::eR32Sfloat,
               {kTfEntries, 1, 1},
               1,
               U::eSampled | U::eTransferDst,
               vk::ImageViewType::e1D},
              "anisotropy table");
  for (Image* integral : {&tf_integral_a, &tf_integral_b})
    if (st)
      st = make(*integral,
                {vk::ImageType::e1D,
                 vk::Format::eR32G32B32A32Sfloat,
                 {kTfEntries, 1, 1},
                 1,
                 U::eSampled | U::eTransferDst,
                 vk::ImageViewType::e1D},
                "pre-integration table");
  if (st)
    st = make(phase_table,
              {vk::ImageType::e2D,
               vk::Format::eR32Sfloat,
               {std::uint32_t(nu), std::uint32_t(nv), 1},
               1,
               U::eSampled | U::eTransferDst,
               vk::ImageViewType::e2D},
              "phase table");
  if (!st) return st.error();
  {
    mie::GpuPhaseTable white;
    white.size = 2;
    white.rgb.assign(6, 1.0f);
    white.key = "white";
    st = ensure_rgb_table(white);
    if (!st) return st.error();
  }
  auto ubo =
      memory.create_buffer(sizeof(gpu::PenFrameParams), vk::BufferUsageFlagBits::eUniformBuffer,
                           MemoryDomain::upload, "frame parameters");
  if (!ubo) return ubo.error();
  params_buffer = std::move(*ubo);
  auto staging = memory.create_buffer(kTfEntries * kTfStagingFloats * sizeof(float),
                                      vk::BufferUsageFlagBits::eTransferSrc, MemoryDomain::upload,
                                      "transfer-function staging");
  if (!staging) return staging.error();
  tf_staging = std::move(*staging);

  // The (theta, g) table of renormalized HG, filled in double from the shared math.
  auto table_staging =
      memory.create_buffer(std::uint64_t(nu) * nv * 4, vk::BufferUsageFlagBits::eTransferSrc,
                           MemoryDomain::upload, "phase-table staging");
  if (!table_staging) return table_staging.error();
  auto* table = static_cast<float*>(table_staging->mapped);
  for (int j = 0; j < nv; ++j) {
    double g = shared::f64::pen_phase_table_g(double(j) / (nv - 1));
    for (int i = 0; i < nu; ++i) {
      double c = shared::f64::pen_phase_table_cos(double(i) / (nu - 1));
      table[std::size_t(j) * nu + i] = float(shared::f64::pen_hg_renormalized(1.0 - c, 1.0 + c, g));
    }
  }
  return ctx.submit_and_wait(
      [&](vk::raii::CommandBuffer& cmd) { upload_image(cmd, *table_staging, phase_table); });
}

Status RendererImpl::ensure_rgb_table(const mie::GpuPhaseTable& table) {
  if (table.key == rgb_table_key && *rgb_table.image) return Ok{};
  const std::uint32_t size = std::uint32_t(table.size);
  if (!*rgb_table.image || rgb_table.desc.extent.width != size) {
    rgb_table = {};  // the old one's memory back first
    auto image = memory.create_image(
        {vk::ImageType::e1D,
         vk::Format::eR32G32B32A32Sfloat,
         {size, 1, 1},
         1,
         vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eTransferDst,
         vk::ImageViewType::e1D},
        "RGB phase table");
    if (!image) return image.error();
    rgb_table = std::move(*image);
  }
  auto staging =
      memory.create_buffer(std::uint64_t(size) * 16, vk::BufferUsageFlagBits::eTransferSrc,
                           MemoryDomain::upload, "RGB phase-table staging");
  if (!staging) return staging.error();
  auto* texels = static_cast<float*>(staging->mapped);
  for (std::uint32_t i = 0; i < size; ++i) {
    for (int c = 0; c < 3; ++c) texels[i * 4 + c] = table.rgb[i * 3 + c];
    texels[i * 4 + 3] = 1.0f;
  }
  Status st = ctx.submit_and_wait(
      [&](vk::raii::CommandBuffer& cmd) { upload_image(cmd, *staging, rgb_table); });
  if (!st) return st;
  rgb_table_key = table.key;
  return Ok{};
}

vk::Pipeline RendererImpl::pipeline(int pass, const PipelineKey& k) {
  auto key = std::make_tuple(pass, k.light, k.phase_path, k.normalization, k.g_source,
                             k.preintegration, k.skipping, k.surfaces);
  auto it = pipelines.find(key);
  if (it != pipelines.end()) return *it->second;
  const std::int32_t values[7] = {k.light,          k.phase_path, k.normalization, k.g_source,
                                  k.preintegration, k.skipping,   k.surfaces};
  vk::SpecializationMapEntry entries[7];
  for (std::uint32_t i = 0; i < 7; ++i)
    entries[i] = vk::SpecializationMapEntry{.constantID = i, .offset = i * 4, .size = 4};
  vk::SpecializationInfo spec{
      .mapEntryCount = 7, .pMapEntries = entries, .dataSize = sizeof(values), .pData = values};
  vk::ComputePipelineCreateInfo info{.stage = {.stage = vk::ShaderStageFlagBits::eCompute,
                                               .module = pass == 0 ? *light_module : *eye_module,
                                               .pName = "main",
                                               .pSpecializationInfo = &spec},
                                     .layout = pass == 0 ? *light_layout : *eye_layout};
  auto [pos, _] = pipelines.emplace(key, vk::raii::Pipeline(ctx.device, nullptr, info));
  return *pos->second;
}

Result<ResidentVolume*> RendererImpl::resident(const scene::Volume& volume, double& upload_ms) {
  auto it = volumes.find(volume.id);
  if (it != volumes.end()) {
    it->second.last_used = ++use_counter;
    return &it->second;
  }
  auto t0 = Clock::now();
  // Integer volumes stay integers on the device: uint16 as R16_UNORM, and uint8 as R16_UNORM
  // too (v * 257 / 65535 == v / 255 exactly), because lavapipe filters 8-bit textures with
  // 8-bit weights (errors up to 5e-3 of the range) but 16-bit ones in float; float32 as R32F.
  const bool integer = volume.dtype != scene::Dtype::float32;
  const std::uint64_t texel_bytes = integer ? 2 : 4;
  const std::uint64_t bytes = volume.voxel_count() * texel_bytes;
  ImageDesc desc{
      vk::ImageType::e3D,
      integer ? vk::Format::eR16Unorm : vk::Format::eR32Sfloat,
      {std::uint32_t(volume.dims[0]), std::uint32_t(volume.dims[1]), std::uint32_t(volume.dims[2])},
      1,
      vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eTransferDst,
      vk::ImageViewType::e3D};
  const auto& lim = ctx.limits;
  for (int a = 0; a < 3; ++a)
    if (std::uint32_t(volume.dims[a]) > lim.maxImageDimension3D)
      return Error{"volume_too_large",
                   "volume dims exceed the device's largest 3D image (" +
                       std::to_string(lim.maxImageDimension3D) + " voxels per axis)",
                   "volume"};
  // Least recently used volumes make room; a volume that cannot fit at all fails with sizes.
  for (;;) {
    auto image = memory.create_image(desc, "volume texture");
    auto staging = image ? memory.create_buffer(bytes, vk::BufferUsageFlagBits::eTransferSrc,
                                                MemoryDomain::upload, "volume staging")
                         : Result<Buffer>(image.error());
    if (image && staging) {
      if (integer) {
        const float to_texel = volume.dtype == scene::Dtype::uint8 ? 257.0f : 1.0f;
        auto* texels = static_cast<std::uint16_t*>(staging->mapped);
        for (std::size_t i = 0; i < volume.voxel_count(); ++i)
          texels[i] = std::uint16_t(std::lround(volume.values[i] * to_texel));
      } else {
        std::memcpy(staging->mapped, volume.values.data(), bytes);
      }
      Status st = ctx.submit_and_wait(
          [&](vk::raii::CommandBuffer& cmd) { upload_image(cmd, *staging, *image); });
      if (!st) return st.error();
      const double value_scale = volume.dtype == scene::Dtype::uint8    ? 255.0
                                 : volume.dtype == scene::Dtype::uint16 ? 65535.0
                                                                        : 1.0;
      BrickGrid bricks = compute_bricks(volume);
      const glm::uvec3 count(bricks.count);
      auto occupancy = memory.create_image(
          {vk::ImageType::e3D,
           vk::Format::eR8Uint,
           {count.x, count.y, count.z},
           1,
           vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eTransferDst,
           vk::ImageViewType::e3D},
          "brick occupancy");
      if (!occupancy) return occupancy.error();
      auto occupancy_staging =
          memory.create_buffer(bricks.lo.size(), vk::BufferUsageFlagBits::eTransferSrc,
                               MemoryDomain::upload, "brick occupancy staging");
      if (!occupancy_staging) return occupancy_staging.error();
      ResidentVolume entry{volume.id,
                           std::move(*image),
                           std::move(bricks),
                           std::move(*occupancy),
                           std::move(*occupancy_staging),
                           value_scale,
                           ++use_counter};
      auto [pos, _] = volumes.emplace(volume.id, std::move(entry));
      upload_ms = ms_since(t0);
      return &pos->second;
    }
    const Error& error = image ? staging.error() : image.error();
    if (error.code != "out_of_device_memory" || volumes.empty()) return error;
    auto lru = std::min_element(volumes.begin(), volumes.end(), [](const auto& a, const auto& b) {
      return a.second.last_used < b.second.last_used;
    });
    volumes.erase(lru);
  }
}

Status RendererImpl::ensure_frame(int width, int height, const SlicingPlan& plan, bool fp16) {
  const bool chunked = plan.chunks > 1;
  auto key =
      std::make_tuple(width, height, plan.light_resolution, plan.chunk_slices, fp16, chunked);
  if (frame && frame->key == key) return Ok{};
  frame.reset();  // give the old frame's memory back before asking for the new one
  FrameResources f;
  f.key = key;
  using U = vk::ImageUsageFlagBits;
  const std::uint32_t side = plan.light_resolution;
  struct Want {
    Image* out;
    ImageDesc desc;
    const char* label;
  };
  const Want wants[] = {
      {&f.light_buffers,
       {vk::ImageType::e2D,
        fp16 ? vk::Format::eR16Sfloat : vk::Format::eR32Sfloat,
        {side, side, 1},
        std::uint32_t(plan.chunk_slices),
        U::eStorage | U::eSampled,
        vk::ImageViewType::e2DArray},
       "light buffers"},
      {&f.light_carry,
       {vk::ImageType::e2D,
        vk::Format::eR32Sfloat,
        {side, side, 1},
        1,
        U::eStorage,
        vk::ImageViewType::e2D},
       "light carry"},
      {&f.eye_state,
       {vk::ImageType::e2D, vk::Format::eR32G32B32A32Sfloat,
        chunked ? vk::Extent3D{std::uint32_t(width), std::uint32_t(height), 1}
                : vk::Extent3D{1, 1, 1},
        1, U::eStorage, vk::ImageViewType::e2D},
       "eye state"},
      {&f.frame_out,
       {vk::ImageType::e2D,
        fp16 ? vk::Format::eR16G16B16A16Sfloat : vk::Format::eR32G32B32A32Sfloat,
        {std::uint32_t(width), std::uint32_t(height), 1},
        1,
        U::eStorage | U::eTransferSrc,
        vk::ImageViewType::e2D},
       "eye buffer"},
  };
  for (const auto& want : wants) {
    auto image = memory.create_image(want.desc, want.label);
    if (!image) return image.error();
    *want.out = std::move(*image);
  }
  auto readback = memory.create_buffer(std::uint64_t(width) * height * (fp16 ? 8 : 16),
                                       vk::BufferUsageFlagBits::eTransferDst,
                                       MemoryDomain::readback, "frame readback");
  if (!readback) return readback.error();
  f.readback = std::move(*readback);
  frame = std::move(f);
  return Ok{};
}

bool RendererImpl::choose_preintegration(const scene::FrameSetup& setup, const ResidentVolume& vol,
                                         const SlicingPlan& plan) const {
  if (options.preintegration != Preintegration::automatic)
    return options.preintegration == Preintegration::on;
  // The midpoint sample misses a transfer-function feature narrower than the value change
  // between two samples; pre-integration integrates it. Where every feature is wider, the
  // midpoint rule is as accurate and cheaper (one table fetch per sample instead of four).
  const double value_per_slab = vol.bricks.value_step / plan.slices_per_voxel;
  return narrowest_opacity_feature(setup.tf) < value_per_slab;
}

Result<RenderOutput> RendererImpl::render(const scene::FrameSetup& setup,
                                          const scene::Volume& volume) {
  RenderOutput out;
  FrameStats& stats = out.stats;
  auto resident_volume = resident(volume, stats.upload_ms);
  if (!resident_volume) return resident_volume.error();
  ResidentVolume& vol = **resident_volume;
  auto t0 = Clock::now();

  const glm::ivec3 dims(volume.dims[0], volume.dims[1], volume.dims[2]);
  FrameInputs in{setup, vol, build_tf_tables(setup.tf), {}, {}};
  in.occupancy = brick_occupancy(vol.bricks, in.tables);
  const OccupiedBox occupied = occupied_box(vol.bricks, in.occupancy, volume, setup);
  in.clip_lo = occupied.lo;
  in.clip_hi = occupied.hi;

  FrameChoice choice;
  choice.fp16 = setup.quality.precision == protocol::Precision::float16;
  choice.light_on = setup.light.enabled() && occupied.visible;
  // Skipping costs an occupancy lookup per brick crossed and pays where most of the clip box
  // is empty (hollow shells); a solid or mostly full block keeps the plain march.
  choice.skipping = options.space_skipping == SpaceSkipping::on ||
                    (options.space_skipping == SpaceSkipping::automatic &&
                     occupied.empty_fraction >= kSkippingMinEmptyFraction);
  // Hard surfaces (a medium that turns opaque within a voxel: bone in a CT preset) are located
  // inside their pieces and lit through their skin (eye_pass.comp, SPEC_SURFACES); a volume
  // with no such transition in its transfer function keeps the plain march.
  choice.surfaces = choice.light_on && has_hard_surfaces(in.tables, vol.bricks, setup, dims);
  // The cheapest phase path that is exact for the scene (DESIGN.md: model only what it needs).
  choice.phase_path = gpu::PEN_PHASE_PER_PIXEL;
  const bool varying_g = setup.phase.g_source != protocol::GSource::constant;
  if (setup.phase.model == protocol::PhaseModel::isotropic)
    choice.phase_path = gpu::PEN_PHASE_ISOTROPIC;
  else if (setup.phase_table)
    choice.phase_path = gpu::PEN_PHASE_MIE;
  else if (varying_g)
    choice.phase_path = options.varying_g == PhaseEvaluation::table ? gpu::PEN_PHASE_TABLE
                                                                    : gpu::PEN_PHASE_ANALYTIC;

  SlicingLimits limits;
  limits.light_buffer_bytes = options.light_buffer_bytes;
  limits.light_texel_bytes = choice.fp16 ? 2 : 4;
  limits.max_array_layers = int(std::min<std::uint32_t>(ctx.limits.maxImageArrayLayers, 1u << 16));
  auto plan_for = [&](double spacing_scale, double light_scale) {
    SlicingLimits l = limits;
    l.spacing_scale = spacing_scale;
    l.light_scale = light_scale;
    SlicingPlan plan = plan_slicing(setup, dims, in.clip_lo, in.clip_hi, l);
    if (!choice.light_on) {  // no light pass: a minimal light buffer keeps the descriptors valid
      plan.light_resolution = 8;
      plan.chunk_slices = plan.slices;
      plan.chunks = 1;
    }
    return plan;
  };
  SlicingPlan plan = plan_for(1.0, 1.0);
  choice.preint = choose_preintegration(setup, vol, plan);
  stats.tf_feature = narrowest_opacity_feature(setup.tf);
  if (occupied.visible) {
    auto planned = plan_frame(in, choice, plan_for);
    if (!planned) return planned.error();
    choice.preint = planned->preint;
    const Estimate* estimate = &planned->estimate;
    const SlicingPlan chosen = plan_for(estimate->spacing_scale, estimate->light_scale);
    // The skin model's own error (a normal from the gradient, a locally plane skin) does not
    // shrink with the slices or the light buffer that the estimate varies: a frame with hard
    // surfaces says its error is not estimated rather than print a number that misses it.
    stats.error_estimated = estimate->estimated && !choice.surfaces;
    in.radiance_floor = estimate->radiance_rms;
    stats.predicted_error = estimate->error;
    stats.predicted_light_error = estimate->light_error;
    stats.estimate_ms = estimate->ms;
    stats.error_order = estimate->order;
    plan = chosen;
  }

  stats.plan = plan;
  stats.value_per_slab = vol.bricks.value_step / plan.slices_per_voxel;
  const glm::dvec3 extent = 2.0 * setup.box_half;
  const glm::dvec3 clip = in.clip_hi - in.clip_lo;
  stats.occupied_fraction =
      occupied.visible ? clip.x * clip.y * clip.z / (extent.x * extent.y * extent.z) : 0.0;
  stats.light_pass = choice.light_on;
  stats.precision = choice.fp16 ? "float16" : "float32";
  stats.preintegrated = choice.preint;
  stats.space_skipping = choice.skipping;
  stats.surfaces = choice.surfaces;
  const char* path_names[] = {"isotropic", "per_ray", "per_sample_analytic", "per_sample_table",
                              varying_g && setup.phase_table_weight < 1.0
                                  ? "rgb_table_per_ray_hg_per_sample"
                                  : "rgb_table_per_ray"};
  stats.phase_path = choice.light_on ? path_names[choice.phase_path] : "none";

  auto frame_out = dispatch(in, choice, plan, setup.image.width, setup.image.height, stats);
  if (!frame_out) return frame_out.error();
  out.frame = std::move(*frame_out);
  stats.render_ms = ms_since(t0);
  stats.device_bytes = memory.used();
  return out;
}

Result<RendererImpl::Planned> RendererImpl::plan_frame(const FrameInputs& in,
                                                      const FrameChoice& choice,
                                                      const PlanFor& plan_for) {
  const scene::FrameSetup& setup = in.setup;
  const PreviewWindow window = preview_window(setup, in.clip_lo, in.clip_hi);
  // Where pre-integration was chosen automatically, the midpoint rule may still meet the
  // target with fewer slabs' worth of work: both are estimated and the cheaper kept (a
  // pre-integrated slab costs kPreintegrationCost midpoint slabs); only that one is verified.
  const bool either = choice.preint && options.preintegration == Preintegration::automatic &&
                      !setup.quality.slices;
  // The phase path is not part of the key: a table and the analytic function it samples
  // give the same plan.
  const std::string key =
      estimate_key(setup, in.vol.id, choice.fp16, choice.preint, choice.skipping, window) +
      (either ? "|or-midpoint" : "");
  if (auto it = estimates.find(key); it != estimates.end()) {
    Planned cached = it->second;
    cached.estimate.ms = 0.0;
    return cached;
  }
  FrameStats scratch;
  auto estimator = [&](const FrameChoice& c) {
    EstimateProblem problem{setup};
    problem.light_on = c.light_on;
    problem.light_free = c.light_on && !setup.quality.light_resolution;
    // Skipping empty bricks halves the eye pass's work per pixel (the shell, bench report).
    problem.eye_cost = c.skipping ? 0.5 : 1.0;
    problem.window = window;
    problem.plan_for = plan_for;
    problem.preview = [this, &in, c, window, &scratch](const SlicingPlan& plan) {
      return dispatch(in, c, plan, window.width, window.height, scratch, &window);
    };
    return Estimator(std::move(problem));
  };
  Estimator integrated = estimator(choice);
  auto first = integrated.first();
  if (!first) return first.error();
  Estimator* kept = &integrated;
  Planned planned{*first, choice.preint};
  std::optional<Estimator> midpoint;
  double other_ms = 0.0;  // round 0 of the one not kept
  if (either) {
    FrameChoice c = choice;
    c.preint = false;
    midpoint.emplace(estimator(c));
    auto alternative = midpoint->first();
    if (!alternative) return alternative.error();
    const SlicingPlan mine = plan_for(first->spacing_scale, first->light_scale);
    const SlicingPlan other = plan_for(alternative->spacing_scale, alternative->light_scale);
    const double reachable =
        1.05 * std::max(first->error, kTargetShare * setup.quality.max_error);
    other_ms = alternative->ms;
    if (other.slices <= kPreintegrationCost * mine.slices && alternative->error <= reachable) {
      kept = &*midpoint;
      planned.preint = false;
      other_ms = first->ms;
    }
  }
  auto verified = kept->verify();
  if (!verified) return verified.error();
  planned.estimate = *verified;
  planned.estimate.ms += other_ms;  // round 0 of both, and the verification (0: none made)
  if (estimates.size() >= 256) estimates.clear();  // bounded; a new session re-estimates
  estimates.emplace(key, planned);
  return planned;
}

Result<image::Frame> RendererImpl::dispatch(const FrameInputs& in, const FrameChoice& choice,
                                            const SlicingPlan& plan, int width, int height,
                                            FrameStats& stats, const PreviewWindow* window) {
  const scene::FrameSetup& setup = in.setup;
  ResidentVolume& vol = in.vol;
  const TfTables& tables = in.tables;
  const std::vector<std::uint8_t>& occupancy = in.occupancy;
  const glm::dvec3 clip_lo = in.clip_lo, clip_hi = in.clip_hi;
  const glm::ivec3 dims(vol.image.desc.extent.width, vol.image.desc.extent.height,
                        vol.image.desc.extent.depth);
  const bool fp16 = choice.fp16, light_on = choice.light_on;
  const int phase_path = choice.phase_path;
  const int normalization = int(setup.phase.normalization);
  const int g_source = int(setup.phase.g_source);
  stats.light_ms = stats.eye_ms = 0.0;
  if (cancelled()) return cancelled_error();  // between the estimate's previews and the frame

  Status st = ensure_frame(width, height, plan, fp16);
  if (!st) return st.error();
  FrameResources& fr = *frame;

  // Frame parameters.
  gpu::PenFrameParams p{};
  p.box_half = v4(setup.box_half, 1.0 / setup.tf.opacity_unit_distance);
  p.slice_axis = v4(plan.axis, plan.first_plane);
  p.slice_step = glm::vec4(float(plan.spacing), float(plan.light_step),
                           float(plan.early_termination), float(window ? 0.0 : in.radiance_floor));
  p.slice_count = glm::ivec4(plan.slices, 0, 0, 0);
  p.light_dir = v4(setup.light.direction, setup.light.ambient);
  p.light_radiance = v4(setup.light.radiance, 0.0);
  p.light_u = v4(plan.light_u, plan.u_min);
  p.light_v = v4(plan.light_v, plan.v_min);
  p.light_extent =
      glm::vec4(float(1.0 / (plan.u_max - plan.u_min)), float(1.0 / (plan.v_max - plan.v_min)),
                float(plan.light_resolution), 0.0f);
  const auto& cam = setup.camera;
  p.camera_position = v4(cam.position, cam.scale);
  p.camera_forward = v4(cam.forward, cam.aspect);
  p.camera_right = v4(cam.right, cam.projection == protocol::Projection::orthographic ? 1.0 : 0.0);
  p.camera_up = v4(cam.up, 0.0);
  p.image_size =
      glm::vec4(float(width), float(height), float(setup.image.width), float(setup.image.height));
  const auto& bg = setup.image.background;
  p.background =
      window ? glm::vec4(0.0f) : glm::vec4(float(bg[0]), float(bg[1]), float(bg[2]), float(bg[3]));
  p.viewport = window ? glm::vec4(float(window->x0), float(window->y0), float(window->scale_x()),
                                  float(window->scale_y()))
                      : glm::vec4(0.0f, 0.0f, 1.0f, 1.0f);
  // A bound on a per-sample phase function, for early termination: the renormalized forms
  // peak at 1, the normalized ones at their peak for the largest |g| a sample can have.
  const double phase_bound = setup.phase.normalization == protocol::Normalization::normalized
                                 ? shared::f64::pen_hg_peak(shared::f64::PEN_G_MAX)
                                 : 1.0;
  p.phase = glm::vec4(float(setup.phase.g), float(phase_bound), 0.0f, 0.0f);
  if (setup.phase_table) {
    const bool normalized = setup.phase.normalization == protocol::Normalization::normalized;
    const auto& k = setup.phase_table->to_normalized;
    p.phase_table = normalized ? glm::vec4(float(k[0]), float(k[1]), float(k[2]), 0.0f)
                               : glm::vec4(1.0f, 1.0f, 1.0f, 0.0f);
    p.phase_table.w = float(setup.phase_table_weight);
    Status table = ensure_rgb_table(*setup.phase_table);
    if (!table) return table.error();
  }

  // Transfer-function tables over [first point, last point] (constant beyond, clamp-to-edge).
  const double v0 = tables.first_value, v1 = tables.last_value;
  p.tf_domain = glm::vec4(float(v0), float((kTfEntries - 1) / ((v1 - v0) * kTfEntries)),
                          0.5f / kTfEntries, float(vol.value_scale));
  {
    auto* staging = static_cast<float*>(tf_staging.mapped);
    std::memcpy(staging, tables.color_opacity.data(), kTfEntries * sizeof(glm::vec4));
    staging += kTfEntries * 4;
    std::memcpy(staging, tables.anisotropy.data(), kTfEntries * sizeof(float));
    staging += kTfEntries;
    std::memcpy(staging, tables.integral_a.data(), kTfEntries * sizeof(glm::vec4));
    staging += kTfEntries * 4;
    std::memcpy(staging, tables.integral_b.data(), kTfEntries * sizeof(glm::vec4));
    std::memcpy(vol.occupancy_staging.mapped, occupancy.data(), occupancy.size());
  }
  p.clip_min = v4(clip_lo, 0.0);
  p.clip_max = v4(clip_hi, 0.0);
  p.volume_dims = glm::ivec4(dims, BrickGrid::kBrick);
  std::memcpy(params_buffer.mapped, &p, sizeof(p));

  try {
    auto& device = ctx.device;
    pool.reset();
    vk::DescriptorSetLayout set_layouts[] = {*light_set_layout, *eye_set_layout};
    vk::raii::DescriptorSets sets(
        device, vk::DescriptorSetAllocateInfo{
                    .descriptorPool = *pool, .descriptorSetCount = 2, .pSetLayouts = set_layouts});
    vk::DescriptorBufferInfo ubo{*params_buffer.buffer, 0, sizeof(gpu::PenFrameParams)};
    auto sampled = [&](const Image& image, vk::ImageLayout layout) {
      return vk::DescriptorImageInfo{*sampler, *image.view, layout};
    };
    const auto ro = vk::ImageLayout::eShaderReadOnlyOptimal, general = vk::ImageLayout::eGeneral;
    // Bindings 8, 9, 10 of both sets.
    vk::DescriptorImageInfo shared_infos[] = {sampled(tf_integral_a, ro),
                                              sampled(tf_integral_b, ro),
                                              {*nearest, *vol.occupancy.view, ro}};
    vk::DescriptorImageInfo light_infos[] = {sampled(vol.image, ro),
                                             sampled(tf_color, ro),
                                             sampled(tf_anisotropy, ro),
                                             {nullptr, *fr.light_buffers.view, general},
                                             {nullptr, *fr.light_carry.view, general}};
    vk::DescriptorImageInfo eye_infos[] = {sampled(vol.image, ro),
                                           sampled(tf_color, ro),
                                           sampled(tf_anisotropy, ro),
                                           sampled(fr.light_buffers, general),
                                           sampled(phase_table, ro),
                                           {nullptr, *fr.eye_state.view, general},
                                           {nullptr, *fr.frame_out.view, general}};
    std::vector<vk::WriteDescriptorSet> writes;
    auto add = [&](vk::DescriptorSet set, std::uint32_t binding, vk::DescriptorType type,
                   const vk::DescriptorImageInfo* image, const vk::DescriptorBufferInfo* buffer) {
      writes.push_back({.dstSet = set,
                        .dstBinding = binding,
                        .descriptorCount = 1,
                        .descriptorType = type,
                        .pImageInfo = image,
                        .pBufferInfo = buffer});
    };
    using T = vk::DescriptorType;
    add(*sets[0], 0, T::eUniformBuffer, nullptr, &ubo);
    add(*sets[1], 0, T::eUniformBuffer, nullptr, &ubo);
    for (std::uint32_t b = 1; b <= 5; ++b)
      add(*sets[0], b, b <= 3 ? T::eCombinedImageSampler : T::eStorageImage, &light_infos[b - 1],
          nullptr);
    for (std::uint32_t b = 1; b <= 7; ++b)
      add(*sets[1], b, b <= 5 ? T::eCombinedImageSampler : T::eStorageImage, &eye_infos[b - 1],
          nullptr);
    for (std::uint32_t b = 8; b <= 10; ++b)
      for (int set = b <= 9 ? 0 : 1; set < 2; ++set)
        add(*sets[set], b, T::eCombinedImageSampler, &shared_infos[b - 8], nullptr);
    const vk::DescriptorImageInfo rgb_table_info = sampled(rgb_table, ro);
    add(*sets[1], 11, T::eCombinedImageSampler, &rgb_table_info, nullptr);
    device.updateDescriptorSets(writes, {});

    const int preintegration = choice.preint ? 1 : 0;
    const int skipping = choice.skipping ? 1 : 0;
    vk::Pipeline light_pipeline =
        light_on ? pipeline(0, {1, 0, 0, 0, preintegration, 0, 0}) : vk::Pipeline{};
    vk::Pipeline eye_pipeline =
        pipeline(1, {light_on ? 1 : 0, phase_path, normalization, g_source, preintegration,
                     skipping, choice.surfaces ? 1 : 0});

    // One submission for the whole frame; where the frame may be cancelled, one per chunk of
    // slices, asking between them (the barriers at the end of each chunk order the next
    // chunk's work after it across submissions too: submission order spans them).
    const std::uint32_t light_groups = (plan.light_resolution + 7) / 8;
    const bool timed = plan.chunks * 2 + 1 <= int(kMaxTimestamps);
    std::uint32_t query = 0;
    const int chunks_per_submission = cancel ? 1 : plan.chunks;
    for (int first = 0; first < plan.chunks; first += chunks_per_submission) {
      const int last = std::min(plan.chunks, first + chunks_per_submission);
      if (first > 0 && cancelled()) return cancelled_error();
      st = ctx.submit_and_wait([&](vk::raii::CommandBuffer& cmd) {
        using S = vk::PipelineStageFlagBits;
        using A = vk::AccessFlagBits;
        if (first == 0) {
          vk::BufferImageCopy tf_region{
              .imageSubresource = {vk::ImageAspectFlagBits::eColor, 0, 0, 1},
              .imageExtent = {kTfEntries, 1, 1}};
          const std::pair<Image*, std::uint64_t> tf_images[] = {{&tf_color, 0},
                                                                {&tf_anisotropy, kTfEntries * 16},
                                                                {&tf_integral_a, kTfEntries * 20},
                                                                {&tf_integral_b, kTfEntries * 36}};
          for (auto [image, offset] : tf_images) {
            image_barrier(cmd, *image->image, vk::ImageLayout::eUndefined,
                          vk::ImageLayout::eTransferDstOptimal, S::eTopOfPipe, {}, S::eTransfer,
                          A::eTransferWrite);
            tf_region.bufferOffset = offset;
            cmd.copyBufferToImage(*tf_staging.buffer, *image->image,
                                  vk::ImageLayout::eTransferDstOptimal, tf_region);
            image_barrier(cmd, *image->image, vk::ImageLayout::eTransferDstOptimal, ro,
                          S::eTransfer, A::eTransferWrite, S::eComputeShader, A::eShaderRead);
          }
          upload_image(cmd, vol.occupancy_staging, vol.occupancy);
          for (Image* image : {&fr.light_buffers, &fr.light_carry, &fr.eye_state, &fr.frame_out})
            image_barrier(cmd, *image->image, vk::ImageLayout::eUndefined, general, S::eTopOfPipe,
                          {}, S::eComputeShader, A::eShaderRead | A::eShaderWrite);
          if (timed) {
            cmd.resetQueryPool(*timestamps, 0, kMaxTimestamps);
            cmd.writeTimestamp(S::eComputeShader, *timestamps, query++);
          }
        }
        for (int c = first; c < last; ++c) {
          gpu::PenChunk chunk{};
          chunk.range.x = c * plan.chunk_slices;
          chunk.range.y = std::min(plan.slices, (c + 1) * plan.chunk_slices);
          chunk.range.z = (c == 0 ? gpu::PEN_FLAG_FIRST_CHUNK : 0) |
                          (c == plan.chunks - 1 ? gpu::PEN_FLAG_LAST_CHUNK : 0);
          if (light_on) {
            cmd.bindPipeline(vk::PipelineBindPoint::eCompute, light_pipeline);
            cmd.bindDescriptorSets(vk::PipelineBindPoint::eCompute, *light_layout, 0, *sets[0], {});
            cmd.pushConstants<gpu::PenChunk>(*light_layout, vk::ShaderStageFlagBits::eCompute, 0,
                                             chunk);
            cmd.dispatch(light_groups, light_groups, 1);
            memory_barrier(cmd, S::eComputeShader, A::eShaderWrite, S::eComputeShader,
                           A::eShaderRead | A::eShaderWrite);
          }
          if (timed) cmd.writeTimestamp(S::eComputeShader, *timestamps, query++);
          cmd.bindPipeline(vk::PipelineBindPoint::eCompute, eye_pipeline);
          cmd.bindDescriptorSets(vk::PipelineBindPoint::eCompute, *eye_layout, 0, *sets[1], {});
          cmd.pushConstants<gpu::PenChunk>(*eye_layout, vk::ShaderStageFlagBits::eCompute, 0,
                                           chunk);
          cmd.dispatch((width + 7) / 8, (height + 7) / 8, 1);
          // The next chunk's light pass overwrites the buffers this eye pass read, and its eye
          // pass reads the state this one wrote.
          memory_barrier(cmd, S::eComputeShader, A::eShaderRead | A::eShaderWrite,
                         S::eComputeShader, A::eShaderRead | A::eShaderWrite);
          if (timed) cmd.writeTimestamp(S::eComputeShader, *timestamps, query++);
        }
        if (last < plan.chunks) return;
        image_barrier(cmd, *fr.frame_out.image, general, vk::ImageLayout::eTransferSrcOptimal,
                      S::eComputeShader, A::eShaderWrite, S::eTransfer, A::eTransferRead);
        vk::BufferImageCopy region{.imageSubresource = {vk::ImageAspectFlagBits::eColor, 0, 0, 1},
                                   .imageExtent = {std::uint32_t(width), std::uint32_t(height), 1}};
        cmd.copyImageToBuffer(*fr.frame_out.image, vk::ImageLayout::eTransferSrcOptimal,
                              *fr.readback.buffer, region);
        memory_barrier(cmd, S::eTransfer, A::eTransferWrite, S::eHost, A::eHostRead);
      });
      if (!st) return st.error();
    }
    const std::uint32_t queries = std::uint32_t(plan.chunks) * 2 + 1;
    if (queries <= kMaxTimestamps) {
      auto [result, ticks] = timestamps.getResults<std::uint64_t>(
          0, queries, queries * sizeof(std::uint64_t), sizeof(std::uint64_t),
          vk::QueryResultFlagBits::e64 | vk::QueryResultFlagBits::eWait);
      const double period_ms = ctx.limits.timestampPeriod * 1e-6;
      for (int c = 0; c < plan.chunks; ++c) {
        stats.light_ms += double(ticks[2 * c + 1] - ticks[2 * c]) * period_ms;
        stats.eye_ms += double(ticks[2 * c + 2] - ticks[2 * c + 1]) * period_ms;
      }
    }
  } catch (const std::exception& e) {
    return vulkan_error("rendering a frame", e);
  }

  image::Frame frame_out;
  frame_out.width = width;
  frame_out.height = height;
  frame_out.rgba.resize(std::size_t(width) * height * 4);
  if (fp16) {
    const auto* half = static_cast<const std::uint16_t*>(fr.readback.mapped);
    for (std::size_t i = 0; i < frame_out.rgba.size(); ++i)
      frame_out.rgba[i] = glm::unpackHalf1x16(half[i]);
  } else {
    std::memcpy(frame_out.rgba.data(), fr.readback.mapped, frame_out.rgba.size() * sizeof(float));
  }
  return frame_out;
}

Renderer::Renderer(std::unique_ptr<RendererImpl> impl) : impl_(std::move(impl)) {}
Renderer::~Renderer() = default;

Result<std::unique_ptr<Renderer>> Renderer::create(Context& context,
                                                   const RendererOptions& options) {
  auto impl = std::make_unique<RendererImpl>(context, options);
  Status st = impl->init();
  if (!st) return st.error();
  return std::unique_ptr<Renderer>(new Renderer(std::move(impl)));
}

Result<RenderOutput> Renderer::render(const scene::FrameSetup& setup, const scene::Volume& volume,
                                      const std::function<bool()>& cancelled) {
  impl_->cancel = cancelled ? &cancelled : nullptr;
  auto out = impl_->render(setup, volume);
  impl_->cancel = nullptr;
  return out;
}

std::uint64_t Renderer::device_bytes() const { return impl_->memory.used(); }
void Renderer::set_varying_g(PhaseEvaluation evaluation) { impl_->options.varying_g = evaluation; }
void Renderer::set_preintegration(Preintegration mode) { impl_->options.preintegration = mode; }
void Renderer::set_space_skipping(SpaceSkipping mode) { impl_->options.space_skipping = mode; }

}  // namespace penumbra::render
