// The rendering service behind the HTTP API: resolves a scene's volume (store, builtin or an
// allowlisted path), queues the frame on the one render worker that owns the device, encodes
// it, and caches encoded frames by ETag. Many request threads, one device: the queue is
// bounded (full -> "queue_full"), each request has a deadline, and a newer request with the
// same supersede key replaces an older one still waiting. Thread-safe.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "penumbra/formats/loaders.h"
#include "penumbra/protocol/scene.h"
#include "penumbra/render/renderer.h"
#include "penumbra/scene/phase_tables.h"
#include "penumbra/service/metrics.h"
#include "penumbra/store/volume_store.h"

namespace penumbra::service {

struct ServiceOptions {
  std::filesystem::path data_dir = "penumbra-data";
  bool shared_data_dir = false;  // replicas use data_dir at once (store::Sharing::shared)
  std::uint64_t device_budget = 4ull << 30;        // device memory for volumes and frames
  int tile_voxels = 0;  // > 0: every volume as tiles of this side (render::RendererOptions)
  std::uint64_t host_cache_bytes = 2ull << 30;     // volumes kept in host memory: uploaded ones,
                                                   // and builtin and path ones, each this much
  std::uint64_t frame_cache_bytes = 256ull << 20;  // encoded frames kept by ETag
  std::uint64_t mie_cache_bytes = 256ull << 20;    // computed Mie tables' files on disk
  int queue_length = 32;                           // frames waiting for the device
  std::chrono::milliseconds deadline{30000};       // per request, queueing included
  protocol::Limits limits;
  // What an upload or a path volume may hold, before the device's own bound (load_limits()):
  // no constant caps the voxels or the axes here.
  formats::LoadLimits load_limits{.max_voxels = std::uint64_t(1) << 40, .max_dim = 1 << 20};
  std::vector<std::filesystem::path> import_allowlist;  // directories "volume.path" may name
  store::PreviewPolicy previews;  // which stored volumes get a low-resolution copy
  // A full frame of a stored volume read from the store first is planned on its copy while
  // the volume is read (Renderer::plan_on_copy); false: on the volume alone.
  bool estimate_on_copy = true;
  render::ContextOptions device;
};

struct EncodedFrame {
  std::vector<std::uint8_t> bytes;
  protocol::ImageFormat format = protocol::ImageFormat::png;
  std::string etag;  // quoted strong ETag of the canonical scene (volume id inside)
  render::FrameStats stats;
  double load_ms = 0.0;   // resolving the volume (host cache or disk)
  double queue_ms = 0.0;  // waiting for the device
  double encode_ms = 0.0;
  bool cached = false;  // served from the frame cache
  // The volume the frame shows, box-averaged by these factors per axis ({1, 1, 1}: the volume
  // itself): volume.downsample, or the fallback for a volume the device cannot hold, or
  // (stand_in) quality.preview's low-resolution copy of a stored volume not on the device. A
  // stand-in's frame is not cached, its ETag is not the scene's, and its error against the
  // full volume is not estimated.
  std::array<int, 3> volume_copy{1, 1, 1};
  bool stand_in = false;
  bool from_copy() const { return volume_copy != std::array<int, 3>{1, 1, 1}; }
};

class RenderServiceImpl;

class RenderService {
 public:
  static Result<std::unique_ptr<RenderService>> create(const ServiceOptions& options);
  ~RenderService();

  // The ETag a frame of this scene has (cheap: no rendering).
  static std::string etag_of(const protocol::Scene& scene);

  // Renders a scene, or returns the cached frame with the same ETag. Errors: "not_found"
  // (volume id), "queue_full", "deadline_exceeded", "superseded", "shutting_down",
  // "out_of_device_memory"/"volume_too_large", "forbidden" (path outside the allowlist), ...
  // `deadline`: this request's own, at most the daemon's (longer ones are capped); zero means
  // the daemon's. Past it the frame is abandoned: not rendered if still queued, its device work
  // cancelled between submissions if rendering (render::Renderer::render). `client_gone`, when
  // given, is asked every 50 ms while the frame is awaited (on the calling thread): once true
  // the frame is abandoned the same way and the error is "client_closed".
  Result<EncodedFrame> render(const protocol::Scene& scene, const std::string& supersede_key = {},
                              std::chrono::milliseconds deadline = {},
                              const std::function<bool()>& client_gone = {});

  // Scene state for interactive clients: whole scene documents by id (random, 32 hex).
  // At most kMaxScenes; beyond, "too_many_scenes". Unknown ids: "not_found" (field "id").
  static constexpr std::size_t kMaxScenes = 4096;
  Result<std::string> create_scene(const protocol::Scene& scene);
  Result<protocol::Scene> get_scene(const std::string& id) const;
  Status put_scene(const std::string& id, const protocol::Scene& scene);
  Status delete_scene(const std::string& id);
  std::vector<std::string> scene_ids() const;

  store::VolumeStore& volumes();
  // options.load_limits bounded by the device: a volume is at most 2 x 2 x 2 tiles of the
  // device's largest 3D image (render::kMaxVolumeTiles), so each axis within twice
  // maxImageDimension3D, and its texels (4 bytes a voxel, float32's, the most a dtype takes)
  // within half the device budget. Beyond them a volume is box-averaged (or refused with
  // downsample off), and the answer says so.
  const formats::LoadLimits& load_limits() const;
  // Uploaded phase tables (data_dir/phase-tables) and computed Mie tables (data_dir/mie-cache),
  // which scenes with phase.model "mie" are resolved against.
  store::PhaseTableStore& phase_tables();
  const render::DeviceReport& device() const;
  Metrics& metrics();
  int queue_depth() const;
  bool rendering() const;  // a frame is on the device now
  std::uint64_t device_bytes() const;
  std::uint64_t device_budget() const;
  std::uint64_t frame_cache_bytes() const;  // encoded frames held (options.frame_cache_bytes)
  // Builtin and path volumes held in host memory (bounded by options.host_cache_bytes, as the
  // store's cache of uploaded volumes is).
  std::uint64_t loaded_volume_bytes() const;

  // Stops taking frames: queued ones fail with "shutting_down", the one rendering finishes.
  void shutdown();

 private:
  explicit RenderService(std::unique_ptr<RenderServiceImpl> impl);
  std::unique_ptr<RenderServiceImpl> impl_;
};

}  // namespace penumbra::service
