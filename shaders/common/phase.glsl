// Phase functions shared verbatim by the shaders (GLSL, REAL = float) and the CPU code
// (C++, REAL = float or double, see shared_math.h). DESIGN.md section 1, RTVG 6.2.
//
// Angles are passed as one_minus_cos = 1 - cos(theta) and one_plus_cos = 1 + cos(theta),
// computed by the caller from vectors (0.5 * |d - l|^2 and 0.5 * |d + l|^2) so that the
// forward and backward peaks keep their digits in float32 as |g| -> 1.

const REAL PEN_PI = REAL(3.14159265358979323846);
const REAL PEN_INV_4PI = REAL(0.07957747154594766788);
// |g| is clamped here: HG degenerates to a delta at |g| = 1 (0/0 at the peak). Documented limit.
const REAL PEN_G_MAX = REAL(0.9999);

REAL pen_clamp_g(REAL g) { return clamp(g, -PEN_G_MAX, PEN_G_MAX); }

// (1 + g^2 - 2 g cos) written as m^2 + 2 |g| (1 - sign(g) cos), m = 1 - |g|: no cancellation.
REAL pen_hg_denominator(REAL one_minus_cos, REAL one_plus_cos, REAL g) {
  REAL m = REAL(1) - abs(g);
  REAL away = g >= REAL(0) ? one_minus_cos : one_plus_cos;
  return m * m + REAL(2) * abs(g) * away;
}

// RTVG eq. 6.1: normalized Henyey-Greenstein, units 1/sr, integrates to 1 over the sphere.
REAL pen_hg_normalized(REAL one_minus_cos, REAL one_plus_cos, REAL g) {
  g = pen_clamp_g(g);
  REAL m = REAL(1) - abs(g);
  REAL den = pen_hg_denominator(one_minus_cos, one_plus_cos, g);
  // 1 - g^2 = m (2 - m), exact for |g| near 1.
  return PEN_INV_4PI * m * (REAL(2) - m) / (den * sqrt(den));
}

// RTVG eq. 6.2: G / G(0, g) for g >= 0, G / G(180 deg, g) for g < 0. Maximum exactly 1.
REAL pen_hg_renormalized(REAL one_minus_cos, REAL one_plus_cos, REAL g) {
  g = pen_clamp_g(g);
  REAL m = REAL(1) - abs(g);
  REAL ratio = (m * m) / pen_hg_denominator(one_minus_cos, one_plus_cos, g);
  return ratio * sqrt(ratio);
}

// The factor that turns the renormalized value into the normalized one: G(peak, g).
REAL pen_hg_peak(REAL g) {
  g = pen_clamp_g(g);
  REAL m = REAL(1) - abs(g);
  return PEN_INV_4PI * (REAL(2) - m) / (m * m);
}

// Phase normalization selector values (match protocol::Normalization).
const int PEN_NORM_RENORMALIZED = 0;
const int PEN_NORM_NORMALIZED = 1;

REAL pen_hg(REAL one_minus_cos, REAL one_plus_cos, REAL g, int normalization) {
  return normalization == PEN_NORM_NORMALIZED
             ? pen_hg_normalized(one_minus_cos, one_plus_cos, g)
             : pen_hg_renormalized(one_minus_cos, one_plus_cos, g);
}

REAL pen_isotropic(int normalization) {
  return normalization == PEN_NORM_NORMALIZED ? PEN_INV_4PI : REAL(1);
}

// Coordinates of the 2D (theta, g) lookup table, both in [0, 1]. The table holds the
// renormalized value; pen_hg_peak turns it into the normalized one.
// theta: theta = pi (1 - cos(pi u)) / 2, so rows crowd towards both peaks (0 and 180 deg)
//   where HG is narrowest; theta itself is taken from the stable half-angle form.
// g: the peak's width scales with m = 1 - |g|, and its value at a fixed angle changes by
//   ~3 dg / m, so columns must be spaced ~ m apart near |g| = 1: uniform in
//   sign(g) log(1 + K |g| / m) (K = 8 keeps them near-uniform around g = 0).
const REAL PEN_TABLE_G_K = REAL(8);
REAL pen_phase_table_u(REAL one_minus_cos, REAL one_plus_cos) {
  REAL theta = REAL(2) * atan(sqrt(one_minus_cos), sqrt(one_plus_cos));
  return acos(clamp(REAL(1) - REAL(2) * theta / PEN_PI, REAL(-1), REAL(1))) / PEN_PI;
}
REAL pen_phase_table_g_span() {
  return log(REAL(1) + PEN_TABLE_G_K * PEN_G_MAX / (REAL(1) - PEN_G_MAX));
}
REAL pen_phase_table_v(REAL g) {
  g = pen_clamp_g(g);
  REAL s = log(REAL(1) + PEN_TABLE_G_K * abs(g) / (REAL(1) - abs(g))) / pen_phase_table_g_span();
  return REAL(0.5) + REAL(0.5) * (g >= REAL(0) ? s : -s);
}
// Inverses, used to fill the table.
REAL pen_phase_table_cos(REAL u) { return cos(PEN_PI * REAL(0.5) * (REAL(1) - cos(PEN_PI * u))); }
REAL pen_phase_table_g(REAL v) {
  REAL y = exp(abs(REAL(2) * v - REAL(1)) * pen_phase_table_g_span()) - REAL(1);
  REAL a = y / (PEN_TABLE_G_K + y);
  return v >= REAL(0.5) ? a : -a;
}
