// Point and spot lights (issue 16; DESIGN.md section 1, `position`), shared by the eye pass, the
// light grid and the CPU reference. A light at P reaches a point x from the direction
// l = (P - x) / r, r = |P - x|, with radiance E * falloff(r) * spot(-l . axis) * T_light(x):
//  - falloff: 1 / (r^2 + r_min^2) (inverse square, softened), or 1. The softening r_min (half
//    the volume's smallest voxel, LightSetup::min_distance) makes a light inside the medium a
//    small blob of that radius rather than a point: an eye ray through the light's own position
//    stays finite. Along a straight piece its mean has a closed form (pen_point_falloff_mean),
//    which both renderers take: near the light 1/r^2 changes far faster than a piece's
//    exponentials, which no midpoint sample would follow.
//  - spot: 1 inside the cone's inner part, 0 outside its rim, smoothstep between, in the cosine
//    of the angle between the spot's axis and -l (the way the light travels to x). A point
//    light has cos_outer = cos_inner = -2, so every x is inside.

const int PEN_POINT_INVERSE_SQUARE = 1;

REAL pen_point_falloff(REAL r2, REAL r_min2, int falloff) {
  return falloff == PEN_POINT_INVERSE_SQUARE ? REAL(1) / (r2 + r_min2) : REAL(1);
}

// The falloff's mean over the piece o + t d, t in [ta, tb] (d unit), w = P - o: with
// tc = dot(w, d) and B^2 = |w - tc d|^2 + r_min^2, the integral of 1 / ((t - tc)^2 + B^2) is
// (atan((tb - tc) / B) - atan((ta - tc) / B)) / B. A piece shorter than B / 16 takes its middle's
// value instead (relative error at most (1/16)^2 / 12, 3e-4), where the difference of the two
// arctangents would lose its digits.
// Also (y) where the falloff's weight lies along the piece, its centroid
// tc + (1/2) ln(((tb - tc)^2 + B^2) / ((ta - tc)^2 + B^2)) / (the integral): the point at which
// both renderers take the light's direction (and so the phase function) for the piece, so
// that a piece passing the light, whose light comes mostly from its part next to it, is not
// lit from its middle's direction. (The middle, for a short piece or no falloff.)
REAL2 pen_point_falloff_piece(REAL3 w, REAL3 d, REAL ta, REAL tb, REAL r_min2, int falloff) {
  REAL middle = REAL(0.5) * (ta + tb);
  if (falloff != PEN_POINT_INVERSE_SQUARE) return REAL2(REAL(1), middle);
  REAL tc = dot(w, d);
  REAL3 across = w - tc * d;
  REAL b = sqrt(dot(across, across) + r_min2);
  REAL len = tb - ta;
  if (len * REAL(16) < b) {
    REAL m = middle - tc;
    return REAL2(REAL(1) / (m * m + b * b), middle);
  }
  REAL ya = (ta - tc) / b, yb = (tb - tc) / b;
  REAL integral = (atan(yb) - atan(ya)) / b;
  REAL at = tc + REAL(0.5) * log((REAL(1) + yb * yb) / (REAL(1) + ya * ya)) / integral;
  return REAL2(integral / len, clamp(at, ta, tb));
}
REAL pen_point_falloff_mean(REAL3 w, REAL3 d, REAL ta, REAL tb, REAL r_min2, int falloff) {
  return pen_point_falloff_piece(w, d, ta, tb, r_min2, falloff).x;
}

REAL pen_spot_factor(REAL cos_axis, REAL cos_outer, REAL cos_inner) {
  if (cos_inner <= cos_outer) return cos_axis >= cos_outer ? REAL(1) : REAL(0);  // a hard rim
  REAL t = clamp((cos_axis - cos_outer) / (cos_inner - cos_outer), REAL(0), REAL(1));
  return t * t * (REAL(3) - REAL(2) * t);
}
