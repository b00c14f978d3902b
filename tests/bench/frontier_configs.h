// The configurations bench_frontier measures on each scene: the plain one-slice-per-voxel
// baseline, a grid of slice counts and light-buffer sizes (as multiples of the baseline's), and
// one-axis variations on it (buffer precision, pre-integration, phase table), plus the
// quality.max_error points whose achieved error and time the report checks.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "penumbra/protocol/scene.h"
#include "penumbra/render/renderer.h"

namespace penumbra::bench {

struct Config {
  // baseline | grid | precision | preintegration | skipping | light_events | thin_light |
  // phase_table | max_error
  std::string kind;
  std::string label;
  double slice_factor = 0.0;  // slices = slice_factor * baseline slices (0: chosen by max_error)
  double light_factor = 0.0;  // light_resolution = light_factor * baseline light resolution
  protocol::Precision precision = protocol::Precision::float32;
  render::Preintegration preintegration = render::Preintegration::automatic;
  render::SpaceSkipping space_skipping = render::SpaceSkipping::automatic;
  render::LightEvents light_events = render::LightEvents::automatic;
  render::ThinLight thin_light = render::ThinLight::automatic;
  render::PhaseEvaluation phase = render::PhaseEvaluation::analytic;
  int table_resolution = 1024;  // rows = columns of the (theta, g) table
  std::optional<double> max_error;
};

// quick: a handful of points per scene for a smoke run. varying_g: add the phase-table axis.
std::vector<Config> make_configs(bool quick, bool varying_g);

const char* to_string(render::Preintegration mode);
const char* to_string(render::SpaceSkipping mode);

}  // namespace penumbra::bench
