// Multiple scattering's diffuse field for a frame (quality.multiple_scattering; diffusion.h):
// whether the frame models it, the field (solved once per light, medium and clipping: it does
// not depend on the view, so an orbit reuses it), and its five 3D textures.
#include <cstdio>

#include "renderer_impl.h"

namespace penumbra::render {

namespace {

// Solved fields kept: one per light of a few scenes.
constexpr std::size_t kMaxFields = 16;
// The approximation's error against the path tracer, as a share of the multiply scattered
// radiance it models: 0.26 back-lit and 0.10 front-lit on the thick cloud
// (bench_multiple_scattering: 15.5% and 9.2% of the frame, whose diffuse share is 0.59 and
// 0.95), taken at its larger value and rounded up.
constexpr double kApproximationShare = 0.3;
// "auto" leaves a frame single-scattering only where the field's share, this many times over,
// is within max_error: against the path tracer (its noise taken out) the share is 0.80-0.89
// of what single scattering misses on the 32^3 cloud at opacity 0.02-0.55 (6.6% against 8.3%,
// 28% against 32%, 54% against 53%).
constexpr double kShareMargin = 1.5;

std::string field_key(const scene::FrameSetup& s, const std::string& volume_id) {
  std::string key = volume_id;
  auto add = [&](double v) {
    char text[32];
    std::snprintf(text, sizeof text, "|%.17g", v);
    key += text;
  };
  for (const auto& p : s.tf.points)
    for (double v : {p.value, p.color[0], p.color[1], p.color[2], p.opacity, p.albedo}) add(v);
  add(s.tf.opacity_unit_distance);
  for (int a = 0; a < 3; ++a)
    for (double v : {s.tf.extinction[a], s.light.direction[a], s.light.radiance[a], s.box_half[a],
                     s.clip.lo[a], s.clip.hi[a]})
      add(v);
  add(double(s.clip.light_clipped));
  for (const glm::dvec4& p : s.clip.planes)
    for (int a = 0; a < 4; ++a) add(p[a]);
  add(double(s.phase.model));
  add(s.phase.g);
  return key;
}

}  // namespace

Result<std::shared_ptr<const diffusion::Field>> RendererImpl::multiple_field(
    const scene::FrameSetup& setup, const formats::Volume& volume, FrameStats& stats,
    std::string& key_out) {
  using protocol::MultipleScattering;
  const MultipleScattering mode = setup.quality.multiple_scattering;
  // Off, or a light that is off (nothing to scatter: its frame is black either way).
  if (mode == MultipleScattering::off || !setup.light.enabled())
    return std::shared_ptr<const diffusion::Field>{};
  if (auto why = diffusion::unsupported(setup)) {
    if (mode == MultipleScattering::on)
      return Error{"unsupported", "quality.multiple_scattering \"on\": " + *why,
                   "quality.multiple_scattering"};
    stats.multiple_scattering_reason = "single scattering: not modelled with " + *why;
    return std::shared_ptr<const diffusion::Field>{};
  }
  const std::string key = field_key(setup, volume.id);
  key_out = key;
  auto it = fields.find(key);
  if (it == fields.end()) {
    if (fields.size() >= kMaxFields) fields.clear();
    auto field = std::make_shared<const diffusion::Field>(diffusion::solve(setup, volume));
    stats.multiple_ms = field->stats.ms;
    it = fields.emplace(key, std::move(field)).first;
  }
  const std::shared_ptr<const diffusion::Field>& field = it->second;
  // Its share of the radiance for this view (1.4 ms for the 64^3 cloud's 22^3 field: kept, as
  // an orbit's frames change the view and not the field).
  std::string view = key;
  const scene::CameraSetup& cam = setup.camera;
  for (double v :
       {cam.position.x, cam.position.y, cam.position.z, cam.forward.x, cam.forward.y, cam.forward.z,
        cam.up.x, cam.up.y, cam.up.z, cam.scale, cam.aspect, double(cam.projection)}) {
    char number[32];
    std::snprintf(number, sizeof number, "|%.17g", v);
    view += number;
  }
  auto found = shares.find(view);
  if (found == shares.end()) {
    if (shares.size() >= 256) shares.clear();
    found = shares.emplace(view, diffusion::radiance_share(*field, setup)).first;
  }
  const double share = found->second;
  char text[200];
  if (mode == MultipleScattering::automatic && kShareMargin * share <= setup.quality.max_error) {
    std::snprintf(text, sizeof text,
                  "single scattering: it misses %.2g of the radiance, within max_error %.2g", share,
                  setup.quality.max_error);
    stats.multiple_scattering_reason = text;
    stats.model_error = share;
    return std::shared_ptr<const diffusion::Field>{};
  }
  std::snprintf(
      text, sizeof text,
      "multiple scattering: %.2g of the radiance, modelled to about %.2g (the "
      "approximation's error against the path tracer)%s",
      share, kApproximationShare * share,
      kApproximationShare * share > setup.quality.max_error ? ", more than max_error" : "");
  stats.multiple_scattering_reason = text;
  stats.model_error = kApproximationShare * share;
  stats.multiple_scattering = true;
  stats.multiple_cells = std::max({field->cells.x, field->cells.y, field->cells.z});
  return field;
}

Status RendererImpl::ensure_multiple_field(const diffusion::Field* field, const std::string& key) {
  const glm::ivec3 cells = field ? field->cells : glm::ivec3(1);
  const vk::Extent3D extent{std::uint32_t(cells.x), std::uint32_t(cells.y), std::uint32_t(cells.z)};
  const std::uint64_t bytes = std::uint64_t(cells.x) * cells.y * cells.z * sizeof(glm::vec4);
  if (*multiple_images[0].image && multiple_images[0].desc.extent == extent &&
      uploaded_field == key)
    return Ok{};
  if (!*multiple_images[0].image || multiple_images[0].desc.extent != extent) {
    for (Image& image : multiple_images) image = {};  // the old ones' memory back first
    multiple_staging = {};
    for (Image& image : multiple_images) {
      auto made = memory.create_image(
          {vk::ImageType::e3D, vk::Format::eR32G32B32A32Sfloat, extent, 1,
           vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eTransferDst,
           vk::ImageViewType::e3D},
          "multiple-scattering field");
      if (!made) return made.error();
      image = std::move(*made);
    }
    auto staging = memory.create_buffer(5 * bytes, vk::BufferUsageFlagBits::eTransferSrc,
                                        MemoryDomain::upload, "multiple-scattering staging");
    if (!staging) return staging.error();
    multiple_staging = std::move(*staging);
  }
  auto* out = static_cast<std::uint8_t*>(multiple_staging.mapped);
  for (int t = 0; t < 5; ++t) {
    if (field)
      std::memcpy(out + t * bytes, field->textures[t].data(), bytes);
    else
      std::memset(out + t * bytes, 0, bytes);
  }
  uploaded_field = key;
  field_pending = true;
  return Ok{};
}

}  // namespace penumbra::render
