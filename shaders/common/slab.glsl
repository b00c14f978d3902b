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
// affine along a piece while the light leaves through one face and reaches x one way: the eye
// pass ends its pieces at these light events too (where f = e, and where the exit face
// changes), so that each piece is one affine part, exact. That is what makes hard lit faces
// exact at any slice spacing and light-buffer size, grazing light included.

// S of one affine part: sigma_len = sigma * (its length), p_a / p_b the exponents at its ends:
// sigma_len exp(-min(p_a, p_b)) phi(d), phi(d) = (1 - exp(-d)) / d, d = |p_b - p_a|. Both ways
// of phi are computed and one selected, with no branch (SIMD CPUs such as lavapipe run both
// sides of a branch anyway): below d = 0.01 its series to d^4, exact to 1.4e-13 there (double
// too), above it the quotient, whose rounding is at most ulp(1) / d (1.2e-5 in float32).
REAL pen_affine_scatter(REAL sigma_len, REAL p_a, REAL p_b) {
  REAL d = abs(p_b - p_a);
  REAL series = REAL(1) - d * (REAL(0.5) - d * (REAL(1) / REAL(6) - d * (REAL(1) / REAL(24) - d / REAL(120))));
  REAL quotient = (REAL(1) - exp(-d)) / max(d, REAL(1e-30));
  REAL phi = d < REAL(0.01) ? series : quotient;
  return sigma_len * exp(-min(p_a, p_b)) * phi;
}

// The light's optical depth at a point of a piece (the derivation above): sigma e through a
// face (e < f), sigma_bar (e - f) + sigma f through the slab's front plane.
REAL pen_light_depth(bool face, REAL sigma, REAL sigma_bar, REAL e, REAL f) {
  return face ? sigma * e : sigma_bar * (e - f) + sigma * f;
}

// Extinction in nepers per world unit from the tables' optical depth in bits per
// opacity_unit_distance, capped so that sigma * len stays finite for a = 1 (stored as the
// largest float): 1e6 bits per unit distance leaves a transmittance of 2^-1e6 = 0 across any
// slab, the opaque limit, while the Lommel-Seeliger ratio above keeps float32's precision.
const REAL PEN_SIGMA_OD_CAP = REAL(1.0e6);
REAL pen_sigma(REAL od_bits, REAL inv_unit) {
  return min(od_bits, PEN_SIGMA_OD_CAP) * REAL(0.69314718055994531) * inv_unit;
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

// Distance from x along l to where the light ray leaves the box.
REAL pen_light_exit(REAL3 x, REAL3 l, REAL3 half_extent) {
  REAL3 e = pen_light_exits(x, l, half_extent);
  return min(min(e.x, e.y), e.z);
}

// The light buffer's mean extinction (nepers per world unit) is stored at most this large:
// float16's range, and still opaque (e^-60000) over a thousandth of a world unit.
const REAL PEN_SIGMA_BAR_MAX = REAL(6.0e4);

// A hard surface (eye_pass.comp, SPEC_SURFACES): its skin begins where the medium turns denser
// than PEN_SKIN_NEPERS_PER_VOXEL (per voxel of the finest axis), and the model is used for
// bodies that are opaque within a voxel, PEN_OPAQUE_NEPERS_PER_VOXEL (bone under a CT preset's
// opacity 1). Less dense media, dense sheets of a few nepers included, are integrated piece by
// piece as they are (their light through the slab's plane is accurate there).
const REAL PEN_SKIN_NEPERS_PER_VOXEL = REAL(1.0);
const REAL PEN_OPAQUE_NEPERS_PER_VOXEL = REAL(16.0);
// A piece that starts in a skin's dense outer part enters the surface where its end is this
// many times denser than its start (eye_pass.comp).
const REAL PEN_SKIN_JUMP = REAL(16.0);
