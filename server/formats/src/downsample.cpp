// Rows of source samples into a Volume, box-averaged when the source is larger than the
// limits (LoadLimits in loaders.h). Every loader ends
// here, so the limits, the finiteness check, the range and the id are computed in one place.
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <span>
#include <vector>

#include "penumbra/formats/loaders.h"

namespace penumbra::formats {
namespace {

Error not_finite(float value, int x, int y, int z) {
  const char* what = std::isnan(value) ? "NaN" : "infinite";
  return Error{"invalid_value",
               "the value at voxel (" + std::to_string(x) + "," + std::to_string(y) + "," +
                   std::to_string(z) + ") is " + what + "; volumes must hold finite values",
               "body"};
}

Status check_row(std::span<const float> row, int y, int z) {
  for (std::size_t x = 0; x < row.size(); ++x) {
    if (!std::isfinite(row[x])) return not_finite(row[x], int(x), y, z);
  }
  return Ok{};
}

int ceil_div(int n, int f) { return int((std::int64_t(n) + f - 1) / f); }

std::uint64_t product(const std::array<int, 3>& dims) {
  return std::uint64_t(dims[0]) * std::uint64_t(dims[1]) * std::uint64_t(dims[2]);
}

}  // namespace

Result<std::uint64_t> checked_source_voxel_count(const std::array<std::int64_t, 3>& dims,
                                                 const LoadLimits& limits, std::string_view field) {
  if (!limits.downsample) return checked_voxel_count(dims, limits, field);
  LoadLimits source = limits;
  source.max_voxels = std::max(limits.max_voxels, limits.max_source_voxels);
  source.max_dim = std::max(limits.max_dim, limits.max_source_dim);
  return checked_voxel_count(dims, source, field);
}

std::array<int, 3> downsample_factors(const std::array<int, 3>& dims, const LoadLimits& limits) {
  const int max_dim = std::max(limits.max_dim, 1);
  const std::uint64_t max_voxels = std::max<std::uint64_t>(limits.max_voxels, 1);
  std::array<int, 3> factor{1, 1, 1}, out = dims;
  for (int a = 0; a < 3; ++a) {
    factor[a] = std::max(1, ceil_div(dims[a], max_dim));
    out[a] = ceil_div(dims[a], factor[a]);
  }
  // Each step shrinks the longest output axis; at most sum(dims) steps, and one voxel always
  // fits, so this ends.
  while (product(out) > max_voxels) {
    const int a = int(std::max_element(out.begin(), out.end()) - out.begin());
    ++factor[a];
    out[a] = ceil_div(dims[a], factor[a]);
  }
  return factor;
}

// The rows box-averaged by `factor` voxels per axis (volume_from_rows, box_average).
static Result<Volume> rows_by_factor(const std::array<int, 3>& source_dims,
                                     const std::array<double, 3>& spacing, Dtype dtype,
                                     const RowReader& read_row, const std::array<int, 3>& factor,
                                     VolumeSink* sink) {
  const bool whole = factor == std::array<int, 3>{1, 1, 1};
  Volume volume;
  volume.dtype = dtype;
  volume.source_dims = source_dims;
  volume.downsample = factor;
  for (int a = 0; a < 3; ++a) {
    volume.dims[a] = ceil_div(source_dims[a], factor[a]);
    // The extent dims * spacing stays the source's exactly, whatever the remainder.
    volume.spacing[a] = spacing[a] * double(source_dims[a]) / double(volume.dims[a]);
  }
  const auto [nx, ny, nz] = source_dims;
  const auto [mx, my, mz] = volume.dims;
  const std::size_t slice_values = std::size_t(mx) * std::size_t(my);

  // Output slice oz is filled in place in the Volume's values, or, with a sink, in one slice of
  // scratch that goes to the sink (with the range and the content hash taken on the way).
  std::vector<float> scratch;
  std::optional<ContentHasher> hasher;
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  if (sink) {
    if (auto st = sink->begin(volume.dims, volume.spacing, dtype); !st) return st.error();
    scratch.resize(slice_values);
    hasher.emplace(volume.dims, volume.spacing, dtype);
  } else {
    volume.values.resize(volume.voxel_count());
  }
  const auto slice_of = [&](int oz) -> std::span<float> {
    if (sink) return scratch;
    return std::span<float>(volume.values).subspan(slice_values * std::size_t(oz), slice_values);
  };
  const auto slice_done = [&](std::span<const float> slice) -> Status {
    if (!sink) return Ok{};
    for (float v : slice) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    hasher->update(slice);
    return sink->write(slice);
  };

  if (whole) {
    for (int z = 0; z < nz; ++z) {
      const std::span<float> slice = slice_of(z);
      for (int y = 0; y < ny; ++y) {
        const std::span<float> row =
            slice.subspan(std::size_t(nx) * std::size_t(y), std::size_t(nx));
        if (auto st = read_row(y, z, row); !st) return st.error();
        if (auto st = check_row(row, y, z); !st) return st.error();
      }
      if (auto st = slice_done(slice); !st) return st.error();
    }
  } else {
    // One output slab of sums at a time: mx * my doubles (at most max_voxels / mz).
    std::vector<float> row(static_cast<std::size_t>(nx));
    std::vector<double> slab(slice_values);
    const bool integer = dtype != Dtype::float32;
    for (int oz = 0; oz < mz; ++oz) {
      std::fill(slab.begin(), slab.end(), 0.0);
      const int z_end = std::min(nz, (oz + 1) * factor[2]);
      for (int z = oz * factor[2]; z < z_end; ++z) {
        for (int y = 0; y < ny; ++y) {
          if (auto st = read_row(y, z, row); !st) return st.error();
          if (auto st = check_row(row, y, z); !st) return st.error();
          double* sums = slab.data() + std::size_t(y / factor[1]) * std::size_t(mx);
          for (int x = 0; x < nx; ++x) sums[x / factor[0]] += row[std::size_t(x)];
        }
      }
      const int bz = z_end - oz * factor[2];
      const std::span<float> slice = slice_of(oz);
      for (int oy = 0; oy < my; ++oy) {
        const int by = std::min(ny, (oy + 1) * factor[1]) - oy * factor[1];
        for (int ox = 0; ox < mx; ++ox) {
          const int bx = std::min(nx, (ox + 1) * factor[0]) - ox * factor[0];
          double mean = slab[std::size_t(oy) * std::size_t(mx) + std::size_t(ox)] /
                        (double(bx) * double(by) * double(bz));
          if (integer) mean = std::round(mean);
          slice[std::size_t(ox) + std::size_t(mx) * std::size_t(oy)] = float(mean);
        }
      }
      if (auto st = slice_done(slice); !st) return st.error();
    }
  }
  if (sink) {
    volume.range = {lo, hi};
    volume.id = hasher->finish();
  } else {
    update_range(volume);
    volume.id = content_hash(volume);
  }
  return volume;
}

Result<Volume> volume_from_rows(const std::array<int, 3>& source_dims,
                                const std::array<double, 3>& spacing, Dtype dtype,
                                const RowReader& read_row, const LoadLimits& limits,
                                VolumeSink* sink) {
  // Voxel sizes far from any physical one would overflow (or vanish in) the box-averaged
  // spacing and the extent dims * spacing: every format's header is held to this range.
  for (int a = 0; a < 3; ++a) {
    if (!(spacing[a] >= 1e-30 && spacing[a] <= 1e30))
      return Error{"out_of_range",
                   "spacing[" + std::to_string(a) + "] is " + std::to_string(spacing[a]) +
                       "; voxel sizes must be between 1e-30 and 1e30",
                   "spacing"};
  }
  const std::array<std::int64_t, 3> extent{source_dims[0], source_dims[1], source_dims[2]};
  if (auto count = checked_source_voxel_count(extent, limits, "dims"); !count) {
    return count.error();
  }
  const std::array<int, 3> factor = downsample_factors(source_dims, limits);
  const bool whole = factor == std::array<int, 3>{1, 1, 1};
  if (!whole && !limits.downsample) {  // checked_source_voxel_count already refused it
    return Error{"internal", "a source beyond the limits reached volume_from_rows", ""};
  }

  return rows_by_factor(source_dims, spacing, dtype, read_row, factor, sink);
}

Result<Volume> box_average(const Volume& volume, const std::array<int, 3>& factors) {
  for (int a = 0; a < 3; ++a)
    if (factors[a] < 1)
      return Error{"invalid_value", "box-averaging factors must be >= 1", "downsample"};
  std::array<int, 3> clamped = factors;  // beyond an axis, the whole axis in one voxel
  for (int a = 0; a < 3; ++a) clamped[a] = std::min(clamped[a], std::max(volume.dims[a], 1));
  return rows_by_factor(volume.dims, volume.spacing, volume.dtype, rows_of(volume), clamped,
                        nullptr);
}

RowReader rows_of(const Volume& volume) {
  return [&volume](int y, int z, std::span<float> row) -> Status {
    const std::size_t at = (std::size_t(z) * std::size_t(volume.dims[1]) + std::size_t(y)) *
                           std::size_t(volume.dims[0]);
    std::copy_n(volume.values.data() + at, row.size(), row.data());
    return Ok{};
  };
}

}  // namespace penumbra::formats
