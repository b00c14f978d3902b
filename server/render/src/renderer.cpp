#include "penumbra/render/renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <glm/gtc/packing.hpp>
#include <map>
#include <optional>
#include <tuple>

#include "bricks.h"
#include "device_memory.h"
#include "gpu_structs.h"
#include "shared_math.h"
#include "vk.h"

namespace penumbra::shaders {
extern const std::uint32_t light_pass_spv[];
extern const std::size_t light_pass_spv_words;
extern const std::uint32_t eye_pass_spv[];
extern const std::size_t eye_pass_spv_words;
}  // namespace penumbra::shaders

namespace penumbra::render {
namespace {

// Transfer-function tables: entries at evenly spaced values between the first and last control
// point; 4096 keeps the linear-interpolation error of a kink below 1/4096 of the value span.
constexpr int kTfEntries = 4096;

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
  Image image;
  BrickGrid bricks;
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

  ContextImpl& ctx;
  RendererOptions options;
  DeviceMemory memory;
  vk::raii::Sampler sampler{nullptr};
  vk::raii::DescriptorSetLayout light_set_layout{nullptr}, eye_set_layout{nullptr};
  vk::raii::PipelineLayout light_layout{nullptr}, eye_layout{nullptr};
  vk::raii::ShaderModule light_module{nullptr}, eye_module{nullptr};
  vk::raii::DescriptorPool pool{nullptr};
  // Timestamps around the light and eye passes: [0] start, [1] after light passes of chunk 0..,
  // written as light/eye pairs per chunk; only the totals are reported.
  vk::raii::QueryPool timestamps{nullptr};
  static constexpr std::uint32_t kMaxTimestamps = 2 * 64 + 2;
  std::map<std::tuple<int, int, int, int, int>, vk::raii::Pipeline> pipelines;
  Image tf_color, tf_anisotropy, phase_table;
  Buffer params_buffer, tf_staging;
  std::map<std::string, ResidentVolume> volumes;
  std::uint64_t use_counter = 0;
  std::optional<FrameResources> frame;

 private:
  Result<ResidentVolume*> resident(const scene::Volume& volume, double& upload_ms);
  Status ensure_frame(int width, int height, const SlicingPlan& plan, bool fp16);
  vk::Pipeline pipeline(int pass, int light, int phase_path, int normalization, int g_source);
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
    using T = vk::DescriptorType;
    auto layout_of = [&](std::initializer_list<T> types) {
      std::vector<vk::DescriptorSetLayoutBinding> bindings;
      std::uint32_t i = 0;
      for (T t : types)
        bindings.push_back({.binding = i++,
                            .descriptorType = t,
                            .descriptorCount = 1,
                            .stageFlags = vk::ShaderStageFlagBits::eCompute});
      return vk::raii::DescriptorSetLayout(
          device, vk::DescriptorSetLayoutCreateInfo{.bindingCount = std::uint32_t(bindings.size()),
                                                    .pBindings = bindings.data()});
    };
    light_set_layout =
        layout_of({T::eUniformBuffer, T::eCombinedImageSampler, T::eCombinedImageSampler,
                   T::eCombinedImageSampler, T::eStorageImage, T::eStorageImage});
    eye_set_layout =
        layout_of({T::eUniformBuffer, T::eCombinedImageSampler, T::eCombinedImageSampler,
                   T::eCombinedImageSampler, T::eCombinedImageSampler, T::eCombinedImageSampler,
                   T::eStorageImage, T::eStorageImage});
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
        {T::eUniformBuffer, 2}, {T::eCombinedImageSampler, 8}, {T::eStorageImage, 4}};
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
  auto ubo =
      memory.create_buffer(sizeof(gpu::PenFrameParams), vk::BufferUsageFlagBits::eUniformBuffer,
                           MemoryDomain::upload, "frame parameters");
  if (!ubo) return ubo.error();
  params_buffer = std::move(*ubo);
  auto staging =
      memory.create_buffer(kTfEntries * 5 * sizeof(float), vk::BufferUsageFlagBits::eTransferSrc,
                           MemoryDomain::upload, "transfer-function staging");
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

vk::Pipeline RendererImpl::pipeline(int pass, int light, int phase_path, int normalization,
                                    int g_source) {
  auto key = std::make_tuple(pass, light, phase_path, normalization, g_source);
  auto it = pipelines.find(key);
  if (it != pipelines.end()) return *it->second;
  const std::int32_t values[4] = {light, phase_path, normalization, g_source};
  vk::SpecializationMapEntry entries[4];
  for (std::uint32_t i = 0; i < 4; ++i)
    entries[i] = vk::SpecializationMapEntry{.constantID = i, .offset = i * 4, .size = 4};
  vk::SpecializationInfo spec{
      .mapEntryCount = 4, .pMapEntries = entries, .dataSize = sizeof(values), .pData = values};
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
      ResidentVolume entry{std::move(*image), compute_bricks(volume), value_scale, ++use_counter};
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

Result<RenderOutput> RendererImpl::render(const scene::FrameSetup& setup,
                                          const scene::Volume& volume) {
  RenderOutput out;
  FrameStats& stats = out.stats;
  auto resident_volume = resident(volume, stats.upload_ms);
  if (!resident_volume) return resident_volume.error();
  ResidentVolume& vol = **resident_volume;
  auto t0 = Clock::now();

  const int width = setup.image.width, height = setup.image.height;
  const glm::ivec3 dims(volume.dims[0], volume.dims[1], volume.dims[2]);
  const bool fp16 = setup.quality.precision == protocol::Precision::float16;
  glm::dvec3 clip_lo, clip_hi;
  const bool visible = occupied_box(vol.bricks, volume, setup, clip_lo, clip_hi);
  if (!visible) clip_lo = clip_hi = glm::dvec3(0.0);
  const bool light_on = setup.light.enabled() && visible;

  SlicingLimits limits;
  limits.light_buffer_bytes = options.light_buffer_bytes;
  limits.light_texel_bytes = fp16 ? 2 : 4;
  limits.max_array_layers = int(std::min<std::uint32_t>(ctx.limits.maxImageArrayLayers, 1u << 16));
  stats.plan = plan_slicing(setup, dims, glm::dvec2(volume.range[0], volume.range[1]), clip_lo,
                            clip_hi, limits);
  if (!light_on) {  // no light pass: a minimal light buffer keeps the descriptors valid
    stats.plan.light_resolution = 8;
    stats.plan.chunk_slices = stats.plan.slices;
    stats.plan.chunks = 1;
  }
  const SlicingPlan& plan = stats.plan;
  const glm::dvec3 extent = 2.0 * setup.box_half;
  stats.occupied_fraction = visible ? (clip_hi.x - clip_lo.x) * (clip_hi.y - clip_lo.y) *
                                          (clip_hi.z - clip_lo.z) / (extent.x * extent.y * extent.z)
                                    : 0.0;
  stats.light_pass = light_on;
  stats.precision = fp16 ? "float16" : "float32";

  // The cheapest phase path that is exact for the scene (DESIGN.md: model only what it needs).
  int phase_path = gpu::PEN_PHASE_PER_PIXEL;
  const bool varying_g = setup.phase.g_source != protocol::GSource::constant;
  if (setup.phase.model == protocol::PhaseModel::isotropic)
    phase_path = gpu::PEN_PHASE_ISOTROPIC;
  else if (varying_g)
    phase_path = options.varying_g == PhaseEvaluation::table ? gpu::PEN_PHASE_TABLE
                                                             : gpu::PEN_PHASE_ANALYTIC;
  const char* path_names[] = {"isotropic", "per_ray", "per_sample_analytic", "per_sample_table"};
  stats.phase_path = light_on ? path_names[phase_path] : "none";
  const int normalization = int(setup.phase.normalization);
  const int g_source = int(setup.phase.g_source);

  Status st = ensure_frame(width, height, plan, fp16);
  if (!st) return st.error();
  FrameResources& fr = *frame;

  // Frame parameters.
  gpu::PenFrameParams p{};
  p.box_half = v4(setup.box_half, 1.0 / setup.tf.opacity_unit_distance);
  p.slice_axis = v4(plan.axis, plan.first_plane);
  p.slice_step =
      glm::vec4(float(plan.spacing), float(plan.light_step), float(plan.early_termination), 0.0f);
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
  p.image_size = glm::vec4(float(width), float(height), 0.0f, 0.0f);
  const auto& bg = setup.image.background;
  p.background = glm::vec4(float(bg[0]), float(bg[1]), float(bg[2]), float(bg[3]));
  p.phase = glm::vec4(float(setup.phase.g), 0.0f, 0.0f, 0.0f);

  // Transfer-function tables over [first point, last point] (constant beyond, clamp-to-edge).
  const auto& points = setup.tf.points;
  double v0 = points.front().value, v1 = points.back().value;
  if (v1 <= v0) {
    v0 -= 0.5;
    v1 += 0.5;
  }
  p.tf_domain = glm::vec4(float(v0), float((kTfEntries - 1) / ((v1 - v0) * kTfEntries)),
                          0.5f / kTfEntries, float(vol.value_scale));
  auto* tf = static_cast<float*>(tf_staging.mapped);
  for (int i = 0; i < kTfEntries; ++i) {
    scene::TfSample s = setup.tf.evaluate(v0 + (v1 - v0) * i / (kTfEntries - 1));
    tf[i * 4 + 0] = float(s.color.r);
    tf[i * 4 + 1] = float(s.color.g);
    tf[i * 4 + 2] = float(s.color.b);
    tf[i * 4 + 3] = float(shared::f64::pen_optical_depth_bits(s.opacity));
    tf[kTfEntries * 4 + i] = float(s.g);
  }
  p.clip_min = v4(clip_lo, 0.0);
  p.clip_max = v4(clip_hi, 0.0);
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
    device.updateDescriptorSets(writes, {});

    vk::Pipeline light_pipeline = light_on ? pipeline(0, 1, 0, 0, 0) : vk::Pipeline{};
    vk::Pipeline eye_pipeline = pipeline(1, light_on ? 1 : 0, phase_path, normalization, g_source);

    st = ctx.submit_and_wait([&](vk::raii::CommandBuffer& cmd) {
      using S = vk::PipelineStageFlagBits;
      using A = vk::AccessFlagBits;
      vk::BufferImageCopy tf_region{.imageSubresource = {vk::ImageAspectFlagBits::eColor, 0, 0, 1},
                                    .imageExtent = {kTfEntries, 1, 1}};
      for (Image* image : {&tf_color, &tf_anisotropy}) {
        image_barrier(cmd, *image->image, vk::ImageLayout::eUndefined,
                      vk::ImageLayout::eTransferDstOptimal, S::eTopOfPipe, {}, S::eTransfer,
                      A::eTransferWrite);
        tf_region.bufferOffset = image == &tf_color ? 0 : kTfEntries * 16;
        cmd.copyBufferToImage(*tf_staging.buffer, *image->image,
                              vk::ImageLayout::eTransferDstOptimal, tf_region);
        image_barrier(cmd, *image->image, vk::ImageLayout::eTransferDstOptimal, ro, S::eTransfer,
                      A::eTransferWrite, S::eComputeShader, A::eShaderRead);
      }
      for (Image* image : {&fr.light_buffers, &fr.light_carry, &fr.eye_state, &fr.frame_out})
        image_barrier(cmd, *image->image, vk::ImageLayout::eUndefined, general, S::eTopOfPipe, {},
                      S::eComputeShader, A::eShaderRead | A::eShaderWrite);
      const std::uint32_t light_groups = (plan.light_resolution + 7) / 8;
      const bool timed = plan.chunks * 2 + 1 <= int(kMaxTimestamps);
      std::uint32_t query = 0;
      if (timed) {
        cmd.resetQueryPool(*timestamps, 0, kMaxTimestamps);
        cmd.writeTimestamp(S::eComputeShader, *timestamps, query++);
      }
      for (int c = 0; c < plan.chunks; ++c) {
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
        cmd.pushConstants<gpu::PenChunk>(*eye_layout, vk::ShaderStageFlagBits::eCompute, 0, chunk);
        cmd.dispatch((width + 7) / 8, (height + 7) / 8, 1);
        // The next chunk's light pass overwrites the buffers this eye pass read, and its eye
        // pass reads the state this one wrote.
        memory_barrier(cmd, S::eComputeShader, A::eShaderRead | A::eShaderWrite, S::eComputeShader,
                       A::eShaderRead | A::eShaderWrite);
        if (timed) cmd.writeTimestamp(S::eComputeShader, *timestamps, query++);
      }
      image_barrier(cmd, *fr.frame_out.image, general, vk::ImageLayout::eTransferSrcOptimal,
                    S::eComputeShader, A::eShaderWrite, S::eTransfer, A::eTransferRead);
      vk::BufferImageCopy region{.imageSubresource = {vk::ImageAspectFlagBits::eColor, 0, 0, 1},
                                 .imageExtent = {std::uint32_t(width), std::uint32_t(height), 1}};
      cmd.copyImageToBuffer(*fr.frame_out.image, vk::ImageLayout::eTransferSrcOptimal,
                            *fr.readback.buffer, region);
      memory_barrier(cmd, S::eTransfer, A::eTransferWrite, S::eHost, A::eHostRead);
    });
    if (!st) return st.error();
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

  out.frame.width = width;
  out.frame.height = height;
  out.frame.rgba.resize(std::size_t(width) * height * 4);
  if (fp16) {
    const auto* half = static_cast<const std::uint16_t*>(fr.readback.mapped);
    for (std::size_t i = 0; i < out.frame.rgba.size(); ++i)
      out.frame.rgba[i] = glm::unpackHalf1x16(half[i]);
  } else {
    std::memcpy(out.frame.rgba.data(), fr.readback.mapped, out.frame.rgba.size() * sizeof(float));
  }
  stats.render_ms = ms_since(t0);
  stats.device_bytes = memory.used();
  return out;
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

Result<RenderOutput> Renderer::render(const scene::FrameSetup& setup, const scene::Volume& volume) {
  return impl_->render(setup, volume);
}

std::uint64_t Renderer::device_bytes() const { return impl_->memory.used(); }
void Renderer::set_varying_g(PhaseEvaluation evaluation) { impl_->options.varying_g = evaluation; }
void Renderer::set_preintegration(Preintegration mode) { impl_->options.preintegration = mode; }
void Renderer::set_space_skipping(SpaceSkipping mode) { impl_->options.space_skipping = mode; }

}  // namespace penumbra::render
