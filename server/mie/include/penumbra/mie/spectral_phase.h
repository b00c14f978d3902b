// Spectral Mie phase functions for droplet clouds: a size distribution of water (or fixed-
// index) spheres, many wavelengths, integrated against the CIE 1931 colour-matching functions
// under an equal-energy illuminant and turned into one phase function per linear-sRGB
// channel, sampled on the 1D table coordinate u of shaders/common/phase_table.glsl.
#pragma once

#include <array>
#include <complex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/mie/optics_data.h"
#include "penumbra/protocol/result.h"

namespace penumbra::mie {

enum class DistributionKind { monodisperse, lognormal, gamma };

// Droplet radii (um). Lognormal and gamma are sampled at `nodes` quantiles of their
// cross-section-weighted distribution (pi r^2 n(r)), shifted per wavelength so that the
// wavelengths' samples interleave in size parameter (see spectral_phase.cpp).
struct SizeDistribution {
  DistributionKind kind = DistributionKind::monodisperse;
  // monodisperse: the radius; lognormal: the median radius r_g; gamma: the effective radius
  // r_eff = <r^3>/<r^2> (Hansen & Travis 1974, Space Sci. Rev. 16, 527, eq. 2.53).
  double radius_um = 5.0;
  double sigma_ln = 0.1;  // lognormal: standard deviation of ln r, (0, 1.5]
  double v_eff = 0.1;     // gamma: effective variance (H&T eq. 2.54), (0, 0.5)
  int nodes = 48;         // radius samples per wavelength for lognormal and gamma, [1, 256]

  friend bool operator==(const SizeDistribution&, const SizeDistribution&) = default;
};

struct MieParams {
  SizeDistribution distribution;
  double wavelength_min_nm = 380.0;
  double wavelength_max_nm = 780.0;
  int wavelengths = 200;  // uniform samples including both ends (1: a single wavelength)
  // Sphere index relative to the medium; unset = water from water_refractive_index().
  std::optional<std::complex<double>> fixed_index;
  WaterState water;
  int table_size = 1024;  // entries over u in [0, 1]
  int threads = 0;        // 0: std::thread::hardware_concurrency()

  friend bool operator==(const MieParams&, const MieParams&) = default;
};

// Named parameter sets (DESIGN: phase.model = "mie"):
//   glory   - water drops r = 5 um monodisperse, 200 wavelengths: coloured rings near 180 deg
//             (RTVG fig. 6.8; Laven 2005: inner red ring ~176 deg for r = 5 um).
//   fog     - gamma distribution r_eff = 10 um, v_eff = 0.2, 48 radii x 40 wavelengths:
//             corona and glory wash out, nearly grey apart from the forward peak.
//   rainbow - water drops r = 0.5 mm monodisperse, 40 wavelengths: primary bow near 138 deg,
//             red outside (smaller scattering angle), secondary near 129 deg.
Result<MieParams> preset_params(std::string_view name);
std::vector<std::string> preset_names();

// Checks ranges and the compute budget (sum over wavelengths and sizes of terms * angles),
// so that a request cannot tie a daemon up for minutes.
Status validate(const MieParams& params);

// One phase function per linear-sRGB channel on the table grid u_i = i / (size - 1).
struct RgbPhaseTable {
  std::vector<double> u;
  std::vector<double> theta_rad;
  // Normalized, 1/sr: each channel, linearly interpolated in u, integrates to 1 over 4 pi.
  std::array<std::vector<double>, 3> normalized;
  std::array<double, 3> peak{};  // max of each channel: renormalized = normalized / peak
  std::array<double, 3> g{};     // <cos theta> of each channel
  // Fraction of (angle, channel) samples below zero after XYZ -> sRGB (spectral colours
  // outside the sRGB gamut), clamped to 0 before normalising.
  double clamped_fraction = 0.0;
  // Cross-section weighted means over the spectrum (equal-energy, 380-780 nm ybar-weighted).
  double mean_qsca = 0.0;
  double mean_qext = 0.0;
  // The extinction efficiency per linear-sRGB channel: sum of C_ext over sum of the droplets'
  // area, both over the spectrum with the channel's own colour-matching weights (the table's),
  // so that <Q_ext>_c / mean_qext is channel c's extinction relative to the luminance's
  // (phase.mie.extinction "spectral").
  std::array<double, 3> channel_qext{};
  int wavelengths = 0;
  int size_nodes = 0;
  int max_terms = 0;
  double compute_ms = 0.0;
};

Result<RgbPhaseTable> compute_rgb_table(const MieParams& params);

// The cache key: every parameter that changes the table, printed exactly (%.17g).
std::string cache_key(const MieParams& params);

// Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_n; Numerical Recipes 4.6).
void gauss_legendre(int n, std::vector<double>& nodes, std::vector<double>& weights);

}  // namespace penumbra::mie
