// The store of users' uploaded phase tables for phase.model "mie" (DESIGN.md section 1):
// content-addressed, persisted under the daemon's data directory, with the cache of computed
// Mie tables beside them. scene/phase_tables.h resolves a scene's phase.mie against it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/mie/gpu_table.h"
#include "penumbra/mie/spectral_phase.h"
#include "penumbra/protocol/phase_table.h"
#include "penumbra/protocol/result.h"
#include "penumbra/store/volume_store.h"  // Sharing

namespace penumbra::store {

struct PhaseTableInfo {
  std::string id;  // SHA-256 of the parsed table (kind, angles, wavelengths, values): 64 hex
  protocol::PhaseTable::Kind kind = protocol::PhaseTable::Kind::rgb;
  int columns = 0;                     // value columns as uploaded: 1 grey, 3 rgb, N wavelengths
  int angles = 0;                      // rows
  std::vector<double> wavelengths_nm;  // spectral tables only
  std::array<double, 3> g{};           // <cos theta> per sRGB channel of the resampled table
  mie::ResampleError error;            // resampled table against the uploaded rows
  std::uint64_t bytes = 0;             // the uploaded text
};

std::string_view to_string(protocol::PhaseTable::Kind kind);  // "grey", "rgb", "spectral"

// Uploaded tables by id. Each is kept as the text that was uploaded, in
// data_dir/phase-tables/<id>.table, written to <id>.<random>.part, fsynced and renamed (then
// the directory fsynced), so a crash leaves the old state or the new one; leftover .part files
// are removed on open, and a file that no longer parses or hashes to its name is renamed
// <name>.corrupt and reported by skipped(). Tables computed from Mie parameters are cached
// in data_dir/mie-cache (mie::PhaseTableCache). Thread-safe. The daemon's data directory
// lock (VolumeStore) keeps a second daemon out, unless every daemon on it shares it
// (Sharing::shared, as for the volume store): then a table another daemon stored is read
// from disk when asked for, one it removed is dropped, list() reads the directory again,
// and only .part files older than an hour are removed on open.
class PhaseTableStore {
 public:
  static constexpr std::size_t kMaxTables = 1024;  // 8 MiB of text each at most: 8 GiB
  static constexpr int kTableSize = 1024;          // entries the uploads are resampled to

  // data_dir empty: in memory only (nothing written). Errors: "io_error".
  // mie_cache_bytes bounds the computed tables' files (mie::PhaseTableCache).
  static Result<std::unique_ptr<PhaseTableStore>> open(
      const std::filesystem::path& data_dir, const protocol::PhaseTableLimits& limits = {},
      Sharing sharing = Sharing::exclusive,
      std::uint64_t mie_cache_bytes = mie::kDefaultDiskCacheBytes);

  // Parses, validates and resamples a CSV or JSON table (protocol/phase_table.h) and stores it.
  // Storing the same table again (even spelt differently) is a no-op returning the same info;
  // `created` tells which. Nothing is stored on error. Errors: the parser's ("invalid_table",
  // "too_large", "malformed_json", "unknown_field"), "storage_full" (kMaxTables, or the disk),
  // "io_error".
  Result<PhaseTableInfo> put(std::string_view text, bool* created = nullptr);
  // The resampled table (its key is "table:<id>"). Error "not_found" (field "id").
  Result<std::shared_ptr<const mie::GpuPhaseTable>> get(std::string_view id) const;
  std::optional<PhaseTableInfo> info(std::string_view id) const;
  std::vector<PhaseTableInfo> list() const;  // sorted by id
  Status remove(std::string_view id);        // "not_found" (field "id"), "io_error"
  std::vector<std::string> skipped() const;  // files set aside on open, with the reason

  // Tables computed from Mie parameters and presets.
  mie::PhaseTableCache& computed() { return *computed_; }

  ~PhaseTableStore();

 private:
  struct Entry {
    PhaseTableInfo info;
    std::shared_ptr<const mie::GpuPhaseTable> table;
  };
  PhaseTableStore(std::filesystem::path dir, std::string cache_dir,
                  const protocol::PhaseTableLimits& limits, std::uint64_t mie_cache_bytes);
  Status load_existing();
  Result<Entry> make_entry(std::string_view text) const;
  Result<Entry> read_entry(const std::filesystem::path& path) const;
  void refresh(std::string_view id) const;  // shared: the entry of `id` in line with the disk
  void rescan() const;                      // shared: every entry in line with the disk
  Status write_file(const std::string& id, std::string_view text) const;

  std::filesystem::path dir_;  // empty: memory only
  protocol::PhaseTableLimits limits_;
  std::unique_ptr<mie::PhaseTableCache> computed_;
  bool shared_ = false;
  mutable std::mutex mutex_;
  // Mutable: in a shared directory, lookups (const) bring in what other daemons stored.
  mutable std::map<std::string, Entry, std::less<>> entries_;
  std::vector<std::string> skipped_;
};

}  // namespace penumbra::store
