#include "frontier_configs.h"

#include <cstdio>
#include <utility>

namespace penumbra::bench {
namespace {

std::string factor_label(double slice_factor, double light_factor) {
  char text[64];
  std::snprintf(text, sizeof text, "slices %.2gx light %.2gx", slice_factor, light_factor);
  return text;
}

}  // namespace

const char* to_string(render::Preintegration mode) {
  switch (mode) {
    case render::Preintegration::automatic:
      return "auto";
    case render::Preintegration::off:
      return "off";
    case render::Preintegration::on:
      return "on";
  }
  return "?";
}

const char* to_string(render::SpaceSkipping mode) {
  switch (mode) {
    case render::SpaceSkipping::automatic:
      return "auto";
    case render::SpaceSkipping::off:
      return "off";
    case render::SpaceSkipping::on:
      return "on";
  }
  return "?";
}

std::vector<Config> make_configs(bool quick, bool varying_g) {
  std::vector<Config> configs;
  // The plain configuration: one slice per voxel along the slicing axis, the light buffer at the
  // volume's resolution, float32, and none of the optional work savers.
  Config baseline;
  baseline.kind = "baseline";
  baseline.label = "one slice per voxel";
  baseline.slice_factor = baseline.light_factor = 1.0;
  baseline.preintegration = render::Preintegration::off;
  baseline.space_skipping = render::SpaceSkipping::off;
  configs.push_back(baseline);

  // Slices are second-order accurate (midpoint slabs) and light buffers cost per slice, so the
  // interesting range is well below one slice per voxel; 2x shows where more stops helping.
  const std::vector<double> slice_factors =
      quick ? std::vector<double>{0.5, 1.0}
            : std::vector<double>{0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0};
  const std::vector<double> light_factors =
      quick ? std::vector<double>{0.5} : std::vector<double>{0.25, 0.5, 1.0};
  const double axis_light = 0.5;  // light-buffer size of the one-axis variations
  auto grid_point = [&](double sf, double lf) {
    Config c;
    c.kind = "grid";
    c.label = factor_label(sf, lf);
    c.slice_factor = sf;
    c.light_factor = lf;
    configs.push_back(c);
  };
  for (double sf : slice_factors)
    for (double lf : light_factors) grid_point(sf, lf);
  // Small volumes (the MRI: 25-41 voxels per axis) reach the tightest target only past 2x
  // slices and with a light buffer finer than its voxels.
  if (!quick)
    for (auto [sf, lf] : {std::pair{2.0, 2.0}, {2.8, 1.0}, {2.8, 2.0}}) grid_point(sf, lf);
  for (double sf : slice_factors) {
    Config c;
    c.kind = "precision";
    c.slice_factor = sf;
    c.light_factor = axis_light;
    c.precision = protocol::Precision::float16;
    c.label = factor_label(sf, axis_light) + " float16";
    configs.push_back(c);
    if (quick && sf != slice_factors.front()) continue;
    for (auto mode : {render::Preintegration::off, render::Preintegration::on}) {
      Config p;
      p.kind = "preintegration";
      p.slice_factor = sf;
      p.light_factor = axis_light;
      p.preintegration = mode;
      p.label = factor_label(sf, axis_light) + " preint " + to_string(mode);
      configs.push_back(p);
    }
  }
  // Empty-space skipping against the clip box alone, at three densities (the grid points
  // above use the renderer's automatic choice).
  for (double sf : quick ? std::vector<double>{0.5} : std::vector<double>{0.35, 0.7, 1.4})
    for (auto mode : {render::SpaceSkipping::off, render::SpaceSkipping::on}) {
      Config c;
      c.kind = "skipping";
      c.slice_factor = sf;
      c.light_factor = axis_light;
      c.space_skipping = mode;
      c.label = factor_label(sf, axis_light) + " skip " + to_string(mode);
      configs.push_back(c);
    }
  // Light events left out, and thin light forced (explicit plans keep the events and the slab
  // integral; the max_error points leave the events out, or take thin light, where the
  // estimate finds it does not matter): what each costs, and what it changes.
  for (const bool thin : {false, true})
    for (double sf : quick ? std::vector<double>{0.5} : std::vector<double>{0.35, 1.0}) {
      Config c;
      c.kind = thin ? "thin_light" : "light_events";
      c.slice_factor = sf;
      c.light_factor = axis_light;
      if (thin)
        c.thin_light = render::ThinLight::on;
      else
        c.light_events = render::LightEvents::off;
      c.label = factor_label(sf, axis_light) + (thin ? " thin light" : " events off");
      configs.push_back(c);
    }
  if (varying_g) {
    const std::vector<int> resolutions =
        quick ? std::vector<int>{64} : std::vector<int>{64, 256, 1024};
    const std::vector<double> table_slices =
        quick ? std::vector<double>{0.5} : std::vector<double>{0.5, 1.0};
    for (int resolution : resolutions)
      for (double sf : table_slices) {
        Config c;
        c.kind = "phase_table";
        c.slice_factor = sf;
        c.light_factor = axis_light;
        c.phase = render::PhaseEvaluation::table;
        c.table_resolution = resolution;
        c.label = factor_label(sf, axis_light) + " table " + std::to_string(resolution);
        configs.push_back(c);
      }
  }
  const std::vector<double> targets =
      quick ? std::vector<double>{0.02} : std::vector<double>{0.04, 0.02, 0.01, 0.005};
  for (double target : targets) {
    Config c;
    c.kind = "max_error";
    c.max_error = target;
    char text[32];
    std::snprintf(text, sizeof text, "max_error %g", target);
    c.label = text;
    configs.push_back(c);
  }
  return configs;
}

}  // namespace penumbra::bench
