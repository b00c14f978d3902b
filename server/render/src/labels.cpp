// Label maps on the device (scene::LabelSetup; pass_common.glsl SPEC_LABELS): the labels as an
// integer image, read by texelFetch (never filtered), and per frame the slot of each label value
// and each slot's row of the transfer-function tables.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "renderer_impl.h"

namespace penumbra::render {
namespace {

constexpr std::uint32_t kSlotSide = 256;  // the slot map: 256 x 256 label values

ImageDesc sampled_desc(vk::ImageType type, vk::ImageViewType view, vk::Format format,
                       vk::Extent3D extent) {
  return {type,
          format,
          extent,
          1,
          vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eTransferDst,
          view};
}

}  // namespace

Status RendererImpl::init_labels() {
  auto empty = memory.create_image(
      sampled_desc(vk::ImageType::e3D, vk::ImageViewType::e3D, vk::Format::eR16Uint, {1, 1, 1}),
      "empty label map");
  if (!empty) return empty.error();
  labels.empty_map = std::move(*empty);
  auto slots = memory.create_image(sampled_desc(vk::ImageType::e2D, vk::ImageViewType::e2D,
                                                vk::Format::eR8Uint, {kSlotSide, kSlotSide, 1}),
                                   "label slots");
  if (!slots) return slots.error();
  labels.slots = std::move(*slots);
  auto slots_staging =
      memory.create_buffer(kSlotSide * kSlotSide, vk::BufferUsageFlagBits::eTransferSrc,
                           MemoryDomain::upload, "label slots staging");
  if (!slots_staging) return slots_staging.error();
  labels.slots_staging = std::move(*slots_staging);
  auto empty_staging = memory.create_buffer(2, vk::BufferUsageFlagBits::eTransferSrc,
                                            MemoryDomain::upload, "empty label map staging");
  if (!empty_staging) return empty_staging.error();
  std::memset(empty_staging->mapped, 0, 2);
  // One transparent row, so that every descriptor is valid before the first label map.
  TfTables none;
  none.label_rows = 1;
  none.label_color_opacity.assign(kTfEntries, glm::vec4(0.0f));
  none.label_anisotropy.assign(kTfEntries, 0.0f);
  scene::LabelSetup no_labels;
  no_labels.slot_of.assign(std::size_t(protocol::kMaxLabelValue) + 1, 0);
  Status st = stage_labels(none, no_labels);
  if (!st) return st;
  return ctx.submit_and_wait([&](vk::raii::CommandBuffer& cmd) {
    upload_image(cmd, *empty_staging, labels.empty_map);
    record_labels(cmd);
  });
}

Result<const Image*> RendererImpl::resident_labels(const formats::Volume& volume,
                                                   const std::string& keep, double& upload_ms) {
  if (auto it = label_maps.find(volume.id); it != label_maps.end()) {
    it->second.last_used = ++use_counter;
    return &it->second.image;
  }
  const auto t0 = Clock::now();
  const glm::uvec3 dims(volume.dims[0], volume.dims[1], volume.dims[2]);
  const std::uint64_t bytes = std::uint64_t(dims.x) * dims.y * dims.z * 2;
  const std::uint32_t max_side = ctx.limits.maxImageDimension3D;
  const std::uint64_t max_bytes = std::min<std::uint64_t>(
      ctx.report.max_allocation_bytes > 0 ? ctx.report.max_allocation_bytes : UINT64_MAX,
      options.memory_budget / 2);
  // A label map is one image (tiles hold the intensity volume only).
  if (std::max({dims.x, dims.y, dims.z}) > max_side || bytes > max_bytes)
    return Error{"volume_too_large",
                 "the label map (" + std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" +
                     std::to_string(dims.z) + ", " + std::to_string(bytes >> 20) +
                     " MiB as 16-bit labels) exceeds one device image (" +
                     std::to_string(max_side) + " per axis, " + std::to_string(max_bytes >> 20) +
                     " MiB)",
                 "volume.labels.id"};
  for (;;) {
    auto image = memory.create_image(sampled_desc(vk::ImageType::e3D, vk::ImageViewType::e3D,
                                                  vk::Format::eR16Uint, {dims.x, dims.y, dims.z}),
                                     "label map");
    Result<Buffer> staging = Error{"out_of_device_memory", "", ""};
    if (image)
      staging = memory.create_buffer(bytes, vk::BufferUsageFlagBits::eTransferSrc,
                                     MemoryDomain::upload, "label map staging");
    if (image && staging) {
      auto* texels = static_cast<std::uint16_t*>(staging->mapped);
      // make_label_setup checked that every value is an integer in [0, kMaxLabelValue].
      for (std::size_t i = 0; i < volume.values.size(); ++i)
        texels[i] = std::uint16_t(std::lround(volume.values[i]));
      Status st = ctx.submit_and_wait(
          [&](vk::raii::CommandBuffer& cmd) { upload_image(cmd, *staging, *image); });
      if (!st) return st.error();
      auto [pos, _] =
          label_maps.emplace(volume.id, ResidentLabels{std::move(*image), ++use_counter});
      upload_ms += ms_since(t0);
      return &pos->second.image;
    }
    const Error why = image ? staging.error() : image.error();
    if (why.code != "out_of_device_memory") return why;
    // Room: a stopped upload's partial volume, then the least recently used label map, else
    // volume, other than this frame's.
    if (partial) {
      partial.reset();
      continue;
    }
    auto lru_label = std::min_element(
        label_maps.begin(), label_maps.end(),
        [](const auto& a, const auto& b) { return a.second.last_used < b.second.last_used; });
    if (lru_label != label_maps.end()) {
      label_maps.erase(lru_label);
      continue;
    }
    auto lru = volumes.end();
    for (auto it = volumes.begin(); it != volumes.end(); ++it)
      if (it->first != keep &&
          (lru == volumes.end() || it->second.last_used < lru->second.last_used))
        lru = it;
    if (lru == volumes.end()) return why;
    note_resident(lru->first, false);
    volumes.erase(lru);
  }
}

Status RendererImpl::stage_labels(const TfTables& tables, const scene::LabelSetup& setup) {
  const int rows = tables.label_rows;
  if (rows != labels.rows) {  // the rows' images and staging, sized for this frame's slots
    labels.color_opacity = {};
    labels.anisotropy = {};
    labels.rows_staging = {};
    labels.g_staging = {};
    labels.rows = 0;
    const vk::Extent3D extent{std::uint32_t(kTfEntries), std::uint32_t(rows), 1};
    auto color = memory.create_image(sampled_desc(vk::ImageType::e2D, vk::ImageViewType::e2D,
                                                  vk::Format::eR32G32B32A32Sfloat, extent),
                                     "label transfer-function rows");
    if (!color) return color.error();
    auto g = memory.create_image(
        sampled_desc(vk::ImageType::e2D, vk::ImageViewType::e2D, vk::Format::eR32Sfloat, extent),
        "label anisotropy rows");
    if (!g) return g.error();
    const std::uint64_t entries = std::uint64_t(kTfEntries) * std::uint64_t(rows);
    auto rows_staging = memory.create_buffer(entries * 16, vk::BufferUsageFlagBits::eTransferSrc,
                                             MemoryDomain::upload, "label rows staging");
    if (!rows_staging) return rows_staging.error();
    auto g_staging = memory.create_buffer(entries * 4, vk::BufferUsageFlagBits::eTransferSrc,
                                          MemoryDomain::upload, "label anisotropy staging");
    if (!g_staging) return g_staging.error();
    labels.color_opacity = std::move(*color);
    labels.anisotropy = std::move(*g);
    labels.rows_staging = std::move(*rows_staging);
    labels.g_staging = std::move(*g_staging);
    labels.rows = rows;
  }
  auto* slot = static_cast<std::uint8_t*>(labels.slots_staging.mapped);
  std::copy(setup.slot_of.begin(), setup.slot_of.end(), slot);
  std::memcpy(labels.rows_staging.mapped, tables.label_color_opacity.data(),
              tables.label_color_opacity.size() * sizeof(glm::vec4));
  std::memcpy(labels.g_staging.mapped, tables.label_anisotropy.data(),
              tables.label_anisotropy.size() * sizeof(float));
  labels.staged = true;
  return Ok{};
}

void RendererImpl::record_labels(vk::raii::CommandBuffer& cmd) {
  if (!labels.staged) return;
  upload_image(cmd, labels.slots_staging, labels.slots);
  upload_image(cmd, labels.rows_staging, labels.color_opacity);
  upload_image(cmd, labels.g_staging, labels.anisotropy);
  labels.staged = false;
}

}  // namespace penumbra::render
