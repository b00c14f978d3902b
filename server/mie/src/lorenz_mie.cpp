// Lorenz-Mie coefficients and amplitudes. Formulation (Wiscombe 1980; Bohren & Huffman 1983,
// sec. 4.8 and appendix A):
//   a_n = [(D_n(mx)/m + n/x) psi_n - psi_{n-1}] / [(D_n(mx)/m + n/x) xi_n - xi_{n-1}]
//   b_n = [(m D_n(mx) + n/x) psi_n - psi_{n-1}] / [(m D_n(mx) + n/x) xi_n - xi_{n-1}]
// with psi_n(x) = x j_n(x), chi_n(x) = -x y_n(x), xi_n = psi_n - i chi_n (B&H eq. 4.88-4.89).
//
// Stability:
// * D_n(mx) = psi_n'(mx)/psi_n(mx) by DOWNWARD recurrence D_{n-1} = n/z - 1/(D_n + n/z), which
//   is stable for every m x (Wiscombe 1980 sec. III); its starting value D_N is not guessed
//   (zero at some N + 15, B&H) but computed exactly from Lentz's continued fraction
//   (Lentz 1976, Appl. Opt. 15, 668) for J_{N-1/2}(z)/J_{N+1/2}(z), so strongly absorbing
//   spheres (|m x| >> N) get a correct start.
// * psi_n(x) from the same ratio A_n(x) = psi_{n-1}/psi_n recurred downward (Miller's
//   direction: psi_n is the decaying solution for n > x), anchored at psi_0 = sin x or
//   psi_1 = sin x / x - cos x, whichever is larger. Upward recurrence of psi from sin x, cos x
//   (B&H) loses all digits for x << 1 (psi_2(1e-3) ~ 7e-11 out of terms ~1e-3).
// * chi_n(x) by upward recurrence, stable because chi is the growing solution.
// Small x needs no separate series: nothing above cancels for x -> 0 except through m - 1.
#include "penumbra/mie/lorenz_mie.h"

#include <cmath>
#include <string>

namespace penumbra::mie {
namespace {

// J_{n-1/2}(z) / J_{n+1/2}(z) = (2n+1)/z - 1/((2n+3)/z - 1/((2n+5)/z - ...)), evaluated with
// the modified Lentz algorithm (Numerical Recipes 3rd ed. sec. 5.2; Lentz 1976). Converges
// for every z; it needs about max(|z| - n, 0) + 50 terms, <= ~1e7 in the documented range.
template <class T>
T bessel_ratio(int n, T z) {
  constexpr double kTiny = 1e-300;
  constexpr double kEps = 1e-16;
  const T inv_z = T(1.0) / z;
  T f = double(2 * n + 1) * inv_z;
  if (std::abs(f) == 0.0) f = kTiny;
  T c = f;
  T d = 0.0;
  for (long k = 1; k < 20'000'000; ++k) {
    const T bk = double(2 * n + 1 + 2 * k) * inv_z;
    d = bk - d;  // a_k = -1
    if (std::abs(d) == 0.0) d = kTiny;
    c = bk - T(1.0) / c;
    if (std::abs(c) == 0.0) c = kTiny;
    d = T(1.0) / d;
    const T delta = c * d;
    f *= delta;
    if (std::abs(delta - T(1.0)) < kEps) break;
  }
  return f;
}

// ratio[j] = A_j(z) = J_{j-1/2}(z)/J_{j+1/2}(z) for j = 1..n (ratio[0] unused).
template <class T>
std::vector<T> bessel_ratios(int n, T z) {
  std::vector<T> ratio(n + 1);
  ratio[n] = bessel_ratio(n, z);
  for (int j = n; j > 1; --j) ratio[j - 1] = double(2 * j - 1) / z - T(1.0) / ratio[j];
  return ratio;
}

}  // namespace

int terms_needed(double x) { return std::max(1, static_cast<int>(x + 4.05 * std::cbrt(x) + 2.0)); }

Result<MieSolution> solve_sphere(double x, Complex m) {
  if (!std::isfinite(x) || x < 1e-6 || x > 2e5)
    return Error{"invalid_value",
                 "size parameter x = " + std::to_string(x) + " is outside [1e-6, 2e5]", "x"};
  if (!std::isfinite(m.real()) || !std::isfinite(m.imag()) || m.real() <= 0.0 || m.imag() < 0.0)
    return Error{"invalid_value",
                 "refractive index must be n + ik with n > 0 and k >= 0 (k absorbs)", "m"};
  if (m.imag() == 0.0 && m.real() == 1.0)
    return Error{"invalid_value", "m = 1 is matched to the medium and does not scatter", "m"};
  if (std::abs(m) * x > 1e7)
    return Error{"invalid_value", "|m| x is above 1e7, beyond the solver's tested range", "m"};

  const int terms = terms_needed(x);
  const Complex mx = m * x;
  const std::vector<Complex> a_mx = bessel_ratios(terms, mx);
  const std::vector<double> a_x = bessel_ratios(terms, x);

  // psi_n(x), n = 0..terms, from the anchor downward-ratio products (see the file comment).
  std::vector<double> psi(terms + 1);
  psi[0] = std::sin(x);
  const double psi1 = std::sin(x) / x - std::cos(x);
  if (std::abs(psi1) > std::abs(psi[0]) && terms >= 1) {
    psi[1] = psi1;
  } else {
    psi[1] = psi[0] / a_x[1];
  }
  for (int n = 2; n <= terms; ++n) psi[n] = psi[n - 1] / a_x[n];

  MieSolution s;
  s.x_ = x;
  s.m_ = m;
  s.a_.resize(terms);
  s.b_.resize(terms);
  double chi_prev = -std::sin(x);  // chi_{-1}
  double chi = std::cos(x);        // chi_0
  for (int n = 1; n <= terms; ++n) {
    const double chi_next = double(2 * n - 1) / x * chi - chi_prev;
    const Complex xi(psi[n], -chi_next);
    const Complex xi_prev(psi[n - 1], -chi);
    chi_prev = chi;
    chi = chi_next;
    const Complex d = a_mx[n] - double(n) / mx;  // D_n(mx) = A_n - n/z
    const Complex da = d / m + double(n) / x;
    const Complex db = m * d + double(n) / x;
    s.a_[n - 1] = (da * psi[n] - psi[n - 1]) / (da * xi - xi_prev);
    s.b_[n - 1] = (db * psi[n] - psi[n - 1]) / (db * xi - xi_prev);
  }

  // Efficiencies (B&H eqs. 4.61, 4.62), asymmetry (B&H p. 120), backscatter (B&H eq. 4.82
  // with S1(180) = -S2(180) = 1/2 sum (2n+1)(-1)^(n+1)(a_n - b_n)).
  double ext = 0.0, sca = 0.0, gq = 0.0;
  Complex back = 0.0;
  for (int n = 1; n <= terms; ++n) {
    const Complex an = s.a_[n - 1], bn = s.b_[n - 1];
    ext += (2 * n + 1) * (an.real() + bn.real());
    sca += (2 * n + 1) * (std::norm(an) + std::norm(bn));
    back += double((2 * n + 1) * (n % 2 ? -1 : 1)) * (an - bn);
    gq += (2.0 * n + 1.0) / (double(n) * (n + 1)) * (an * std::conj(bn)).real();
    if (n < terms) {
      const Complex an1 = s.a_[n], bn1 = s.b_[n];
      gq += double(n) * (n + 2) / (n + 1) * (an * std::conj(an1) + bn * std::conj(bn1)).real();
    }
  }
  Efficiencies& e = s.efficiencies_;
  e.qsca = 2.0 / (x * x) * sca;
  // For k = 0 extinction is scattering exactly; the series for Re(a_n) ~ |a_n|^2 << |a_n|
  // would otherwise lose digits as x -> 0.
  e.qext = m.imag() == 0.0 ? e.qsca : 2.0 / (x * x) * ext;
  e.qabs = m.imag() == 0.0 ? 0.0 : e.qext - e.qsca;
  e.qback = std::norm(back) / (x * x);
  e.g = e.qsca > 0.0 ? 4.0 / (x * x) * gq / e.qsca : 0.0;
  return s;
}

void MieSolution::amplitudes_pair(double mu, Amplitudes& at_mu, Amplitudes& at_minus_mu) const {
  // Angular functions (B&H eq. 4.47): pi_1 = 1, pi_0 = 0,
  // pi_{n+1} = ((2n+1) mu pi_n - (n+1) pi_{n-1}) / n, tau_n = n mu pi_n - (n+1) pi_{n-1}.
  // Odd and even orders are summed apart so that -mu follows from the parities.
  Complex a_pi[2], b_tau[2], a_tau[2], b_pi[2];
  double pi_prev = 0.0, pi = 1.0;
  const int terms = this->terms();
  for (int n = 1; n <= terms; ++n) {
    const double tau = n * mu * pi - (n + 1) * pi_prev;
    const double f = (2.0 * n + 1.0) / (double(n) * (n + 1));
    const Complex fa = f * a_[n - 1], fb = f * b_[n - 1];
    const int odd = n & 1;
    a_pi[odd] += fa * pi;
    b_tau[odd] += fb * tau;
    a_tau[odd] += fa * tau;
    b_pi[odd] += fb * pi;
    const double pi_next = ((2.0 * n + 1.0) * mu * pi - (n + 1.0) * pi_prev) / n;
    pi_prev = pi;
    pi = pi_next;
  }
  at_mu.s1 = a_pi[0] + a_pi[1] + b_tau[0] + b_tau[1];
  at_mu.s2 = a_tau[0] + a_tau[1] + b_pi[0] + b_pi[1];
  at_minus_mu.s1 = (a_pi[1] - b_tau[1]) - (a_pi[0] - b_tau[0]);
  at_minus_mu.s2 = (a_tau[0] - b_pi[0]) - (a_tau[1] - b_pi[1]);
}

Amplitudes MieSolution::amplitudes(double mu) const {
  Amplitudes at_mu, at_minus_mu;
  amplitudes_pair(mu, at_mu, at_minus_mu);
  return at_mu;
}

double MieSolution::phase_normalized(double mu) const {
  return intensity(amplitudes(mu)) / (M_PI * x_ * x_ * efficiencies_.qsca);
}

}  // namespace penumbra::mie
