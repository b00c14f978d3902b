// Flux-limited diffusion of a directional light's scattered light (diffusion.h).
#include "penumbra/diffusion/diffusion.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <thread>

#include "shared_math.h"

namespace penumbra::diffusion {

namespace sm = shared::f64;

std::optional<std::string> unsupported(const scene::FrameSetup& setup) {
  if (setup.light.positional) return "a point or spot light (only a directional light's)";
  if (!setup.light.shadows) return "light.shadows false (the light is not attenuated)";
  if (setup.phase.model == protocol::PhaseModel::mie)
    return "phase model mie (only hg and isotropic)";
  if (setup.phase.normalization != protocol::Normalization::normalized)
    return "phase normalization \"renormalized\", which does not conserve energy (use "
           "\"normalized\")";
  if (setup.phase.model == protocol::PhaseModel::hg &&
      setup.phase.g_source != protocol::GSource::constant)
    return "a g that varies per sample (only a constant g)";
  if (setup.labels.on()) return "a label map (the field classifies by the transfer function)";
  return std::nullopt;
}

namespace {

using Clock = std::chrono::steady_clock;
// The beam's grid: at most this many cells along the volume's longest axis.
constexpr int kBeamCells = 128;

// A cell-centred scalar grid over the box, x fastest.
struct Grid {
  glm::ivec3 n{0};
  std::vector<double> v;
  explicit Grid(glm::ivec3 dims, double fill = 0.0)
      : n(dims), v(std::size_t(dims.x) * dims.y * dims.z, fill) {}
  std::size_t index(int x, int y, int z) const {
    return std::size_t(x) + std::size_t(n.x) * (std::size_t(y) + std::size_t(n.y) * z);
  }
  double& at(int x, int y, int z) { return v[index(x, y, z)]; }
  double at(int x, int y, int z) const { return v[index(x, y, z)]; }
  // Trilinear at world x over the box [-half, half], clamped to the edge cells.
  double sample(glm::dvec3 x, glm::dvec3 half) const {
    glm::dvec3 u = (x / (2.0 * half) + 0.5) * glm::dvec3(n) - 0.5;
    u = glm::clamp(u, glm::dvec3(0.0), glm::dvec3(n - 1));
    const glm::ivec3 i = glm::min(glm::ivec3(glm::floor(u)), glm::max(n - 2, glm::ivec3(0)));
    const glm::dvec3 f = glm::clamp(u - glm::dvec3(i), 0.0, 1.0);
    const glm::ivec3 j = glm::min(i + 1, n - 1);
    auto c = [&](int a, int b, int d) { return at(a, b, d); };
    const double lo = glm::mix(glm::mix(c(i.x, i.y, i.z), c(j.x, i.y, i.z), f.x),
                               glm::mix(c(i.x, j.y, i.z), c(j.x, j.y, i.z), f.x), f.y);
    const double hi = glm::mix(glm::mix(c(i.x, i.y, j.z), c(j.x, i.y, j.z), f.x),
                               glm::mix(c(i.x, j.y, j.z), c(j.x, j.y, j.z), f.x), f.y);
    return glm::mix(lo, hi, f.z);
  }
};

glm::dvec3 centre(glm::ivec3 i, glm::ivec3 n, glm::dvec3 half) {
  return ((glm::dvec3(i) + 0.5) / glm::dvec3(n) * 2.0 - 1.0) * half;
}

void parallel(int count, int threads, const std::function<void(int)>& work) {
  const int workers = std::max(
      1, std::min(count, threads > 0 ? threads : int(std::thread::hardware_concurrency())));
  std::vector<std::thread> pool;
  for (int w = 0; w < workers; ++w)
    pool.emplace_back([&, w] {
      for (int i = w; i < count; i += workers) work(i);
    });
  for (std::thread& t : pool) t.join();
}

// One channel's medium on the cells: sigma* and sigma_a (nepers per world unit) and the source.
struct Channel {
  Grid sigma_star, sigma_a, source;
};

// -div(D grad phi) + sigma_a phi = q by finite volumes (harmonic means of D on the faces,
// Marshak's outflow phi_face / 2 through the box), Jacobi-preconditioned conjugate gradients
// from phi's current value. Returns the iterations taken.
int solve_cg(const Grid& D, const Grid& sigma_a, const Grid& q, glm::dvec3 h, double tolerance,
             Grid& phi) {
  const glm::ivec3 n = D.n;
  const double volume = h.x * h.y * h.z;
  const glm::dvec3 area(h.y * h.z, h.x * h.z, h.x * h.y);
  const std::size_t count = D.v.size();
  // Face conductances toward +x, +y, +z (0 past the last cell) and the diagonal.
  std::array<std::vector<double>, 3> k;
  for (auto& v : k) v.assign(count, 0.0);
  std::vector<double> diag(count);
  auto boundary = [&](int a, double d) { return area[a] / (h[a] / (2.0 * d) + 2.0); };
  for (int z = 0; z < n.z; ++z)
    for (int y = 0; y < n.y; ++y)
      for (int x = 0; x < n.x; ++x) {
        const std::size_t i = D.index(x, y, z);
        double sum = sigma_a.v[i] * volume;
        const glm::ivec3 c(x, y, z);
        for (int a = 0; a < 3; ++a) {
          for (int side = -1; side <= 1; side += 2) {
            glm::ivec3 o = c;
            o[a] += side;
            if (o[a] < 0 || o[a] >= n[a]) {
              sum += boundary(a, D.v[i]);
              continue;
            }
            const double dj = D.at(o.x, o.y, o.z);
            const double face = area[a] * 2.0 * D.v[i] * dj / (D.v[i] + dj) / h[a];
            sum += face;
            if (side > 0) k[a][i] = face;
          }
        }
        diag[i] = sum;
      }
  const std::size_t stride[3] = {1, std::size_t(n.x), std::size_t(n.x) * n.y};
  auto apply = [&](const std::vector<double>& p, std::vector<double>& out) {
    for (std::size_t i = 0; i < count; ++i) out[i] = diag[i] * p[i];
    for (int a = 0; a < 3; ++a)
      for (std::size_t i = 0; i < count; ++i)
        if (k[a][i] != 0.0) {
          out[i] -= k[a][i] * p[i + stride[a]];
          out[i + stride[a]] -= k[a][i] * p[i];
        }
  };
  std::vector<double> r(count), z(count), p(count), ap(count);
  apply(phi.v, ap);
  double bn = 0.0;
  for (std::size_t i = 0; i < count; ++i) {
    const double b = q.v[i] * volume;
    r[i] = b - ap[i];
    bn += b * b;
  }
  bn = std::sqrt(bn);
  if (bn == 0.0) {
    std::fill(phi.v.begin(), phi.v.end(), 0.0);
    return 0;
  }
  double rz = 0.0;
  for (std::size_t i = 0; i < count; ++i) {
    z[i] = r[i] / diag[i];
    p[i] = z[i];
    rz += r[i] * z[i];
  }
  const int max_iterations = 20 * (n.x + n.y + n.z) + 200;
  int it = 0;
  for (; it < max_iterations; ++it) {
    double rr = 0.0;
    for (std::size_t i = 0; i < count; ++i) rr += r[i] * r[i];
    if (std::sqrt(rr) <= tolerance * bn) break;
    apply(p, ap);
    double pap = 0.0;
    for (std::size_t i = 0; i < count; ++i) pap += p[i] * ap[i];
    const double alpha = rz / pap;
    double rz_next = 0.0;
    for (std::size_t i = 0; i < count; ++i) {
      phi.v[i] += alpha * p[i];
      r[i] -= alpha * ap[i];
      z[i] = r[i] / diag[i];
      rz_next += r[i] * z[i];
    }
    const double beta = rz_next / rz;
    rz = rz_next;
    for (std::size_t i = 0; i < count; ++i) p[i] = z[i] + beta * p[i];
  }
  return it;
}

// grad phi at a cell, central differences inside, one-sided at the box (numpy.gradient's).
glm::dvec3 gradient(const Grid& phi, int x, int y, int z, glm::dvec3 h) {
  glm::dvec3 g(0.0);
  const glm::ivec3 c(x, y, z);
  for (int a = 0; a < 3; ++a) {
    if (phi.n[a] < 2) continue;
    glm::ivec3 lo = c, hi = c;
    lo[a] = std::max(c[a] - 1, 0);
    hi[a] = std::min(c[a] + 1, phi.n[a] - 1);
    g[a] = (phi.at(hi.x, hi.y, hi.z) - phi.at(lo.x, lo.y, lo.z)) / (double(hi[a] - lo[a]) * h[a]);
  }
  return g;
}

// Field texture t at world x: trilinear between the cell centres, clamped to the edge cells
// (the GPU's linear sampler with clamp-to-edge).
glm::dvec4 texel(const Field& field, int t, glm::dvec3 x) {
  const std::vector<glm::vec4>& tex = field.textures[t];
  const glm::ivec3 n = field.cells;
  glm::dvec3 u = (x / (2.0 * field.box_half) + 0.5) * glm::dvec3(n) - 0.5;
  u = glm::clamp(u, glm::dvec3(0.0), glm::dvec3(n - 1));
  const glm::ivec3 i = glm::min(glm::ivec3(glm::floor(u)), glm::max(n - 2, glm::ivec3(0)));
  const glm::dvec3 f = glm::clamp(u - glm::dvec3(i), 0.0, 1.0);
  const glm::ivec3 j = glm::min(i + 1, n - 1);
  auto c = [&](int a, int b, int e) {
    return glm::dvec4(
        tex[std::size_t(a) + std::size_t(n.x) * (std::size_t(b) + std::size_t(n.y) * e)]);
  };
  const glm::dvec4 lo = glm::mix(glm::mix(c(i.x, i.y, i.z), c(j.x, i.y, i.z), f.x),
                                 glm::mix(c(i.x, j.y, i.z), c(j.x, j.y, i.z), f.x), f.y);
  const glm::dvec4 hi = glm::mix(glm::mix(c(i.x, i.y, j.z), c(j.x, i.y, j.z), f.x),
                                 glm::mix(c(i.x, j.y, j.z), c(j.x, j.y, j.z), f.x), f.y);
  return glm::mix(lo, hi, f.z);
}

}  // namespace

Field solve(const scene::FrameSetup& setup, const formats::Volume& volume, const Options& options) {
  if (auto why = unsupported(setup)) throw std::invalid_argument("multiple scattering: " + *why);
  const auto t0 = Clock::now();
  Field field;
  field.box_half = setup.box_half;
  field.g = setup.phase.model == protocol::PhaseModel::hg ? sm::pen_clamp_g(setup.phase.g) : 0.0;
  const double f = field.g;  // similarity: the share of a scattering taken as not scattered
  const glm::ivec3 dims(volume.dims[0], volume.dims[1], volume.dims[2]);
  const double inv_unit = 1.0 / setup.tf.opacity_unit_distance;
  const glm::dvec3 k = setup.tf.extinction;

  // The medium on the beam's grid: the volume's voxels, or blocks of them where it has more
  // than kBeamCells along its longest axis (a 512^3 volume's field is solved from 128^3 block
  // means, in 1/64 of the memory). Per voxel the transfer function is read from a table over
  // the volume's value range (kTable entries, linear between them): sigma (densest channel)
  // and sigma w per channel, 0 where the light's clipping removes the voxel.
  const glm::dvec3 lo = setup.clip.light_clipped ? setup.clip.lo : -setup.box_half;
  const glm::dvec3 hi = setup.clip.light_clipped ? setup.clip.hi : setup.box_half;
  constexpr int kTable = 4096;
  double v0 = volume.range[0], v1 = volume.range[1];
  if (!(v1 > v0) && !volume.values.empty()) {  // a volume whose range was not set
    const auto [a, b] = std::minmax_element(volume.values.begin(), volume.values.end());
    v0 = *a;
    v1 = *b;
  }
  std::vector<glm::dvec4> table(kTable);  // sigma, then sigma w per channel
  for (int i = 0; i < kTable; ++i) {
    const scene::TfSample s = setup.tf.evaluate(v0 + (v1 - v0) * i / (kTable - 1));
    const double a = std::min(s.opacity, 1.0);
    const double sg = a >= 1.0 ? sm::PEN_SIGMA_OD_CAP * 0.69314718055994531 * inv_unit
                               : -std::log1p(-a) * inv_unit;
    table[i] = glm::dvec4(sg, sg * glm::clamp(s.color, 0.0, 1.0));
  }
  const double to_entry = v1 > v0 ? (kTable - 1) / (v1 - v0) : 0.0;
  const int longest = std::max({dims.x, dims.y, dims.z});
  const int fine_block = (longest + kBeamCells - 1) / kBeamCells;
  const glm::ivec3 fd = (dims + fine_block - 1) / fine_block;
  Grid sigma(fd), voxels(fd);
  std::array<Grid, 3> sigma_w{Grid(fd), Grid(fd), Grid(fd)};
  // Voxel i belongs to cell i * cells / voxels (a uniform partition of the box).
  parallel(fd.z, options.threads, [&](int fz) {
    for (int z = 0; z < dims.z; ++z) {
      if (z * fd.z / dims.z != fz) continue;
      for (int y = 0; y < dims.y; ++y)
        for (int x = 0; x < dims.x; ++x) {
          const int fx = x * fd.x / dims.x, fy = y * fd.y / dims.y;
          voxels.at(fx, fy, fz) += 1.0;
          const glm::dvec3 p = centre({x, y, z}, dims, setup.box_half);
          bool kept = glm::all(glm::greaterThanEqual(p, lo)) && glm::all(glm::lessThanEqual(p, hi));
          if (setup.clip.light_clipped)
            for (const glm::dvec4& plane : setup.clip.planes)
              kept = kept && glm::dot(glm::dvec3(plane), p) + plane.w >= 0.0;
          if (!kept) continue;
          const double e =
              std::clamp((double(volume.at(x, y, z)) - v0) * to_entry, 0.0, double(kTable - 1));
          const int i = std::min(int(e), kTable - 2);
          const glm::dvec4 m = glm::mix(table[i], table[i + 1], e - i);
          sigma.at(fx, fy, fz) += m.x;
          for (int c = 0; c < 3; ++c) sigma_w[c].at(fx, fy, fz) += m[1 + c];
        }
    }
  });
  for (std::size_t i = 0; i < sigma.v.size(); ++i) {
    const double k_count = std::max(voxels.v[i], 1.0);
    sigma.v[i] /= k_count;
    for (int c = 0; c < 3; ++c) sigma_w[c].v[i] /= k_count;
  }

  // The cells: about max_cells along the longest axis, each a block of the beam's grid.
  const int finest = std::max({fd.x, fd.y, fd.z});
  const int block = std::max(1, (finest + options.max_cells - 1) / std::max(1, options.max_cells));
  const glm::ivec3 n = (fd + block - 1) / block;
  field.cells = n;
  const glm::dvec3 h = 2.0 * setup.box_half / glm::dvec3(n);  // a cell's sides
  Grid cell_sigma(n);
  std::array<Grid, 3> cell_sigma_w{Grid(n), Grid(n), Grid(n)};
  Grid cell_count(n);
  for (int z = 0; z < fd.z; ++z)
    for (int y = 0; y < fd.y; ++y)
      for (int x = 0; x < fd.x; ++x) {
        const int cx = x * n.x / fd.x, cy = y * n.y / fd.y, cz = z * n.z / fd.z;
        const double w = voxels.at(x, y, z);
        cell_sigma.at(cx, cy, cz) += w * sigma.at(x, y, z);
        for (int c = 0; c < 3; ++c) cell_sigma_w[c].at(cx, cy, cz) += w * sigma_w[c].at(x, y, z);
        cell_count.at(cx, cy, cz) += w;
      }
  for (std::size_t i = 0; i < cell_sigma.v.size(); ++i) {
    const double k_count = std::max(cell_count.v[i], 1.0);
    cell_sigma.v[i] /= k_count;
    for (int c = 0; c < 3; ++c) cell_sigma_w[c].v[i] /= k_count;
  }

  // The exact and the similarity beam at each cell centre: optical depths toward the light,
  // half a cell of the beam's grid per step, through the light's box.
  const glm::dvec3 l = glm::normalize(setup.light.direction);
  const glm::dvec3 fine = 2.0 * setup.box_half / glm::dvec3(fd);
  const double step = 0.5 * std::min({fine.x, fine.y, fine.z});
  std::array<Grid, 3> beam{Grid(n), Grid(n), Grid(n)}, excess{Grid(n), Grid(n), Grid(n)};
  Grid exact_beam(n);  // the densest channel's
  parallel(n.z, options.threads, [&](int z) {
    for (int y = 0; y < n.y; ++y)
      for (int x = 0; x < n.x; ++x) {
        const glm::dvec3 p = centre({x, y, z}, n, setup.box_half);
        const glm::dvec2 span = sm::pen_ray_box(p - 0.5 * (lo + hi), l, 0.5 * (hi - lo));
        const double length = std::max(span.y, 0.0);
        double tau = 0.0;
        glm::dvec3 tau_w(0.0);
        for (double t = 0.0; t < length; t += step) {
          const double w = std::min(step, length - t);
          const glm::dvec3 q = p + (t + 0.5 * w) * l;
          tau += sigma.sample(q, setup.box_half) * w;
          for (int c = 0; c < 3; ++c) tau_w[c] += sigma_w[c].sample(q, setup.box_half) * w;
        }
        exact_beam.at(x, y, z) = std::exp(-tau);
        for (int c = 0; c < 3; ++c) {
          const double exact = std::exp(-k[c] * tau);
          const double similar = std::exp(-k[c] * (tau - f * tau_w[c]));
          beam[c].at(x, y, z) = similar;
          excess[c].at(x, y, z) = setup.light.radiance[c] * (similar - exact);
        }
      }
  });

  // Each distinct channel's diffusion (equal media share one solve).
  auto same = [&](int a, int b) {
    return k[a] == k[b] && cell_sigma_w[a].v == cell_sigma_w[b].v &&
           setup.light.radiance[a] == setup.light.radiance[b];
  };
  std::array<int, 3> solved_as{0, 1, 2};
  for (int c = 1; c < 3; ++c)
    for (int b = 0; b < c; ++b)
      if (solved_as[c] == c && same(b, c)) solved_as[c] = solved_as[b];
  std::array<Grid, 3> phi{Grid(n), Grid(n), Grid(n)}, D{Grid(n), Grid(n), Grid(n)};
  std::array<int, 3> iterations{0, 0, 0};
  const double extent = 2.0 * std::max({setup.box_half.x, setup.box_half.y, setup.box_half.z});
  std::vector<int> distinct;
  for (int c = 0; c < 3; ++c)
    if (solved_as[c] == c) distinct.push_back(c);
  parallel(int(distinct.size()), options.threads, [&](int i) {
    const int c = distinct[i];
    Grid sigma_star(n), sigma_a(n), q(n);
    for (std::size_t j = 0; j < q.v.size(); ++j) {
      const double s = k[c] * cell_sigma.v[j], sw = k[c] * cell_sigma_w[c].v[j];
      sigma_star.v[j] = std::max(s - f * sw, 1e-3 / extent);
      sigma_a.v[j] = std::max(s - sw, 0.0);
      q.v[j] = (1.0 - f) * sw * setup.light.radiance[c] * beam[c].v[j];
    }
    // From diffusion with a diffusion length no longer than the box's, the flux limiter's D by
    // damped fixed-point iterations (the geometric mean of the old and the new D).
    for (std::size_t j = 0; j < q.v.size(); ++j)
      D[c].v[j] = 1.0 / (3.0 * std::max(sigma_star.v[j], 4.0 / extent));
    for (int it = 0; it < options.fixed_point_iterations; ++it) {
      iterations[c] += solve_cg(D[c], sigma_a, q, h, options.tolerance, phi[c]);
      if (it + 1 == options.fixed_point_iterations) break;
      for (int z = 0; z < n.z; ++z)
        for (int y = 0; y < n.y; ++y)
          for (int x = 0; x < n.x; ++x) {
            const std::size_t j = phi[c].index(x, y, z);
            const double R = glm::length(gradient(phi[c], x, y, z, h)) /
                             (sigma_star.v[j] * std::max(phi[c].v[j], 1e-300));
            const double limited = (2.0 + R) / (6.0 + 3.0 * R + R * R) / sigma_star.v[j];
            D[c].v[j] = std::sqrt(D[c].v[j] * limited);
          }
    }
  });

  const std::size_t count = std::size_t(n.x) * n.y * n.z;
  for (auto& t : field.textures) t.assign(count, glm::vec4(0.0f));
  const double twice_peak = sm::pen_hg_peak(field.g * field.g);
  for (int z = 0; z < n.z; ++z)
    for (int y = 0; y < n.y; ++y)
      for (int x = 0; x < n.x; ++x) {
        const std::size_t j = phi[0].index(x, y, z);
        field.textures[0][j].w = float(cell_sigma.v[j]);
        field.textures[1][j].w = float(exact_beam.v[j]);
        for (int c = 0; c < 3; ++c) {
          const int s = solved_as[c];
          const glm::dvec3 F = -D[s].v[j] * gradient(phi[s], x, y, z, h);
          field.textures[0][j][c] = float(phi[s].v[j]);
          field.textures[1][j][c] = float(excess[c].v[j]);
          const double w = cell_sigma.v[j] > 0.0 ? cell_sigma_w[c].v[j] / cell_sigma.v[j] : 0.0;
          field.textures[2 + c][j] = glm::vec4(glm::vec3(F), float(w));
          field.source_bound =
              std::max(field.source_bound,
                       (phi[s].v[j] + 3.0 * std::abs(field.g) * glm::length(F)) * sm::PEN_INV_4PI +
                           excess[c].v[j] * twice_peak);
        }
      }
  field.stats.channels_solved = int(distinct.size());
  for (int c : distinct) field.stats.cg_iterations += iterations[c];
  field.stats.ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return field;
}

glm::dvec3 source(const Field& field, glm::dvec3 x, glm::dvec3 d, glm::dvec3 l) {
  auto sample = [&](int t) { return texel(field, t, x); };
  const glm::dvec3 to_eye = -d;
  const glm::dvec3 flux(glm::dot(glm::dvec3(sample(2)), to_eye),
                        glm::dot(glm::dvec3(sample(3)), to_eye),
                        glm::dot(glm::dvec3(sample(4)), to_eye));
  double omc, opc;
  const glm::dvec3 dm = d - l, dp = d + l;
  omc = 0.5 * glm::dot(dm, dm);
  opc = 0.5 * glm::dot(dp, dp);
  return sm::pen_multiple_source(glm::dvec3(sample(0)), flux, glm::dvec3(sample(1)), field.g, omc,
                                 opc);
}

}  // namespace penumbra::diffusion

namespace penumbra::diffusion {

double radiance_share(const Field& field, const scene::FrameSetup& setup) {
  const glm::ivec3 n = field.cells;
  if (n.x <= 0) return 0.0;
  const scene::CameraSetup& cam = setup.camera;
  const int projection = cam.projection == protocol::Projection::orthographic ? sm::PEN_ORTHOGRAPHIC
                                                                              : sm::PEN_PERSPECTIVE;
  const glm::dvec3 l = glm::normalize(setup.light.direction);
  const glm::dvec3 k = setup.tf.extinction;
  const glm::dvec3 h = 2.0 * field.box_half / glm::dvec3(n);
  const double step = 0.5 * std::min({h.x, h.y, h.z});
  constexpr int kSide = 16;
  double multiple = 0.0, total = 0.0;
  for (int py = 0; py < kSide; ++py)
    for (int px = 0; px < kSide; ++px) {
      glm::dvec3 origin, d;
      sm::pen_camera_ray(projection, cam.position, cam.forward, cam.right, cam.up, cam.scale,
                         cam.aspect, sm::pen_pixel_ndc(px, py, kSide, kSide), origin, d);
      const glm::dvec2 span = sm::pen_ray_box(origin, d, field.box_half);
      if (!(span.x < span.y)) continue;
      double omc, opc;
      const glm::dvec3 dm = d - l, dp = d + l;
      omc = 0.5 * glm::dot(dm, dm);
      opc = 0.5 * glm::dot(dp, dp);
      const double p = setup.phase.model == protocol::PhaseModel::hg
                           ? sm::pen_hg_normalized(omc, opc, field.g)
                           : sm::PEN_INV_4PI;
      glm::dvec3 t_eye(1.0), single(0.0), diffuse(0.0);
      for (double t = std::max(span.x, 0.0); t < span.y; t += step) {
        const double len = std::min(step, span.y - t);
        const glm::dvec3 x = origin + (t + 0.5 * len) * d;
        const glm::dvec4 m0 = texel(field, 0, x), m1 = texel(field, 1, x);
        if (m0.w <= 0.0) continue;
        const glm::dvec3 s = source(field, x, d, l);
        for (int c = 0; c < 3; ++c) {
          const double w = texel(field, 2 + c, x).w;
          const double alpha = -std::expm1(-k[c] * m0.w * len);
          single[c] += t_eye[c] * alpha * w * setup.light.radiance[c] * std::pow(m1.w, k[c]) * p;
          diffuse[c] += t_eye[c] * alpha * w * s[c];
          t_eye[c] *= 1.0 - alpha;
        }
        if (std::max({t_eye.x, t_eye.y, t_eye.z}) < 1e-6) break;
      }
      for (int c = 0; c < 3; ++c) {
        multiple += diffuse[c] * diffuse[c];
        total += (single[c] + diffuse[c]) * (single[c] + diffuse[c]);
      }
    }
  return total > 0.0 ? std::sqrt(multiple / total) : 0.0;
}

}  // namespace penumbra::diffusion
