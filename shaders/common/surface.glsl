// The gradient surface term (issue 16; protocol::Surface), shared verbatim by the eye pass
// (GLSL) and the CPU reference (C++, shared_math.h). Kroes et al. 2012 ("Exposure Render")
// blend a phase function and a surface BRDF by the local gradient magnitude, stochastically;
// here the blend is deterministic, p = (1 - P) p_phase + P p_surface, so the frame has no noise.

// The surface's share of a sample's scattering, P = weight (1 - exp(-x^3)), x the gradient
// magnitude over the scene's reference gradient (Kroes et al.'s 1 - exp(-25 m^3) for m the
// gradient over the volume's largest, here over a gradient the scene names).
REAL pen_surface_share(REAL weight, REAL x) { return weight * (REAL(1) - exp(-x * x * x)); }

// The gradient of a field from its values at the corners x + h (1, 1, 1), x + h (1, -1, -1),
// x + h (-1, 1, -1) and x + h (-1, -1, 1) of a tetrahedron around x: exact for a linear field.
REAL3 pen_tetra_gradient(REAL v0, REAL v1, REAL v2, REAL v3, REAL3 h) {
  return REAL3(v0 + v1 - v2 - v3, v0 - v1 + v2 - v3, v0 - v1 - v2 + v3) / (REAL(4) * h);
}

// The surface's phase function. Its reflectance per unit of light is
//     R = ((1 - specular) + specular (n.h)^shininess) mu0,   mu0 = n.l (0 behind the surface),
// Lambert's law and a Blinn-Phong lobe, both weighted by mu0; n is the unit normal facing the
// eye (mu = n.v >= 0, v = -d), h the half vector of l and v. As a phase function it is R over
// the Lommel-Seeliger factor mu0 / (mu0 + mu): a medium that is opaque at a plane skin
// in-scatters exactly mu0 / (mu0 + mu) of the light it gets (slab.glsl), so an opaque body with
// a sharp boundary returns R itself, the surface's closed form, while a thin medium with a
// steep gradient is shaded by R (mu0 + mu) / mu0. Renormalized: Lambert's peak is 1, as the
// renormalized phase functions' is; normalized: over pi (1/sr, an albedo-1 Lambertian surface).
REAL pen_surface_phase(REAL3 n, REAL3 l, REAL3 v, REAL specular, REAL shininess,
                       int normalization) {
  REAL mu0 = dot(n, l);
  REAL mu = max(dot(n, v), REAL(0));
  if (!(mu0 > REAL(0))) return REAL(0);
  REAL3 half_vector = l + v;
  REAL half_length = length(half_vector);
  REAL nh = half_length > REAL(1e-6) ? max(dot(n, half_vector) / half_length, REAL(0)) : REAL(0);
  REAL lobe = (REAL(1) - specular) + specular * pow(nh, shininess);
  REAL value = lobe * (mu0 + mu);
  return normalization == PEN_NORM_NORMALIZED ? value / PEN_PI : value;
}

// The normal facing the eye (ray direction d) from a gradient, and 0 where there is none.
REAL3 pen_facing_normal(REAL3 gradient, REAL3 d) {
  REAL g = length(gradient);
  if (!(g > REAL(0))) return REAL3(REAL(0));
  return gradient * ((dot(gradient, d) > REAL(0) ? REAL(-1) : REAL(1)) / g);
}
