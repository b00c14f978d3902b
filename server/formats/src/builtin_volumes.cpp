// Builtin procedural volumes (DESIGN.md 2a): a fractal cloud and three analytic shapes.
//
// Determinism: the same name and size give bit-identical values on every machine and thread
// count. The noise is integer-only (hashed lattice values, fixed-point quintic interpolation);
// the few floating-point steps are single IEEE operations (add, subtract, divide, sqrt) on
// exactly representable inputs, written so that no multiply feeds an add: a compiler that fuses
// a*b+c into an FMA (aarch64, -march with FMA) cannot change a result.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <new>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "penumbra/formats/volume.h"

namespace penumbra::formats {
namespace {

constexpr int kMaxBuiltinSize = 512;  // 512^3 float32 = 512 MiB

// Voxel i of n has its centre at ((i + 0.5) / n - 0.5) box units = (2i + 1 - n) / (2n): the
// integer numerator is the centre in half-voxel units, exact for any size.
inline std::int64_t half_voxel_centre(int i, int n) { return 2 * std::int64_t(i) + 1 - n; }

// Distance from the box centre in voxels: sqrt of an exact integer (< 2^32), halved.
inline double radius_in_voxels(std::int64_t cx, std::int64_t cy, std::int64_t cz) {
  return std::sqrt(double(cx * cx + cy * cy + cz * cz)) / 2.0;
}

inline float clamp01(double v) { return float(std::clamp(v, 0.0, 1.0)); }

// Fills the volume row by row (x fastest), split into two z-slabs on two threads when the
// machine has them. make_row_filler() is called once per thread so that each gets its own
// scratch; each voxel depends only on its indices, so the split cannot change a value.
template <class MakeRowFiller>
void fill_rows(Volume& volume, MakeRowFiller make_row_filler) {
  const int nx = volume.dims[0], ny = volume.dims[1], nz = volume.dims[2];
  auto fill_slab = [&](int z_begin, int z_end) {
    auto fill_row = make_row_filler();
    for (int z = z_begin; z < z_end; ++z) {
      for (int y = 0; y < ny; ++y) {
        fill_row(y, z,
                 volume.values.data() + std::size_t(nx) * (std::size_t(y) + std::size_t(ny) * z));
      }
    }
  };
  const bool split = std::thread::hardware_concurrency() >= 2 && nz >= 32;
  if (split) {
    try {
      std::thread worker(fill_slab, nz / 2, nz);
      fill_slab(0, nz / 2);
      worker.join();
      return;
    } catch (const std::system_error&) {
      // No thread available: fall through and do the whole volume here.
    }
  }
  fill_slab(0, nz);
}

// ---- Integer value noise ----------------------------------------------------------------

// Lattice hash: a linear mix of the coordinates, then murmur3's 32-bit finalizer.
inline std::uint32_t lattice_hash(int x, int y, int z, std::uint32_t seed) {
  std::uint32_t h = std::uint32_t(x) * 0x8da6b343u + std::uint32_t(y) * 0xd8163841u +
                    std::uint32_t(z) * 0xcb1ab31fu + seed * 0x9e3779b9u;
  h ^= h >> 16;
  h *= 0x85ebca6bu;
  h ^= h >> 13;
  h *= 0xc2b2ae35u;
  h ^= h >> 16;
  return h;
}

// Lattice value in Q15: [-32768, 32767] stands for [-1, 1).
inline std::int64_t lattice_value(int x, int y, int z, std::uint32_t seed) {
  return std::int64_t(lattice_hash(x, y, z, seed) >> 16) - 32768;
}

// Quintic fade 6f^5 - 15f^4 + 10f^3 (C2-continuous, no lattice creases) in Q16 fixed point.
inline std::int64_t quintic_q16(std::int64_t f) {
  const std::int64_t f3 = (((f * f) >> 16) * f) >> 16;
  const std::int64_t inner = ((f * (6 * f - 15 * 65536)) >> 16) + 10 * 65536;
  return (f3 * inner) >> 16;
}

inline std::int64_t lerp_q16(std::int64_t a, std::int64_t b, std::int64_t w) {
  return a + (((b - a) * w) >> 16);
}

// Where voxel centre i falls on one octave's lattice along one axis.
struct LatticeCoord {
  int cell;           // floor of the lattice coordinate
  std::int64_t fade;  // quintic weight of the fractional part, Q16
};

struct CloudShape {
  double radius = 0.35;      // box units: mean surface of the cloud
  double amplitude = 0.20;   // box units the fbm (in [-1, 1]) can move the surface
  double edge_width = 0.20;  // box units over which density ramps from 0 to 1
  int octaves = 5;
  int base_frequency = 4;  // lattice cells per box unit at octave 0; doubles per octave
  std::uint32_t seed = 0x5eed;
};

// fbm = sum_k noise_k * 2^(octaves-1-k) (gain 1/2): |fbm| <= fbm_scale stands for 1.
constexpr std::int64_t fbm_scale(int octaves) { return ((std::int64_t(1) << octaves) - 1) * 32768; }

class CloudRowFiller {
 public:
  CloudRowFiller(const CloudShape& shape, int n) : shape_(shape), n_(n) {
    for (int axis = 0; axis < 3; ++axis) {
      coords_[axis].resize(std::size_t(shape.octaves) * n);
      for (int k = 0; k < shape.octaves; ++k) {
        // A per-octave, per-axis shift of the lattice (a multiple of 2^-16) keeps the octaves'
        // lattice points from lining up at the box centre.
        const double shift = double(lattice_hash(k, axis, 7, shape.seed) >> 16) / 65536.0;
        const double frequency = double(shape.base_frequency << k);  // power of two: exact
        for (int i = 0; i < n; ++i) {
          const double p = double(half_voxel_centre(i, n)) / double(2 * n);
          const double t = frequency * p + shift;  // frequency * p exact: no FMA hazard
          const double cell = std::floor(t);
          const auto frac_q16 = std::int64_t((t - cell) * 65536.0);
          coords_[axis][std::size_t(k) * n + i] = {int(cell), quintic_q16(frac_q16)};
        }
      }
    }
    fbm_.resize(n);
    noise_divisor_ = double(fbm_scale(shape.octaves)) / shape.amplitude;
    columns_.reserve(std::size_t(shape.base_frequency << (shape.octaves - 1)) + 3);
  }

  void operator()(int y, int z, float* row) {
    const std::int64_t cy = half_voxel_centre(y, n_), cz = half_voxel_centre(z, n_);
    const double voxels_per_unit = double(n_);
    // Rows that cannot reach the perturbed surface are empty; rows entirely inside the core
    // are solid. The 1e-9 margin covers rounding, so skipping never changes a value.
    const std::int64_t cx_min = n_ % 2 == 0 ? 1 : 0;  // smallest |2i + 1 - n| (centre column)
    const double r_min = radius_in_voxels(cx_min, cy, cz) / voxels_per_unit;
    const double r_max = radius_in_voxels(n_ - 1, cy, cz) / voxels_per_unit;
    if (r_min > shape_.radius + shape_.amplitude + 1e-9) {
      std::fill(row, row + n_, 0.0f);
      return;
    }
    if (r_max < shape_.radius - shape_.amplitude - shape_.edge_width - 1e-9) {
      std::fill(row, row + n_, 1.0f);
      return;
    }
    accumulate_fbm(y, z);
    for (int x = 0; x < n_; ++x) {
      const double r = radius_in_voxels(half_voxel_centre(x, n_), cy, cz) / voxels_per_unit;
      // density = clamp(((R - r) + amplitude * fbm) / edge_width, 0, 1), as RTVG ch. 6's
      // spherical cloud: dense core, noise-eroded wispy edge.
      const double displacement = double(fbm_[x]) / noise_divisor_;
      row[x] = clamp01(((shape_.radius - r) + displacement) / shape_.edge_width);
    }
  }

 private:
  // fbm_[x] for the row (y, z). Per octave, the noise is bilinear in (y, z) at each lattice
  // column the row crosses, then interpolated along x: ~130 columns instead of 8 * n lookups.
  void accumulate_fbm(int y, int z) {
    std::fill(fbm_.begin(), fbm_.end(), 0);
    for (int k = 0; k < shape_.octaves; ++k) {
      const std::uint32_t seed = shape_.seed + 0x1000u * std::uint32_t(k);
      const LatticeCoord* xs = coords_[0].data() + std::size_t(k) * n_;
      const LatticeCoord ly = coords_[1][std::size_t(k) * n_ + y];
      const LatticeCoord lz = coords_[2][std::size_t(k) * n_ + z];
      const int first_cell = xs[0].cell, last_cell = xs[n_ - 1].cell + 1;
      columns_.clear();
      for (int cx = first_cell; cx <= last_cell; ++cx) {
        const std::int64_t v00 = lattice_value(cx, ly.cell, lz.cell, seed);
        const std::int64_t v10 = lattice_value(cx, ly.cell + 1, lz.cell, seed);
        const std::int64_t v01 = lattice_value(cx, ly.cell, lz.cell + 1, seed);
        const std::int64_t v11 = lattice_value(cx, ly.cell + 1, lz.cell + 1, seed);
        columns_.push_back(
            lerp_q16(lerp_q16(v00, v10, ly.fade), lerp_q16(v01, v11, ly.fade), lz.fade));
      }
      const int weight_shift = shape_.octaves - 1 - k;
      for (int x = 0; x < n_; ++x) {
        const std::size_t c = std::size_t(xs[x].cell - first_cell);
        fbm_[x] +=
            lerp_q16(columns_[c], columns_[c + 1], xs[x].fade) * (std::int64_t(1) << weight_shift);
      }
    }
  }

  CloudShape shape_;
  int n_;
  std::vector<LatticeCoord> coords_[3];  // [axis][octave * n + i]
  std::vector<std::int64_t> fbm_;        // this row's fbm, |fbm| <= fbm_scale
  std::vector<std::int64_t> columns_;    // this octave's noise at the row's lattice columns
  double noise_divisor_ = 1.0;           // fbm / noise_divisor_ = displacement in box units
};

void fill_cloud(Volume& volume) {
  const CloudShape shape;
  const int n = volume.dims[0];
  fill_rows(volume, [&] { return CloudRowFiller(shape, n); });
}

// Sphere of radius 0.4 with a linear edge one voxel wide centred on the surface.
void fill_sphere(Volume& volume) {
  const int n = volume.dims[0];
  const double radius = double(2 * n) / 5.0;  // 0.4 box units, in voxels
  fill_rows(volume, [&] {
    return [=](int y, int z, float* row) {
      const std::int64_t cy = half_voxel_centre(y, n), cz = half_voxel_centre(z, n);
      for (int x = 0; x < n; ++x) {
        const double r = radius_in_voxels(half_voxel_centre(x, n), cy, cz);
        row[x] = clamp01((radius - r) + 0.5);
      }
    };
  });
}

// Shell centred on radius 0.4, max(2 voxels, 0.02 box units) thick, with one-voxel edges.
void fill_shell(Volume& volume) {
  const int n = volume.dims[0];
  const double radius = double(2 * n) / 5.0;
  const double half_thickness = std::max(2.0, double(n) / 50.0) / 2.0;  // voxels
  fill_rows(volume, [&] {
    return [=](int y, int z, float* row) {
      const std::int64_t cy = half_voxel_centre(y, n), cz = half_voxel_centre(z, n);
      for (int x = 0; x < n; ++x) {
        const double r = radius_in_voxels(half_voxel_centre(x, n), cy, cz);
        row[x] = clamp01((half_thickness - std::fabs(r - radius)) + 0.5);
      }
    };
  });
}

}  // namespace

Result<Volume> make_builtin(std::string_view name, int size) {
  if (name != "cloud" && name != "box" && name != "sphere" && name != "shell") {
    return Error{
        "invalid_value",
        "unknown builtin volume \"" + std::string(name) + "\"; allowed: cloud, box, sphere, shell",
        "volume.builtin"};
  }
  if (size < 1 || size > kMaxBuiltinSize) {
    return Error{"out_of_range",
                 "builtin volume size " + std::to_string(size) + " is outside [1, " +
                     std::to_string(kMaxBuiltinSize) + "] voxels per axis",
                 "volume.size"};
  }
  Volume volume;
  volume.dims = {size, size, size};
  volume.spacing = {1.0, 1.0, 1.0};
  volume.dtype = Dtype::float32;
  volume.id = "builtin:" + std::string(name) + ":" + std::to_string(size);
  try {
    volume.values.assign(volume.voxel_count(), name == "box" ? 1.0f : 0.0f);
  } catch (const std::bad_alloc&) {
    return Error{"out_of_memory",
                 "no host memory for a " + std::to_string(size) + "^3 float32 builtin volume",
                 "volume.size"};
  }
  if (name == "cloud") fill_cloud(volume);
  if (name == "sphere") fill_sphere(volume);
  if (name == "shell") fill_shell(volume);
  update_range(volume);
  return volume;
}

}  // namespace penumbra::formats
