// 1D tabulated phase functions (Mie, imported tables): the table's coordinate u in [0, 1] and
// the blend with Henyey-Greenstein. Shared verbatim by the shaders (GLSL, REAL = float) and
// the C++ code that fills and checks the table (REAL = float or double, see shared_math.h).
// Needs phase.glsl (PEN_PI) included first.
//
// Warp: theta(u) = pi sin^2(pi u / 2), so d theta / du = (pi^2 / 2) sin(pi u) and samples
// crowd quadratically toward both 0 (the diffraction peak, ~3.8 / x rad wide: 5e-4 rad for
// 0.5 mm drops) and 180 degrees (the glory); with N = 1024 entries the first sample off
// each end is at 7.4e-6 rad and the middle spacing is 0.28 degrees. The inverse is taken
// from the half-angle form, u = (2/pi) atan(sqrt(theta), sqrt(pi - theta)), with theta and
// pi - theta each from their own stable argument, so it keeps float32 digits at both ends.

// u of the direction pair given as one_minus_cos = 1 - cos(theta), one_plus_cos = 1 + cos(theta)
// (computed from vectors by the caller, as for pen_hg).
REAL pen_phase1d_u(REAL one_minus_cos, REAL one_plus_cos) {
  REAL theta = REAL(2) * atan(sqrt(one_minus_cos), sqrt(one_plus_cos));
  REAL theta_back = REAL(2) * atan(sqrt(one_plus_cos), sqrt(one_minus_cos));
  return (REAL(2) / PEN_PI) * atan(sqrt(theta), sqrt(theta_back));
}

// Scattering angle (radians) of table coordinate u, and its complement pi - theta (exact
// near 180 degrees, where theta itself has lost the digits).
REAL pen_phase1d_theta(REAL u) {
  REAL s = sin(REAL(0.5) * PEN_PI * u);
  return PEN_PI * s * s;
}
REAL pen_phase1d_theta_back(REAL u) {
  REAL c = cos(REAL(0.5) * PEN_PI * u);
  return PEN_PI * c * c;
}

// d theta / d u: the Jacobian for integrals over the table, int f dtheta = int f theta' du.
REAL pen_phase1d_dtheta_du(REAL u) { return REAL(0.5) * PEN_PI * PEN_PI * sin(PEN_PI * u); }

// Texture coordinate of u in a linearly filtered 1D texture of `size` texels whose texel i
// holds the value at u_i = i / (size - 1): texel centres at (i + 0.5) / size.
REAL pen_phase1d_texcoord(REAL u, int size) {
  return (u * REAL(size - 1) + REAL(0.5)) / REAL(size);
}

// w * table + (1 - w) * HG, both already in the same normalization (DESIGN.md section 1):
// a normalized blend still integrates to 1; a renormalized one has its maximum <= 1.
REAL pen_phase_blend(REAL table_value, REAL hg_value, REAL table_weight) {
  return table_weight * table_value + (REAL(1) - table_weight) * hg_value;
}
