// The volume store: an index of the files in <dir>/volumes, a host cache in front of them, and
// the write protocol (temporary file, fsync, rename, fsync the directory) that keeps every
// stored volume whole across crashes. File I/O runs outside the store's mutex.
#include "penumbra/store/volume_store.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <climits>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <future>
#include <list>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <system_error>
#include <unordered_map>

#include "penumbra/formats/loaders.h"
#include "penumbra/store/host_cache.h"
#include "volume_file.h"

namespace penumbra::store {

using formats::Dtype;
using formats::Volume;
namespace {

namespace fs = std::filesystem;

using SharedVolume = std::shared_ptr<const Volume>;
using LoadResult = Result<SharedVolume>;

Error not_found(const std::string& id) {
  // Only a well-formed id is echoed; anything else could be arbitrarily long or hostile.
  const std::string shown = is_volume_id(id) ? id : "(malformed id)";
  return Error{"not_found", "no volume with id " + shown + " in this store", "id"};
}

Error io_error(const std::string& what, const fs::path& path, const std::error_code& ec) {
  return Error{"io_error", what + " " + path.string() + ": " + ec.message(), ""};
}

Error io_error(const std::string& what, const fs::path& path, int err) {
  return io_error(what, path, std::error_code(err, std::generic_category()));
}

std::string random_suffix() {
  thread_local std::mt19937_64 generator{std::random_device{}()};
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(generator()));
  return text;
}

}  // namespace

class VolumeStoreImpl {
 public:
  VolumeStoreImpl(const fs::path& dir, std::uint64_t host_cache_bytes, Sharing sharing)
      : volumes_dir(dir / "volumes"),
        tmp_dir(dir / "tmp"),
        sharing(sharing),
        cache(host_cache_bytes) {}
  ~VolumeStoreImpl() {
    if (lock_fd >= 0) ::close(lock_fd);
  }

  fs::path path_of(const std::string& id) const { return volumes_dir / (id + ".pvol"); }
  fs::path preview_path_of(const std::string& id) const { return volumes_dir / (id + ".preview"); }
  static std::string preview_key(const std::string& id) { return id + ".preview"; }
  fs::path meta_path_of(const std::string& id) const { return volumes_dir / (id + ".meta"); }

  // The meta kept beside a volume; empty where there is none. A sidecar that does not parse
  // (a torn write cannot happen: it is renamed into place) is ignored, never fatal to its
  // volume.
  protocol::VolumeMeta read_meta(const std::string& id) const {
    std::ifstream in(meta_path_of(id));
    if (!in) return {};
    const nlohmann::json body = nlohmann::json::parse(in, nullptr, false);
    if (body.is_discarded()) return {};
    auto meta = protocol::parse_volume_meta(body);
    return meta ? std::move(*meta) : protocol::VolumeMeta{};
  }

  // Keeps non-empty `meta` beside stored volume `info` (temporary file, fsync, rename) where it
  // differs from what is kept, and in `info`.
  Status keep_meta(VolumeInfo& info, const protocol::VolumeMeta& meta) {
    if (meta.empty() || meta == info.meta) return Ok{};
    const fs::path part = tmp_dir / (info.id + "." + random_suffix() + ".meta");
    if (Status written = volume_file::write_small_file(
            part, meta_path_of(info.id), protocol::to_json(meta).dump(), "a volume's metadata");
        !written)
      return written.error();
    info.meta = meta;
    std::lock_guard lock(mutex);
    if (const auto it = index.find(info.id); it != index.end()) it->second.meta = meta;
    return Ok{};
  }

  // The limits whose downsampling makes a volume's preview copy (PreviewPolicy).
  formats::LoadLimits preview_limits() const {
    formats::LoadLimits limits;
    limits.max_dim = previews.max_dim;
    limits.max_voxels = std::uint64_t(previews.max_dim) * std::uint64_t(previews.max_dim) *
                        std::uint64_t(previews.max_dim);
    limits.max_source_voxels = UINT64_MAX;
    limits.max_source_dim = INT_MAX;
    return limits;
  }
  std::array<int, 3> preview_factors(const VolumeInfo& info) const {
    if (info.voxels <= previews.min_voxels) return {1, 1, 1};
    return formats::downsample_factors(info.dims, preview_limits());
  }

  // Writes the preview copy of a stored volume from its rows, where the policy names one: to
  // tmp/, then renamed beside the volume. A failure leaves no copy (frames use the volume).
  void write_preview(const VolumeInfo& info, const formats::RowReader& rows) {
    if (preview_factors(info) == std::array<int, 3>{1, 1, 1}) return;
    auto writer = volume_file::Writer::create(tmp_dir / (random_suffix() + ".preview"));
    if (!writer) return;
    PendingVolume sink(std::move(*writer));  // the sink an upload writes into
    if (!formats::volume_from_rows(info.dims, info.spacing, info.dtype, rows, preview_limits(),
                                   &sink))
      return;
    if (!sink.writer_->finish()) return;
    const fs::path final_path = preview_path_of(info.id);
    if (::rename(sink.writer_->path().c_str(), final_path.c_str()) != 0) return;
    (void)volume_file::fsync_dir(volumes_dir);
    // Removed while its copy was written: the copy goes too.
    std::lock_guard lock(mutex);
    if (!index.contains(info.id)) ::unlink(final_path.c_str());
  }

  Status lock_dir(const fs::path& dir) {
    const fs::path lock_path = dir / "lock";
    lock_fd = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd < 0) return io_error("cannot open", lock_path, errno);
    const bool shared = sharing == Sharing::shared;
    if (::flock(lock_fd, (shared ? LOCK_SH : LOCK_EX) | LOCK_NB) == 0) return Ok{};
    if (errno != EWOULDBLOCK) return io_error("cannot lock", lock_path, errno);
    if (shared)
      return Error{"data_dir_in_use",
                   "a volume store that does not share it (a penumbrad without "
                   "--shared-data-dir?) already uses the data directory " +
                       dir.string(),
                   ""};
    return Error{"data_dir_in_use",
                 "another volume store (another penumbrad?) already uses the data directory " +
                     dir.string() +
                     "; give each daemon its own --data-dir, or start every daemon on it with "
                     "--shared-data-dir 1",
                 ""};
  }

  // A partial write from before a crash is all that tmp/ can hold; none of it is a volume.
  // In a shared directory a recent one may be another store's write in progress: only files
  // untouched for an hour are taken as leftovers.
  Status clear_tmp() {
    std::error_code ec;
    const auto stale_before = fs::file_time_type::clock::now() - std::chrono::hours(1);
    for (const auto& entry : fs::directory_iterator(tmp_dir, ec)) {
      if (sharing == Sharing::shared) {
        std::error_code time_ec;
        const auto written = fs::last_write_time(entry.path(), time_ec);
        if (time_ec || written > stale_before) continue;
      }
      fs::remove_all(entry.path(), ec);
      if (ec) return io_error("cannot remove the leftover", entry.path(), ec);
    }
    if (ec) return io_error("cannot list", tmp_dir, ec);
    return Ok{};
  }

  Status scan() {
    std::error_code ec;
    std::vector<fs::path> previews_found;  // and metadata sidecars
    for (const auto& entry : fs::directory_iterator(volumes_dir, ec)) {
      if (entry.path().extension() == ".preview" || entry.path().extension() == ".meta")
        previews_found.push_back(entry.path());
      if (entry.path().extension() != ".pvol" || !entry.is_regular_file()) continue;
      auto header = volume_file::read_header(entry.path());
      if (header) {
        header->info.meta = read_meta(header->info.id);
        index[header->info.id] = header->info;
        continue;
      }
      SkippedFile file{entry.path(), {}, header.error().message};
      // Only a file known to be bad is moved aside; an unreadable one (permissions, EIO) stays.
      if (header.error().code == "corrupt_volume") file.renamed_to = set_aside(entry.path());
      skipped.push_back(std::move(file));
    }
    if (ec) return io_error("cannot list", volumes_dir, ec);
    // A copy or metadata whose volume is gone (removed by a store that crashed before it
    // removed them; shared directories leave them to the store that removes the volume).
    if (sharing == Sharing::exclusive)
      for (const fs::path& copy : previews_found)
        if (!index.contains(copy.stem().string())) ::unlink(copy.c_str());
    if (!skipped.empty()) (void)volume_file::fsync_dir(volumes_dir);
    return Ok{};
  }

  // Renames a bad file to <name>.corrupt (or .corrupt.N if taken): kept for inspection,
  // never deleted, and no longer a *.pvol the store would read. Returns the new path, or
  // an empty one if the rename failed.
  fs::path set_aside(const fs::path& path) {
    std::error_code ec;
    fs::path target = path.string() + ".corrupt";
    for (int n = 1; fs::exists(target, ec) && n < 1000; ++n) {
      target = path.string() + ".corrupt." + std::to_string(n);
    }
    if (::rename(path.c_str(), target.c_str()) != 0) return {};
    return target;
  }

  // Shared stores only: brings the index entry of `id` in line with the disk, where another
  // store may have stored or removed it since. Called without the mutex (the file I/O runs
  // outside it). A file that is not (or no longer) whole and valid leaves the id unknown.
  void refresh(const std::string& id) {
    if (sharing != Sharing::shared || !is_volume_id(id)) return;
    std::error_code ec;
    const bool on_disk = fs::exists(path_of(id), ec);
    if (ec) return;  // cannot tell: keep what we know
    {
      std::lock_guard lock(mutex);
      const bool known = index.contains(id);
      if (known == on_disk || writing.contains(id)) return;
      if (known) {
        // Removed by another store, unless this one stored it since the check (a put
        // renames the file before it takes the mutex to index it): look again under it.
        if (!fs::exists(path_of(id), ec) && !ec) {
          index.erase(id);
          cache.erase(id);
        }
        return;
      }
    }
    auto header = volume_file::read_header(path_of(id));
    if (!header) return;
    header->info.meta = read_meta(id);
    std::lock_guard lock(mutex);
    index.emplace(id, header->info);
  }

  // Shared stores only: list() reads the directory again, adding the volumes other stores
  // stored and dropping those they removed.
  void rescan() {
    if (sharing != Sharing::shared) return;
    std::error_code ec;
    std::set<std::string> on_disk;
    for (const auto& entry : fs::directory_iterator(volumes_dir, ec)) {
      const std::string id = entry.path().stem().string();
      if (entry.path().extension() == ".pvol" && is_volume_id(id)) on_disk.insert(id);
    }
    if (ec) return;
    std::vector<std::string> unknown;
    {
      std::lock_guard lock(mutex);
      for (auto it = index.begin(); it != index.end();) {
        std::error_code gone_ec;
        if (on_disk.contains(it->first) || writing.contains(it->first) ||
            fs::exists(path_of(it->first), gone_ec) || gone_ec) {  // stored since the listing
          ++it;
        } else {
          cache.erase(it->first);
          it = index.erase(it);
        }
      }
      for (const auto& id : on_disk)
        if (!index.contains(id)) unknown.push_back(id);
    }
    for (const auto& id : unknown) {
      auto header = volume_file::read_header(path_of(id));
      if (!header) continue;
      header->info.meta = read_meta(id);
      std::lock_guard lock(mutex);
      index.emplace(id, header->info);
    }
  }

  // Called with the mutex held, after a load found the file corrupt.
  void drop_corrupt(const std::string& id) {
    if (!index.contains(id)) return;  // removed meanwhile
    set_aside(path_of(id));
    (void)volume_file::fsync_dir(volumes_dir);
    index.erase(id);
    cache.erase(id);
  }

  // Writes the volume file and renames it into place (no lock held: only this thread writes
  // this id, see `writing`).
  Result<VolumeInfo> write_file(const Volume& volume) {
    VolumeInfo info = describe(volume);
    const fs::path part = tmp_dir / (volume.id + "." + random_suffix() + ".part");
    auto bytes = volume_file::write(part, volume, info);
    if (!bytes) return bytes.error();
    info.file_bytes = *bytes;
    const fs::path final_path = path_of(volume.id);
    if (::rename(part.c_str(), final_path.c_str()) != 0) {
      const int err = errno;
      ::unlink(part.c_str());
      return io_error("cannot rename " + part.string() + " to", final_path, err);
    }
    if (auto synced = volume_file::fsync_dir(volumes_dir); !synced) return synced.error();
    return info;
  }

  fs::path volumes_dir;
  fs::path tmp_dir;
  Sharing sharing;
  PreviewPolicy previews;
  int lock_fd = -1;

  mutable std::mutex mutex;  // guards everything below
  std::condition_variable put_done;
  std::map<std::string, VolumeInfo> index;  // ordered: list() is sorted by id
  std::set<std::string> writing;            // ids whose put is writing the file now
  std::map<std::string, std::shared_future<LoadResult>> loading;  // ids being read from disk
  HostCache cache;
  std::vector<SkippedFile> skipped;
};

bool is_volume_id(std::string_view id) {
  if (id.size() != 64) return false;
  for (char c : id) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

std::vector<std::pair<int, std::uint64_t>> present_values(const VolumeInfo& info) {
  std::vector<std::pair<int, std::uint64_t>> out;
  if (info.dtype == formats::Dtype::float32 || info.histogram.size() != 256) return out;
  const int lo = int(info.range[0]), hi = int(info.range[1]);
  if (hi - lo > 255) return out;
  for (int v = lo; v <= hi; ++v)
    if (const std::uint64_t n =
            info.histogram[volume_file::histogram_bin(float(v), info.range[0], info.range[1])])
      out.emplace_back(v, n);
  return out;
}

VolumeInfo describe(const Volume& volume) {
  VolumeInfo info;
  info.id = volume.id;
  info.dims = volume.dims;
  info.spacing = volume.spacing;
  info.dtype = volume.dtype;
  info.range = volume.range;
  info.voxels = volume.voxel_count();
  info.histogram.assign(256, 0);
  for (float v : volume.values)
    ++info.histogram[volume_file::histogram_bin(v, volume.range[0], volume.range[1])];
  return info;
}

VolumeStore::VolumeStore(std::unique_ptr<VolumeStoreImpl> impl) : impl_(std::move(impl)) {}
VolumeStore::~VolumeStore() = default;

Result<std::unique_ptr<VolumeStore>> VolumeStore::open(const fs::path& dir,
                                                       std::uint64_t host_cache_bytes,
                                                       Sharing sharing, PreviewPolicy previews) {
  auto impl = std::make_unique<VolumeStoreImpl>(dir, host_cache_bytes, sharing);
  impl->previews = previews;
  for (const fs::path& sub : {impl->volumes_dir, impl->tmp_dir}) {
    std::error_code ec;
    fs::create_directories(sub, ec);
    if (ec) return io_error("cannot create", sub, ec);
  }
  if (auto locked = impl->lock_dir(dir); !locked) return locked.error();
  if (auto cleared = impl->clear_tmp(); !cleared) return cleared.error();
  if (auto scanned = impl->scan(); !scanned) return scanned.error();
  return std::unique_ptr<VolumeStore>(new VolumeStore(std::move(impl)));
}

Result<VolumeInfo> VolumeStore::put(Volume volume, bool* created) {
  if (created) *created = false;
  if (auto storable = volume_file::check_storable(volume); !storable) return storable.error();
  update_range(volume);  // the stored range and histogram must describe these very values
  volume.id = content_hash(volume);
  const std::string id = volume.id;
  VolumeStoreImpl& store = *impl_;
  store.refresh(id);  // shared: another store may have stored these very data
  {
    // One writer per id: a concurrent put of the same data waits for it, then finds it stored.
    std::unique_lock lock(store.mutex);
    store.put_done.wait(lock, [&] { return !store.writing.contains(id); });
    if (const auto it = store.index.find(id); it != store.index.end()) {
      VolumeInfo known = it->second;
      lock.unlock();
      if (auto kept = store.keep_meta(known, volume.meta); !kept) return kept.error();
      return known;
    }
    store.writing.insert(id);
  }
  auto stored = store.write_file(volume);
  if (stored)
    if (auto kept = store.keep_meta(*stored, volume.meta); !kept) stored = kept.error();
  const auto kept_volume = std::make_shared<const Volume>(std::move(volume));
  {
    std::lock_guard lock(store.mutex);
    store.writing.erase(id);
    if (stored) {
      store.index[id] = *stored;
      store.cache.insert(id, kept_volume);
    }
  }
  store.put_done.notify_all();
  if (stored && created) *created = true;
  if (stored) store.write_preview(*stored, formats::rows_of(*kept_volume));
  return stored;
}

PendingVolume::PendingVolume(std::unique_ptr<volume_file::Writer> writer)
    : writer_(std::move(writer)) {}
PendingVolume::~PendingVolume() = default;

Status PendingVolume::begin(const std::array<int, 3>& dims, const std::array<double, 3>& spacing,
                            Dtype dtype) {
  return writer_->begin(dims, spacing, dtype);
}

Status PendingVolume::write(std::span<const float> slice) { return writer_->write(slice); }

fs::path VolumeStore::temp_path(std::string_view what) const {
  return impl_->tmp_dir / (random_suffix() + "." + std::string(what));
}

Result<std::unique_ptr<PendingVolume>> VolumeStore::begin_put() {
  auto writer = volume_file::Writer::create(temp_path("part"));
  if (!writer) return writer.error();
  return std::unique_ptr<PendingVolume>(new PendingVolume(std::move(*writer)));
}

Result<VolumeInfo> VolumeStore::commit(std::unique_ptr<PendingVolume> pending, bool* created) {
  if (created) *created = false;
  volume_file::Writer& writer = *pending->writer_;
  auto finished = writer.finish();
  if (!finished) return finished.error();
  const fs::path part = writer.path();
  const std::string id = finished->id;
  VolumeStoreImpl& store = *impl_;
  store.refresh(id);
  {
    std::unique_lock lock(store.mutex);
    store.put_done.wait(lock, [&] { return !store.writing.contains(id); });
    if (const auto it = store.index.find(id); it != store.index.end()) {
      ::unlink(part.c_str());  // the same data is stored already
      VolumeInfo known = it->second;
      lock.unlock();
      if (auto kept = store.keep_meta(known, pending->meta_); !kept) return kept.error();
      return known;
    }
    store.writing.insert(id);
  }
  Result<VolumeInfo> stored = *finished;
  const fs::path final_path = store.path_of(id);
  if (::rename(part.c_str(), final_path.c_str()) != 0) {
    const int err = errno;
    ::unlink(part.c_str());
    stored = io_error("cannot rename " + part.string() + " to", final_path, err);
  } else if (auto synced = volume_file::fsync_dir(store.volumes_dir); !synced) {
    stored = synced.error();
  } else if (auto kept = store.keep_meta(*stored, pending->meta_); !kept) {
    stored = kept.error();
  }
  {
    std::lock_guard lock(store.mutex);
    store.writing.erase(id);
    if (stored) store.index[id] = *stored;
  }
  store.put_done.notify_all();
  if (stored && created) *created = true;
  // The preview copy from the stored file's rows (in the page cache: just written and read
  // back for the histogram), one output slab in memory.
  if (stored)
    if (auto rows = volume_file::open_rows(final_path)) store.write_preview(*stored, *rows);
  return stored;
}

Result<std::shared_ptr<const Volume>> VolumeStore::get(const std::string& id,
                                                       const std::function<bool()>& stop) {
  VolumeStoreImpl& store = *impl_;
  store.refresh(id);
  std::promise<LoadResult> promise;
  std::shared_future<LoadResult> pending;
  {
    std::lock_guard lock(store.mutex);
    if (!is_volume_id(id) || !store.index.contains(id)) return not_found(id);
    if (auto hit = store.cache.find(id)) return hit;
    // Concurrent gets of one uncached volume share a single read (and a single copy).
    if (const auto it = store.loading.find(id); it != store.loading.end()) {
      pending = it->second;
    } else {
      store.loading[id] = promise.get_future().share();
    }
  }
  if (pending.valid()) return pending.get();

  auto loaded = volume_file::read(store.path_of(id), stop);
  LoadResult result = loaded ? LoadResult(std::make_shared<const Volume>(std::move(loaded).value()))
                             : LoadResult(loaded.error());
  {
    std::lock_guard lock(store.mutex);
    store.loading.erase(id);
    if (!result && result.error().code == "corrupt_volume") store.drop_corrupt(id);
    if (!result && result.error().code == "not_found") result = not_found(id);
    if (result && store.index.contains(id)) store.cache.insert(id, *result);  // unless removed
  }
  promise.set_value(result);
  return result;
}

std::optional<VolumeInfo> VolumeStore::info(const std::string& id) const {
  impl_->refresh(id);
  std::lock_guard lock(impl_->mutex);
  if (!is_volume_id(id)) return std::nullopt;
  const auto it = impl_->index.find(id);
  if (it == impl_->index.end()) return std::nullopt;
  return it->second;
}

std::vector<VolumeInfo> VolumeStore::list() const {
  impl_->rescan();
  std::lock_guard lock(impl_->mutex);
  std::vector<VolumeInfo> infos;
  infos.reserve(impl_->index.size());
  for (const auto& [id, info] : impl_->index) infos.push_back(info);
  return infos;
}

std::size_t VolumeStore::size() const {
  impl_->rescan();
  std::lock_guard lock(impl_->mutex);
  return impl_->index.size();
}

Status VolumeStore::remove(const std::string& id) {
  VolumeStoreImpl& store = *impl_;
  store.refresh(id);
  std::lock_guard lock(store.mutex);
  if (!is_volume_id(id) || !store.index.contains(id)) return not_found(id);
  const fs::path path = store.path_of(id);
  if (::unlink(path.c_str()) != 0 && errno != ENOENT) return io_error("cannot remove", path, errno);
  store.index.erase(id);
  store.cache.erase(id);
  const fs::path copy = store.preview_path_of(id);
  ::unlink(copy.c_str());  // none, for most volumes
  ::unlink(store.meta_path_of(id).c_str());
  store.cache.erase(VolumeStoreImpl::preview_key(id));
  return volume_file::fsync_dir(store.volumes_dir);
}

Result<std::shared_ptr<const Volume>> VolumeStore::preview(const std::string& id) {
  VolumeStoreImpl& store = *impl_;
  const std::string key = VolumeStoreImpl::preview_key(id);
  {
    std::lock_guard lock(store.mutex);
    if (!is_volume_id(id) || !store.index.contains(id)) return not_found(id);
    if (auto hit = store.cache.find(key)) return hit;
  }
  const fs::path path = store.preview_path_of(id);
  auto loaded = volume_file::read(path);
  if (!loaded) {
    if (loaded.error().code == "not_found")
      return Error{"not_found", "volume " + id + " has no preview copy", "id"};
    if (loaded.error().code == "corrupt_volume") ::unlink(path.c_str());
    return loaded.error();
  }
  auto shared = std::make_shared<const Volume>(std::move(loaded).value());
  std::lock_guard lock(store.mutex);
  if (store.index.contains(id)) store.cache.insert(key, shared);
  return shared;
}

Status VolumeStore::ensure_preview(const std::string& id) {
  VolumeStoreImpl& store = *impl_;
  const auto known = info(id);
  if (!known) return not_found(id);
  if (store.preview_factors(*known) == std::array<int, 3>{1, 1, 1}) return Ok{};
  std::error_code ec;
  if (fs::exists(store.preview_path_of(id), ec)) return Ok{};
  std::shared_ptr<const Volume> cached;
  {
    std::lock_guard lock(store.mutex);
    cached = store.cache.find(id);
  }
  if (cached) {
    store.write_preview(*known, formats::rows_of(*cached));
  } else {
    auto rows = volume_file::open_rows(store.path_of(id));
    if (!rows) return rows.error();
    store.write_preview(*known, *rows);
  }
  if (!fs::exists(store.preview_path_of(id), ec))
    return Error{"io_error", "the preview copy of volume " + id + " could not be written", "id"};
  return Ok{};
}

std::array<int, 3> VolumeStore::preview_factors(const VolumeInfo& info) const {
  return impl_->preview_factors(info);
}

std::vector<std::string> VolumeStore::skipped() const {
  std::lock_guard lock(impl_->mutex);
  std::vector<std::string> paths;
  for (const auto& file : impl_->skipped) paths.push_back(file.path.string());
  return paths;
}

std::vector<SkippedFile> VolumeStore::skipped_files() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->skipped;
}

bool VolumeStore::in_memory(const std::string& id) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->cache.contains(id);
}

std::uint64_t VolumeStore::cached_bytes() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->cache.bytes();
}

}  // namespace penumbra::store
