// Multiple scattering (issue 18): the diffuse light of a directional light in the volume, from
// flux-limited diffusion on a coarse grid, for the slicer's eye pass and the CPU reference to
// add to DESIGN.md's single-scattering integral. Chosen by measurement against the path tracer
// (tests/bench/multiple_scattering/formulations.py, README "Albedo and multiple scattering");
// the model has no free parameter (the grid's size is one of cost: 16^3 is within 1% of 64^3).
//
// The model. Similarity theory (van de Hulst) treats a fraction f = g of each scattering as not
// scattered: the light's beam is attenuated by sigma* = sigma (1 - w f) instead of sigma, and
// what it loses to scattering is isotropic with albedo w* = w (1 - f) / (1 - w f). That light
// is the source of a diffuse fluence phi (per channel), from
//
//     -div(D grad phi) + sigma_a phi = Q = w (1 - f) sigma E T*,    sigma_a = sigma (1 - w),
//
// D = lambda(R) / sigma* with the Levermore-Pomraning flux limiter lambda(R) = (2 + R) /
// (6 + 3 R + R^2), R = |grad phi| / (sigma* phi): diffusion (D = 1 / (3 sigma*)) where the medium
// is thick, free streaming (|F| = phi) in empty space, so that no diffusion length has to be
// made up where there is no medium. Marshak's condition on the box (outward flux phi / 2). The
// radiance of the diffuse light is (phi + 3 F.s) / 4pi with F = -D grad phi; scattered toward
// the eye by the phase function it is (phi + 3 g F.s) / 4pi, s the way to the eye. The beam's
// excess over the exact one, E (T* - T), is light already scattered forward at least once, and
// reaches the eye through HG(g^2), the phase function of two scatterings (multiple.glsl).
// The term added along an eye ray is then
//
//     integral T_eye sigma w [ (phi + 3 g F.s) / 4pi + E (T* - T) HG(cos theta; g^2) ] dt,
//
// which the single-scattering integral (with T) completes; DESIGN.md's ambient term, a
// stand-in for this light, is left out where it is on.
#pragma once

#include <array>
#include <glm/glm.hpp>
#include <optional>
#include <string>
#include <vector>

#include "penumbra/scene/frame_setup.h"

namespace penumbra::diffusion {

// Why a frame's multiple scattering cannot be modelled, or nothing where it can: a directional
// light with its shadows on, phase model hg or isotropic, normalization "normalized" (the
// renormalized phase functions do not conserve energy), a constant g.
std::optional<std::string> unsupported(const scene::FrameSetup& setup);

struct Options {
  int max_cells = 24;              // grid cells along the volume's longest axis (16: within 1%)
  int fixed_point_iterations = 5;  // of the flux limiter's D (converged to 1e-3 by the 5th)
  double tolerance = 1e-6;         // conjugate gradients: residual relative to the source
  int threads = 0;                 // 0: the hardware's
};

struct Stats {
  int channels_solved = 0;  // 1 where the three channels' media are equal
  int cg_iterations = 0;    // over all channels and fixed-point iterations
  double ms = 0.0;
};

// The diffuse light on a cell-centred grid over the volume box [-box_half, box_half], cells
// x fastest. textures[0]: phi (rgb); [1]: E (T* - T) (rgb); [2], [3], [4]: F of the red, green
// and blue channel (xyz). Read trilinearly with clamp to the edge cells, as the GPU's linear
// sampler reads them. The w components hold the cells' medium, for radiance_share: [0] sigma
// (densest channel, nepers per world unit), [1] the exact beam's T (densest channel), [2..4]
// each channel's scattering colour w.
struct Field {
  glm::ivec3 cells{0};
  glm::dvec3 box_half{0.5};
  std::array<std::vector<glm::vec4>, 5> textures;
  double g = 0.0;  // the phase function's
  // A bound on the source (multiple.glsl) over the grid and every direction, per unit of w
  // (early termination's bound on what the medium behind may add).
  double source_bound = 0.0;
  Stats stats;
};

// The field of setup's first light (a single-light setup: scene::single_light_setup). Throws
// std::invalid_argument where unsupported(setup) says why.
Field solve(const scene::FrameSetup& setup, const formats::Volume& volume,
            const Options& options = {});

// The share of a frame's radiance that is multiply scattered, from eye rays through the
// field's cells (16 x 16 over the image, steps of half a cell): the RMS of the diffuse light's
// radiance over the RMS of it plus single scattering's, over rays and channels. It is what
// single scattering alone misses (its relative RMSE against the field's model), and what
// quality.multiple_scattering "auto" weighs against max_error.
double radiance_share(const Field& field, const scene::FrameSetup& setup);

// The multiply scattered source at world point x for an eye ray of unit direction d (from the
// eye) and the unit direction l toward the light, per channel, per unit of w: what the eye pass
// computes (shaders/common/multiple.glsl), in double.
glm::dvec3 source(const Field& field, glm::dvec3 x, glm::dvec3 d, glm::dvec3 l);

}  // namespace penumbra::diffusion
