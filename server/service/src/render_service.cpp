#include "penumbra/service/render_service.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <future>
#include <iomanip>
#include <list>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <unordered_map>

#include "penumbra/image/frame.h"
#include "penumbra/store/host_cache.h"
#include "render_queue.h"

namespace penumbra::service {
namespace {

// Scene ids are 32 lowercase hex digits (create_scene); only such an id is echoed, anything
// else a client sends could be long or hostile.
Error scene_not_found(const std::string& id) {
  const bool well_formed = id.size() == 32 && std::all_of(id.begin(), id.end(), [](char c) {
                             return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
                           });
  return Error{"not_found",
               "no scene with id " + (well_formed ? id : std::string("(malformed id)")), "id"};
}

double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// Modification time and size of a file: a path volume edited in place is loaded again, and
// its frames get new ETags.
std::string path_stamp(const std::filesystem::path& file) {
  std::error_code ec;
  auto time = std::filesystem::last_write_time(file, ec).time_since_epoch().count();
  auto size = std::filesystem::file_size(file, ec);
  return ":" + std::to_string(time) + ":" + std::to_string(ec ? 0 : size);
}

// The id of the stored volume a scene shows (its id, or its series' frame); empty for builtin
// and path volumes.
std::string stored_id(const protocol::VolumeRef& ref) {
  using Kind = protocol::VolumeRef::Kind;
  if (ref.kind == Kind::id) return ref.id;
  if (ref.kind == Kind::series) return ref.series.at(std::size_t(ref.index));
  return "";
}

// A series frame's next frames to prefetch: the `count` after `index` (wrapping, as playback
// loops), other than the frame itself.
std::vector<std::string> frames_after(const protocol::VolumeRef& ref, std::size_t count) {
  std::vector<std::string> out;
  const std::size_t n = ref.series.size();
  for (std::size_t step = 1; step <= count && step < n; ++step) {
    const std::string& id = ref.series[(std::size_t(ref.index) + step) % n];
    if (id != ref.series[std::size_t(ref.index)] &&
        std::find(out.begin(), out.end(), id) == out.end())
      out.push_back(id);
  }
  return out;
}

}  // namespace

class RenderServiceImpl {
 public:
  ServiceOptions options;
  std::unique_ptr<render::Context> context;
  std::unique_ptr<render::Renderer> renderer;
  std::unique_ptr<store::VolumeStore> store;
  std::unique_ptr<store::PhaseTableStore> phase_tables;
  formats::LoadLimits load_limits;  // options.load_limits bounded by the device
  Metrics metrics;

  std::unique_ptr<RenderQueue> queue;  // after what it uses: stopped and gone first

  // Builtin and path volumes, least recently used first out once they pass
  // options.host_cache_bytes (a client walking through builtin sizes, or a file edited again
  // and again, would otherwise keep every one it ever asked for); made again when needed.
  mutable std::mutex volumes_mutex;
  store::HostCache loaded{0};

  mutable std::mutex scenes_mutex;
  std::map<std::string, protocol::Scene> scenes;

  std::mutex cache_mutex;
  // By the scene's ETag (a fallback frame's own ETag differs: see render()); front = most recent.
  std::list<std::pair<std::string, EncodedFrame>> cache_lru;
  std::unordered_map<std::string, std::list<std::pair<std::string, EncodedFrame>>::iterator>
      cache_index;
  std::uint64_t cache_bytes = 0;

  // A series is one grid over time: every frame stored, each with frame 0's dims and spacing
  // (playback, prefetch and a scene's clip box and camera all assume it). Metadata lookups
  // only: no volume is read.
  Status check_series(const protocol::VolumeRef& ref) const {
    std::optional<store::VolumeInfo> first;
    const auto text = [](const store::VolumeInfo& v) {
      char out[160];
      std::snprintf(out, sizeof out, "%dx%dx%d voxels of %g x %g x %g", v.dims[0], v.dims[1],
                    v.dims[2], v.spacing[0], v.spacing[1], v.spacing[2]);
      return std::string(out);
    };
    for (std::size_t k = 0; k < ref.series.size(); ++k) {
      const std::string field = "volume.series[" + std::to_string(k) + "]";
      auto info = store->info(ref.series[k]);
      if (!info) return Error{"not_found", field + " names no volume in this store", field};
      if (!first) {
        first = std::move(info);
        continue;
      }
      bool same = info->dims == first->dims;
      for (int a = 0; a < 3; ++a)
        same = same && std::abs(info->spacing[a] - first->spacing[a]) <= 1e-4 * first->spacing[a];
      if (!same)
        return Error{"invalid_value",
                     field + " has " + text(*info) + " and volume.series[0] " + text(*first) +
                         ": the frames of a series share one grid",
                     field};
    }
    return Ok{};
  }

  Result<std::shared_ptr<const formats::Volume>> resolve(const protocol::VolumeRef& ref) {
    using Kind = protocol::VolumeRef::Kind;
    if (ref.kind == Kind::series) {  // the frame shown: a stored volume
      protocol::VolumeRef frame;
      frame.kind = Kind::id;
      frame.id = ref.series.at(std::size_t(ref.index));
      auto volume = resolve(frame);
      if (!volume && volume.error().field == "volume.id") {
        Error e = volume.error();
        e.field = "volume.series[" + std::to_string(ref.index) + "]";
        return e;
      }
      return volume;
    }
    if (ref.kind == Kind::id) {
      // Name the field as the scene document spells it, like every other scene error.
      auto volume = store->get(ref.id);
      if (!volume && volume.error().field == "id") {
        Error e = volume.error();
        e.field = "volume.id";
        return e;
      }
      return volume;
    }
    std::string key;
    std::filesystem::path file;
    if (ref.kind == Kind::builtin) {
      key = "builtin:" + ref.builtin + ":" + std::to_string(ref.size);
    } else {
      std::error_code ec;
      file = std::filesystem::weakly_canonical(ref.path, ec);
      bool allowed = false;
      for (const auto& dir : options.import_allowlist) {
        auto base = std::filesystem::weakly_canonical(dir, ec);
        auto rel = file.lexically_relative(base);
        if (!rel.empty() && *rel.begin() != "..") allowed = true;
      }
      if (!allowed)
        return Error{"forbidden",
                     "volume.path is outside the daemon's import allowlist; upload the file to "
                     "/v1/volumes instead",
                     "volume.path"};
      key = "path:" + file.string() + path_stamp(file);
    }
    std::lock_guard lock(volumes_mutex);
    if (auto hit = loaded.find(key)) return hit;
    Result<formats::Volume> volume = Error{"internal", "", ""};
    if (ref.kind == Kind::builtin) {
      volume = formats::make_builtin(ref.builtin, ref.size);
    } else {
      // Any format, a DICOM folder included; detached NRRD data must lie beside the header.
      volume = formats::load_volume_file(file, {.limits = load_limits});
      if (!volume && volume.error().field == "path") {
        Error e = volume.error();
        e.field = "volume.path";
        return e;
      }
    }
    if (!volume) return volume.error();
    auto shared = std::make_shared<const formats::Volume>(std::move(*volume));
    loaded.insert(key, shared);
    return shared;
  }

  // A volume box-averaged by `factors` (formats::box_average), kept with the builtin and path
  // volumes in the host cache.
  Result<std::shared_ptr<const formats::Volume>> box_averaged(
      const std::shared_ptr<const formats::Volume>& volume, const std::array<int, 3>& factors) {
    const std::string key = "downsample:" + volume->id + ":" + std::to_string(factors[0]) + "," +
                            std::to_string(factors[1]) + "," + std::to_string(factors[2]);
    std::lock_guard lock(volumes_mutex);
    if (auto hit = loaded.find(key)) return hit;
    auto averaged = formats::box_average(*volume, factors);
    if (!averaged) return averaged.error();
    auto shared = std::make_shared<const formats::Volume>(std::move(*averaged));
    loaded.insert(key, shared);
    return shared;
  }

  std::optional<EncodedFrame> cache_get(const std::string& etag) {
    std::lock_guard lock(cache_mutex);
    auto it = cache_index.find(etag);
    if (it == cache_index.end()) return std::nullopt;
    cache_lru.splice(cache_lru.begin(), cache_lru, it->second);
    return it->second->second;
  }

  void cache_put(const std::string& key, const EncodedFrame& frame) {
    if (frame.bytes.size() > options.frame_cache_bytes / 4) return;  // keep the cache useful
    std::lock_guard lock(cache_mutex);
    if (cache_index.count(key)) return;
    cache_lru.emplace_front(key, frame);
    cache_index[key] = cache_lru.begin();
    cache_bytes += frame.bytes.size();
    while (cache_bytes > options.frame_cache_bytes && !cache_lru.empty()) {
      cache_bytes -= cache_lru.back().second.bytes.size();
      cache_index.erase(cache_lru.back().first);
      cache_lru.pop_back();
    }
  }
};

RenderService::RenderService(std::unique_ptr<RenderServiceImpl> impl) : impl_(std::move(impl)) {}
RenderService::~RenderService() = default;

Result<std::unique_ptr<RenderService>> RenderService::create(const ServiceOptions& options) {
  auto impl = std::make_unique<RenderServiceImpl>();
  impl->options = options;
  impl->loaded = store::HostCache(options.host_cache_bytes);
  const auto sharing = options.shared_data_dir ? store::Sharing::shared : store::Sharing::exclusive;
  auto store = store::VolumeStore::open(options.data_dir, options.host_cache_bytes, sharing,
                                        options.previews);
  if (!store) return store.error();
  impl->store = std::move(*store);
  auto phase_tables =
      store::PhaseTableStore::open(options.data_dir, {}, sharing, options.mie_cache_bytes);
  if (!phase_tables) return phase_tables.error();
  impl->phase_tables = std::move(*phase_tables);
  auto context = render::Context::create(options.device);
  if (!context) return context.error();
  impl->context = std::move(*context);
  {
    const render::DeviceReport& device = impl->context->report();
    formats::LoadLimits& limits = impl->load_limits;
    limits = options.load_limits;
    // Two tiles per axis (8 in all, render::kMaxVolumeTiles), each within the device's
    // largest 3D image, and 4 bytes a voxel (float32's, the most a dtype takes) within half the
    // device budget: the rest holds a frame's buffers while a tile's staging copy uploads.
    if (device.max_image_dimension_3d > 1)
      limits.max_dim = int(std::min<std::uint64_t>(std::uint64_t(std::max(limits.max_dim, 1)),
                                                   2 * (device.max_image_dimension_3d - 1)));
    limits.max_voxels = std::min<std::uint64_t>(
        limits.max_voxels, std::max<std::uint64_t>(options.device_budget / 2 / 4, 1));
  }
  auto renderer = render::Renderer::create(
      *impl->context,
      {.memory_budget = options.device_budget, .tile_voxels = glm::ivec3(options.tile_voxels)});
  if (!renderer) return renderer.error();
  impl->renderer = std::move(*renderer);
  impl->queue = std::make_unique<RenderQueue>(*impl->renderer, *impl->store, impl->metrics,
                                              options.queue_length);
  return std::unique_ptr<RenderService>(new RenderService(std::move(impl)));
}

std::string RenderService::etag_of(const protocol::Scene& scene) {
  // The canonical document with the renderer's version: a new renderer's frames are new.
  return '"' +
         protocol::fnv1a_hex(std::string(render::kRendererVersion) +
                             protocol::to_json(scene).dump()) +
         '"';
}

Result<EncodedFrame> RenderService::render(const protocol::Scene& scene,
                                           const std::string& supersede_key,
                                           std::chrono::milliseconds deadline,
                                           const std::function<bool()>& client_gone) {
  RenderServiceImpl& s = *impl_;
  const auto start = Clock::now();
  std::string etag = etag_of(scene);
  if (scene.volume.kind == protocol::VolumeRef::Kind::path) {  // a file, not a content id
    std::error_code ec;
    auto stamp = path_stamp(std::filesystem::weakly_canonical(scene.volume.path, ec));
    etag.insert(etag.size() - 1, "-" + std::to_string(std::hash<std::string>{}(stamp)));
  }
  if (auto hit = s.cache_get(etag)) {
    ++s.metrics.frame_cache_hits;
    hit->cached = true;
    // What this answer cost: no load, queue, upload or encode (the stats say how it was made).
    hit->queue_ms = hit->encode_ms = hit->load_ms = 0.0;
    hit->stats.upload_ms = 0.0;
    return *hit;
  }
  ++s.metrics.frame_cache_misses;
  if (scene.volume.kind == protocol::VolumeRef::Kind::series)
    if (Status series = s.check_series(scene.volume); !series) return series.error();
  // A preview frame of a stored volume that is not on the device: its low-resolution copy now,
  // the full volume loaded and uploaded behind it. Not with a label map, whose dims are the
  // full volume's.
  std::array<int, 3> copy_factors{1, 1, 1};
  std::shared_ptr<const formats::Volume> copy;
  scene::FullVolume copied;  // the full volume, where the copy stands in
  if (const std::string id = stored_id(scene.volume);
      scene.quality.preview && !scene.volume.labels && !scene.volume.downsampled() && !id.empty() &&
      !s.renderer->is_resident(id)) {
    if (const auto info = s.store->info(id)) {
      copy_factors = s.store->preview_factors(*info);
      auto found = copy_factors != std::array<int, 3>{1, 1, 1}
                       ? s.store->preview(id)
                       : Result<std::shared_ptr<const formats::Volume>>(Error{"not_found", "", ""});
      if (found) {
        copy = *found;
        copied = {info->dims, info->range};
        s.queue->want_full(id);
      } else {
        // No copy (stored before copies were kept): the volume now, its copy written behind.
        if (copy_factors != std::array<int, 3>{1, 1, 1} && found.error().code == "not_found")
          s.queue->want_copy(id);
        copy_factors = {1, 1, 1};
      }
    }
  }
  const auto budget =
      deadline.count() > 0 ? std::min(deadline, s.options.deadline) : s.options.deadline;
  // A full frame of a stored volume that must be read from the store first (neither on the
  // device nor in host memory), with a low-resolution copy: the error estimate's rounds run on
  // the copy while the volume is read (Renderer::plan_on_copy, queued before the frame), and
  // the frame verifies that plan on its own previews. An automatic plan of one light without
  // a label map (the only ones plan_on_copy plans).
  AbandonOnExit planning;
  if (const std::string id = stored_id(scene.volume);
      s.options.estimate_on_copy && !copy && !scene.quality.preview && !scene.quality.slices &&
      !scene.volume.labels && !scene.volume.downsampled() && !id.empty() &&
      !s.renderer->is_resident(id) && !s.store->in_memory(id)) {
    const auto info = s.store->info(id);
    if (info && s.store->preview_factors(*info) != std::array<int, 3>{1, 1, 1}) {
      auto found = s.store->preview(id);
      const scene::FullVolume stands_for{info->dims, info->range};
      auto setup = found ? scene::make_frame_setup(scene, **found, s.phase_tables.get(), nullptr,
                                                   &stands_for)
                         : Result<scene::FrameSetup>(found.error());
      if (setup && setup->more_lights.empty()) {
        auto job = std::make_shared<Job>();
        job->setup = std::move(*setup);
        job->volume = *found;
        job->plan_for_id = id;
        job->plan_for_dims = info->dims;
        // Superseded with its frame's scene, never by its own frame (queued after it).
        if (!supersede_key.empty()) job->supersede_key = supersede_key + "|plan";
        job->enqueued = Clock::now();
        job->deadline = start + budget;
        if (s.queue->push_plan(job)) planning.job = std::move(job);
      }
    }
  }
  auto volume =
      copy ? Result<std::shared_ptr<const formats::Volume>>(copy) : s.resolve(scene.volume);
  if (!volume) return volume.error();
  // volume.downsample, and the fallback for a volume the device cannot hold (stored by a
  // daemon with a larger device, or opened under a smaller --device-budget-mib): the volume
  // box-averaged, by the scene's factors or the smallest that fit the load limits, whichever
  // is larger per axis. The frame is the scene's, at that resolution, and says so.
  const scene::FullVolume full_grid{(*volume)->dims, (*volume)->range};
  const std::string volume_name = copy ? stored_id(scene.volume) : (*volume)->id;
  std::array<int, 3> averaged{1, 1, 1};
  if (!copy) {
    const std::array<int, 3> fit = formats::downsample_factors((*volume)->dims, s.load_limits);
    for (int a = 0; a < 3; ++a) averaged[a] = std::max(scene.volume.downsample[a], fit[a]);
    if (averaged != std::array<int, 3>{1, 1, 1}) {
      if (scene.volume.labels)  // a label map of the volume's dims cannot be averaged with it
        return Error{"volume_too_large",
                     "the volume does not fit this daemon's device, and a volume with "
                     "volume.labels is never box-averaged",
                     "volume.labels"};
      auto smaller = s.box_averaged(*volume, averaged);
      if (!smaller) return smaller.error();
      averaged = (*smaller)->downsample;  // as applied (a factor beyond an axis is its dims)
      volume = *smaller;
    }
  }
  // A label map (volume.labels): its own stored volume, or the volume itself.
  std::shared_ptr<const formats::Volume> labels;
  if (const auto& map = scene.volume.labels) {
    if (map->id.empty()) {
      labels = *volume;
    } else {
      protocol::VolumeRef ref;
      ref.kind = protocol::VolumeRef::Kind::id;
      ref.id = map->id;
      auto found = s.resolve(ref);
      if (!found) {
        Error e = found.error();
        if (e.field == "volume.id" || e.field == "id") e.field = "volume.labels.id";
        e.message = "volume.labels.id: " + e.message;
        return e;
      }
      labels = *found;
    }
  }
  const double load_ms = ms_between(start, Clock::now());
  std::optional<scene::FullVolume> full;
  if (copy) {
    full = copied;
  } else if (averaged != std::array<int, 3>{1, 1, 1}) {
    full = full_grid;
  }
  auto setup = scene::make_frame_setup(scene, **volume, s.phase_tables.get(), std::move(labels),
                                       full ? &*full : nullptr);
  if (!setup) return setup.error();

  auto job = std::make_shared<Job>();
  job->setup = std::move(*setup);
  job->volume = *volume;
  if (scene.volume.kind == protocol::VolumeRef::Kind::series) {
    job->prefetch = frames_after(scene.volume, 2);
    s.queue->read_ahead(frames_after(scene.volume, 3));
  }
  job->supersede_key = supersede_key;
  job->enqueued = Clock::now();
  job->deadline = start + budget;
  auto future = job->promise.get_future();
  if (Status queued = s.queue->push_frame(job, planning.job.get()); !queued) return queued.error();
  // Waits for the frame, for the deadline, or (asked every 50 ms) for the client to leave: a
  // frame nobody will read is abandoned, not rendered if still queued, else cancelled.
  constexpr auto kClientPoll = std::chrono::milliseconds(50);
  for (;;) {
    const auto now = Clock::now();
    const auto until = client_gone ? std::min(job->deadline, now + kClientPoll) : job->deadline;
    if (future.wait_until(until) == std::future_status::ready) break;
    if (Clock::now() >= job->deadline) {
      job->abandoned = true;
      ++s.metrics.deadline_exceeded;
      return Error{
          "deadline_exceeded",
          "the frame was not ready within the " + std::to_string(budget.count()) + " ms deadline",
          ""};
    }
    if (client_gone()) {
      job->abandoned = true;
      return Error{"client_closed", "the client closed its connection before the frame was ready",
                   ""};
    }
  }
  auto rendered = future.get();
  if (!rendered) return rendered.error();
  const auto rendered_at = Clock::now();

  EncodedFrame frame;
  frame.format = scene.image.format;
  frame.etag = etag;
  frame.stats = rendered->stats;
  frame.volume_copy = copy ? copy_factors : averaged;
  frame.stand_in = bool(copy);
  if (frame.stand_in) {
    // Not the scene's frame: another ETag (If-None-Match with it never matches the scene's),
    // and no estimate of its error against the full volume.
    frame.etag.insert(frame.etag.size() - 1, "-copy");
    frame.stats.error_estimated = false;
    ++s.metrics.frames_from_copy;
  } else if (averaged != scene.volume.downsample) {
    // This daemon's fallback averaged beyond what the scene asks (its device cannot hold the
    // volume): the frame is not the one a replica with a larger device sends for the scene, so
    // it has an ETag of its own. A client holding the scene's ETag (a better frame) still gets
    // its 304; one holding this frame gets the full one from that replica.
    frame.etag.insert(frame.etag.size() - 1, "-fit" + std::to_string(averaged[0]) + "x" +
                                                 std::to_string(averaged[1]) + "x" +
                                                 std::to_string(averaged[2]));
  }
  frame.queue_ms = ms_between(job->enqueued, job->started);
  frame.load_ms = load_ms;
  // A copy's frame names the volume the scene names, and the copy it shows.
  image::Provenance provenance =
      render::frame_provenance(scene, frame.from_copy() ? volume_name : (*volume)->id, frame.stats);
  if (frame.from_copy())
    provenance.emplace_back("volume_copy", std::to_string(copy_factors[0]) + "x" +
                                               std::to_string(copy_factors[1]) + "x" +
                                               std::to_string(copy_factors[2]));
  auto bytes = image::encode(rendered->frame, scene.image.format, scene.image.exposure, provenance);
  if (!bytes) return bytes.error();
  frame.bytes = std::move(*bytes);
  frame.encode_ms = ms_between(rendered_at, Clock::now());
  s.metrics.render_ms.observe(frame.stats.render_ms);
  if (frame.stats.estimate_ms > 0.0) s.metrics.estimate_ms.observe(frame.stats.estimate_ms);
  s.metrics.count_frame(frame.stats.phase_path, frame.stats.light_pass, frame.stats.preintegrated,
                        frame.stats.space_skipping, frame.stats.precision);
  s.metrics.encode_ms.observe(frame.encode_ms);
  s.metrics.queue_ms.observe(frame.queue_ms);
  if (!frame.stand_in) s.cache_put(etag, frame);
  return frame;
}

Result<std::string> RenderService::create_scene(const protocol::Scene& scene) {
  static thread_local std::mt19937_64 random{std::random_device{}()};
  std::lock_guard lock(impl_->scenes_mutex);
  if (impl_->scenes.size() >= kMaxScenes)
    return Error{"too_many_scenes",
                 "the daemon holds " + std::to_string(kMaxScenes) + " scenes; delete some first",
                 ""};
  std::ostringstream id;
  id << std::hex << std::setfill('0') << std::setw(16) << random() << std::setw(16) << random();
  impl_->scenes[id.str()] = scene;
  return id.str();
}

Result<protocol::Scene> RenderService::get_scene(const std::string& id) const {
  std::lock_guard lock(impl_->scenes_mutex);
  auto it = impl_->scenes.find(id);
  if (it == impl_->scenes.end()) return scene_not_found(id);
  return it->second;
}

Status RenderService::put_scene(const std::string& id, const protocol::Scene& scene) {
  std::lock_guard lock(impl_->scenes_mutex);
  auto it = impl_->scenes.find(id);
  if (it == impl_->scenes.end()) return scene_not_found(id);
  it->second = scene;
  return Ok{};
}

Status RenderService::delete_scene(const std::string& id) {
  std::lock_guard lock(impl_->scenes_mutex);
  if (!impl_->scenes.erase(id)) return scene_not_found(id);
  return Ok{};
}

std::vector<std::string> RenderService::scene_ids() const {
  std::lock_guard lock(impl_->scenes_mutex);
  std::vector<std::string> ids;
  for (const auto& [id, _] : impl_->scenes) ids.push_back(id);
  return ids;
}

store::VolumeStore& RenderService::volumes() { return *impl_->store; }
store::PhaseTableStore& RenderService::phase_tables() { return *impl_->phase_tables; }
const render::DeviceReport& RenderService::device() const { return impl_->context->report(); }
const formats::LoadLimits& RenderService::load_limits() const { return impl_->load_limits; }
Metrics& RenderService::metrics() { return impl_->metrics; }
int RenderService::queue_depth() const { return impl_->queue->depth(); }
bool RenderService::rendering() const { return impl_->queue->rendering(); }
std::uint64_t RenderService::device_bytes() const { return impl_->renderer->device_bytes(); }
std::uint64_t RenderService::device_budget() const { return impl_->options.device_budget; }
std::uint64_t RenderService::loaded_volume_bytes() const {
  std::lock_guard lock(impl_->volumes_mutex);
  return impl_->loaded.bytes();
}
std::uint64_t RenderService::frame_cache_bytes() const {
  std::lock_guard lock(impl_->cache_mutex);
  return impl_->cache_bytes;
}
void RenderService::shutdown() { impl_->queue->stop(); }

}  // namespace penumbra::service
