// Published optical data the spectral phase functions need: water's refractive index and the
// CIE 1931 colour-matching functions with the XYZ -> linear sRGB matrix. Sources per function;
// the numbers are those collected, with their sources, in shared/data/spectral.json.
#pragma once

#include <array>
#include <complex>

namespace penumbra::mie {

// Liquid water's state for its refractive index.
struct WaterState {
  double temperature_c = 5.0;  // MiePlot's default for water (philiplaven.com/p20.html)
  double density_kg_m3 = 0.0;  // 0: from temperature (Kell 1975)
  friend bool operator==(const WaterState&, const WaterState&) = default;
};

// Density of air-free water at 1 atm, kg/m^3, Kell 1975 (J. Chem. Eng. Data 20, 97), 0-100 C.
double water_density_kg_m3(double temperature_c);

// Real part: IAPWS R9-97 (Release on the refractive index of ordinary water substance, 1997),
// valid 200-1100 nm, -12..500 C. Imaginary part: Hale & Querry 1973 (Appl. Opt. 12, 555),
// 25 C, log-linear between its 25 nm samples 350-800 nm (held constant outside).
std::complex<double> water_refractive_index(double wavelength_nm, const WaterState& state = {});

// CIE 1931 2-degree colour-matching functions (xbar, ybar, zbar), 5 nm table 380-780 nm
// (CIE 15:2004), linear between samples, 0 outside.
std::array<double, 3> cie1931_xyz(double wavelength_nm);

// XYZ -> linear sRGB (IEC 61966-2-1 primaries and D65 white, full precision matrix).
std::array<double, 3> xyz_to_linear_srgb(const std::array<double, 3>& xyz);

}  // namespace penumbra::mie
