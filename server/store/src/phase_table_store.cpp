// The phase-table store (phase_table_store.h): uploaded tables by content id, each file written
// with the volume store's protocol (temporary name, fsync, rename, fsync the directory).
#include "penumbra/store/phase_table_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <system_error>

#include "penumbra/formats/sha256.h"
#include "volume_file.h"

namespace penumbra::store {

namespace {

namespace fs = std::filesystem;
using Kind = protocol::PhaseTable::Kind;

constexpr const char* kTableExtension = ".table";

Error io_error(const std::string& what, const fs::path& path, int err) {
  return Error{"io_error", what + " " + path.string() + ": " + std::strerror(err), ""};
}

bool is_table_id(std::string_view id) {
  return id.size() == 64 && std::all_of(id.begin(), id.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

Error not_found(std::string_view id) {
  // Only a well-formed id is echoed; anything else could be arbitrarily long or hostile.
  const std::string shown = is_table_id(id) ? std::string(id) : "(malformed id)";
  return Error{"not_found",
               "no phase table with id " + shown +
                   " in this store; upload it with POST "
                   "/v1/phase-tables",
               "id"};
}

std::string random_suffix() {
  thread_local std::mt19937_64 generator{std::random_device{}()};
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(generator()));
  return text;
}

// SHA-256 over what the table means, not how it was spelt: a version tag, the kind, the
// shape, then every number as its 8 IEEE bytes (the parser's doubles, so the same text
// always hashes the same on every machine with IEEE doubles).
std::string content_id(const protocol::PhaseTable& table) {
  formats::Sha256 sha;
  const auto put = [&](const void* bytes, std::size_t count) { sha.update(bytes, count); };
  const auto put_u64 = [&](std::uint64_t v) {
    unsigned char le[8];
    for (int b = 0; b < 8; ++b) le[b] = static_cast<unsigned char>(v >> (8 * b));
    put(le, 8);
  };
  const auto put_doubles = [&](const std::vector<double>& values) {
    put_u64(values.size());
    for (double v : values) {
      std::uint64_t bits = 0;
      std::memcpy(&bits, &v, sizeof bits);
      put_u64(bits);
    }
  };
  const char tag[] = "penumbra-phase-table-1";
  put(tag, sizeof tag - 1);
  put_u64(static_cast<std::uint64_t>(table.kind));
  put_doubles(table.angles_deg);
  put_doubles(table.wavelengths_nm);
  put_u64(table.values.size());
  for (const auto& column : table.values) put_doubles(column);
  return sha.hex();
}

}  // namespace

std::string_view to_string(Kind kind) {
  switch (kind) {
    case Kind::grey:
      return "grey";
    case Kind::rgb:
      return "rgb";
    case Kind::spectral:
      return "spectral";
  }
  return "unknown";
}

PhaseTableStore::PhaseTableStore(fs::path dir, std::string cache_dir,
                                 const protocol::PhaseTableLimits& limits,
                                 std::uint64_t mie_cache_bytes)
    : dir_(std::move(dir)),
      limits_(limits),
      computed_(std::make_unique<mie::PhaseTableCache>(std::move(cache_dir), 32, mie_cache_bytes)) {
}

PhaseTableStore::~PhaseTableStore() = default;

Result<std::unique_ptr<PhaseTableStore>> PhaseTableStore::open(
    const fs::path& data_dir, const protocol::PhaseTableLimits& limits, Sharing sharing,
    std::uint64_t mie_cache_bytes) {
  if (data_dir.empty())
    return std::unique_ptr<PhaseTableStore>(new PhaseTableStore({}, {}, limits, mie_cache_bytes));
  const fs::path dir = data_dir / "phase-tables";
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return io_error("cannot create", dir, ec.value());
  std::unique_ptr<PhaseTableStore> store(
      new PhaseTableStore(dir, (data_dir / "mie-cache").string(), limits, mie_cache_bytes));
  store->shared_ = sharing == Sharing::shared;
  if (Status loaded = store->load_existing(); !loaded) return loaded.error();
  // A computed Mie table's cache write cut short by a crash (mie-cache/*.tmp, see
  // mie::PhaseTableCache) is never read: removed, like the partial uploads. In a shared
  // directory a recent one may be another daemon's write in progress.
  const auto stale_before = fs::file_time_type::clock::now() - std::chrono::hours(1);
  for (const auto& file : fs::directory_iterator(data_dir / "mie-cache", ec)) {
    if (file.path().extension() != ".tmp") continue;
    std::error_code time_ec;
    if (store->shared_ && (fs::last_write_time(file.path(), time_ec) > stale_before || time_ec))
      continue;
    std::error_code remove_ec;
    fs::remove(file.path(), remove_ec);
  }
  return store;
}

Result<PhaseTableStore::Entry> PhaseTableStore::make_entry(std::string_view text) const {
  auto parsed = protocol::parse_phase_table(text, limits_);
  if (!parsed) return parsed.error();
  auto resampled = mie::resample_table(*parsed, kTableSize);
  if (!resampled) return resampled.error();
  Entry entry;
  PhaseTableInfo& info = entry.info;
  info.id = content_id(*parsed);
  info.kind = parsed->kind;
  info.columns = static_cast<int>(parsed->columns());
  info.angles = static_cast<int>(parsed->rows());
  info.wavelengths_nm = parsed->wavelengths_nm;
  info.g = resampled->table.g;
  info.error = resampled->error;
  info.bytes = text.size();
  auto table = std::make_shared<mie::GpuPhaseTable>(mie::to_gpu_table(*resampled));
  table->key = "table:" + info.id;  // the renderer may keep its upload by this key
  entry.table = std::move(table);
  return entry;
}

Result<PhaseTableStore::Entry> PhaseTableStore::read_entry(const fs::path& path) const {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return in ? make_entry(text.str()) : Result<Entry>(Error{"io_error", "unreadable", ""});
}

void PhaseTableStore::refresh(std::string_view id) const {
  if (!shared_ || dir_.empty() || !is_table_id(id)) return;
  const fs::path path = dir_ / (std::string(id) + kTableExtension);
  std::error_code ec;
  const bool on_disk = fs::exists(path, ec);
  if (ec) return;  // cannot tell: keep what we know
  {
    std::lock_guard lock(mutex_);
    const auto it = entries_.find(id);
    if ((it != entries_.end()) == on_disk) return;
    if (it != entries_.end()) {
      // Removed by another daemon, unless this one stored it since the check (put and
      // remove hold the mutex while they write or unlink): look again under the mutex.
      if (!fs::exists(path, ec) && !ec) entries_.erase(it);
      return;
    }
  }
  auto entry = read_entry(path);               // parse and resample outside the lock
  if (!entry || entry->info.id != id) return;  // not a whole, valid table: stays unknown
  std::lock_guard lock(mutex_);
  entries_.emplace(std::string(id), std::move(*entry));
}

void PhaseTableStore::rescan() const {
  if (!shared_ || dir_.empty()) return;
  std::error_code ec;
  std::vector<std::string> ids;
  for (const auto& file : fs::directory_iterator(dir_, ec))
    if (file.path().extension() == kTableExtension) ids.push_back(file.path().stem().string());
  if (ec) return;
  std::vector<std::string> known;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, entry] : entries_) known.push_back(id);
  }
  for (const auto& id : known) refresh(id);  // drops the removed ones
  for (const auto& id : ids) refresh(id);    // reads the new ones
}

Status PhaseTableStore::load_existing() {
  std::error_code ec;
  const auto stale_before = fs::file_time_type::clock::now() - std::chrono::hours(1);
  for (const auto& file : fs::directory_iterator(dir_, ec)) {
    const fs::path path = file.path();
    const std::string name = path.filename().string();
    if (path.extension() == ".part") {
      // A write cut short by a crash: never renamed, never a table. In a shared directory a
      // recent one may be another daemon's write in progress.
      std::error_code time_ec;
      if (shared_ && (fs::last_write_time(path, time_ec) > stale_before || time_ec)) continue;
      fs::remove(path, ec);
      continue;
    }
    if (path.extension() != kTableExtension) continue;
    std::string reason;
    auto entry = read_entry(path);
    if (!entry)
      reason = entry.error().message;
    else if (entry->info.id != path.stem().string())
      reason = "its content hashes to " + entry->info.id + ", not to its name";
    if (reason.empty()) {
      const std::string id = entry->info.id;
      entries_.emplace(id, std::move(*entry));
      continue;
    }
    // Set aside, never deleted: an operator may want to look at it.
    fs::rename(path, fs::path(path).concat(".corrupt"), ec);
    skipped_.push_back(name + ": " + reason);
  }
  if (ec) return io_error("cannot list", dir_, ec.value());
  if (!skipped_.empty()) (void)volume_file::fsync_dir(dir_);
  return Ok{};
}

Status PhaseTableStore::write_file(const std::string& id, std::string_view text) const {
  const fs::path part = dir_ / (id + "." + random_suffix() + ".part");
  const fs::path final_path = dir_ / (id + kTableExtension);
  return volume_file::write_small_file(part, final_path, text, "this phase table");
}

Result<PhaseTableInfo> PhaseTableStore::put(std::string_view text, bool* created) {
  if (created) *created = false;
  auto entry = make_entry(text);  // parse and resample outside the lock
  if (!entry) return entry.error();
  const std::string id = entry->info.id;
  refresh(id);  // shared: another daemon may have stored this very table
  // Writes hold the lock: uploads are rare and small (<= 8 MiB), and holding it keeps two
  // uploads of one table from both writing it.
  std::lock_guard lock(mutex_);
  if (auto it = entries_.find(id); it != entries_.end()) return it->second.info;
  if (entries_.size() >= kMaxTables)
    return Error{"storage_full",
                 "the store holds " + std::to_string(kMaxTables) +
                     " phase tables; delete some (DELETE /v1/phase-tables/{id}) first",
                 ""};
  if (!dir_.empty()) {
    if (Status written = write_file(id, text); !written) return written.error();
  }
  PhaseTableInfo info = entry->info;
  entries_.emplace(id, std::move(*entry));
  if (created) *created = true;
  return info;
}

Result<std::shared_ptr<const mie::GpuPhaseTable>> PhaseTableStore::get(std::string_view id) const {
  refresh(id);
  std::lock_guard lock(mutex_);
  const auto it = entries_.find(id);
  if (it == entries_.end()) return not_found(id);
  return it->second.table;
}

std::optional<PhaseTableInfo> PhaseTableStore::info(std::string_view id) const {
  refresh(id);
  std::lock_guard lock(mutex_);
  const auto it = entries_.find(id);
  if (it == entries_.end()) return std::nullopt;
  return it->second.info;
}

std::vector<PhaseTableInfo> PhaseTableStore::list() const {
  rescan();
  std::lock_guard lock(mutex_);
  std::vector<PhaseTableInfo> out;
  for (const auto& [id, entry] : entries_) out.push_back(entry.info);
  return out;
}

Status PhaseTableStore::remove(std::string_view id) {
  refresh(id);
  std::lock_guard lock(mutex_);
  const auto it = entries_.find(id);
  if (it == entries_.end()) return not_found(id);
  if (!dir_.empty()) {
    const fs::path path = dir_ / (std::string(id) + kTableExtension);
    if (::unlink(path.c_str()) != 0 && errno != ENOENT)
      return io_error("cannot remove", path, errno);
    if (Status synced = volume_file::fsync_dir(dir_); !synced) return synced.error();
  }
  entries_.erase(it);  // frames already holding the table keep their shared_ptr
  return Ok{};
}

std::vector<std::string> PhaseTableStore::skipped() const {
  std::lock_guard lock(mutex_);
  return skipped_;
}

}  // namespace penumbra::store
