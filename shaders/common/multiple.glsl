// The multiply scattered source the eye pass adds where a frame models multiple scattering
// (server/diffusion/diffusion.h, issue 18), per channel and per unit of the scattering colour
// w: the diffuse light's fluence phi and flux F (per channel: F.s with s the unit way to the
// eye) scattered toward the eye by the phase function, (phi + 3 g F.s) / 4pi, plus the
// similarity beam's excess over the exact beam, E (T* - T), through HG(g^2), the phase function
// of two scatterings; never below 0 (a first-order radiance can be, where the flux is strong).
// Written in the common subset of GLSL and C++ (shared_math.h). Needs phase.glsl.
REAL3 pen_multiple_source(REAL3 fluence, REAL3 flux_to_eye, REAL3 excess, REAL g,
                          REAL one_minus_cos, REAL one_plus_cos) {
  REAL3 diffuse = (fluence + REAL(3) * g * flux_to_eye) * PEN_INV_4PI;
  REAL twice = pen_hg_normalized(one_minus_cos, one_plus_cos, g * g);
  return max(diffuse + excess * twice, REAL3(REAL(0)));
}
