#include "renderer_impl.h"

namespace penumbra::shaders {
extern const std::uint32_t light_pass_spv[];
extern const std::size_t light_pass_spv_words;
extern const std::uint32_t eye_pass_spv[];
extern const std::size_t eye_pass_spv_words;
extern const std::uint32_t light_grid_spv[];
extern const std::size_t light_grid_spv_words;
}  // namespace penumbra::shaders

namespace penumbra::render {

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
    // pre-integration tables (both passes), 10 the brick occupancy, 11 the RGB phase table
    // (Mie) and 12 a point light's grid, which only the eye pass reads. The light grid's pass
    // (light_grid.comp) has the light pass's layout, its grid in binding 4.
    // The eye pass's binding 13: multiple scattering's field, an array of five textures.
    // Both sets' 14 .. 17: a label map and its tables (labels.cpp).
    auto layout_of = [&](std::initializer_list<T> types, std::uint32_t last_shared,
                         std::uint32_t field_textures = 0) {
      std::vector<vk::DescriptorSetLayoutBinding> bindings;
      std::uint32_t i = 0;
      for (T t : types) {
        // Binding 1: the volume's image or tiles (pass_common.glsl volume_texture).
        const std::uint32_t count = i == 1 ? std::uint32_t(gpu::PEN_MAX_VOLUME_TILES) : 1;
        bindings.push_back({.binding = i++,
                            .descriptorType = t,
                            .descriptorCount = count,
                            .stageFlags = vk::ShaderStageFlagBits::eCompute});
      }
      for (std::uint32_t b = 8; b <= last_shared; ++b)
        bindings.push_back({.binding = b,
                            .descriptorType = T::eCombinedImageSampler,
                            .descriptorCount = 1,
                            .stageFlags = vk::ShaderStageFlagBits::eCompute});
      for (std::uint32_t b = 14; b <= 17; ++b)  // label maps (pass_common.glsl SPEC_LABELS)
        bindings.push_back({.binding = b,
                            .descriptorType = T::eCombinedImageSampler,
                            .descriptorCount = 1,
                            .stageFlags = vk::ShaderStageFlagBits::eCompute});
      if (field_textures > 0)
        bindings.push_back({.binding = 13,
                            .descriptorType = T::eCombinedImageSampler,
                            .descriptorCount = field_textures,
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
                  12, 5);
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
    grid_module = vk::raii::ShaderModule(
        device, vk::ShaderModuleCreateInfo{.codeSize = shaders::light_grid_spv_words * 4,
                                           .pCode = shaders::light_grid_spv});
    vk::DescriptorPoolSize sizes[] = {
        {T::eUniformBuffer, 2},
        {T::eCombinedImageSampler, 28 + 2 * std::uint32_t(gpu::PEN_MAX_VOLUME_TILES)},
        {T::eStorageImage, 4}};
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
  // A point light's grid, resized per frame (ensure_point_grid); 2^3 nodes until then keep the
  // eye pass's descriptor valid.
  if (st) st = ensure_point_grid(glm::ivec3(2));
  if (!st) return st.error();
  st = ensure_multiple_field(nullptr, "");
  if (!st) return st.error();
  st = init_labels();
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

Status RendererImpl::ensure_point_grid(glm::ivec3 nodes) {
  const vk::Extent3D extent{std::uint32_t(nodes.x), std::uint32_t(nodes.y), std::uint32_t(nodes.z)};
  if (*point_grid.image && point_grid.desc.extent == extent) return Ok{};
  point_grid = {};  // the old one's memory back first
  auto image = memory.create_image(
      {vk::ImageType::e3D, vk::Format::eR32Sfloat, extent, 1,
       vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eStorage, vk::ImageViewType::e3D},
      "point-light grid");
  if (!image) return image.error();
  point_grid = std::move(*image);
  return Ok{};
}

vk::Pipeline RendererImpl::pipeline(int pass, const PipelineKey& k) {
  auto key =
      std::make_tuple(pass, k.light, k.phase_path, k.normalization, k.g_source, k.preintegration,
                      k.skipping, k.surfaces, k.light_events, k.thin_light, k.clip_planes,
                      k.chromatic, k.surface_term, k.point, k.multiple, k.tiled, k.labels);
  auto it = pipelines.find(key);
  if (it != pipelines.end()) return *it->second;
  constexpr std::uint32_t kCount = 16;
  const std::int32_t values[kCount] = {
      k.light,    k.phase_path,   k.normalization, k.g_source,    k.preintegration, k.skipping,
      k.surfaces, k.light_events, k.thin_light,    k.clip_planes, k.chromatic,      k.surface_term,
      k.point,    k.multiple,     k.tiled,         k.labels};
  vk::SpecializationMapEntry entries[kCount];
  for (std::uint32_t i = 0; i < kCount; ++i)
    entries[i] = vk::SpecializationMapEntry{.constantID = i, .offset = i * 4, .size = 4};
  vk::SpecializationInfo spec{
      .mapEntryCount = kCount, .pMapEntries = entries, .dataSize = sizeof(values), .pData = values};
  vk::ComputePipelineCreateInfo info{.stage = {.stage = vk::ShaderStageFlagBits::eCompute,
                                               .module = pass == 0   ? *light_module
                                                         : pass == 1 ? *eye_module
                                                                     : *grid_module,
                                               .pName = "main",
                                               .pSpecializationInfo = &spec},
                                     .layout = pass == 1 ? *eye_layout : *light_layout};
  auto [pos, _] = pipelines.emplace(key, vk::raii::Pipeline(ctx.device, nullptr, info));
  return *pos->second;
}

Result<ResidentVolume*> RendererImpl::resident(const formats::Volume& volume, double& upload_ms,
                                               bool evict) {
  auto it = volumes.find(volume.id);
  if (it != volumes.end()) {
    it->second.last_used = ++use_counter;
    return &it->second;
  }
  auto t0 = Clock::now();
  // Integer volumes stay integers on the device: uint16 as R16_UNORM, and uint8 as R16_UNORM
  // too (v * 257 / 65535 == v / 255 exactly), because lavapipe filters 8-bit textures with
  // 8-bit weights (errors up to 5e-3 of the range) but 16-bit ones in float; float32 as R32F.
  const bool integer = volume.dtype != formats::Dtype::float32;
  const std::uint64_t texel_bytes = integer ? 2 : 4;
  const glm::ivec3 dims(volume.dims[0], volume.dims[1], volume.dims[2]);
  // One image where the device's limits allow, else tiles (volume_tiles.h); each image is one
  // allocation, so maxMemoryAllocationSize bounds it as maxImageDimension3D does its axes.
  // Half the budget at most, so that an image's staging copy and a frame's buffers fit beside it.
  const std::uint64_t max_image_bytes = std::min<std::uint64_t>(
      ctx.report.max_allocation_bytes > 0 ? ctx.report.max_allocation_bytes : UINT64_MAX,
      options.memory_budget / 2);
  auto layout = plan_tiles(dims, texel_bytes, ctx.limits.maxImageDimension3D, max_image_bytes,
                           options.tile_voxels);
  if (!layout) return layout.error();
  const float to_texel = volume.dtype == formats::Dtype::uint8 ? 257.0f : 1.0f;
  // An upload of this volume that was stopped goes on where it stopped; one of another volume
  // gives its memory back.
  std::optional<PartialUpload> resume;
  if (partial && partial->id == volume.id) resume = std::move(partial);
  partial.reset();
  // Tile by tile, each in slabs of z-slices through one staging buffer of at most
  // options.upload_slab_bytes (so that the staging memory is a slab's, whatever the volume's
  // size, and a cancelled upload stops within a slab: a background upload gives way to a
  // frame); least recently used volumes make room, and a volume that cannot fit fails with
  // sizes.
  const auto upload_tiles = [&](std::vector<Image>& tiles) -> Status {
    int first_z = 0;
    if (resume) {
      tiles = std::move(resume->tiles);
      first_z = resume->z0;
    }
    for (int index = int(tiles.size()); index < layout->tiles(); ++index) {
      const glm::ivec3 t = layout->tile(index);
      const glm::ivec3 lo = layout->lo(t), extent = layout->hi(t) - lo;
      ImageDesc desc{vk::ImageType::e3D,
                     integer ? vk::Format::eR16Unorm : vk::Format::eR32Sfloat,
                     {std::uint32_t(extent.x), std::uint32_t(extent.y), std::uint32_t(extent.z)},
                     1,
                     vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eTransferDst,
                     vk::ImageViewType::e3D};
      Result<Image> image = Error{"internal", "", ""};
      if (resume && resume->current) {
        image = std::move(*resume->current);
      } else {
        image = memory.create_image(desc, layout->tiled() ? "volume tile" : "volume texture");
        first_z = 0;
      }
      resume.reset();
      if (!image) return image.error();
      const std::uint64_t slice_bytes =
          std::uint64_t(extent.x) * std::uint64_t(extent.y) * texel_bytes;
      const int slab = int(std::clamp<std::uint64_t>(options.upload_slab_bytes / slice_bytes, 1,
                                                     std::uint64_t(extent.z)));
      auto staging = memory.create_buffer(slice_bytes * std::uint64_t(slab),
                                          vk::BufferUsageFlagBits::eTransferSrc,
                                          MemoryDomain::upload, "volume staging");
      if (!staging) return staging.error();
      auto* texels16 = static_cast<std::uint16_t*>(staging->mapped);
      auto* texels32 = static_cast<float*>(staging->mapped);
      for (int z0 = first_z; z0 < extent.z; z0 += slab) {
        if (z0 > first_z && cancelled()) {
          // Kept for the next time it is asked for: its tiles so far, and this one to z0.
          partial = PartialUpload{volume.id, std::move(tiles), std::move(*image), z0};
          return cancelled_error();
        }
        const int depth = std::min(slab, extent.z - z0);
        std::size_t out = 0;
        for (int z = lo.z + z0; z < lo.z + z0 + depth; ++z)
          for (int y = lo.y; y < lo.y + extent.y; ++y) {
            const float* row =
                volume.values.data() +
                (std::size_t(z) * std::size_t(dims.y) + std::size_t(y)) * std::size_t(dims.x) +
                std::size_t(lo.x);
            if (integer) {
              for (int x = 0; x < extent.x; ++x)
                texels16[out++] = std::uint16_t(std::lround(row[x] * to_texel));
            } else {
              std::memcpy(texels32 + out, row, std::size_t(extent.x) * sizeof(float));
              out += std::size_t(extent.x);
            }
          }
        Status st = ctx.submit_and_wait([&](vk::raii::CommandBuffer& cmd) {
          upload_slab(cmd, *staging, *image, z0, depth, z0 == 0, z0 + depth == extent.z);
        });
        if (!st) return st;
      }
      tiles.push_back(std::move(*image));
      first_z = 0;
    }
    return Ok{};
  };
  for (;;) {
    std::vector<Image> tiles;
    Status uploaded = upload_tiles(tiles);
    if (uploaded) {
      const double value_scale = volume.dtype == formats::Dtype::uint8    ? 255.0
                                 : volume.dtype == formats::Dtype::uint16 ? 65535.0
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
                           *layout,
                           std::move(tiles),
                           std::move(bricks),
                           std::move(*occupancy),
                           std::move(*occupancy_staging),
                           value_scale,
                           ++use_counter};
      auto [pos, _] = volumes.emplace(volume.id, std::move(entry));
      note_resident(volume.id, true);
      upload_ms = ms_since(t0);
      return &pos->second;
    }
    tiles.clear();  // this volume's partial tiles go before another is evicted
    if (uploaded.error().code == "cancelled") return uploaded.error();  // kept in `partial`
    partial.reset();
    if (uploaded.error().code != "out_of_device_memory" || volumes.empty() || !evict)
      return uploaded.error();
    auto lru = std::min_element(volumes.begin(), volumes.end(), [](const auto& a, const auto& b) {
      return a.second.last_used < b.second.last_used;
    });
    note_resident(lru->first, false);
    volumes.erase(lru);
  }
}

Status RendererImpl::ensure_frame(int width, int height, const SlicingPlan& plan, bool fp16,
                                  bool chromatic) {
  const bool chunked = plan.chunks > 1;
  auto key = std::make_tuple(width, height, plan.light_resolution, plan.chunk_slices, fp16, chunked,
                             chromatic);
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
        // A chromatic frame's eye state keeps T per channel in a second half, below.
        chunked ? vk::Extent3D{std::uint32_t(width), std::uint32_t(height * (chromatic ? 2 : 1)), 1}
                : vk::Extent3D{1, 1, 1},
        1, U::eStorage, vk::ImageViewType::e2D},
       "eye state"},
      {&f.frame_out,
       {vk::ImageType::e2D,
        fp16 ? vk::Format::eR16G16B16A16Sfloat : vk::Format::eR32G32B32A32Sfloat,
        {std::uint32_t(width), std::uint32_t(height), 1},
        1,
        U::eStorage | U::eTransferSrc | U::eTransferDst,  // cleared where no ray meets the box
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

Renderer::Renderer(std::unique_ptr<RendererImpl> impl) : impl_(std::move(impl)) {}
Renderer::~Renderer() = default;

Result<std::unique_ptr<Renderer>> Renderer::create(Context& context,
                                                   const RendererOptions& options) {
  auto impl = std::make_unique<RendererImpl>(context, options);
  Status st = impl->init();
  if (!st) return st.error();
  return std::unique_ptr<Renderer>(new Renderer(std::move(impl)));
}

Result<RenderOutput> Renderer::render(const scene::FrameSetup& setup, const formats::Volume& volume,
                                      const std::function<bool()>& cancelled) {
  impl_->cancel = cancelled ? &cancelled : nullptr;
  auto out = setup.more_lights.empty() ? impl_->render(setup, volume)
                                       : render_lights(*impl_, setup, volume);
  impl_->cancel = nullptr;
  return out;
}

Result<FrameStats> Renderer::plan_on_copy(const scene::FrameSetup& setup,
                                          const formats::Volume& copy, const std::string& full_id,
                                          const std::array<int, 3>& full_dims,
                                          const std::function<bool()>& cancelled) {
  // One light's frames only: several lights are planned each as its own frame (lights.cpp).
  if (!setup.more_lights.empty() || setup.quality.slices || setup.labels.on()) return FrameStats{};
  impl_->cancel = cancelled ? &cancelled : nullptr;
  impl_->planning_for =
      RendererImpl::PlanningFor{full_id, glm::ivec3(full_dims[0], full_dims[1], full_dims[2])};
  auto out = impl_->render(setup, copy);
  impl_->planning_for.reset();
  impl_->cancel = nullptr;
  if (!out) return out.error();
  return out->stats;
}

bool Renderer::prefetch(const formats::Volume& volume, double* upload_ms,
                        const std::function<bool()>& cancelled, bool evict) {
  impl_->cancel = cancelled ? &cancelled : nullptr;
  const bool done = impl_->prefetch(volume, upload_ms, evict);
  impl_->cancel = nullptr;
  return done;
}

bool RendererImpl::prefetch(const formats::Volume& volume, double* upload_ms, bool evict) {
  RendererImpl& r = *this;
  if (r.volumes.contains(volume.id)) return true;
  // Its texels (integers as 16 bits, floats as 32), within half the budget beside what is
  // resident, unless it may evict.
  const std::uint64_t texels =
      std::uint64_t(volume.voxel_count()) * (volume.dtype == formats::Dtype::float32 ? 4 : 2);
  if (!evict && r.memory.used() + texels > r.memory.budget() / 2) return false;
  double ms = 0.0;
  auto resident = r.resident(volume, ms, evict);
  if (upload_ms) *upload_ms = ms;
  return bool(resident);
}

bool Renderer::is_resident(const std::string& id) const {
  std::lock_guard lock(impl_->resident_mutex);
  return impl_->resident_ids.contains(id);
}

void RendererImpl::note_resident(const std::string& id, bool resident) {
  std::lock_guard lock(resident_mutex);
  if (resident)
    resident_ids.insert(id);
  else
    resident_ids.erase(id);
}

std::uint64_t Renderer::device_bytes() const { return impl_->memory.used(); }
void Renderer::set_varying_g(PhaseEvaluation evaluation) { impl_->options.varying_g = evaluation; }
void Renderer::set_preintegration(Preintegration mode) { impl_->options.preintegration = mode; }
void Renderer::set_space_skipping(SpaceSkipping mode) { impl_->options.space_skipping = mode; }
void Renderer::set_light_events(LightEvents mode) { impl_->options.light_events = mode; }
void Renderer::set_thin_light(ThinLight mode) { impl_->options.thin_light = mode; }

}  // namespace penumbra::render
