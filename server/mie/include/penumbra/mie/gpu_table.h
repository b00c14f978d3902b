// What the renderer uploads for phase.model = "mie": one linear-RGB phase function over the
// table coordinate u of shaders/common/phase_table.glsl, from a computed Mie spectrum
// (build_table) or from a user's table (resample_table), and the cache that keeps computed
// tables by their parameters.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "penumbra/mie/spectral_phase.h"
#include "penumbra/protocol/phase_table.h"
#include "penumbra/protocol/result.h"

namespace penumbra::mie {

// How far the GPU table is from a user's table, per channel.
struct ResampleError {
  // max |table(theta_i) - v_i| / v_i over the input rows with v_i > 0, and where (degrees).
  std::array<double, 3> max_relative{};
  std::array<double, 3> max_relative_at_deg{};
  // |E_table / E_input - 1|: sphere integrals of the linear-in-u table and of the input,
  // linear in theta between its rows (before both are normalised).
  std::array<double, 3> energy{};
};

struct GpuPhaseTable {
  int size = 0;
  // size * 3 floats, texel i = (r, g, b) at u_i = i / (size - 1), renormalized: each channel's
  // maximum is 1. Normalized (1/sr) = renormalized * to_normalized[channel].
  std::vector<float> rgb;
  std::array<double, 3> to_normalized{};
  std::array<double, 3> g{};  // <cos theta> per channel
  // Computed droplets: each channel's extinction relative to the luminance-weighted one,
  // channel_qext / mean_qext (phase.mie.extinction "spectral"); has_extinction false and
  // (1, 1, 1) for an uploaded table, which holds no extinction.
  std::array<double, 3> extinction{1.0, 1.0, 1.0};
  bool has_extinction = false;
  ResampleError error;        // zero for computed tables (sampled, not resampled)
  std::string key;            // cache key (computed) or "table" (imported)
};

GpuPhaseTable to_gpu_table(const RgbPhaseTable& table);

// Computed tables by cache_key(params): in memory (least recently used dropped beyond
// max_entries) and, if disk_dir is not empty, as JSON files there (mie-<hash>.json), read
// back when the key in the file matches. The files stay within max_disk_bytes: past it the
// least recently used go (a table read back counts as used), so a client sweeping droplet
// sizes cannot fill the disk. Thread-safe; two threads missing the same key at once both
// compute it.
inline constexpr std::uint64_t kDefaultDiskCacheBytes = 256ull << 20;
class PhaseTableCache {
 public:
  explicit PhaseTableCache(std::string disk_dir = {}, std::size_t max_entries = 32,
                           std::uint64_t max_disk_bytes = kDefaultDiskCacheBytes);
  Result<std::shared_ptr<const RgbPhaseTable>> get(const MieParams& params);

  struct Stats {
    std::size_t memory_hits = 0, disk_hits = 0, computed = 0;
  };
  Stats stats() const;

 private:
  std::shared_ptr<const RgbPhaseTable> load(const std::string& key) const;
  void store(const std::string& key, const RgbPhaseTable& table) const;
  void prune(const std::string& kept) const;  // the files within max_disk_bytes_

  std::string disk_dir_;
  std::size_t max_entries_;
  std::uint64_t max_disk_bytes_;
  mutable std::mutex mutex_;
  std::list<std::string> order_;  // most recent first
  std::map<std::string, std::shared_ptr<const RgbPhaseTable>> tables_;
  Stats stats_;
};

// The renderer's entry point: the GPU table for the parameters (cache may be null).
Result<GpuPhaseTable> build_table(const MieParams& params, PhaseTableCache* cache = nullptr);

// A user's table resampled onto `size` entries and normalised per channel. Spectral columns
// become r, g, b through the CIE 1931 functions (trapezoid over the given wavelengths,
// equal-energy illuminant); grey columns fill all three channels.
struct ResampledTable {
  RgbPhaseTable table;
  ResampleError error;
};
Result<ResampledTable> resample_table(const protocol::PhaseTable& input, int size = 1024);
GpuPhaseTable to_gpu_table(const ResampledTable& resampled);

// w * table + (1 - w) * HG (g), in `normalized` (true: 1/sr) or renormalized form, at the
// scattering angle theta (radians): what the renderer's shader computes, for the CPU reference.
std::array<double, 3> blend_with_hg(const GpuPhaseTable& table, double theta, double hg_g,
                                    double table_weight, bool normalized);

}  // namespace penumbra::mie
