// Spectral integration of Mie phase functions into linear-sRGB channel phase functions.
//
// For each wavelength lambda the size-averaged differential scattering cross-section is
//   beta(lambda, theta) = sum_i w_i (|S1|^2 + |S2|^2) / (2 k^2),  k = 2 pi / lambda  (um^2/sr)
// (B&H eq. 3.12 per sphere; w_i the number weights of the radius quadrature). The channel
// phase functions are
//   P_c(theta) = int E(lambda) rbar_c(lambda) beta(lambda, theta) dlambda,
// rbar_c = M_XYZ->sRGB [xbar, ybar, zbar] and E = 1 (equal-energy illuminant), by the
// trapezoidal rule over the wavelength samples; negatives (out-of-gamut colours) are clamped
// to 0 and each channel is normalised over the sphere. Weighting by beta rather than by the
// normalized phase function keeps each wavelength's share of the light proportional to its
// scattering cross-section, as in a real droplet cloud.
#include "penumbra/mie/spectral_phase.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "penumbra/mie/lorenz_mie.h"
#include "penumbra/mie/table_grid.h"

namespace penumbra::mie {
namespace {

struct SizeNode {
  double radius_um;
  double weight;  // number weight: weight * pi r^2 summed over the nodes is 1
};

// The cross-section-weighted radius distribution A(r) ~ pi r^2 n(r) as a fine table of its
// cumulative distribution, for quantile sampling.
struct RadiusSampler {
  std::vector<double> radius, cdf;

  double quantile(double p) const {
    const auto it = std::lower_bound(cdf.begin(), cdf.end(), p);
    if (it == cdf.begin()) return radius.front();
    if (it == cdf.end()) return radius.back();
    const std::size_t i = it - cdf.begin();
    const double f = (p - cdf[i - 1]) / std::max(cdf[i] - cdf[i - 1], 1e-300);
    return radius[i - 1] + f * (radius[i] - radius[i - 1]);
  }
};

RadiusSampler make_sampler(const SizeDistribution& d) {
  constexpr int kGrid = 8192;
  RadiusSampler s;
  s.radius.resize(kGrid);
  std::vector<double> density(kGrid);
  if (d.kind == DistributionKind::lognormal) {
    // ln r of the number density is N(ln r_g, sigma^2); times r^2 it is N(ln r_g + 2 sigma^2,
    // sigma^2). +-5 sigma holds all but 6e-7 of it.
    const double c = std::log(d.radius_um) + 2.0 * d.sigma_ln * d.sigma_ln;
    for (int i = 0; i < kGrid; ++i) {
      const double z = -5.0 + 10.0 * i / (kGrid - 1);
      s.radius[i] = std::exp(c + d.sigma_ln * z);
      density[i] = std::exp(-0.5 * z * z) / s.radius[i];  // per unit r
    }
  } else {
    // Hansen & Travis gamma, n(r) ~ r^((1-3b)/b) exp(-r/(a b)): r^2 n(r) is a gamma
    // distribution of shape 1/b, scale a b (mean a, standard deviation a sqrt(b)).
    const double a = d.radius_um, b = d.v_eff, sd = std::sqrt(b);
    const double lo = a * std::max(1e-3, 1.0 - 5.0 * sd), hi = a * (1.0 + 7.0 * sd);
    for (int i = 0; i < kGrid; ++i) {
      s.radius[i] = lo + (hi - lo) * i / (kGrid - 1);
      density[i] =
          std::exp((1.0 / b - 1.0) * std::log(s.radius[i] / a) - (s.radius[i] - a) / (a * b));
    }
  }
  s.cdf.assign(kGrid, 0.0);
  for (int i = 1; i < kGrid; ++i)
    s.cdf[i] = s.cdf[i - 1] + 0.5 * (density[i] + density[i - 1]) * (s.radius[i] - s.radius[i - 1]);
  for (double& c : s.cdf) c /= s.cdf.back();
  return s;
}

// Radii for one wavelength: the quantiles (k + shift) / K of A(r), each carrying 1/K of the
// cross-section. The shift changes with the wavelength (golden-ratio sequence), so the
// wavelengths' radius sets interleave and together sample the size parameter x = 2 pi r /
// lambda ~K * wavelengths-per-channel times more densely than one set: the phase function
// oscillates in x with a period ~1-3, and a fixed Gauss-Legendre set aliases that into
// colour noise.
std::vector<SizeNode> size_nodes(const SizeDistribution& d, const RadiusSampler& sampler,
                                 double shift) {
  if (d.kind == DistributionKind::monodisperse)
    return {{d.radius_um, 1.0 / (M_PI * d.radius_um * d.radius_um)}};
  std::vector<SizeNode> nodes;
  for (int k = 0; k < d.nodes; ++k) {
    const double r = sampler.quantile((k + shift) / d.nodes);
    nodes.push_back({r, 1.0 / (d.nodes * M_PI * r * r)});
  }
  return nodes;
}

double wavelength_shift(int j) { return std::fmod(0.5 + 0.6180339887498949 * j, 1.0); }

std::vector<double> wavelength_samples(const MieParams& p) {
  if (p.wavelengths == 1) return {0.5 * (p.wavelength_min_nm + p.wavelength_max_nm)};
  std::vector<double> l(p.wavelengths);
  for (int j = 0; j < p.wavelengths; ++j)
    l[j] =
        p.wavelength_min_nm + (p.wavelength_max_nm - p.wavelength_min_nm) * j / (p.wavelengths - 1);
  return l;
}

std::complex<double> sphere_index(const MieParams& p, double lambda_nm) {
  return p.fixed_index ? *p.fixed_index : water_refractive_index(lambda_nm, p.water);
}

// Per wavelength: beta on the table grid and the cross-sections for the means.
struct Spectral {
  std::vector<double> beta;
  double c_sca = 0.0, c_ext = 0.0, area = 0.0;
  int max_terms = 0;
};

Spectral compute_wavelength(const MieParams& p, const std::vector<SizeNode>& nodes,
                            const std::vector<double>& mu, double lambda_nm) {
  const int size = p.table_size;
  Spectral out;
  out.beta.assign(size, 0.0);
  const double k = 2.0 * M_PI / (lambda_nm * 1e-3);  // 1/um
  const std::complex<double> m = sphere_index(p, lambda_nm);
  for (const SizeNode& node : nodes) {
    auto solution = solve_sphere(k * node.radius_um, m);
    if (!solution) continue;  // validate() has ruled this out
    const double scale = node.weight / (k * k);
    for (int i = 0; 2 * i < size; ++i) {
      Amplitudes at, mirror;
      solution->amplitudes_pair(mu[i], at, mirror);
      out.beta[i] += scale * MieSolution::intensity(at);
      if (size - 1 - i != i) out.beta[size - 1 - i] += scale * MieSolution::intensity(mirror);
    }
    const double area = M_PI * node.radius_um * node.radius_um;
    out.c_sca += node.weight * area * solution->efficiencies().qsca;
    out.c_ext += node.weight * area * solution->efficiencies().qext;
    out.area += node.weight * area;
    out.max_terms = std::max(out.max_terms, solution->terms());
  }
  return out;
}

// Pair-terms summed by the angle loops: the unit of the compute budget (~3-5 ns each here).
double cost_estimate(const MieParams& p) {
  const SizeDistribution& d = p.distribution;
  const RadiusSampler sampler =
      d.kind == DistributionKind::monodisperse ? RadiusSampler{} : make_sampler(d);
  const auto nodes = size_nodes(d, sampler, 0.5);
  double cost = 0.0;
  for (double lambda : wavelength_samples(p))
    for (const auto& n : nodes)
      cost += terms_needed(2.0 * M_PI * n.radius_um / (lambda * 1e-3)) * 0.5 * p.table_size;
  return cost;
}

constexpr double kMaxCost = 1.5e9;  // ~5 s on one core

}  // namespace

void gauss_legendre(int n, std::vector<double>& nodes, std::vector<double>& weights) {
  nodes.assign(n, 0.0);
  weights.assign(n, 0.0);
  for (int i = 0; i < (n + 1) / 2; ++i) {
    double z = std::cos(M_PI * (i + 0.75) / (n + 0.5)), pp = 1.0;
    for (int it = 0; it < 100; ++it) {
      double p1 = 1.0, p2 = 0.0;
      for (int j = 0; j < n; ++j) {
        const double p3 = p2;
        p2 = p1;
        p1 = ((2.0 * j + 1.0) * z * p2 - j * p3) / (j + 1);
      }
      pp = n * (z * p1 - p2) / (z * z - 1.0);
      const double dz = p1 / pp;
      z -= dz;
      if (std::abs(dz) < 1e-16) break;
    }
    nodes[i] = -z;
    nodes[n - 1 - i] = z;
    weights[i] = weights[n - 1 - i] = 2.0 / ((1.0 - z * z) * pp * pp);
  }
}

std::vector<std::string> preset_names() { return {"glory", "fog", "rainbow"}; }

Result<MieParams> preset_params(std::string_view name) {
  MieParams p;
  if (name == "glory") {
    p.distribution = {DistributionKind::monodisperse, 5.0};
    p.wavelengths = 200;
  } else if (name == "fog") {
    p.distribution.kind = DistributionKind::gamma;
    p.distribution.radius_um = 10.0;
    p.distribution.v_eff = 0.2;
    p.distribution.nodes = 48;
    p.wavelengths = 40;
  } else if (name == "rainbow") {
    p.distribution = {DistributionKind::monodisperse, 500.0};
    p.wavelengths = 40;
  } else {
    return Error{"invalid_value",
                 "unknown Mie preset '" + std::string(name) + "'; presets are glory, fog, rainbow",
                 "preset"};
  }
  return p;
}

Status validate(const MieParams& p) {
  auto bad = [](std::string message, std::string field) {
    return Error{"invalid_value", std::move(message), std::move(field)};
  };
  const SizeDistribution& d = p.distribution;
  if (!(d.radius_um > 0.0 && d.radius_um <= 5000.0))
    return bad("radius must be in (0, 5000] um", "distribution.radius_um");
  if (d.kind == DistributionKind::lognormal && !(d.sigma_ln > 0.0 && d.sigma_ln <= 1.5))
    return bad("lognormal sigma (of ln r) must be in (0, 1.5]", "distribution.sigma_ln");
  if (d.kind == DistributionKind::gamma && !(d.v_eff > 0.0 && d.v_eff < 0.5))
    return bad("gamma effective variance must be in (0, 0.5)", "distribution.v_eff");
  if (d.kind != DistributionKind::monodisperse && (d.nodes < 1 || d.nodes > 256))
    return bad("size quadrature nodes must be in [1, 256]", "distribution.nodes");
  if (p.wavelengths < 1 || p.wavelengths > 2000)
    return bad("wavelength count must be in [1, 2000]", "wavelengths");
  // IAPWS R9-97 holds from 200 to 1100 nm; a fixed index has no such limit.
  const double lo = p.fixed_index ? 1.0 : 200.0, hi = p.fixed_index ? 1e6 : 1100.0;
  if (!(p.wavelength_min_nm >= lo && p.wavelength_max_nm <= hi &&
        p.wavelength_min_nm <= p.wavelength_max_nm))
    return bad("wavelengths must satisfy " + std::to_string(int(lo)) +
                   " <= min <= max <= " + std::to_string(int(hi)) + " nm",
               "wavelength_min_nm");
  if (p.fixed_index &&
      !(p.fixed_index->real() > 0.0 && p.fixed_index->imag() >= 0.0 &&
        std::isfinite(p.fixed_index->real()) && std::isfinite(p.fixed_index->imag())))
    return bad("refractive index must be n + ik with n > 0, k >= 0", "index");
  if (p.table_size < 16 || p.table_size > 16384)
    return bad("table size must be in [16, 16384]", "table_size");
  if (p.threads < 0 || p.threads > 256) return bad("threads must be in [0, 256]", "threads");
  const double cost = cost_estimate(p);
  if (cost > kMaxCost) {
    char text[200];
    std::snprintf(text, sizeof text,
                  "this table needs %.3g Mie term evaluations, above the budget of %.3g; use "
                  "fewer wavelengths, size nodes or table entries, or smaller drops",
                  cost, kMaxCost);
    return Error{"too_expensive", text, "wavelengths"};
  }
  return Ok{};
}

std::string cache_key(const MieParams& p) {
  const SizeDistribution& d = p.distribution;
  char text[512];
  std::snprintf(text, sizeof text,
                "mie-v1 dist=%d r=%.17g s=%.17g v=%.17g nodes=%d lmin=%.17g lmax=%.17g nl=%d "
                "index=%s:%.17g:%.17g water=%.17g:%.17g size=%d",
                static_cast<int>(d.kind), d.radius_um,
                d.kind == DistributionKind::lognormal ? d.sigma_ln : 0.0,
                d.kind == DistributionKind::gamma ? d.v_eff : 0.0,
                d.kind == DistributionKind::monodisperse ? 1 : d.nodes, p.wavelength_min_nm,
                p.wavelength_max_nm, p.wavelengths, p.fixed_index ? "fixed" : "water",
                p.fixed_index ? p.fixed_index->real() : 0.0,
                p.fixed_index ? p.fixed_index->imag() : 0.0,
                p.fixed_index ? 0.0 : p.water.temperature_c,
                p.fixed_index ? 0.0 : p.water.density_kg_m3, p.table_size);
  return text;
}

Result<RgbPhaseTable> compute_rgb_table(const MieParams& p) {
  if (auto ok = validate(p); !ok) return ok.error();
  const auto start = std::chrono::steady_clock::now();
  const int size = p.table_size;
  RgbPhaseTable table;
  table.u = table_u(size);
  table.theta_rad = table_theta(size);
  std::vector<double> mu(size);
  for (int i = 0; i < size; ++i) mu[i] = std::cos(table.theta_rad[i]);

  const SizeDistribution& d = p.distribution;
  const RadiusSampler sampler =
      d.kind == DistributionKind::monodisperse ? RadiusSampler{} : make_sampler(d);
  const auto lambdas = wavelength_samples(p);
  const int count = static_cast<int>(lambdas.size());
  std::vector<Spectral> spectra(count);
  int threads = p.threads > 0 ? p.threads : int(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::min(threads, count);
  // Wavelengths are independent; thread t takes j = t, t + T, ... (the large-x, short-lambda
  // end and the cheap end interleave, which balances the load). The spectra are summed in
  // wavelength order afterwards, so the result does not depend on the thread count.
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      for (int j = t; j < count; j += threads)
        spectra[j] =
            compute_wavelength(p, size_nodes(d, sampler, wavelength_shift(j)), mu, lambdas[j]);
    });
  for (auto& thread : pool) thread.join();

  std::array<std::vector<double>, 3> channel;
  for (auto& c : channel) c.assign(size, 0.0);
  double y_weight = 0.0, sca = 0.0, ext = 0.0;
  std::array<double, 3> channel_ext{}, channel_area{};
  for (int j = 0; j < count; ++j) {
    double dl = 1.0;
    std::array<double, 3> rgb{1.0, 1.0, 1.0};
    double y = 1.0;
    if (count > 1) {
      dl = (lambdas[1] - lambdas[0]) * (j == 0 || j == count - 1 ? 0.5 : 1.0);
      const auto xyz = cie1931_xyz(lambdas[j]);
      rgb = xyz_to_linear_srgb(xyz);
      y = xyz[1];
    }
    for (int c = 0; c < 3; ++c)
      for (int i = 0; i < size; ++i) channel[c][i] += rgb[c] * dl * spectra[j].beta[i];
    y_weight += y * dl * spectra[j].area;
    sca += y * dl * spectra[j].c_sca;
    ext += y * dl * spectra[j].c_ext;
    for (int c = 0; c < 3; ++c) {
      channel_ext[c] += rgb[c] * dl * spectra[j].c_ext;
      channel_area[c] += rgb[c] * dl * spectra[j].area;
    }
    table.max_terms = std::max(table.max_terms, spectra[j].max_terms);
  }
  int clamped = 0;
  for (int c = 0; c < 3; ++c) {
    for (double& v : channel[c])
      if (v < 0.0) {
        v = 0.0;
        ++clamped;
      }
    const double total = table_sphere_integral(channel[c]);
    if (!(total > 0.0))
      return Error{"invalid_value",
                   "the spectrum gives no light in one sRGB channel; widen the wavelength range",
                   "wavelengths"};
    for (double& v : channel[c]) v /= total;
    table.peak[c] = *std::max_element(channel[c].begin(), channel[c].end());
    table.g[c] = table_mean_cos(channel[c]);
  }
  table.normalized = std::move(channel);
  table.clamped_fraction = double(clamped) / (3.0 * size);
  table.mean_qsca = y_weight > 0.0 ? sca / y_weight : 0.0;
  table.mean_qext = y_weight > 0.0 ? ext / y_weight : 0.0;
  for (int c = 0; c < 3; ++c)
    table.channel_qext[c] = channel_area[c] > 0.0 ? channel_ext[c] / channel_area[c] : 0.0;
  table.wavelengths = count;
  table.size_nodes = d.kind == DistributionKind::monodisperse ? 1 : d.nodes;
  table.compute_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return table;
}

}  // namespace penumbra::mie
