// Lorenz-Mie scattering by a homogeneous sphere (Bohren & Huffman 1983, ch. 4; Wiscombe 1980,
// "Improved Mie scattering algorithms", Appl. Opt. 19, 1505).
//
// Conventions (Bohren & Huffman): time dependence exp(-i w t), relative refractive index
// m = n + i k with k >= 0 absorbing, size parameter x = 2 pi r n_medium / lambda. The
// amplitudes S1, S2 are Bohren & Huffman's; Wiscombe's MIEV0 (exp(+i w t), m = n - i k) prints
// their complex conjugates. Intensities, efficiencies and g are the same in both.
//
// Range: x in [1e-6, 2e5], |m x| <= 1e7, 0 <= k, n > 0. Measured against the references in
// tests/unit/test_mie.cpp: efficiencies and g to ~1e-9 relative for x in [1e-3, 1e4];
// qback and deep minima of nearly matched spheres (m - 1 ~ 1e-4), which cancel to ~1e-8 of
// their terms, to ~1e-7.
#pragma once

#include <complex>
#include <span>
#include <vector>

#include "penumbra/protocol/result.h"

namespace penumbra::mie {

using Complex = std::complex<double>;

struct Efficiencies {
  double qext = 0.0;   // extinction efficiency, C_ext / (pi r^2)
  double qsca = 0.0;   // scattering efficiency
  double qabs = 0.0;   // qext - qsca
  double qback = 0.0;  // backscattering efficiency, 4 |S1(180 deg)|^2 / x^2 (radar convention)
  double g = 0.0;      // asymmetry parameter <cos theta>
};

struct Amplitudes {
  Complex s1;  // perpendicular polarisation (B&H eq. 4.74)
  Complex s2;  // parallel polarisation
};

// The solved sphere: its Mie coefficients a_n, b_n (n = 1..terms) and what follows from them.
class MieSolution {
 public:
  double x() const { return x_; }
  Complex m() const { return m_; }
  int terms() const { return static_cast<int>(a_.size()); }
  const std::vector<Complex>& a() const { return a_; }
  const std::vector<Complex>& b() const { return b_; }
  const Efficiencies& efficiencies() const { return efficiencies_; }

  // S1, S2 at mu = cos(theta), theta the scattering angle (0 = forward).
  Amplitudes amplitudes(double mu) const;
  // The same at mu and -mu with one recurrence (pi_n(-mu) = (-1)^(n+1) pi_n(mu),
  // tau_n(-mu) = (-1)^n tau_n(mu)): half the cost for grids symmetric about 90 degrees.
  void amplitudes_pair(double mu, Amplitudes& at_mu, Amplitudes& at_minus_mu) const;

  // Unpolarised phase function normalised over the sphere, 1/sr:
  // p = (|S1|^2 + |S2|^2) / (2 pi x^2 qsca); integrates to 1 over 4 pi sr.
  double phase_normalized(double mu) const;
  // Differential scattering cross-section per unit k^-2 : (|S1|^2 + |S2|^2) / 2 (B&H eq. 3.12
  // with k^2 dC/dOmega); multiply by (lambda / 2 pi)^2 for um^2/sr.
  static double intensity(const Amplitudes& s) { return 0.5 * (std::norm(s.s1) + std::norm(s.s2)); }

 private:
  friend Result<MieSolution> solve_sphere(double x, Complex m);
  double x_ = 0.0;
  Complex m_;
  std::vector<Complex> a_, b_;
  Efficiencies efficiencies_;
};

// Wiscombe 1980 eq. 4: terms summed, N_stop = x + 4.05 x^(1/3) + 2 (at least 1).
int terms_needed(double x);

// Solves the sphere. Errors (invalid_value) for x or m outside the documented range.
Result<MieSolution> solve_sphere(double x, Complex m);

}  // namespace penumbra::mie
