// The in-slab integral shared by the slicer's passes and the CPU reference (DESIGN.md section 1,
// "Radiance"; issue 15). Written in the common subset of GLSL and C++ (shared_math.h).
//
// Derivation. Take one piece of an eye ray, of length len, on which the extinction sigma
// (nepers per world unit) is constant, and let tau in [0, len] be the distance from the piece's
// start. The eye's transmittance from the piece's start is exp(-sigma tau). The light reaching
// x(tau) has crossed an in-medium path of length L(tau) since its last known value T0, so
// T_light(x(tau)) = T0 exp(-sigma L(tau)). The piece's shadowed in-scattering is then
//
//     S = integral_0^len sigma exp(-sigma (tau + L(tau))) dtau.
//
// Where L is affine in tau, the exponent P(tau) = sigma (tau + L(tau)) is affine, from Pa to Pb,
// and the integral is exact:
//
//     S = sigma len (exp(-Pa) - exp(-Pb)) / (Pb - Pa) = sigma len exp(-min(Pa, Pb)) phi(|Pb - Pa|),
//     phi(x) = (1 - exp(-x)) / x.
//
// As sigma grows without bound only the piece's start contributes: with L(0) = 0 on a face the
// light enters (T0 = 1 there) and L growing at mu / mu0 per unit of eye path (mu, mu0: the
// cosines of the eye and light rays to the face normal), S -> 1 / (1 + mu / mu0) =
// mu0 / (mu0 + mu), the Lommel-Seeliger law. So a = 1 is the limit of a -> 1, with no jump, and a dense medium needs no
// more slices than a thin one: the slab's optical depth enters in closed form, not by sampling.
//
// Inside a slice slab the light is known at the slab's front plane b (in light order) from the
// light buffer: the light ray from x meets b after a path f (the slab fraction of x times the
// light-ray length between planes). But where the light ray leaves the clip box before it meets
// b (an exit distance e < f), nothing attenuated it before the box face (the box is convex and
// empty outside), so T0 = 1 and L = e. Where it meets b inside the box, the light there has
// crossed the in-box path e - f beyond b; the light buffer holds the mean extinction sigma_bar
// along the light ray up to b (its optical depth over its in-box path), so T0 = exp(-sigma_bar
// (e - f)): exact in structure at every box face, however oblique, where a transmittance
// interpolated between texels inside and outside the box would blur a lit face's skin. The
// light's optical depth at x is then
//     sigma e                              where e < f (lit through a box face),
//     sigma_bar (e - f) + sigma f          where e >= f (lit through the plane b),
// affine along the piece in each part (f and e are affine while the light leaves through one
// face): two parts, split where f = e, each exact. That is what makes hard lit faces exact at
// any slice spacing and light-buffer size, grazing light included.

// phi(x) = (1 - exp(-x)) / x for x >= 0, without cancellation near 0 (phi(0) = 1).
REAL pen_phi(REAL x) {
  if (x < REAL(1e-2)) return REAL(1) - x * (REAL(0.5) - x * (REAL(1) / REAL(6) - x / REAL(24)));
  return (REAL(1) - exp(-x)) / x;
}

// S of one affine part: sigma_len = sigma * (its length), p_a / p_b the exponents at its ends.
// Where the exponent changes little along the part (|p_b - p_a| < 0.05: thin media), the same
// value is exp(-(p_a + p_b) / 2) sinh(d / 2) / (d / 2) with d = |p_b - p_a|, whose series
// 1 + d^2 / 24 + d^4 / 1920 is exact to 5e-14 there (double too): one exponential, not two.
REAL pen_affine_scatter(REAL sigma_len, REAL p_a, REAL p_b) {
  REAL d = abs(p_b - p_a);
  if (d < REAL(0.05))
    return sigma_len * exp(REAL(-0.5) * (p_a + p_b)) *
           (REAL(1) + d * d * (REAL(1) / REAL(24) + d * d / REAL(1920)));
  return sigma_len * exp(-min(p_a, p_b)) * pen_phi(d);
}

// Extinction in nepers per world unit from the tables' optical depth in bits per
// opacity_unit_distance, capped so that sigma * len stays finite for a = 1 (stored as the
// largest float): 1e6 bits per unit distance leaves a transmittance of 2^-1e6 = 0 across any
// slab, the opaque limit, while the Lommel-Seeliger ratio above keeps float32's precision.
const REAL PEN_SIGMA_OD_CAP = REAL(1.0e6);
REAL pen_sigma(REAL od_bits, REAL inv_unit) {
  return min(od_bits, PEN_SIGMA_OD_CAP) * REAL(0.69314718055994531) * inv_unit;
}

// Where along an eye piece its two parts meet, as a fraction c of the piece: the light reaches
// [0, c] through a box face when e_a < f_a, else through the slab's front plane, and [c, 1] the
// other way (c = 1: one way throughout). f_a, f_b: the light-ray path from the front plane to
// the piece's ends; e_a, e_b: the light ray's exit distance from the clip box there (>= 0).
REAL pen_slab_split(REAL f_a, REAL f_b, REAL e_a, REAL e_b) {
  REAL d_a = e_a - f_a, d_b = e_b - f_b;  // < 0: lit through the face
  if ((d_a < REAL(0)) == (d_b < REAL(0))) return REAL(1);
  return clamp(d_a / (d_a - d_b), REAL(0), REAL(1));
}

// The fraction of the piece where the light buffer is read for sigma_bar: the middle of the
// part lit through the plane; negative when no part is.
REAL pen_slab_lookup(REAL f_a, REAL f_b, REAL e_a, REAL e_b) {
  REAL c = pen_slab_split(f_a, f_b, e_a, e_b);
  bool face_a = e_a < f_a;
  if (c >= REAL(1)) return face_a ? REAL(-1) : REAL(0.5);
  return face_a ? REAL(0.5) * (REAL(1) + c) : REAL(0.5) * c;
}

// The shadowed in-scattering S of one eye piece of length len inside one slab (the
// derivation above): sigma its extinction, sigma_bar the light buffer's mean extinction, c from
// pen_slab_split. S is then multiplied by the light's radiance and phase function.
REAL pen_slab_scatter(REAL sigma, REAL sigma_bar, REAL len, REAL f_a, REAL f_b, REAL e_a, REAL e_b,
                      REAL c) {
  // The light's optical depth at a point with paths f and e, on either side.
  bool face_a = e_a < f_a;
  bool face_b = c >= REAL(1) ? face_a : !face_a;
  REAL depth_a = face_a ? sigma * e_a : sigma_bar * (e_a - f_a) + sigma * f_a;
  REAL depth_b = face_b ? sigma * e_b : sigma_bar * (e_b - f_b) + sigma * f_b;
  if (c >= REAL(1)) return pen_affine_scatter(sigma * len, depth_a, sigma * len + depth_b);
  REAL f_c = f_a + c * (f_b - f_a);  // = e there: both sides give sigma f_c
  REAL depth_c = sigma * f_c;
  return pen_affine_scatter(sigma * c * len, depth_a, sigma * c * len + depth_c) +
         pen_affine_scatter(sigma * (REAL(1) - c) * len, sigma * c * len + depth_c,
                            sigma * len + depth_b);
}

// p moved onto the face of the box [-half, half] it lies on (up to rounding): the coordinate
// closest to its face is set to it exactly, so exit distances from an entry point are exactly 0
// on the faces the light enters, however far away the camera is.
REAL3 pen_snap_to_box(REAL3 p, REAL3 half_extent) {
  REAL3 gap = abs(p) - half_extent;
  REAL3 q = p;
  if (gap.x >= gap.y && gap.x >= gap.z)
    q.x = p.x < REAL(0) ? -half_extent.x : half_extent.x;
  else if (gap.y >= gap.z)
    q.y = p.y < REAL(0) ? -half_extent.y : half_extent.y;
  else
    q.z = p.z < REAL(0) ? -half_extent.z : half_extent.z;
  return q;
}

// Distances from x (relative to the box centre, inside the box or on it) along the unit light
// direction l to the three face planes l points at, one per axis (3e38 for an axis l is
// parallel to: a point on a face parallel to l is inside, the light runs along the face).
REAL3 pen_light_exits(REAL3 x, REAL3 l, REAL3 half_extent) {
  REAL3 e = REAL3(REAL(3.0e38));
  if (l.x > REAL(0)) e.x = (half_extent.x - x.x) / l.x;
  if (l.x < REAL(0)) e.x = (-half_extent.x - x.x) / l.x;
  if (l.y > REAL(0)) e.y = (half_extent.y - x.y) / l.y;
  if (l.y < REAL(0)) e.y = (-half_extent.y - x.y) / l.y;
  if (l.z > REAL(0)) e.z = (half_extent.z - x.z) / l.z;
  if (l.z < REAL(0)) e.z = (-half_extent.z - x.z) / l.z;
  return max(e, REAL3(REAL(0)));
}

int pen_argmin3(REAL3 v) { return v.x <= v.y ? (v.x <= v.z ? 0 : 2) : (v.y <= v.z ? 1 : 2); }

// Distance from x along l to where the light ray leaves the box.
REAL pen_light_exit(REAL3 x, REAL3 l, REAL3 half_extent) {
  REAL3 e = pen_light_exits(x, l, half_extent);
  return min(min(e.x, e.y), e.z);
}

// S of a whole eye piece inside one slab, whose light may leave the box through different
// faces at its two ends (near an edge of the box): the piece is cut where the light's exit face
// changes, so that e is affine on each part, and each part is pen_slab_scatter's. e_a3 and e_b3
// are pen_light_exits at the piece's ends.
REAL pen_piece_scatter(REAL sigma, REAL sigma_bar, REAL len, REAL f_a, REAL f_b, REAL3 e_a3,
                       REAL3 e_b3) {
  int i_a = pen_argmin3(e_a3), i_b = pen_argmin3(e_b3);
  REAL e_a = e_a3[i_a], e_b = e_b3[i_b];
  if (i_a == i_b)
    return pen_slab_scatter(sigma, sigma_bar, len, f_a, f_b, e_a, e_b,
                            pen_slab_split(f_a, f_b, e_a, e_b));
  REAL d_a = e_a3[i_a] - e_a3[i_b], d_b = e_b3[i_a] - e_b3[i_b];  // <= 0 at a, > 0 at b
  REAL cut = clamp(d_a / (d_a - d_b), REAL(0), REAL(1));
  REAL e_cut = e_a3[i_a] + cut * (e_b3[i_a] - e_a3[i_a]);
  REAL f_cut = f_a + cut * (f_b - f_a);
  REAL first = pen_slab_scatter(sigma, sigma_bar, cut * len, f_a, f_cut, e_a, e_cut,
                                pen_slab_split(f_a, f_cut, e_a, e_cut));
  REAL second = pen_slab_scatter(sigma, sigma_bar, (REAL(1) - cut) * len, f_cut, f_b, e_cut, e_b,
                                 pen_slab_split(f_cut, f_b, e_cut, e_b));
  return first + exp(-sigma * cut * len) * second;
}

// The light buffer's mean extinction (nepers per world unit) is stored at most this large:
// float16's range, and still opaque (e^-60000) over a thousandth of a world unit.
const REAL PEN_SIGMA_BAR_MAX = REAL(6.0e4);
