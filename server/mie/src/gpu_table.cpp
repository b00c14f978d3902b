// GPU tables from computed spectra and from users' tables; the table cache (gpu_table.h).
#include "penumbra/mie/gpu_table.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "penumbra/mie/optics_data.h"
#include "penumbra/mie/table_grid.h"
#include "shared_math.h"

namespace penumbra::mie {
namespace {

namespace f64 = penumbra::shared::f64;

// u of a scattering angle (radians) through the shared warp, with the stable arguments.
double u_of_theta(double theta) {
  const double s = std::sin(0.5 * theta), c = std::cos(0.5 * theta);
  return f64::pen_phase1d_u(2.0 * s * s, 2.0 * c * c);
}

void normalise(RgbPhaseTable& table) {
  for (int c = 0; c < 3; ++c) {
    const double total = table_sphere_integral(table.normalized[c]);
    for (double& v : table.normalized[c]) v /= total;
    table.peak[c] = *std::max_element(table.normalized[c].begin(), table.normalized[c].end());
    table.g[c] = table_mean_cos(table.normalized[c]);
  }
}

// 2 pi int v sin(theta) dtheta for v linear in theta between the rows (4-point Gauss-Legendre
// per segment: exact for the linear factor, error ~ h^8 for sin).
double input_sphere_integral(const std::vector<double>& theta, const std::vector<double>& v) {
  constexpr double kNode[4] = {0.0694318442029737, 0.3300094782075719, 0.6699905217924281,
                               0.9305681557970263};
  constexpr double kWeight[4] = {0.1739274225687269, 0.3260725774312731, 0.3260725774312731,
                                 0.1739274225687269};
  double sum = 0.0;
  for (std::size_t i = 0; i + 1 < theta.size(); ++i) {
    const double h = theta[i + 1] - theta[i];
    for (int q = 0; q < 4; ++q)
      sum += kWeight[q] * h * ((1.0 - kNode[q]) * v[i] + kNode[q] * v[i + 1]) *
             std::sin(theta[i] + kNode[q] * h);
  }
  return 2.0 * M_PI * sum;
}

std::string disk_path(const std::string& dir, const std::string& key) {
  std::uint64_t hash = 1469598103934665603ull;  // FNV-1a 64
  for (unsigned char c : key) hash = (hash ^ c) * 1099511628211ull;
  char name[40];
  std::snprintf(name, sizeof name, "mie-%016llx.json", static_cast<unsigned long long>(hash));
  return (std::filesystem::path(dir) / name).string();
}

}  // namespace

GpuPhaseTable to_gpu_table(const RgbPhaseTable& table) {
  GpuPhaseTable gpu;
  gpu.size = static_cast<int>(table.u.size());
  gpu.rgb.resize(3 * gpu.size);
  for (int c = 0; c < 3; ++c) {
    gpu.to_normalized[c] = table.peak[c];
    gpu.g[c] = table.g[c];
    for (int i = 0; i < gpu.size; ++i)
      gpu.rgb[3 * i + c] = static_cast<float>(table.normalized[c][i] / table.peak[c]);
  }
  const auto& q = table.channel_qext;
  if (table.mean_qext > 0.0 && q[0] > 0.0 && q[1] > 0.0 && q[2] > 0.0) {
    for (int c = 0; c < 3; ++c) gpu.extinction[c] = q[c] / table.mean_qext;
    gpu.has_extinction = true;
  }
  return gpu;
}

GpuPhaseTable to_gpu_table(const ResampledTable& resampled) {
  GpuPhaseTable gpu = to_gpu_table(resampled.table);
  gpu.error = resampled.error;
  gpu.key = "table";
  gpu.extinction = {1.0, 1.0, 1.0};
  gpu.has_extinction = false;
  return gpu;
}

PhaseTableCache::PhaseTableCache(std::string disk_dir, std::size_t max_entries,
                                 std::uint64_t max_disk_bytes)
    : disk_dir_(std::move(disk_dir)),
      max_entries_(std::max<std::size_t>(1, max_entries)),
      max_disk_bytes_(max_disk_bytes) {}

PhaseTableCache::Stats PhaseTableCache::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

std::shared_ptr<const RgbPhaseTable> PhaseTableCache::load(const std::string& key) const {
  if (disk_dir_.empty()) return nullptr;
  const std::string path = disk_path(disk_dir_, key);
  std::ifstream in(path);
  if (!in) return nullptr;
  try {
    const nlohmann::json doc = nlohmann::json::parse(in);
    if (doc.at("format") != "penumbra-mie-table-1" || doc.at("key") != key) return nullptr;
    auto table = std::make_shared<RgbPhaseTable>();
    table->theta_rad = doc.at("theta").get<std::vector<double>>();
    table->u = table_u(static_cast<int>(table->theta_rad.size()));
    const char* names[3] = {"r", "g", "b"};
    for (int c = 0; c < 3; ++c) {
      table->normalized[c] = doc.at(names[c]).get<std::vector<double>>();
      if (table->normalized[c].size() != table->u.size()) return nullptr;
    }
    table->peak = doc.at("peak").get<std::array<double, 3>>();
    table->g = doc.at("asymmetry").get<std::array<double, 3>>();
    table->clamped_fraction = doc.at("clamped_fraction").get<double>();
    table->mean_qsca = doc.at("mean_qsca").get<double>();
    table->mean_qext = doc.at("mean_qext").get<double>();
    // Files written before the channels' extinction was kept lack it: a miss, rewritten.
    table->channel_qext = doc.at("channel_qext").get<std::array<double, 3>>();
    table->wavelengths = doc.at("wavelengths").get<int>();
    table->size_nodes = doc.at("size_nodes").get<int>();
    table->max_terms = doc.at("max_terms").get<int>();
    table->compute_ms = doc.at("compute_ms").get<double>();
    // Used now: the last the pruning removes (prune orders by modification time).
    std::error_code ec;
    std::filesystem::last_write_time(path, std::filesystem::file_time_type::clock::now(), ec);
    return table;
  } catch (const std::exception&) {
    return nullptr;  // a damaged or foreign file is a miss, and is rewritten
  }
}

void PhaseTableCache::store(const std::string& key, const RgbPhaseTable& table) const {
  if (disk_dir_.empty()) return;
  const nlohmann::json doc = {{"format", "penumbra-mie-table-1"},
                              {"key", key},
                              {"theta", table.theta_rad},
                              {"r", table.normalized[0]},
                              {"g", table.normalized[1]},
                              {"b", table.normalized[2]},
                              {"peak", table.peak},
                              {"asymmetry", table.g},
                              {"clamped_fraction", table.clamped_fraction},
                              {"mean_qsca", table.mean_qsca},
                              {"mean_qext", table.mean_qext},
                              {"channel_qext", table.channel_qext},
                              {"wavelengths", table.wavelengths},
                              {"size_nodes", table.size_nodes},
                              {"max_terms", table.max_terms},
                              {"compute_ms", table.compute_ms}};
  std::error_code ec;
  std::filesystem::create_directories(disk_dir_, ec);
  const std::string path = disk_path(disk_dir_, key);
  // A name of its own per write (two requests may compute the same table at once), removed
  // again when the write fails: on a full disk the cache is only missing, never littered
  // with partial files, and a file cut short is never renamed into place.
  static std::atomic<unsigned long> counter{0};
  const std::string temporary =
      path + "." + std::to_string(::getpid()) + "-" + std::to_string(++counter) + ".tmp";
  bool written = false;
  {
    std::ofstream out(temporary, std::ios::trunc);
    out << doc.dump();
    out.close();  // flushes: a full disk may only show here
    written = !out.fail();
  }
  // The disk cache is best effort: either way the table is returned.
  if (written) std::filesystem::rename(temporary, path, ec);  // readers see old or new
  if (!written || ec) std::filesystem::remove(temporary, ec);
  if (written && !ec) prune(path);
}

// One listing of the directory per table written, which costs far less than computing it.
// Replicas sharing the directory prune it too: a file removed while another reads it is
// still read whole (the open descriptor keeps it), and a file missing is only a miss.
void PhaseTableCache::prune(const std::string& kept) const {
  namespace fs = std::filesystem;
  struct File {
    fs::file_time_type time;
    std::uintmax_t bytes;
    fs::path path;
  };
  std::vector<File> files;
  std::uintmax_t total = 0;
  std::error_code ec;
  for (fs::directory_iterator it(disk_dir_, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind("mie-", 0) != 0 || name.size() < 5 ||
        name.compare(name.size() - 5, 5, ".json") != 0)
      continue;
    std::error_code size_ec, time_ec;
    const std::uintmax_t bytes = it->file_size(size_ec);
    const fs::file_time_type time = it->last_write_time(time_ec);
    if (size_ec || time_ec) continue;
    files.push_back({time, bytes, it->path()});
    total += bytes;
  }
  if (total <= max_disk_bytes_) return;
  std::sort(files.begin(), files.end(),
            [](const File& a, const File& b) { return a.time < b.time; });  // oldest first
  for (const File& file : files) {
    if (total <= max_disk_bytes_) break;
    if (file.path == fs::path(kept)) continue;  // the table just written stays
    std::error_code remove_ec;
    if (fs::remove(file.path, remove_ec)) total -= file.bytes;
  }
}

Result<std::shared_ptr<const RgbPhaseTable>> PhaseTableCache::get(const MieParams& params) {
  const std::string key = cache_key(params);
  {
    std::lock_guard lock(mutex_);
    if (auto it = tables_.find(key); it != tables_.end()) {
      order_.remove(key);
      order_.push_front(key);
      ++stats_.memory_hits;
      return it->second;
    }
  }
  std::shared_ptr<const RgbPhaseTable> table = load(key);
  const bool from_disk = table != nullptr;
  if (!table) {
    auto computed = compute_rgb_table(params);
    if (!computed) return computed.error();
    table = std::make_shared<const RgbPhaseTable>(std::move(*computed));
    store(key, *table);
  }
  std::lock_guard lock(mutex_);
  ++(from_disk ? stats_.disk_hits : stats_.computed);
  if (tables_.emplace(key, table).second) order_.push_front(key);
  while (tables_.size() > max_entries_) {
    tables_.erase(order_.back());
    order_.pop_back();
  }
  return table;
}

Result<GpuPhaseTable> build_table(const MieParams& params, PhaseTableCache* cache) {
  std::shared_ptr<const RgbPhaseTable> table;
  if (cache) {
    auto cached = cache->get(params);
    if (!cached) return cached.error();
    table = *cached;
  } else {
    auto computed = compute_rgb_table(params);
    if (!computed) return computed.error();
    table = std::make_shared<const RgbPhaseTable>(std::move(*computed));
  }
  GpuPhaseTable gpu = to_gpu_table(*table);
  gpu.key = cache_key(params);
  return gpu;
}

Result<ResampledTable> resample_table(const protocol::PhaseTable& input, int size) {
  using Kind = protocol::PhaseTable::Kind;
  if (size < 16 || size > 16384)
    return Error{"invalid_value", "table size must be in [16, 16384]", "table_size"};
  const std::size_t rows = input.rows();
  std::vector<double> theta(rows);
  for (std::size_t i = 0; i < rows; ++i) theta[i] = input.angles_deg[i] * M_PI / 180.0;

  std::array<std::vector<double>, 3> channel;
  if (input.kind == Kind::spectral) {
    const auto& l = input.wavelengths_nm;
    for (auto& c : channel) c.assign(rows, 0.0);
    for (std::size_t j = 0; j < l.size(); ++j) {
      // Trapezoid weights over the given wavelengths (1 for a single column).
      const double dl =
          l.size() == 1 ? 1.0
                        : 0.5 * ((j + 1 < l.size() ? l[j + 1] : l[j]) - (j > 0 ? l[j - 1] : l[j]));
      const auto rgb = xyz_to_linear_srgb(cie1931_xyz(l[j]));
      for (int c = 0; c < 3; ++c)
        for (std::size_t i = 0; i < rows; ++i) channel[c][i] += rgb[c] * dl * input.values[j][i];
    }
    for (auto& c : channel)
      for (double& v : c) v = std::max(v, 0.0);
  } else {
    for (int c = 0; c < 3; ++c) channel[c] = input.values[input.kind == Kind::grey ? 0 : c];
  }

  ResampledTable out;
  RgbPhaseTable& table = out.table;
  table.u = table_u(size);
  table.theta_rad = table_theta(size);
  for (int c = 0; c < 3; ++c) {
    const std::vector<double>& v = channel[c];
    const double input_energy = input_sphere_integral(theta, v);
    if (!(input_energy > 0.0))
      return Error{"invalid_table",
                   "the table gives no light in the " +
                       std::string(c == 0   ? "red"
                                   : c == 1 ? "green"
                                            : "blue") +
                       " channel (its wavelengths lie outside 380-780 nm?)",
                   "header"};
    std::vector<double>& t = table.normalized[c];
    t.resize(size);
    std::size_t segment = 0;
    for (int k = 0; k < size; ++k) {
      const double th = table.theta_rad[k];
      while (segment + 2 < rows && theta[segment + 1] < th) ++segment;
      const double f =
          std::clamp((th - theta[segment]) / (theta[segment + 1] - theta[segment]), 0.0, 1.0);
      t[k] = (1.0 - f) * v[segment] + f * v[segment + 1];
    }
    out.error.energy[c] = std::abs(table_sphere_integral(t) / input_energy - 1.0);
    for (std::size_t i = 0; i < rows; ++i) {
      if (v[i] <= 0.0) continue;
      const double rel = std::abs(table_lookup(t, u_of_theta(theta[i])) - v[i]) / v[i];
      if (rel > out.error.max_relative[c]) {
        out.error.max_relative[c] = rel;
        out.error.max_relative_at_deg[c] = input.angles_deg[i];
      }
    }
  }
  normalise(table);
  return out;
}

std::array<double, 3> blend_with_hg(const GpuPhaseTable& table, double theta, double hg_g,
                                    double table_weight, bool normalized) {
  const double s = std::sin(0.5 * theta), c = std::cos(0.5 * theta);
  const double one_minus_cos = 2.0 * s * s, one_plus_cos = 2.0 * c * c;
  const double u = f64::pen_phase1d_u(one_minus_cos, one_plus_cos);
  const int norm = normalized ? f64::PEN_NORM_NORMALIZED : f64::PEN_NORM_RENORMALIZED;
  const double hg = f64::pen_hg(one_minus_cos, one_plus_cos, hg_g, norm);
  const double x = u * (table.size - 1);
  const int i = std::min(static_cast<int>(x), table.size - 2);
  const double f = x - i;
  std::array<double, 3> out{};
  for (int ch = 0; ch < 3; ++ch) {
    double value = (1.0 - f) * table.rgb[3 * i + ch] + f * table.rgb[3 * (i + 1) + ch];
    if (normalized) value *= table.to_normalized[ch];
    out[ch] = f64::pen_phase_blend(value, hg, table_weight);
  }
  return out;
}

}  // namespace penumbra::mie
