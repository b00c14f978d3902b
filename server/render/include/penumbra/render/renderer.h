// The half-angle slicing renderer: volumes resident on the device, frames rendered by a light
// pass and an eye pass per chunk of slices (see shaders/light_pass.comp, eye_pass.comp), with
// the pipeline chosen per scene so each frame models only what it needs.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "penumbra/formats/volume.h"
#include "penumbra/image/frame.h"
#include "penumbra/render/context.h"
#include "penumbra/render/slicing.h"
#include "penumbra/scene/frame_setup.h"

namespace penumbra::render {

// How a per-sample varying g is evaluated (constant g is always one evaluation per ray).
enum class PhaseEvaluation { analytic, table };

// Transfer-function pre-integration (slab optical depth and colour from cumulative tables over
// the values at the slab's two ends, instead of the value at its middle). automatic: on where
// the transfer function has features finer than the values one slab spans (chosen per frame).
enum class Preintegration { automatic, off, on };

// Empty-space skipping inside the clip box (bricks transparent under the transfer function).
enum class SpaceSkipping { automatic, off, on };
// Light events (eye_pass.comp): automatic compiles them out where the estimate finds that the
// medium at the faces the light enters is too thin for them to matter (render_frame.cpp),
// and keeps them in explicit plans; on and off force either (benchmarks and tests).
enum class LightEvents { automatic, on, off };
// Thin light (eye_pass.comp, light_pass.comp): each piece lit by the light's transmittance at
// its slab's middle plane, interpolated from the light buffer, instead of the closed-form slab
// integral. automatic: where the estimate finds it about as accurate as the integral (it
// differs from it by at most half of the scheme's own error at a coarse preview: thin media;
// render_frame.cpp); on forces it (not for hard surfaces, whose skin needs the integral), off
// never (benchmarks and tests). Explicit plans keep the integral.
enum class ThinLight { automatic, on, off };

// A volume beyond one 3D image of the device is held as at most this many tiles, each within
// maxImageDimension3D per axis and maxMemoryAllocationSize (shaders/common/frame_params.glsl).
inline constexpr int kMaxVolumeTiles = 8;

struct RendererOptions {
  std::uint64_t memory_budget = 4ull << 30;         // device memory for volumes and frames
  // Bound on one chunk's light-buffer array. A chunk is one device submission where a frame
  // may be abandoned (render's `cancelled`), so this also bounds how long an abandoned frame
  // keeps the device: 64 MiB is ~16 M texel-slices, about 0.75 s on lavapipe with 2 cores
  // (256 MiB held it ~3 s). Frames chunked differently differ by < 1e-5 (ChunkedLightBuffers).
  std::uint64_t light_buffer_bytes = 64ull << 20;
  PhaseEvaluation varying_g = PhaseEvaluation::analytic;
  int phase_table_theta = 1024;  // rows of the (theta, g) table
  int phase_table_g = 1024;      // columns (4 MiB of float32 with 1024 rows)
  Preintegration preintegration = Preintegration::automatic;
  SpaceSkipping space_skipping = SpaceSkipping::automatic;
  LightEvents light_events = LightEvents::automatic;
  ThinLight thin_light = ThinLight::automatic;
  // Voxels per tile along each axis for every volume (0: one image where the device allows,
  // tiles only beyond its limits). Tests set it to cut small volumes into tiles.
  glm::ivec3 tile_voxels{0, 0, 0};
  // A volume uploads in slabs of z-slices through a staging buffer of at most this many bytes
  // (one slice at least): the staging memory, and how long a cancelled upload (a background
  // one that gives way to a frame) keeps the device. Tests set it small.
  std::uint64_t upload_slab_bytes = 16ull << 20;
  // The eye pass over every pixel of a frame, not only those that may see the clip box (the
  // frame is the same: tests and benchmarks compare the two).
  bool whole_frame_eye_pass = false;
};

// One light's part of a frame of several (scene::FrameSetup::more_lights).
struct LightStats {
  SlicingPlan plan;
  bool light_pass = false, light_events = false, thin_light = false;
  bool error_estimated = true;
  double max_error = 0.0;        // the target it was planned at: its share of the frame's
  double predicted_error = 0.0;  // relative RMSE of this light's frame, as FrameStats'
  double light_ms = 0.0, eye_ms = 0.0, estimate_ms = 0.0;
};

// What a frame modelled and what it cost; reported with every frame.
struct FrameStats {
  SlicingPlan plan;
  bool light_pass = false;
  std::string phase_path;       // "isotropic", "per_ray", "per_sample_analytic", "per_sample_table"
  std::string precision;        // "float32" or "float16" light/eye buffers
  bool preintegrated = false;   // slabs integrated from cumulative transfer-function tables
  bool space_skipping = false;  // empty bricks inside the clip box skipped per ray
  bool surfaces = false;        // hard surfaces located inside pieces, lit through their skin
  bool light_events = false;    // pieces cut where the light's way in changes (lit box faces)
  bool thin_light = false;      // light at each slab's middle plane, not the slab integral
  bool chromatic = false;       // extinction per colour channel (the eye's T per channel)
  bool surface_term = false;    // the gradient surface term blended with the phase function
  int volume_tiles = 1;         // images the volume is held in (tiles beyond one device image)
  int label_slots = 0;          // with a label map: its classifications (1 + table entries)
  // Multiple scattering (quality.multiple_scattering; penumbra/diffusion): whether the frame
  // adds the diffuse light, and why where the scene asked for "auto" or "on"; its field's grid
  // side (cells along the longest axis) and the time its solve took (0 when cached).
  bool multiple_scattering = false;
  std::string multiple_scattering_reason;
  int multiple_cells = 0;
  double multiple_ms = 0.0;
  // The frame's model against the path-traced ground truth (relative RMSE), where the scene
  // asked for "auto" or "on": single scattering's (the share of the radiance it misses) where
  // the frame is single-scattering, the approximation's known error where it models multiple
  // scattering (fields.cpp). NaN with "off": DESIGN.md's model is the target then.
  double model_error = std::numeric_limits<double>::quiet_NaN();
  // Relative RMSE of the frame's volume radiance against the converged integral, estimated
  // from previews of the part of the frame the volume covers (see Renderer::render), and the
  // light buffer's share of it; never below 1e-6 for a visible volume. When the estimate was
  // not made (an explicit plan whose previews would cost more than a quarter of the frame),
  // error_estimated is false and both are NaN: unknown, not 0. The alpha channel's predicted
  // relative RMSE (over the RMS alpha where the volume is), which the plan meets too.
  bool error_estimated = true;
  double predicted_error = 0.0;
  double predicted_light_error = 0.0;
  double predicted_alpha_error = 0.0;
  double value_per_slab = 0.0;     // typical (90th percentile) volume value change across a slab
  double tf_feature = 0.0;         // narrowest transfer-function opacity segment (value units)
  double occupied_fraction = 1.0;  // volume of the clip box / volume of the box
  // The frame's pixels the eye pass covered: those whose rays may meet the clip box (its
  // projection's bounding rectangle); the rest are the background.
  double eye_window_fraction = 1.0;
  double upload_ms = 0.0;          // volume upload, 0 when resident
  double estimate_ms = 0.0;        // the error estimate (its small previews), 0 when cached
                                   // or not made
  // The part of the estimate made on the volume's low-resolution copy while the full volume
  // was read (Renderer::plan_on_copy), 0 where none was: estimate_ms is then the full volume's
  // verification of that plan.
  double estimate_copy_ms = 0.0;
  double error_order = 0.0;        // the measured order of the error in the slice spacing
  double render_ms = 0.0;          // command recording + GPU work + readback
  double light_ms = 0.0;           // GPU time of the light passes (device timestamps)
  double eye_ms = 0.0;             // GPU time of the eye passes
  std::uint64_t device_bytes = 0;  // device memory in use after the frame
  // A frame of several lights: each light's plan and cost, in the scene's order (empty for one
  // light). The fields above are then the first light's, but for the timings and
  // estimate_ms (the lights' sum), light_pass (any light's) and the predicted errors: of
  // the sum, bounded from the lights' (render_lights in lights.cpp).
  std::vector<LightStats> lights;
};

struct RenderOutput {
  image::Frame frame;
  FrameStats stats;
};

// The renderer's output version: bumped whenever its frames of the same scene change, so that
// frame ETags (service) expire and a saved frame's provenance says which renderer made it.
constexpr const char* kRendererVersion = "penumbra-render-1";

// What produced a frame (issue 16), for its PNG text chunks and EXR header attributes
// (image::encode): the program and renderer versions, the scene's canonical hash and document,
// the volume's id (content hash, or builtin:<name>:<size>), the plan with what it modelled,
// and the predicted error ("not_estimated" where the frame could not bound it). Deterministic:
// no timings, so the same scene gives the same bytes.
image::Provenance frame_provenance(const protocol::Scene& scene, const std::string& volume_id,
                                   const FrameStats& stats);

class RendererImpl;

class Renderer {
 public:
  static Result<std::unique_ptr<Renderer>> create(Context& context,
                                                  const RendererOptions& options = {});
  ~Renderer();

  // Renders one frame. The volume is uploaded on first use and stays resident (by id).
  // The slice spacing and light-buffer size come from quality.max_error (unless given): a
  // model gives a first spacing and texel, and an estimate of their errors (previews of about
  // 4096 pixels at 1, 2 and 4 times the spacing and 1.4 and 2 times the texel: the differences
  // give each knob's order and, by Richardson extrapolation, its error) picks the cheapest pair
  // that meets the target. Estimates are cached per
  // scene (volume, transfer function, phase, light, clipping, quality, view direction to ~7
  // degrees), so an
  // interactive session pays it once per edit, not per frame. Not thread-safe: one frame at a time
  // per Renderer. `cancelled`, when given, is asked before each device submission (each of the
  // estimate's previews, each chunk of slices of the frame, then submitted one at a time): once
  // it answers true the frame is abandoned with Error "cancelled" and the device is free.
  Result<RenderOutput> render(const scene::FrameSetup& setup, const formats::Volume& volume,
                              const std::function<bool()>& cancelled = {});

  // Plans a frame of the full volume `full_id` of `full_dims` voxels on its low-resolution
  // copy (a frame setup of the copy made for the full volume: make_frame_setup's
  // scene::FullVolume), while the full volume is read (service/render_service.cpp): the error
  // estimate's rounds are rendered on the copy at the full volume's slice spacings and light
  // texels, and the plan is kept for the full volume's first frame of the scene, which
  // verifies it on its own previews (FrameStats::estimate_copy_ms, estimate_ms). Renders no
  // frame; a frame already estimated, or whose plan is explicit, costs nothing. The stats say
  // what it did (estimate_ms, upload_ms of the copy). `cancelled` as for render().
  Result<FrameStats> plan_on_copy(const scene::FrameSetup& setup, const formats::Volume& copy,
                                  const std::string& full_id, const std::array<int, 3>& full_dims,
                                  const std::function<bool()>& cancelled = {});

  // Uploads the volume ahead of its frames (a series' next frames, a preview copy's full
  // volume: service/render_service.cpp) where it is not resident. Without `evict` it must fit
  // beside what is resident within half the memory budget, so that frames keep room: nothing
  // is evicted for it; with it, least recently used volumes make room as for a frame.
  // `cancelled`, asked between slabs of the upload, stops it (nothing is kept). True where it
  // is resident now. Not thread-safe, as render().
  bool prefetch(const formats::Volume& volume, double* upload_ms = nullptr,
                const std::function<bool()>& cancelled = {}, bool evict = false);
  // Whether the volume of this id is on the device now. Thread-safe.
  bool is_resident(const std::string& id) const;

  std::uint64_t device_bytes() const;
  void set_varying_g(PhaseEvaluation evaluation);
  void set_preintegration(Preintegration mode);
  void set_space_skipping(SpaceSkipping mode);
  void set_light_events(LightEvents mode);
  void set_thin_light(ThinLight mode);

 private:
  explicit Renderer(std::unique_ptr<RendererImpl> impl);
  std::unique_ptr<RendererImpl> impl_;
};

}  // namespace penumbra::render
