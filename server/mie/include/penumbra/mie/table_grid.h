// The 1D phase-table grid of shaders/common/phase_table.glsl seen from the CPU: values
// v_i at u_i = i / (size - 1), linear in u between them (what a linearly filtered texture
// returns), and integrals of that interpolant over the sphere.
#pragma once

#include <span>
#include <vector>

namespace penumbra::mie {

// u_i and theta(u_i) (radians) for a table of `size` entries; theta is symmetric,
// theta[size-1-i] = pi - theta[i] exactly.
std::vector<double> table_u(int size);
std::vector<double> table_theta(int size);

// The interpolant at u in [0, 1].
double table_lookup(std::span<const double> values, double u);

// 2 pi int v(theta(u)) sin(theta) dtheta over [0, pi], with v linear in u: the sphere integral
// of what the GPU samples. Four-point Gauss-Legendre per cell, exact to ~1e-12 relative
// because the Jacobian sin(theta) theta'(u) is smooth on each cell.
double table_sphere_integral(std::span<const double> values);
// 2 pi int v cos(theta) sin(theta) dtheta: g of a normalized table.
double table_mean_cos(std::span<const double> values);

}  // namespace penumbra::mie
