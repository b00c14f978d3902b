// Optical-model helpers shared by the shaders and the CPU reference (DESIGN.md section 1).

// Opacity of a step of length d for a transfer-function opacity a defined over
// opacity_unit_distance u: 1 - (1 - a)^(d / u). a = 1 is opaque for any d > 0 (infinite
// extinction) and returns exactly 1, never NaN: log2(0) is not evaluated.
REAL pen_step_opacity(REAL a, REAL d_over_u) {
  if (a >= REAL(1)) return REAL(1);
  if (a <= REAL(0)) return REAL(0);
  return REAL(1) - exp2(log2(REAL(1) - a) * d_over_u);
}

// Transmittance of the same step: (1 - a)^(d / u).
REAL pen_step_transmittance(REAL a, REAL d_over_u) {
  return REAL(1) - pen_step_opacity(a, d_over_u);
}

// The same through the optical depth per opacity_unit_distance in bits, od = -log2(1 - a), which
// the GPU tables hold so a sample costs one exp2 (a = 1 is stored as the largest float: any
// step is then opaque, exp2(-inf) = 0).
REAL pen_od_transmittance(REAL od, REAL d_over_u) { return exp2(-od * d_over_u); }
// 1 - exp2(-od * d_over_u) without cancellation: for small optical depths float32 would keep
// only a few digits of the difference (od * d / u = 1e-6 leaves ~6%), so use the series there.
REAL pen_od_opacity(REAL od, REAL d_over_u) {
  REAL x = od * d_over_u * REAL(0.69314718055994531);  // natural-log optical depth
  if (x < REAL(1e-3)) return x * (REAL(1) - x * (REAL(0.5) - x / REAL(6)));
  return REAL(1) - exp2(-od * d_over_u);
}
REAL pen_optical_depth_bits(REAL a) {
  return a >= REAL(1) ? REAL(3.0e38) : -log2(REAL(1) - max(a, REAL(0)));
}

// g source selector values (match protocol::GSource).
const int PEN_G_CONSTANT = 0;
const int PEN_G_TRANSFER_FUNCTION = 1;
const int PEN_G_ONE_MINUS_ALPHA = 2;

// The anisotropy of one sample. one_minus_alpha uses the transfer function's opacity a(s)
// (per opacity_unit_distance, independent of the slice spacing): thin wisps scatter forward,
// dense cores more isotropically (RTVG Fig. 6.6).
REAL pen_sample_g(int g_source, REAL g_constant, REAL g_tf, REAL a) {
  if (g_source == PEN_G_TRANSFER_FUNCTION) return g_tf;
  if (g_source == PEN_G_ONE_MINUS_ALPHA) return REAL(1) - a;
  return g_constant;
}

// sRGB transfer curve (IEC 61966-2-1) of a linear value in [0, 1].
REAL pen_srgb_encode(REAL linear) {
  return linear <= REAL(0.0031308) ? REAL(12.92) * linear
                                   : REAL(1.055) * pow(linear, REAL(1) / REAL(2.4)) - REAL(0.055);
}
