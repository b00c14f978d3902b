#include "renderer_impl.h"

namespace penumbra::render {

bool RendererImpl::choose_preintegration(const scene::FrameSetup& setup, const ResidentVolume& vol,
                                         const SlicingPlan& plan) const {
  // A label map's samples carry their slot in the table coordinate, which only the midpoint
  // rule reads back (pass_common.glsl SPEC_LABELS): its slabs are not pre-integrated.
  if (setup.labels.on()) return false;
  if (options.preintegration != Preintegration::automatic)
    return options.preintegration == Preintegration::on;
  // The midpoint sample misses a transfer-function feature narrower than the value change
  // between two samples; pre-integration integrates it. Where every feature is wider, the
  // midpoint rule is as accurate and cheaper (one table fetch per sample instead of four).
  const double value_per_slab = vol.bricks.value_step / plan.slices_per_voxel;
  return narrowest_opacity_feature(setup.tf) < value_per_slab;
}

// A point light's grid nodes per axis over the light's box: about the plan's light texel apart
// (so that the estimate, varying the light buffer, varies the grid: a floor at the voxel would
// hide the grid's error from it), at most kMaxGridNodes.
namespace {
constexpr int kMaxGridNodes = 160;
glm::ivec3 point_grid_nodes(const SlicingPlan& plan, glm::dvec3 lo, glm::dvec3 hi) {
  const double texel = std::max(plan.u_max - plan.u_min, plan.v_max - plan.v_min) /
                       std::max(1, plan.light_resolution);
  const glm::dvec3 extent = hi - lo;
  glm::ivec3 nodes;
  for (int a = 0; a < 3; ++a)
    nodes[a] = int(std::clamp(std::ceil(extent[a] / texel) + 1.0, 2.0, double(kMaxGridNodes)));
  return nodes;
}
}  // namespace

Result<RenderOutput> RendererImpl::render(const scene::FrameSetup& setup,
                                          const formats::Volume& volume) {
  RenderOutput out;
  FrameStats& stats = out.stats;
  // The label map first: making room for it may evict other volumes, never this one.
  frame_labels = nullptr;
  if (setup.labels.on()) {
    auto map = resident_labels(*setup.labels.volume, volume.id, stats.upload_ms);
    if (!map) return map.error();
    frame_labels = *map;
    stats.label_slots = int(setup.labels.slots.size());
  }
  auto resident_volume = resident(volume, stats.upload_ms);
  if (!resident_volume) return resident_volume.error();
  ResidentVolume& vol = **resident_volume;
  stats.volume_tiles = vol.layout.tiles();
  auto t0 = Clock::now();

  const glm::ivec3 dims(volume.dims[0], volume.dims[1], volume.dims[2]);
  FrameInputs in{setup,
                 vol,
                 setup.labels.on() ? build_label_tables(setup.labels) : build_tf_tables(setup.tf),
                 {},
                 {}};
  in.occupancy = brick_occupancy(vol.bricks, in.tables);
  const OccupiedBox occupied = occupied_box(vol.bricks, in.occupancy, volume, setup);
  // The scene's crop box cuts the occupied box for the eye, and for the light unless the
  // scene keeps the shadows of what it clips (its planes cut the rays in the shaders).
  in.clip_lo = glm::max(occupied.lo, setup.clip.lo);
  in.clip_hi = glm::min(occupied.hi, setup.clip.hi);
  const bool visible = occupied.visible && glm::all(glm::lessThan(in.clip_lo, in.clip_hi));
  if (!visible) in.clip_lo = in.clip_hi = glm::dvec3(0.0);  // as an empty volume's: no ray
  in.light_lo = setup.clip.light_clipped || !visible ? in.clip_lo : occupied.lo;
  in.light_hi = setup.clip.light_clipped || !visible ? in.clip_hi : occupied.hi;

  FrameChoice choice;
  choice.fp16 = setup.quality.precision == protocol::Precision::float16;
  choice.lit = setup.light.enabled() && visible;
  choice.light_on = choice.lit && setup.light.shadows;
  // A point or spot light: its shadows from the light grid (light_grid.comp), the eye pass
  // lighting each piece from its own direction.
  choice.point = setup.light.positional;
  // Skipping costs an occupancy lookup per brick crossed and pays where most of the clip box
  // is empty (hollow shells); a solid or mostly full block keeps the plain march.
  choice.skipping = options.space_skipping == SpaceSkipping::on ||
                    (options.space_skipping == SpaceSkipping::automatic &&
                     occupied.empty_fraction >= kSkippingMinEmptyFraction);
  // Hard surfaces (a medium that turns opaque within a voxel: bone in a CT preset) are located
  // inside their pieces and lit through their skin (eye_pass.comp, SPEC_SURFACES); a volume
  // with no such transition in its transfer function keeps the plain march.
  // (Not with a point light: its skin model assumes one light direction per ray.)
  // (Nor with a label map: its surfaces are located from the pre-integration tables.)
  choice.labels = setup.labels.on();
  choice.surfaces = choice.light_on && !choice.point && !choice.labels &&
                    has_hard_surfaces(in.tables, vol.bricks, setup, dims);
  // Multiple scattering's diffuse light (quality.multiple_scattering, fields.cpp).
  if (visible) {
    auto field = multiple_field(setup, volume, stats, choice.field_key);
    if (!field) return field.error();
    choice.field = std::move(*field);
  }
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
  // A point light's frame is sliced across the view (no light pass runs between its slices,
  // so no half-angle is needed: the eye's samples are spaced best).
  std::optional<scene::FrameSetup> view_sliced;
  if (choice.point) {
    view_sliced = setup;
    view_sliced->light.direction = -setup.camera.forward;
  }
  const scene::FrameSetup& sliced = view_sliced ? *view_sliced : setup;
  // Planned for the full volume while its copy is rendered (plan_on_copy): its voxels.
  const glm::ivec3 plan_dims = planning_for ? planning_for->dims : dims;
  auto plan_for = [&](double spacing_scale, double light_scale) {
    SlicingLimits l = limits;
    l.spacing_scale = spacing_scale;
    l.light_scale = light_scale;
    // The slabs span the light's box (it holds the eye's): the light pass attenuates through
    // all of it.
    SlicingPlan plan = plan_slicing(sliced, plan_dims, in.light_lo, in.light_hi, l);
    if (choice.point) {
      plan.chunk_slices = plan.slices;
      plan.chunks = 1;
      if (choice.light_on) plan.grid_nodes = point_grid_nodes(plan, in.light_lo, in.light_hi);
    }
    if (!choice.light_on) {  // no light pass: a minimal light buffer keeps the descriptors valid
      plan.light_resolution = 8;
      plan.chunk_slices = plan.slices;
      plan.chunks = 1;
    }
    return plan;
  };
  SlicingPlan plan = plan_for(1.0, 1.0);
  choice.preint = choose_preintegration(setup, vol, plan);
  // Hard surfaces are located from the pre-integration tables (eye_pass.comp): their pieces'
  // mean media through the densest point need them at any spacing (mri_bone at 640 slices:
  // 2.4% from the reference with them, 3.0% with the midpoint rule).
  if (choice.surfaces && options.preintegration == Preintegration::automatic) choice.preint = true;
  if (choice.labels) choice.preint = false;
  // Light events (eye_pass.comp): kept where the scene needs them, which the estimate decides.
  choice.light_events =
      choice.light_on && !choice.point && options.light_events != LightEvents::off;
  // Thin light: forced, or chosen by the estimate below (never with hard surfaces).
  choice.thin_light =
      choice.light_on && !choice.surfaces && !choice.point && options.thin_light == ThinLight::on;
  if (choice.thin_light) choice.light_events = false;
  stats.tf_feature = narrowest_opacity_feature(setup.tf);
  if (visible) {
    auto planned = plan_frame(in, choice, plan_for);
    if (!planned) return planned.error();
    if (planning_for) {  // the plan is the frame's work here (plan_on_copy)
      stats.estimate_ms = planned->estimate.ms;
      stats.render_ms = ms_since(t0);
      return out;
    }
    choice.preint = planned->preint;
    choice.light_events = planned->light_events;
    choice.thin_light = planned->thin_light;
    const Estimate* estimate = &planned->estimate;
    const SlicingPlan chosen = plan_for(estimate->spacing_scale, estimate->light_scale);
    // The skin model's own error (a normal from the gradient, a locally plane skin) does not
    // shrink with the slices or the light buffer that the estimate varies: a frame with hard
    // surfaces says its error is not estimated rather than print a number that misses it; so
    // does a frame whose target lies beyond its plan's cap (a label map's: Estimate::beyond_cap).
    stats.error_estimated = estimate->estimated && !choice.surfaces && !estimate->beyond_cap;
    stats.predicted_error = estimate->error;
    stats.predicted_light_error = estimate->light_error;
    stats.predicted_alpha_error = estimate->alpha_error;
    stats.estimate_ms = estimate->ms;
    stats.estimate_copy_ms = estimate->copy_ms;
    stats.error_order = estimate->order;
    plan = chosen;
    // The frame's cut-off: relative to the larger of each ray's radiance and the frame's RMS,
    // at the share the estimate measured (its previews leave the floor at 0).
    plan.radiance_floor = estimate->radiance_rms;
    plan.early_termination *= estimate->termination_scale;
  }

  stats.plan = plan;
  stats.value_per_slab = vol.bricks.value_step / plan.slices_per_voxel;
  const glm::dvec3 extent = 2.0 * setup.box_half;
  const glm::dvec3 clip = in.clip_hi - in.clip_lo;
  stats.occupied_fraction =
      visible ? clip.x * clip.y * clip.z / (extent.x * extent.y * extent.z) : 0.0;
  stats.light_pass = choice.light_on;
  stats.precision = choice.fp16 ? "float16" : "float32";
  stats.preintegrated = choice.preint;
  stats.space_skipping = choice.skipping;
  stats.surfaces = choice.surfaces;
  stats.light_events = choice.light_events;
  stats.thin_light = choice.thin_light;
  stats.chromatic = setup.tf.chromatic();
  stats.surface_term = choice.lit && setup.surface.on;
  const char* path_names[] = {"isotropic", "per_ray", "per_sample_analytic", "per_sample_table",
                              varying_g && setup.phase_table_weight < 1.0
                                  ? "rgb_table_per_ray_hg_per_sample"
                                  : "rgb_table_per_ray"};
  stats.phase_path = choice.lit ? path_names[choice.phase_path] : "none";

  auto frame_out = dispatch(in, choice, plan, setup.image.width, setup.image.height, stats);
  if (!frame_out) return frame_out.error();
  out.frame = std::move(*frame_out);
  stats.render_ms = ms_since(t0);
  stats.device_bytes = memory.used();
  return out;
}

Result<image::Frame> RendererImpl::dispatch(const FrameInputs& in, const FrameChoice& choice,
                                            const SlicingPlan& plan, int width, int height,
                                            FrameStats& stats, const PreviewWindow* window) {
  const scene::FrameSetup& setup = in.setup;
  ResidentVolume& vol = in.vol;
  const TfTables& tables = in.tables;
  const std::vector<std::uint8_t>& occupancy = in.occupancy;
  const glm::dvec3 clip_lo = in.clip_lo, clip_hi = in.clip_hi;
  const glm::ivec3 dims = vol.layout.dims;
  const bool fp16 = choice.fp16, light_on = choice.light_on;
  const int phase_path = choice.phase_path;
  const int normalization = int(setup.phase.normalization);
  const int g_source = int(setup.phase.g_source);
  stats.light_ms = stats.eye_ms = 0.0;
  if (cancelled()) return cancelled_error();  // between the estimate's previews and the frame

  const bool chromatic = setup.tf.chromatic();
  // A point light's light pass is its grid: the light buffers stay minimal.
  SlicingPlan buffers = plan;
  if (choice.point) buffers.light_resolution = 8;
  Status st = ensure_frame(width, height, buffers, fp16, chromatic);
  if (!st) return st.error();
  const diffusion::Field* field = choice.field.get();
  if (field) st = ensure_multiple_field(field, choice.field_key);
  if (!st) return st.error();
  const bool grid_pass = choice.point && light_on;
  if (grid_pass) st = ensure_point_grid(plan.grid_nodes);
  if (!st) return st.error();
  FrameResources& fr = *frame;

  // Frame parameters.
  gpu::PenFrameParams p{};
  p.box_half = v4(setup.box_half, 1.0 / setup.tf.opacity_unit_distance);
  p.slice_axis = v4(plan.axis, plan.first_plane);
  p.slice_step = glm::vec4(float(plan.spacing), float(plan.light_step),
                           float(plan.early_termination), float(plan.radiance_floor));
  p.slice_count = glm::ivec4(plan.slices, 0, 0, 0);
  // Multiple scattering's diffuse light replaces the ambient term.
  p.light_dir = v4(setup.light.direction, field ? 0.0 : setup.light.ambient);
  if (field) p.multiple = glm::vec4(float(field->g), float(field->source_bound), 0.0f, 0.0f);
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
  // The eye pass covers the pixels whose rays may meet the clip box (its projection, a pixel of
  // margin: preview_window); every other ray would march nothing and write the background, so
  // the frame is cleared to it there instead (on lavapipe an invocation that misses still
  // costs about 30 ns). A preview's window is that projection already.
  glm::ivec4 eye_window(0, 0, width, height);
  if (!window && !options.whole_frame_eye_pass) {
    const PreviewWindow covered = preview_window(setup, clip_lo, clip_hi);
    eye_window = covered.empty() ? glm::ivec4(0)
                                 : glm::ivec4(covered.x0, covered.y0, covered.x1, covered.y1);
  }
  p.eye_window = eye_window;
  const glm::ivec2 eye_extent(eye_window.z - eye_window.x, eye_window.w - eye_window.y);
  const bool eye_clears = eye_extent.x * eye_extent.y < width * height;
  stats.eye_window_fraction = double(eye_extent.x) * eye_extent.y / (double(width) * height);
  // A bound on a per-sample phase function, for early termination: the renormalized forms
  // peak at 1, the normalized ones at their peak for the largest |g| a sample can have.
  const double phase_bound = setup.phase.normalization == protocol::Normalization::normalized
                                 ? shared::f64::pen_hg_peak(shared::f64::PEN_G_MAX)
                                 : 1.0;
  p.phase = glm::vec4(float(setup.phase.g), float(phase_bound),
                      float(plan.termination_transmittance), 0.0f);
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
  if (choice.labels) {
    st = stage_labels(tables, setup.labels);
    if (!st) return st.error();
  }
  p.clip_min = v4(clip_lo, 0.0);
  p.clip_max = v4(clip_hi, 0.0);
  p.light_clip_min = v4(in.light_lo, 0.0);
  p.light_clip_max = v4(in.light_hi, 0.0);
  const int planes = int(std::min<std::size_t>(setup.clip.planes.size(), gpu::PEN_MAX_CLIP_PLANES));
  for (int i = 0; i < gpu::PEN_MAX_CLIP_PLANES; ++i)  // unused ones keep everything
    p.clip_planes[i] = i < planes ? glm::vec4(setup.clip.planes[i]) : glm::vec4(0, 0, 0, 1);
  p.clip_counts = glm::ivec4(planes, setup.clip.light_clipped ? planes : 0, 0, 0);
  p.volume_dims = glm::ivec4(dims, BrickGrid::kBrick);
  p.volume_tiles = glm::ivec4(vol.layout.core, vol.layout.tiles());
  const glm::dvec3 k = setup.tf.extinction;
  p.extinction = v4(k, 100.0 / std::min({k.x, k.y, k.z}));
  const scene::SurfaceSetup& sf = setup.surface;
  p.surface =
      glm::vec4(float(sf.weight), float(sf.inv_gradient), float(sf.specular), float(sf.shininess));
  const scene::LightSetup& light = setup.light;
  p.light_cone = glm::vec4(-2.0f, 0.0f, 1.0f, 0.0f);
  if (choice.point) {
    const double r_min2 = light.min_distance * light.min_distance;
    p.light_position = v4(light.position, r_min2);
    p.light_spot = v4(light.spot_axis, light.cos_outer);
    // The falloff's largest value over the eye's clip box: at its point nearest the light.
    const glm::dvec3 nearest = glm::clamp(light.position, clip_lo, clip_hi);
    const glm::dvec3 gap = light.position - nearest;
    const double most = shared::f64::pen_point_falloff(glm::dot(gap, gap), r_min2, light.falloff);
    p.light_cone = glm::vec4(float(light.cos_inner), float(light.falloff), float(most), 0.0f);
    const glm::dvec3 extent = in.light_hi - in.light_lo;
    p.grid_min = v4(in.light_lo, 0.0);
    p.grid_scale = v4(glm::dvec3(glm::max(plan.grid_nodes - 1, 1)) / glm::max(extent, 1e-30), 0.0);
    p.grid_nodes = glm::ivec4(glm::max(plan.grid_nodes, 1), 0);
  }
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
    // Binding 1 of both sets: the volume's image, or its tiles each at its slot (the unused
    // entries repeat the first: every descriptor of the array must be valid).
    std::array<vk::DescriptorImageInfo, gpu::PEN_MAX_VOLUME_TILES> volume_infos;
    volume_infos.fill(sampled(vol.tiles[0], ro));
    for (int i = 0; i < vol.layout.tiles(); ++i)
      volume_infos[std::size_t(TileLayout::slot(vol.layout.tile(i)))] =
          sampled(vol.tiles[std::size_t(i)], ro);
    vk::DescriptorImageInfo light_infos[] = {
        volume_infos[0],
        sampled(tf_color, ro),
        sampled(tf_anisotropy, ro),
        {nullptr, grid_pass ? *point_grid.view : *fr.light_buffers.view, general},
        {nullptr, *fr.light_carry.view, general}};
    vk::DescriptorImageInfo eye_infos[] = {volume_infos[0],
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
    for (std::uint32_t b = 2; b <= 5; ++b)
      add(*sets[0], b, b <= 3 ? T::eCombinedImageSampler : T::eStorageImage, &light_infos[b - 1],
          nullptr);
    for (std::uint32_t b = 2; b <= 7; ++b)
      add(*sets[1], b, b <= 5 ? T::eCombinedImageSampler : T::eStorageImage, &eye_infos[b - 1],
          nullptr);
    for (int set = 0; set < 2; ++set)
      writes.push_back({.dstSet = *sets[set],
                        .dstBinding = 1,
                        .descriptorCount = std::uint32_t(volume_infos.size()),
                        .descriptorType = T::eCombinedImageSampler,
                        .pImageInfo = volume_infos.data()});
    for (std::uint32_t b = 8; b <= 10; ++b)
      for (int set = b <= 9 ? 0 : 1; set < 2; ++set)
        add(*sets[set], b, T::eCombinedImageSampler, &shared_infos[b - 8], nullptr);
    const vk::DescriptorImageInfo rgb_table_info = sampled(rgb_table, ro);
    add(*sets[1], 11, T::eCombinedImageSampler, &rgb_table_info, nullptr);
    const vk::DescriptorImageInfo grid_info = sampled(point_grid, general);
    add(*sets[1], 12, T::eCombinedImageSampler, &grid_info, nullptr);
    // Bindings 14 .. 17 of both sets: the frame's label map and its tables, or placeholders.
    const vk::DescriptorImageInfo label_infos[] = {
        {*nearest, *(choice.labels && frame_labels ? *frame_labels : labels.empty_map).view, ro},
        {*nearest, *labels.slots.view, ro},
        sampled(labels.color_opacity, ro),
        sampled(labels.anisotropy, ro)};
    for (std::uint32_t b = 14; b <= 17; ++b)
      for (int set = 0; set < 2; ++set)
        add(*sets[set], b, T::eCombinedImageSampler, &label_infos[b - 14], nullptr);
    const vk::DescriptorImageInfo field_infos[] = {
        sampled(multiple_images[0], ro), sampled(multiple_images[1], ro),
        sampled(multiple_images[2], ro), sampled(multiple_images[3], ro),
        sampled(multiple_images[4], ro)};
    writes.push_back({.dstSet = *sets[1],
                      .dstBinding = 13,
                      .descriptorCount = 5,
                      .descriptorType = T::eCombinedImageSampler,
                      .pImageInfo = field_infos});
    device.updateDescriptorSets(writes, {});

    const int preintegration = choice.preint ? 1 : 0;
    const int skipping = choice.skipping ? 1 : 0;
    const int thin = light_on && choice.thin_light ? 1 : 0;
    // Clip planes (SPEC_CLIP_PLANES) only where the scene has them: the loops over them are
    // compiled out of every other frame's passes.
    const int clip_planes = setup.clip.planes.empty() ? 0 : 1;
    const int tiled = vol.layout.tiled() ? 1 : 0;  // SPEC_TILED
    const int with_labels = choice.labels ? 1 : 0;  // SPEC_LABELS
    vk::Pipeline light_pipeline = light_on && !choice.point
                                      ? pipeline(0, {1, 0, 0, 0, preintegration, 0, 0, 0, thin,
                                                     clip_planes, 0, 0, 0, 0, tiled, with_labels})
                                      : vk::Pipeline{};
    vk::Pipeline grid_pipeline =
        grid_pass
            ? pipeline(2, {1, 0, 0, 0, 0, 0, 0, 0, 0, clip_planes, 0, 0, 1, 0, tiled, with_labels})
            : vk::Pipeline{};
    vk::Pipeline eye_pipeline =
        pipeline(1, {light_on     ? gpu::PEN_LIGHT_SHADOWED
                     : choice.lit ? gpu::PEN_LIGHT_UNSHADOWED
                                  : gpu::PEN_LIGHT_OFF,
                     phase_path, normalization, g_source, preintegration, skipping,
                     choice.surfaces ? 1 : 0, light_on && choice.light_events ? 1 : 0, thin,
                     clip_planes, chromatic ? 1 : 0, choice.lit && setup.surface.on ? 1 : 0,
                     choice.point ? 1 : 0, field ? 1 : 0, tiled, with_labels});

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
          record_labels(cmd);
          if (field_pending) {  // the multiple-scattering field's five textures, one after another
            const vk::Extent3D e = multiple_images[0].desc.extent;
            const std::uint64_t bytes = std::uint64_t(e.width) * e.height * e.depth * 16;
            for (int t = 0; t < 5; ++t) {
              const Image& image = multiple_images[t];
              image_barrier(cmd, *image.image, vk::ImageLayout::eUndefined,
                            vk::ImageLayout::eTransferDstOptimal, S::eTopOfPipe, {}, S::eTransfer,
                            A::eTransferWrite);
              vk::BufferImageCopy region{
                  .bufferOffset = t * bytes,
                  .imageSubresource = {vk::ImageAspectFlagBits::eColor, 0, 0, 1},
                  .imageExtent = e};
              cmd.copyBufferToImage(*multiple_staging.buffer, *image.image,
                                    vk::ImageLayout::eTransferDstOptimal, region);
              image_barrier(cmd, *image.image, vk::ImageLayout::eTransferDstOptimal, ro,
                            S::eTransfer, A::eTransferWrite, S::eComputeShader, A::eShaderRead);
            }
            field_pending = false;
          }
          for (Image* image :
               {&fr.light_buffers, &fr.light_carry, &fr.eye_state, &fr.frame_out, &point_grid})
            image_barrier(cmd, *image->image, vk::ImageLayout::eUndefined, general, S::eTopOfPipe,
                          {}, S::eComputeShader | S::eTransfer,
                          A::eShaderRead | A::eShaderWrite | A::eTransferWrite);
          if (eye_clears) {  // the pixels outside the eye window: what their rays would write
            const vk::ClearColorValue background(
                std::array<float, 4>{float(bg[0]), float(bg[1]), float(bg[2]), float(bg[3])});
            const vk::ImageSubresourceRange all{vk::ImageAspectFlagBits::eColor, 0, 1, 0, 1};
            cmd.clearColorImage(*fr.frame_out.image, general, background, all);
            memory_barrier(cmd, S::eTransfer, A::eTransferWrite, S::eComputeShader,
                           A::eShaderWrite);
          }
          if (timed) {
            cmd.resetQueryPool(*timestamps, 0, kMaxTimestamps);
            cmd.writeTimestamp(S::eComputeShader, *timestamps, query++);
          }
          // A point light's grid, once for the frame (timed with chunk 0's light pass).
          if (grid_pass) {
            const glm::ivec3 n = plan.grid_nodes;
            cmd.bindPipeline(vk::PipelineBindPoint::eCompute, grid_pipeline);
            cmd.bindDescriptorSets(vk::PipelineBindPoint::eCompute, *light_layout, 0, *sets[0], {});
            cmd.pushConstants<gpu::PenChunk>(*light_layout, vk::ShaderStageFlagBits::eCompute, 0,
                                             gpu::PenChunk{});
            cmd.dispatch(std::uint32_t(n.x + 7) / 8, std::uint32_t(n.y + 7) / 8,
                         std::uint32_t(n.z));
            memory_barrier(cmd, S::eComputeShader, A::eShaderWrite, S::eComputeShader,
                           A::eShaderRead);
          }
        }
        for (int c = first; c < last; ++c) {
          gpu::PenChunk chunk{};
          chunk.range.x = c * plan.chunk_slices;
          chunk.range.y = std::min(plan.slices, (c + 1) * plan.chunk_slices);
          chunk.range.z = (c == 0 ? gpu::PEN_FLAG_FIRST_CHUNK : 0) |
                          (c == plan.chunks - 1 ? gpu::PEN_FLAG_LAST_CHUNK : 0);
          if (light_on && !choice.point) {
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
          if (eye_extent.x > 0 && eye_extent.y > 0)
            cmd.dispatch(std::uint32_t(eye_extent.x + 7) / 8, std::uint32_t(eye_extent.y + 7) / 8,
                         1);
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

}  // namespace penumbra::render
