// The Monte Carlo path tracer (path_tracer.h): spectral tracking through a majorant grid,
// next-event estimation with ratio-tracked shadow rays, phase sampling, Russian roulette.
#include "penumbra/reference/path_tracer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "medium.h"

namespace penumbra::reference {
namespace {

using detail::LightAt;
using detail::Medium;

constexpr double kPi = 3.14159265358979323846;

// SplitMix64 (Steele, Lea and Flood 2014): a 64-bit state, one multiply-xorshift chain per
// draw; passes BigCrush. Each pixel seeds its own stream from (seed, x, y).
struct Rng {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  // An exponential free path of unit rate: -ln(1 - u), u in [0, 1), so never infinite.
  double exponential() { return -std::log1p(-uniform()); }
};

Rng pixel_rng(std::uint64_t seed, int px, int py) {
  Rng r{seed ^ (std::uint64_t(std::uint32_t(px)) << 32 | std::uint32_t(py))};
  r.state = r.next() ^ seed;  // decorrelate neighbouring pixels' starting states
  r.next();
  return r;
}

// An orthonormal basis around the unit n (Duff et al. 2017, "Building an orthonormal basis,
// revisited").
void basis(const glm::dvec3& n, glm::dvec3& t, glm::dvec3& b) {
  const double sign = std::copysign(1.0, n.z);
  const double a = -1.0 / (sign + n.z), c = n.x * n.y * a;
  t = {1.0 + sign * n.x * n.x * a, sign * c, -sign * n.x};
  b = {c, sign + n.y * n.y * a, -n.y};
}

// The unit direction at 1 - cos theta = omc from d, at azimuth phi.
glm::dvec3 around(const glm::dvec3& d, double omc, double phi) {
  glm::dvec3 t, b;
  basis(d, t, b);
  const double cos_t = 1.0 - omc, sin_t = std::sqrt(std::max(0.0, omc * (2.0 - omc)));
  return glm::normalize(sin_t * std::cos(phi) * t + sin_t * std::sin(phi) * b + cos_t * d);
}

// The maximum extinction (densest channel, nepers per world unit) over cells of `cell` voxels
// a side: a trilinear sample lies between the values of the voxels around it, so the transfer
// function's largest opacity over a cell's voxels and their neighbours bounds it there.
struct Majorant {
  glm::ivec3 cells{1};
  glm::dvec3 lo{0.0}, size{1.0};  // world box corner, cell size
  std::vector<double> sigma;

  Majorant(const Medium& m, int cell) {
    const formats::Volume& v = m.volume;
    const glm::ivec3 dims(v.dims[0], v.dims[1], v.dims[2]);
    cells = (dims + cell - 1) / cell;
    lo = -m.setup.box_half;
    // `cell` voxels a side (the last cells of an axis reach past the box where dims is no
    // multiple of it).
    size = 2.0 * m.setup.box_half * double(cell) / glm::dvec3(dims);
    sigma.assign(std::size_t(cells.x) * cells.y * cells.z, 0.0);
    for (int k = 0; k < cells.z; ++k)
      for (int j = 0; j < cells.y; ++j)
        for (int i = 0; i < cells.x; ++i) {
          const glm::ivec3 c(i, j, k);
          // A cell spans voxel centres c * cell - 0.5 ... (c + 1) * cell - 0.5 in texel units
          // (rounded out to whole voxels; its samples read one voxel beyond either side).
          const glm::ivec3 a = glm::clamp(c * cell - 1, glm::ivec3(0), dims - 1);
          const glm::ivec3 b = glm::clamp((c + 1) * cell, glm::ivec3(0), dims - 1);
          float lo_v = std::numeric_limits<float>::infinity(), hi_v = -lo_v;
          for (int z = a.z; z <= b.z; ++z)
            for (int y = a.y; y <= b.y; ++y)
              for (int x = a.x; x <= b.x; ++x) {
                const float value = v.at(x, y, z);
                lo_v = std::min(lo_v, value);
                hi_v = std::max(hi_v, value);
              }
          sigma[index(c)] = m.sigma(m.max_opacity(lo_v, hi_v));
        }
  }
  std::size_t index(const glm::ivec3& c) const {
    return (std::size_t(c.z) * cells.y + c.y) * cells.x + c.x;
  }

  // Calls visit(t_a, t_b, majorant) for the cells the ray o + t d crosses within [t0, t1],
  // in order (a 3D DDA, Amanatides and Woo 1987), until visit returns false.
  template <class Visit>
  void walk(const glm::dvec3& o, const glm::dvec3& d, double t0, double t1, Visit&& visit) const {
    if (!(t1 > t0)) return;
    const glm::dvec3 p = (o + 0.5 * (t0 + std::min(t1, t0 + 1e-9)) * d - lo) / size;
    glm::ivec3 c = glm::clamp(glm::ivec3(glm::floor(p)), glm::ivec3(0), cells - 1);
    glm::ivec3 step(0);
    glm::dvec3 next(std::numeric_limits<double>::infinity()), delta(next);
    for (int a = 0; a < 3; ++a) {
      if (d[a] == 0.0) continue;
      step[a] = d[a] > 0.0 ? 1 : -1;
      const double plane = lo[a] + (c[a] + (d[a] > 0.0 ? 1 : 0)) * size[a];
      next[a] = (plane - o[a]) / d[a];
      delta[a] = size[a] / std::abs(d[a]);
    }
    for (double ta = t0; ta < t1;) {
      const int axis = next.x <= next.y ? (next.x <= next.z ? 0 : 2) : (next.y <= next.z ? 1 : 2);
      const double tb = std::min(next[axis], t1);
      if (tb > ta && !visit(ta, tb, sigma[index(c)])) return;
      ta = std::max(ta, tb);
      c[axis] += step[axis];
      next[axis] += delta[axis];
      if (c[axis] < 0 || c[axis] >= cells[axis]) return;
    }
  }
};

// The phase function's sampling distribution (path_tracer.h: HG analytically, a table by its
// tabulated distribution over the intervals between its entries, the blend as a mixture).
struct PhaseSampler {
  const Medium& medium;
  // The table's intervals [u_i, u_i+1]: 1 - cos theta at their ends (omc) and their solid
  // angles, and the cumulative probabilities of choosing each (the table's channel mean
  // times the solid angle, with a floor so that no direction the table reaches is left out).
  std::vector<double> omc, solid, cdf;
  double table_share = 0.0;  // the mixture's probability of sampling the table

  explicit PhaseSampler(const Medium& m) : medium(m) {
    const mie::GpuPhaseTable* table = m.setup.phase_table.get();
    if (m.setup.phase.model != protocol::PhaseModel::mie || !table) return;
    table_share = std::clamp(m.setup.phase_table_weight, 0.0, 1.0);
    const int n = table->size;
    omc.resize(n);
    for (int i = 0; i < n; ++i) {
      const double u = double(i) / (n - 1);
      // 1 - cos theta = 2 sin^2(theta / 2), from whichever of theta and pi - theta is exact.
      const double theta = detail::sm::pen_phase1d_theta(u);
      const double back = detail::sm::pen_phase1d_theta_back(u);
      omc[i] = theta < 0.5 * kPi ? 2.0 * std::pow(std::sin(0.5 * theta), 2)
                                 : 2.0 - 2.0 * std::pow(std::sin(0.5 * back), 2);
    }
    std::vector<double> weight(n - 1);
    double total = 0.0;
    solid.resize(n - 1);
    for (int i = 0; i + 1 < n; ++i) {
      solid[i] = 2.0 * kPi * (omc[i + 1] - omc[i]);
      double most = 0.0;
      for (int c = 0; c < 3; ++c)
        most += std::max(table->rgb[3 * i + c], table->rgb[3 * (i + 1) + c]) / 3.0;
      weight[i] = most * solid[i];
      total += weight[i];
    }
    cdf.resize(n);
    cdf[0] = 0.0;
    for (int i = 0; i + 1 < n; ++i)
      cdf[i + 1] = cdf[i] + (weight[i] + 1e-4 * total * solid[i] / (4.0 * kPi));
    for (double& c : cdf) c /= cdf.back();
  }

  double table_pdf(double omc_value) const {
    const auto it = std::upper_bound(omc.begin(), omc.end(), omc_value);
    const int i = std::clamp(int(it - omc.begin()) - 1, 0, int(solid.size()) - 1);
    return solid[i] > 0.0 ? (cdf[i + 1] - cdf[i]) / solid[i] : 0.0;
  }

  // g of the HG part at this sample (phase.g or the transfer function's, phase.glsl's clamp).
  double g_at(const scene::TfSample& s) const {
    const protocol::Phase& ph = medium.setup.phase;
    return detail::sm::pen_clamp_g(
        detail::sm::pen_sample_g(int(ph.g_source), ph.g, s.g, s.opacity));
  }

  // A new direction from d and its weight p / pdf per channel.
  glm::dvec3 sample(const glm::dvec3& d, const scene::TfSample& s, Rng& rng,
                    glm::dvec3& weight) const {
    const protocol::PhaseModel model = medium.setup.phase.model;
    const double phi = 2.0 * kPi * rng.uniform();
    double omc_value = 0.0;
    const double g = model == protocol::PhaseModel::isotropic ? 0.0 : g_at(s);
    const bool use_table = table_share > 0.0 && rng.uniform() < table_share;
    if (use_table) {
      const double u = rng.uniform();
      const int i = std::clamp(int(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin()) - 1,
                               0, int(solid.size()) - 1);
      omc_value = omc[i] + (omc[i + 1] - omc[i]) * rng.uniform();
    } else {
      // HG's inverse in 1 - cos theta without cancellation (g = 0: uniform in [0, 2]):
      // s = (1 - g^2) / (1 - g + 2 g xi), 1 - cos = (1 - g)(1 - xi)(s + 1 - g) / (1 - g + 2 g xi).
      const double xi = rng.uniform(), den = 1.0 - g + 2.0 * g * xi;
      const double sv = (1.0 - g * g) / den;
      omc_value = std::clamp((1.0 - g) * (1.0 - xi) * (sv + 1.0 - g) / den, 0.0, 2.0);
    }
    const glm::dvec3 next = around(d, omc_value, phi);
    double omc_v = 0.0, opc_v = 0.0;
    detail::cosines(d, next, omc_v, opc_v);
    const double hg_pdf = detail::sm::pen_hg_normalized(omc_v, opc_v, g);
    const double pdf =
        table_share > 0.0 ? table_share * table_pdf(omc_v) + (1.0 - table_share) * hg_pdf : hg_pdf;
    const glm::dvec3 p = medium.phase_between(d, next, s);
    weight = pdf > 0.0 ? p / pdf : glm::dvec3(0.0);
    return next;
  }
};

struct Tracer {
  const scene::FrameSetup& setup;
  Medium medium;
  Majorant majorant;
  PhaseSampler phase;
  PathOptions options;
  std::vector<const scene::LightSetup*> lights;
  double ambient = 0.0;
  bool grey;

  Tracer(const scene::FrameSetup& s, const formats::Volume& v, const PathOptions& o)
      : setup(s),
        medium(s, v),
        majorant(medium, std::max(1, o.majorant_cell_voxels)),
        phase(medium),
        options(o) {
    lights.push_back(&s.light);
    for (const scene::LightSetup& l : s.more_lights) lights.push_back(&l);
    for (const scene::LightSetup* l : lights) ambient += l->ambient;
    grey = medium.extinction == glm::dvec3(1.0);
  }

  // The tentative collisions along o + t d over [t0, t1]: a Poisson process at each cell's
  // majorant m. Calls visit(t, sample, sigma per channel, m) at each, in order, until it
  // returns false; each counts against the path's budget (past it, budget < 0 and the walk
  // stops).
  template <class Visit>
  void tentative(const glm::dvec3& o, const glm::dvec3& d, double t0, double t1, Rng& rng,
                 std::int64_t& budget, PathStats& stats, Visit&& visit) const {
    majorant.walk(o, d, t0, t1, [&](double ta, double tb, double m) {
      if (!(m > 0.0)) return true;
      for (double t = ta;;) {
        t += rng.exponential() / m;
        if (t >= tb) return true;
        ++stats.collisions;
        if (--budget < 0) return false;
        const scene::TfSample s = medium.classify(o + t * d);
        const glm::dvec3 sigma = medium.extinction * medium.sigma(s.opacity);
        // The majorant bounds the densest channel (its extinction 1, the others' below).
        if (std::max({sigma.x, sigma.y, sigma.z}) > m * (1.0 + 1e-12)) ++stats.over_majorant;
        if (!visit(t, s, sigma, m)) return false;
      }
    });
  }

  // Free-flight sampling along o + t d over [t0, t1] by spectral tracking: true at a real
  // collision (t, its sample s), false past t1. w: the path's channel weights, which the
  // null and real collisions of a chromatic medium reweight (grey: unchanged).
  bool fly(const glm::dvec3& o, const glm::dvec3& d, double t0, double t1, Rng& rng, glm::dvec3& w,
           double& t, scene::TfSample& s, std::int64_t& budget, PathStats& stats) const {
    bool hit = false;
    tentative(o, d, t0, t1, rng, budget, stats,
              [&](double x, const scene::TfSample& at, const glm::dvec3& sigma, double m) {
                const auto collide = [&] { return hit = true, t = x, s = at, false; };
                if (grey) return rng.uniform() * m < sigma.x ? collide() : true;
                // The real collision's probability: the weights' mean of sigma_c / m.
                const double sum = w.x + w.y + w.z;
                const double real =
                    sum > 0.0 ? std::clamp(glm::dot(w, sigma) / (m * sum), 0.0, 1.0) : 0.0;
                if (rng.uniform() < real) {
                  w *= sigma / (m * real);
                  return collide();
                }
                w *= (1.0 - sigma / m) / (1.0 - real);
                return true;
              });
    return hit;
  }

  // The transmittance along l over [0, dist] from x, per channel, by ratio tracking (with
  // Russian roulette once it is small).
  glm::dvec3 transmittance(const glm::dvec3& x, const glm::dvec3& l, double dist, Rng& rng,
                           std::int64_t& budget, PathStats& stats) const {
    glm::dvec3 tr(1.0);
    tentative(x, l, 0.0, dist, rng, budget, stats,
              [&](double, const scene::TfSample&, const glm::dvec3& sigma, double m) {
                tr *= glm::max(1.0 - sigma / m, 0.0);
                if (std::max({tr.x, tr.y, tr.z}) < 1e-3) {
                  if (rng.uniform() < 0.5) return tr = glm::dvec3(0.0), false;
                  tr *= 2.0;
                }
                return true;
              });
    return budget < 0 ? glm::dvec3(0.0) : tr;
  }

  // One path's estimate of the pixel: premultiplied RGBA.
  glm::dvec4 path(const glm::dvec3& origin, const glm::dvec3& d0, Rng& rng,
                  PathStats& stats) const {
    const protocol::Vec4& bg = setup.image.background;
    const glm::dvec3 background(bg[0], bg[1], bg[2]);
    const glm::dvec2 span = medium.eye_span(origin, d0);
    if (!(span.y > span.x)) return {background, bg[3]};
    std::int64_t budget =
        std::int64_t(std::min<std::uint64_t>(options.max_collisions_per_path, 1ull << 62));
    glm::dvec3 w(1.0), radiance(0.0), x = origin + span.x * d0, d = d0;
    double t1 = span.y - span.x;
    for (int bounce = 0;; ++bounce) {
      double t = 0.0;
      scene::TfSample s;
      if (!fly(x, d, 0.0, t1, rng, w, t, s, budget, stats)) {
        if (budget < 0) {  // cut: the collision budget ran out
          ++stats.truncated;
          return {radiance, 1.0};
        }
        stats.longest_path = std::max(stats.longest_path, bounce);
        if (bounce > 0) return {radiance + w * options.environment, 1.0};
        // The eye ray left the medium: the background behind, and alpha from the weights (each
        // channel's an unbiased estimate of its transmittance).
        const double t_mean = (w.x + w.y + w.z) / 3.0;
        return {radiance + w * background, (1.0 - t_mean) + t_mean * bg[3]};
      }
      ++stats.scatterings;
      x += t * d;
      if (bounce == 0) radiance += w * s.color * ambient;
      for (const scene::LightSetup* light : lights) {
        if (!light->enabled()) continue;
        const LightAt at = medium.light_at(*light, x);
        if (!(at.radiance.x > 0 || at.radiance.y > 0 || at.radiance.z > 0)) continue;
        const glm::dvec3 tr =
            light->shadows
                ? transmittance(x, at.l, medium.light_exit(x, at.l, at.reach), rng, budget, stats)
                : glm::dvec3(1.0);
        radiance += w * s.color * at.radiance * tr * medium.phase_between(d, at.l, s);
      }
      if (options.max_bounces > 0 && bounce + 1 >= options.max_bounces) {
        stats.longest_path = std::max(stats.longest_path, bounce + 1);
        return {radiance, 1.0};
      }
      w *= s.color;  // the albedo: the share scattered on
      if (bounce + 1 >= options.roulette_after) {
        const double survive = std::min(1.0, std::max({w.x, w.y, w.z}));
        if (!(survive > 0.0) || rng.uniform() >= survive) {
          stats.longest_path = std::max(stats.longest_path, bounce + 1);
          return {radiance, 1.0};
        }
        w /= survive;
      }
      glm::dvec3 weight;
      d = phase.sample(d, s, rng, weight);
      w *= weight;
      // Scattered light travels through the light's region (with clip.shadows "keep" the
      // removed part still scatters, as it still shadows).
      t1 = medium.light_exit(x, d, std::numeric_limits<double>::infinity());
    }
  }

  PixelEstimate pixel(int px, int py, PathStats& stats) const {
    glm::dvec3 origin, d;
    medium.camera_ray(px, py, origin, d);
    Rng rng = pixel_rng(options.seed, px, py);
    glm::dvec4 sum(0.0), sum2(0.0);
    for (int i = 0; i < options.samples; ++i) {
      const glm::dvec4 c = path(origin, d, rng, stats);
      sum += c;
      sum2 += c * c;
      ++stats.paths;
    }
    const double n = options.samples;
    PixelEstimate e;
    e.mean = sum / n;
    e.variance = glm::max((sum2 - n * e.mean * e.mean) / (n * (n - 1.0)), 0.0);
    return e;
  }
};

void check_path_supported(const scene::FrameSetup& setup, const formats::Volume& volume,
                          const PathOptions& options) {
  detail::check_supported(setup, volume);
  if (setup.surface.on)
    throw std::invalid_argument(
        "path tracer: the gradient surface term is a BRDF on the medium, not a phase function "
        "it can sample; render without it");
  if (options.samples < 2) throw std::invalid_argument("path tracer: samples must be >= 2");
  if (options.max_bounces < 0) throw std::invalid_argument("path tracer: max_bounces < 0");
}

void merge(PathStats& into, const PathStats& from) {
  into.paths += from.paths;
  into.scatterings += from.scatterings;
  into.collisions += from.collisions;
  into.truncated += from.truncated;
  into.over_majorant += from.over_majorant;
  into.longest_path = std::max(into.longest_path, from.longest_path);
}

}  // namespace

PixelEstimate path_trace_pixel(const scene::FrameSetup& setup, const formats::Volume& volume,
                               int px, int py, const PathOptions& options, PathStats* stats) {
  check_path_supported(setup, volume, options);
  PathStats local;
  const PixelEstimate e = Tracer(setup, volume, options).pixel(px, py, local);
  if (stats) merge(*stats, local);
  return e;
}

PathFrame path_trace(const scene::FrameSetup& setup, const formats::Volume& volume,
                     const PathOptions& options) {
  check_path_supported(setup, volume, options);
  PathFrame out;
  out.frame.width = setup.image.width;
  out.frame.height = setup.image.height;
  const std::size_t n = std::size_t(out.frame.width) * out.frame.height * 4;
  out.frame.rgba.assign(n, 0.0f);
  out.variance.assign(n, 0.0f);
  const Tracer tracer(setup, volume, options);
  const int stride = std::max(1, options.pixel_stride);
  const int rows = (out.frame.height + stride - 1) / stride;
  std::vector<PathStats> stats(std::size_t(detail::worker_count(options.threads, rows)));
  detail::parallel_rows(rows, options.threads, [&](int worker, int r) {
    const int y = r * stride;
    for (int x = 0; x < out.frame.width; x += stride) {
      const PixelEstimate e = tracer.pixel(x, y, stats[std::size_t(worker)]);
      const std::size_t at = (std::size_t(y) * out.frame.width + x) * 4;
      for (int k = 0; k < 4; ++k) {
        out.frame.rgba[at + k] = float(e.mean[k]);
        out.variance[at + k] = float(e.variance[k]);
      }
    }
  });
  for (const PathStats& s : stats) merge(out.stats, s);
  return out;
}

}  // namespace penumbra::reference
