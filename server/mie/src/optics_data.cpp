// Tables and formulas of optics_data.h. Every number is from the source named beside it (as
// collected in shared/data/spectral.json); nothing here is fitted.
#include "penumbra/mie/optics_data.h"

#include <algorithm>
#include <cmath>

namespace penumbra::mie {
namespace {

// CIE 1931 2-degree observer, 380..780 nm every 5 nm (CIE 15:2004 "Selected colorimetric
// tables"), 81 rows each.
constexpr double kCmfFirstNm = 380.0;
constexpr double kCmfStepNm = 5.0;
constexpr int kCmfCount = 81;
constexpr double kXbar[kCmfCount] = {
    0.001368, 0.002236, 0.004243, 0.00765,  0.01431,  0.02319,  0.04351,  0.07763, 0.13438,
    0.21477,  0.2839,   0.3285,   0.34828,  0.34806,  0.3362,   0.3187,   0.2908,  0.2511,
    0.19536,  0.1421,   0.09564,  0.05795,  0.03201,  0.0147,   0.0049,   0.0024,  0.0093,
    0.0291,   0.06327,  0.1096,   0.1655,   0.22575,  0.2904,   0.3597,   0.43345, 0.51205,
    0.5945,   0.6784,   0.7621,   0.8425,   0.9163,   0.9786,   1.0263,   1.0567,  1.0622,
    1.0456,   1.0026,   0.9384,   0.85445,  0.7514,   0.6424,   0.5419,   0.4479,  0.3608,
    0.2835,   0.2187,   0.1649,   0.1212,   0.0874,   0.0636,   0.04677,  0.0329,  0.0227,
    0.01584,  0.011359, 0.008111, 0.00579,  0.004109, 0.002899, 0.002049, 0.00144, 0.001,
    0.00069,  0.000476, 0.000332, 0.000235, 0.000166, 0.000117, 8.3e-05,  5.9e-05, 4.2e-05};
constexpr double kYbar[kCmfCount] = {
    3.9e-05,  6.4e-05,  0.00012,  0.000217, 0.000396, 0.00064,  0.00121, 0.00218, 0.004,
    0.0073,   0.0116,   0.01684,  0.023,    0.0298,   0.038,    0.048,   0.06,    0.0739,
    0.09098,  0.1126,   0.13902,  0.1693,   0.20802,  0.2586,   0.323,   0.4073,  0.503,
    0.6082,   0.71,     0.7932,   0.862,    0.91485,  0.954,    0.9803,  0.99495, 1.0,
    0.995,    0.9786,   0.952,    0.9154,   0.87,     0.8163,   0.757,   0.6949,  0.631,
    0.5668,   0.503,    0.4412,   0.381,    0.321,    0.265,    0.217,   0.175,   0.1382,
    0.107,    0.0816,   0.061,    0.04458,  0.032,    0.0232,   0.017,   0.01192, 0.00821,
    0.005723, 0.004102, 0.002929, 0.002091, 0.001484, 0.001047, 0.00074, 0.00052, 0.000361,
    0.000249, 0.000172, 0.00012,  8.5e-05,  6e-05,    4.2e-05,  3e-05,   2.1e-05, 1.5e-05};
constexpr double kZbar[kCmfCount] = {
    0.00645, 0.01055, 0.02005, 0.03621, 0.06785, 0.1102, 0.2074,  0.3713,  0.6456,  1.03905, 1.3856,
    1.62296, 1.74706, 1.7826,  1.77211, 1.7441,  1.6692, 1.5281,  1.28764, 1.0419,  0.81295, 0.6162,
    0.46518, 0.3533,  0.272,   0.2123,  0.1582,  0.1117, 0.07825, 0.05725, 0.04216, 0.02984, 0.0203,
    0.0134,  0.00875, 0.00575, 0.0039,  0.00275, 0.0021, 0.0018,  0.00165, 0.0014,  0.0011,  0.001,
    0.0008,  0.0006,  0.00034, 0.00024, 0.00019, 0.0001, 5e-05,   3e-05,   2e-05,   1e-05,   0.0,
    0.0,     0.0,     0.0,     0.0,     0.0,     0.0,    0.0,     0.0,     0.0,     0.0,     0.0,
    0.0,     0.0,     0.0,     0.0,     0.0,     0.0,    0.0,     0.0,     0.0,     0.0,     0.0,
    0.0,     0.0,     0.0,     0.0};

// XYZ -> linear sRGB derived from the sRGB primaries and D65 (IEC 61966-2-1); the standard's
// 4-digit rounding of it would leave white off (1,1,1) by ~1e-4.
constexpr double kXyzToSrgb[3][3] = {{3.2409699, -1.5373832, -0.4986108},
                                     {-0.9692436, 1.8759675, 0.0415551},
                                     {0.0556301, -0.2039770, 1.0569715}};

// Hale & Querry 1973, liquid water at 25 C: wavelength um, imaginary index k.
constexpr int kHaleQuerryCount = 19;
constexpr double kHaleQuerry[kHaleQuerryCount][2] = {
    {0.350, 6.5e-9},   {0.375, 3.5e-9},  {0.400, 1.86e-9}, {0.425, 1.3e-9},  {0.450, 1.02e-9},
    {0.475, 9.35e-10}, {0.500, 1.0e-9},  {0.525, 1.32e-9}, {0.550, 1.96e-9}, {0.575, 3.6e-9},
    {0.600, 1.09e-8},  {0.625, 1.39e-8}, {0.650, 1.64e-8}, {0.675, 2.23e-8}, {0.700, 3.35e-8},
    {0.725, 9.15e-8},  {0.750, 1.56e-7}, {0.775, 1.48e-7}, {0.800, 1.25e-7}};

}  // namespace

double water_density_kg_m3(double t) {
  const double numerator =
      999.83952 +
      t * (16.945176 +
           t * (-7.9870401e-3 + t * (-46.170461e-6 + t * (105.56302e-9 - t * 280.54253e-12))));
  return numerator / (1.0 + 16.879850e-3 * t);
}

std::complex<double> water_refractive_index(double wavelength_nm, const WaterState& state) {
  // IAPWS R9-97: (n^2 - 1)/(n^2 + 2) = d (a0 + a1 d + a2 t + a3 L^2 t + a4 / L^2
  //   + a5 / (L^2 - Luv^2) + a6 / (L^2 - Lir^2) + a7 d^2), d = rho / 1000 kg/m^3,
  //   t = T / 273.15 K, L = lambda / 0.589 um.
  constexpr double a0 = 0.244257733, a1 = 0.00974634476, a2 = -0.00373234996, a3 = 0.000268678472,
                   a4 = 0.0015892057, a5 = 0.00245934259, a6 = 0.90070492, a7 = -0.0166626219,
                   luv = 0.229202, lir = 5.432937;
  const double rho =
      state.density_kg_m3 > 0.0 ? state.density_kg_m3 : water_density_kg_m3(state.temperature_c);
  const double d = rho / 1000.0;
  const double t = (state.temperature_c + 273.15) / 273.15;
  const double l2 = std::pow(wavelength_nm / 589.0, 2);
  const double a = d * (a0 + a1 * d + a2 * t + a3 * l2 * t + a4 / l2 + a5 / (l2 - luv * luv) +
                        a6 / (l2 - lir * lir) + a7 * d * d);
  const double n = std::sqrt((1.0 + 2.0 * a) / (1.0 - a));

  const double um = wavelength_nm / 1000.0;
  double k = 0.0;
  if (um <= kHaleQuerry[0][0]) {
    k = kHaleQuerry[0][1];
  } else if (um >= kHaleQuerry[kHaleQuerryCount - 1][0]) {
    k = kHaleQuerry[kHaleQuerryCount - 1][1];
  } else {
    int i = 0;
    while (kHaleQuerry[i + 1][0] < um) ++i;
    const double f = (um - kHaleQuerry[i][0]) / (kHaleQuerry[i + 1][0] - kHaleQuerry[i][0]);
    k = std::exp((1.0 - f) * std::log(kHaleQuerry[i][1]) + f * std::log(kHaleQuerry[i + 1][1]));
  }
  return {n, k};
}

std::array<double, 3> cie1931_xyz(double wavelength_nm) {
  const double s = (wavelength_nm - kCmfFirstNm) / kCmfStepNm;
  if (!(s >= 0.0) || s > kCmfCount - 1) return {0.0, 0.0, 0.0};
  const int i = std::min(static_cast<int>(s), kCmfCount - 2);
  const double f = s - i;
  auto lerp = [&](const double* table) { return (1.0 - f) * table[i] + f * table[i + 1]; };
  return {lerp(kXbar), lerp(kYbar), lerp(kZbar)};
}

std::array<double, 3> xyz_to_linear_srgb(const std::array<double, 3>& xyz) {
  std::array<double, 3> rgb{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) rgb[r] += kXyzToSrgb[r][c] * xyz[c];
  return rgb;
}

}  // namespace penumbra::mie
