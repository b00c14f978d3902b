#include "penumbra/mie/table_grid.h"

#include <algorithm>
#include <cmath>

#include "shared_math.h"

namespace penumbra::mie {
namespace {

namespace f64 = penumbra::shared::f64;

// Sum over cells of int (v linear in u) * sin(theta(u)) theta'(u) * weight(theta) du.
template <class Weight>
double integrate(std::span<const double> values, Weight weight) {
  // Gauss-Legendre 4 points on [0, 1] (Abramowitz & Stegun 25.4.30, mapped).
  constexpr double kNode[4] = {0.0694318442029737, 0.3300094782075719, 0.6699905217924281,
                               0.9305681557970263};
  constexpr double kWeight[4] = {0.1739274225687269, 0.3260725774312731, 0.3260725774312731,
                                 0.1739274225687269};
  const int n = static_cast<int>(values.size());
  const double h = 1.0 / (n - 1);
  double sum = 0.0;
  for (int i = 0; i + 1 < n; ++i) {
    double cell = 0.0;
    for (int q = 0; q < 4; ++q) {
      const double u = (i + kNode[q]) * h;
      const double v = (1.0 - kNode[q]) * values[i] + kNode[q] * values[i + 1];
      const double theta = f64::pen_phase1d_theta(u);
      cell += kWeight[q] * v * std::sin(theta) * f64::pen_phase1d_dtheta_du(u) * weight(theta);
    }
    sum += cell * h;
  }
  return 2.0 * M_PI * sum;
}

}  // namespace

std::vector<double> table_u(int size) {
  std::vector<double> u(size);
  for (int i = 0; i < size; ++i) u[i] = double(i) / (size - 1);
  return u;
}

std::vector<double> table_theta(int size) {
  std::vector<double> theta(size);
  for (int i = 0; i < size; ++i) {
    // The upper half mirrors the lower one so that theta[size-1-i] = pi - theta[i] exactly.
    const int j = 2 * i < size ? i : size - 1 - i;
    const double theta_j = f64::pen_phase1d_theta(double(j) / (size - 1));
    theta[i] = j == i ? theta_j : M_PI - theta_j;
  }
  return theta;
}

double table_lookup(std::span<const double> values, double u) {
  const int n = static_cast<int>(values.size());
  const double s = std::clamp(u, 0.0, 1.0) * (n - 1);
  const int i = std::min(static_cast<int>(s), n - 2);
  const double f = s - i;
  return (1.0 - f) * values[i] + f * values[i + 1];
}

double table_sphere_integral(std::span<const double> values) {
  return integrate(values, [](double) { return 1.0; });
}

double table_mean_cos(std::span<const double> values) {
  return integrate(values, [](double theta) { return std::cos(theta); });
}

}  // namespace penumbra::mie
