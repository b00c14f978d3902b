// The daemon's volume store: volumes on disk in the data directory, addressed by content hash,
// with a bounded host-memory cache in front. Nothing stored is ever lost or corrupted by a
// crash: each volume is one file written to a temporary name, fsynced, then renamed into
// place; a partial upload leaves only a temporary file, removed when the store opens.
// Thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/formats/loaders.h"  // VolumeSink
#include "penumbra/formats/volume.h"

namespace penumbra::store {

struct VolumeInfo {
  std::string id;
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> spacing{1, 1, 1};
  formats::Dtype dtype = formats::Dtype::float32;
  std::array<float, 2> range{0, 0};
  std::vector<std::uint64_t> histogram;  // 256 bins, evenly over range
  std::uint64_t file_bytes = 0;          // on disk
  std::uint64_t voxels = 0;
  // What the file said beyond its voxels (formats::Volume::meta: where the volume lies in the
  // patient, a segmentation's segments), kept beside the volume file as <id>.meta. Not part
  // of the id: the same values stored again with other (non-empty) meta replace it.
  protocol::VolumeMeta meta;
};

VolumeInfo describe(const formats::Volume& volume);  // id, dims, ..., histogram (file_bytes 0)

// The values an integer volume holds and their voxel counts, ascending, from its histogram:
// exact where its range spans at most 256 integers (each bin then holds one), which every label
// map of up to 256 labels 0 .. 255 does; empty for any other volume (float32, or wider).
std::vector<std::pair<int, std::uint64_t>> present_values(const VolumeInfo& info);

// True for a store id: 64 lowercase hex digits (^[0-9a-f]{64}$). Nothing else touches the
// filesystem, so an id can never name a path outside the store.
bool is_volume_id(std::string_view id);

// A volume file that failed its check when the store opened.
struct SkippedFile {
  std::filesystem::path path;        // where it was found
  std::filesystem::path renamed_to;  // <name>.corrupt (never deleted); empty if left in place
  std::string reason;                // what was wrong, for the operator's log
};

class VolumeStoreImpl;
namespace volume_file {
class Writer;
}

// A volume being written into the store as it is loaded, never whole in memory (a streamed
// upload): the loaders write its values into it (formats::LoadOptions::sink), then
// VolumeStore::commit stores it. Checks every value as put() does; dropped uncommitted, it
// leaves nothing behind.
class PendingVolume : public formats::VolumeSink {
 public:
  ~PendingVolume() override;
  Status begin(const std::array<int, 3>& dims, const std::array<double, 3>& spacing,
               formats::Dtype dtype) override;
  Status write(std::span<const float> slice) override;
  // What the load said beyond the values (its Volume's meta), stored with them by commit().
  void set_meta(protocol::VolumeMeta meta) { meta_ = std::move(meta); }

 private:
  friend class VolumeStore;
  friend class VolumeStoreImpl;  // its preview copies
  explicit PendingVolume(std::unique_ptr<volume_file::Writer> writer);
  std::unique_ptr<volume_file::Writer> writer_;
  protocol::VolumeMeta meta_;
};

// The low-resolution copy the store keeps beside each large volume (<id>.preview), which
// preview frames (quality.preview) render while the full volume is not on the device: the
// volume box-averaged by the smallest integer factor per axis that leaves at most max_dim
// voxels along each (formats::downsample_factors), for volumes of more than min_voxels.
struct PreviewPolicy {
  std::uint64_t min_voxels = std::uint64_t(1) << 25;  // 32 Mi voxels (512 x 512 x 128)
  int max_dim = 256;
};

// Whether other processes (replicas of the daemon) may use the same data directory.
//  - exclusive: this store owns the directory (the default).
//  - shared: several stores, in several processes or machines (a ReadWriteMany volume), use
//    it at once. Each sees what the others store: an id it does not know is looked up on
//    disk, get() and info() notice a file another store removed, and list() reads the
//    directory again. Only temporary files older than an hour are taken as crash leftovers
//    (a younger one may be another store's upload in progress).
// A shared store and an exclusive one never open the same directory together.
enum class Sharing { exclusive, shared };

class VolumeStore {
 public:
  // Opens (creating) dir/volumes and dir/tmp; removes leftover temporary files; indexes the
  // volume files, skipping (and reporting in `skipped`) any that fail their header check.
  // dir/lock is held (flock) while the store lives: exclusively by an exclusive store, so a
  // second open fails with "data_dir_in_use"; shared by shared stores, so any number of those
  // open together but an exclusive one fails beside them (and they beside it). Other errors:
  // "io_error".
  static Result<std::unique_ptr<VolumeStore>> open(const std::filesystem::path& dir,
                                                   std::uint64_t host_cache_bytes,
                                                   Sharing sharing = Sharing::exclusive,
                                                   PreviewPolicy previews = {});
  ~VolumeStore();

  // Stores a volume (its id is set to content_hash). Storing the same data again is a no-op
  // returning the same info; `created` tells which. Errors: "storage_full" (disk full, the
  // message says how much was needed), "io_error".
  Result<VolumeInfo> put(formats::Volume volume, bool* created = nullptr);
  // The same for a volume written as it loads: begin_put() gives the sink (a file in the
  // store's tmp/), commit() its id, range and histogram computed from what it received,
  // stores it (or finds the same data stored already) and returns its info. Not cached in
  // host memory. Errors as put()'s, and those of its values ("invalid_value").
  Result<std::unique_ptr<PendingVolume>> begin_put();
  Result<VolumeInfo> commit(std::unique_ptr<PendingVolume> pending, bool* created = nullptr);
  // A new path in the store's tmp/ for a file on its way in (an upload's body), removed as a
  // leftover when a store opens; its creator removes it when done. `what` ends the name.
  std::filesystem::path temp_path(std::string_view what) const;
  // Loads through the host cache. Error "not_found" (field "id") for unknown ids. A file
  // whose payload fails its checksum gives "corrupt_volume"; it is renamed <name>.corrupt and
  // dropped from the index (putting the same data again stores it afresh).
  // `stop`, asked as the file is read, gives up a read no one waits for any more (a
  // background load at shutdown): "cancelled".
  Result<std::shared_ptr<const formats::Volume>> get(const std::string& id,
                                                     const std::function<bool()>& stop = {});
  // The volume's low-resolution copy (PreviewPolicy), through the host cache; its own id is
  // its content hash. put() and commit() write it for a volume the policy names, after the
  // volume itself (a crash between leaves a volume without one). Errors: "not_found" (no such
  // volume, or it has no copy: small, or stored before copies were kept), "corrupt_volume"
  // (the copy is removed; the volume is untouched), "io_error".
  Result<std::shared_ptr<const formats::Volume>> preview(const std::string& id);
  // Writes the copy of a volume stored without one (before copies were kept, or under a
  // policy that named none) where the policy names one now; from the host cache where the
  // volume is there, else from its file's rows. Ok where it has one already or needs none.
  Status ensure_preview(const std::string& id);
  // What preview() gives without reading it: the factor per axis, {1, 1, 1} for none.
  std::array<int, 3> preview_factors(const VolumeInfo& info) const;
  std::optional<VolumeInfo> info(const std::string& id) const;
  // Whether get(id) finds the volume in host memory now (no read).
  bool in_memory(const std::string& id) const;
  std::vector<VolumeInfo> list() const;  // sorted by id
  std::size_t size() const;              // how many list() would give, without copying them
  Status remove(const std::string& id);
  std::vector<std::string> skipped() const;        // files that failed their check at open
  std::vector<SkippedFile> skipped_files() const;  // the same, with where they went and why
  std::uint64_t cached_bytes() const;

 private:
  explicit VolumeStore(std::unique_ptr<VolumeStoreImpl> impl);
  std::unique_ptr<VolumeStoreImpl> impl_;
};

}  // namespace penumbra::store
