// The renderer's internals, shared by its two halves: renderer.cpp (device resources,
// pipelines, residency, frame resources, the public API) and render_frame.cpp (one frame: the
// choice of machinery, the plan and its error estimate, the dispatch of the light and eye passes).
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <glm/gtc/packing.hpp>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <tuple>

#include "bricks.h"
#include "device_memory.h"
#include "error_estimate.h"
#include "gpu_structs.h"
#include "penumbra/diffusion/diffusion.h"
#include "penumbra/render/renderer.h"
#include "shared_math.h"
#include "tf_tables.h"
#include "vk.h"
#include "volume_tiles.h"

namespace penumbra::render {

// Cost of a pre-integrated slab in midpoint slabs (four table fetches instead of one filtered
// fetch; measured 1.7x on lavapipe, cloud 128^3 at 256^2).
constexpr double kPreintegrationCost = 1.7;

// Empty-space skipping (eye pass) pays once this share of the clip box's bricks is empty: on
// the hollow shell (most bricks empty) the eye pass is 1.2-1.5x faster at 174-348 slices; where
// a third of the bricks are empty (the cloud's corners, the air around the MRI) the lookups
// cost about what they save (bench report, skip on/off rows).
constexpr double kSkippingMinEmptyFraction = 0.5;

// Light events are compiled out of the eye pass where the verification's coarsest preview
// changes by at most kEventsShare of max_error without them, in radiance and in alpha
// (render_frame.cpp plan_frame): at the chosen plan, twice finer, that is about a sixteenth
// of the target at the scheme's second order, next to the 0.8 the plan aims at.
constexpr double kEventsShare = 0.25;
// Thin light (ThinLight) is tested on the same preview, against the one with the slab
// integral and its events: it is taken where it differs by at most kThinShare of the scheme's
// own error there (or kEventsShare of max_error), so that it is about as accurate; whether it
// meets the target at the plan chosen, the verification measures (its previews are thin too).
// Demo cloud at 27 slices: the two 8.2e-3 apart, each 4.1e-2 from the reference.
constexpr double kThinShare = 0.5;

// Transfer-function staging per entry: colour + od (4), g (1), two pre-integration texels (8).
constexpr int kTfStagingFloats = 13;

using Clock = std::chrono::steady_clock;
inline double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

inline glm::vec4 v4(glm::dvec3 v, double w) { return glm::vec4(glm::vec3(v), float(w)); }

inline void image_barrier(vk::raii::CommandBuffer& cmd, vk::Image image, vk::ImageLayout from,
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

inline void memory_barrier(vk::raii::CommandBuffer& cmd, vk::PipelineStageFlags src_stage,
                           vk::AccessFlags src, vk::PipelineStageFlags dst_stage,
                           vk::AccessFlags dst) {
  vk::MemoryBarrier barrier{.srcAccessMask = src, .dstAccessMask = dst};
  cmd.pipelineBarrier(src_stage, dst_stage, {}, barrier, {}, {});
}

// Copies `depth` z-slices from a staging buffer into a 3D image at z0: the first slab takes the
// image to a transfer destination, the last leaves it ready for sampling.
inline void upload_slab(vk::raii::CommandBuffer& cmd, const Buffer& staging, const Image& image,
                        int z0, int depth, bool first, bool last) {
  using S = vk::PipelineStageFlagBits;
  using A = vk::AccessFlagBits;
  if (first)
    image_barrier(cmd, *image.image, vk::ImageLayout::eUndefined,
                  vk::ImageLayout::eTransferDstOptimal, S::eTopOfPipe, {}, S::eTransfer,
                  A::eTransferWrite);
  vk::BufferImageCopy region{
      .imageSubresource = {vk::ImageAspectFlagBits::eColor, 0, 0, 1},
      .imageOffset = {0, 0, z0},
      .imageExtent = {image.desc.extent.width, image.desc.extent.height, std::uint32_t(depth)}};
  cmd.copyBufferToImage(*staging.buffer, *image.image, vk::ImageLayout::eTransferDstOptimal,
                        region);
  if (last)
    image_barrier(cmd, *image.image, vk::ImageLayout::eTransferDstOptimal,
                  vk::ImageLayout::eShaderReadOnlyOptimal, S::eTransfer, A::eTransferWrite,
                  S::eComputeShader, A::eShaderRead);
}

// Copies a staging buffer into a whole image and leaves it ready for sampling.
inline void upload_image(vk::raii::CommandBuffer& cmd, const Buffer& staging, const Image& image) {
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
  TileLayout layout;         // one image, or tiles (volume_tiles.h)
  std::vector<Image> tiles;  // layout.tiles() images, x fastest
  BrickGrid bricks;
  Image occupancy;  // one byte per brick, rewritten each frame for its transfer function
  Buffer occupancy_staging;
  double value_scale = 1.0;  // volume value = sampled texel * value_scale
  std::uint64_t last_used = 0;
};

// A label map on the device (labels.cpp): its labels as R16_UINT, one image.
struct ResidentLabels {
  Image image;
  std::uint64_t last_used = 0;
};

// The label tables a frame with a label map reads (pass_common.glsl SPEC_LABELS), rewritten by
// each such frame: each label value's slot (256 x 256 R8_UINT, value v at (v % 256, v / 256)),
// and each slot's row of the sampled table and of g (TfTables::label_*). A 1^3 label map and one
// zero row until then keep the descriptors valid.
struct LabelImages {
  Image empty_map, slots, color_opacity, anisotropy;
  Buffer slots_staging, rows_staging, g_staging;
  int rows = 0;
  bool staged = false;  // the staging holds tables the next frame's commands must copy in
};

// Images and buffers of one frame size, kept between frames of the same size.
struct FrameResources {
  // w, h, light side, layers, fp16, chunked, chromatic (the eye state holds T per channel)
  std::tuple<int, int, int, int, bool, bool, bool> key;
  Image light_buffers, light_carry, eye_state, frame_out;
  Buffer readback;
};

class RendererImpl {
 public:
  RendererImpl(Context& context, const RendererOptions& options)
      : ctx(context.impl()), options(options), memory(ctx, options.memory_budget) {}

  Status init();
  Result<RenderOutput> render(const scene::FrameSetup& setup, const formats::Volume& volume);
  bool prefetch(const formats::Volume& volume, double* upload_ms, bool evict);  // Renderer::
  // A volume upload that was stopped between slabs (a background upload giving way to a frame):
  // its finished tiles, the tile under way, and the z-slice it goes on from. resident() of the
  // same volume goes on from there; of another, lets it go.
  struct PartialUpload {
    std::string id;
    std::vector<Image> tiles;
    std::optional<Image> current;
    int z0 = 0;
  };
  std::optional<PartialUpload> partial;
  // The ids in `volumes`, for Renderer::is_resident on other threads.
  mutable std::mutex resident_mutex;
  std::set<std::string> resident_ids;
  void note_resident(const std::string& id, bool resident);

  // While Renderer::plan_on_copy renders a volume's low-resolution copy: the full volume's
  // id, which keys the estimate, and its dims, which size the plan (the copy's previews at
  // the full volume's slice spacings and light texels).
  struct PlanningFor {
    std::string id;
    glm::ivec3 dims{0};
  };
  std::optional<PlanningFor> planning_for;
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
  vk::raii::ShaderModule light_module{nullptr}, eye_module{nullptr}, grid_module{nullptr};
  vk::raii::DescriptorPool pool{nullptr};
  // Timestamps around the light and eye passes: [0] start, [1] after light passes of chunk 0..,
  // written as light/eye pairs per chunk; only the totals are reported.
  vk::raii::QueryPool timestamps{nullptr};
  static constexpr std::uint32_t kMaxTimestamps = 2 * 64 + 2;
  // By pass (0 light, 1 eye, 2 light grid) and PipelineKey.
  std::map<std::tuple<int, int, int, int, int, int, int, int, int, int, int, int, int, int, int,
                      int, int>,
           vk::raii::Pipeline>
      pipelines;
  Image tf_color, tf_anisotropy, tf_integral_a, tf_integral_b, phase_table;
  // The RGB phase table of the last Mie scene (by GpuPhaseTable::key); a 2-texel white table
  // until then keeps the descriptor valid.
  Image rgb_table;
  std::string rgb_table_key;
  // A point or spot light's optical depth over a node grid of the light's box (light_grid.comp).
  Image point_grid;
  // Multiple scattering's field (diffusion::Field: five RGBA32F 3D textures, one 1^3 texel
  // each until a frame needs one), the fields solved so far by key (fields.cpp) and the key of
  // the one in the textures.
  std::array<Image, 5> multiple_images;
  Buffer multiple_staging;
  std::map<std::string, std::shared_ptr<const diffusion::Field>> fields;
  std::map<std::string, double> shares;  // diffusion::radiance_share by field and view
  std::string uploaded_field;
  bool field_pending = false;  // staged, to be copied in by the next frame's commands
  Buffer params_buffer, tf_staging;
  std::map<std::string, ResidentVolume> volumes;
  std::map<std::string, ResidentLabels> label_maps;  // by volume id
  LabelImages labels;
  const Image* frame_labels = nullptr;  // the label map of the frame being rendered, or null
  std::uint64_t use_counter = 0;
  std::optional<FrameResources> frame;
  // Several lights: each light's share of the frame's target (lights.cpp), by the lights'
  // estimate keys.
  std::map<std::string, std::vector<double>> light_targets;

 private:
  // The volume on the device, uploaded on first use; least recently used volumes make room
  // unless !evict (Renderer::prefetch).
  Result<ResidentVolume*> resident(const formats::Volume& volume, double& upload_ms,
                                   bool evict = true);
  // Label maps (labels.cpp). init_labels: the placeholders. resident_labels: the label map's
  // image, uploaded on first use (other label maps, then volumes other than `keep`, make
  // room). stage_labels: a frame's label tables into the staging (images resized to its rows);
  // record_labels: the staged tables copied in, ready for the passes.
  Status init_labels();
  Result<const Image*> resident_labels(const formats::Volume& labels, const std::string& keep,
                                       double& upload_ms);
  Status stage_labels(const TfTables& tables, const scene::LabelSetup& setup);
  void record_labels(vk::raii::CommandBuffer& cmd);
  Status ensure_frame(int width, int height, const SlicingPlan& plan, bool fp16, bool chromatic);
  struct PipelineKey {
    int light, phase_path, normalization, g_source, preintegration, skipping, surfaces,
        light_events, thin_light, clip_planes, chromatic, surface_term, point = 0, multiple = 0,
                                                                        tiled = 0, labels = 0;
  };
  vk::Pipeline pipeline(int pass, const PipelineKey& key);
  Status ensure_rgb_table(const mie::GpuPhaseTable& table);
  Status ensure_point_grid(glm::ivec3 nodes);
  // The field's textures sized for it and its values staged (a 1^3 zero field for null, key
  // ""), field_pending set where the next frame's commands must copy them in.
  Status ensure_multiple_field(const diffusion::Field* field, const std::string& key);
  // The frame's diffuse field (solved, or from `fields`), null where it models none.
  // `key` names it (its textures are kept while it stays the frame's).
  Result<std::shared_ptr<const diffusion::Field>> multiple_field(const scene::FrameSetup& setup,
                                                                 const formats::Volume& volume,
                                                                 FrameStats& stats,
                                                                 std::string& key);
  bool choose_preintegration(const scene::FrameSetup& setup, const ResidentVolume& vol,
                             const SlicingPlan& plan) const;

  // What one frame needs besides its plan, shared by the frame and its error estimate.
  struct FrameInputs {
    const scene::FrameSetup& setup;
    ResidentVolume& vol;
    TfTables tables;
    std::vector<std::uint8_t> occupancy;
    glm::dvec3 clip_lo{0.0}, clip_hi{0.0};    // the eye's clip box (occupied, cropped)
    glm::dvec3 light_lo{0.0}, light_hi{0.0};  // the light's (the same, or uncropped: keep)
  };
  struct FrameChoice {
    // light_on: the light pass runs (the light is on, visible and casts shadows); lit: the
    // light scatters at all (also when unshadowed: light.shadows false, T_light = 1).
    // point: a point or spot light (its light pass is the light grid's).
    bool fp16 = false, light_on = false, lit = false, preint = false, skipping = false,
         surfaces = false, light_events = true, thin_light = false, point = false, labels = false;
    int phase_path = 0;
    // Multiple scattering's diffuse light (null: none), and its textures' key.
    std::shared_ptr<const diffusion::Field> field;
    std::string field_key;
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
    bool light_events = true;
    bool thin_light = false;
  };
  Result<Planned> plan_frame(const FrameInputs& in, const FrameChoice& choice,
                             const PlanFor& plan_for);
  std::map<std::string, Planned> estimates;  // by estimate_key, see plan_frame
  // The scenes in `estimates` by the key a plan on a copy has (plan_frame's copy_key): a
  // plan on a copy of a volume whose frame is estimated already is not made.
  std::set<std::string> estimated_scenes;
  void keep_estimate(const std::string& key, const std::string& copy_key, const Planned& planned);
  // Plans made so on copies, by the full volume's estimate key, each taken once by the full
  // volume's frame, which verifies it on its own previews (plan_frame). With the choices its
  // previews were rendered with that the key does not hold.
  struct CopyPlan {
    Planned planned;
    Estimator::Measured measured;
    bool surfaces = false, light_on = false, point = false;
  };
  std::map<std::string, CopyPlan> copy_plans;
};

// A frame of several lights (lights.cpp): each light's frame (scene::single_light_setup) by
// impl.render, their radiance summed over the first's background and alpha.
Result<RenderOutput> render_lights(RendererImpl& impl, const scene::FrameSetup& setup,
                                   const formats::Volume& volume);

}  // namespace penumbra::render
