// The multiple-scattering tests' scene (issue 18): bench_multiple_scattering's thick cloud on a
// smaller grid and image. The builtin cloud, optical depth ~23 across at opacity 0.55, albedo
// 0.99, HG g = 0.8 normalized, no ambient, a transparent background, seen from +z.
#pragma once

#include "penumbra/protocol/scene.h"

namespace penumbra::testing {

inline protocol::Scene thick_cloud(protocol::Vec3 light, double opacity = 0.55,
                                   double albedo = 0.99, protocol::Vec3 colour = {1, 1, 1},
                                   int side = 24) {
  protocol::Scene s;
  s.volume.builtin = "cloud";
  s.volume.size = 32;
  s.camera.position = {0.0, 0.0, 2.0};
  s.light.direction = light;
  s.light.intensity = 8.0;
  s.light.ambient = 0.0;
  protocol::TfPoint lo{0.0, {1, 1, 1}, 0.0, 0.0}, hi{1.0, colour, opacity, 0.0};
  lo.albedo = hi.albedo = albedo;
  s.transfer_function.points = {lo, hi};
  s.phase.model = protocol::PhaseModel::hg;
  s.phase.g = 0.8;
  s.phase.normalization = protocol::Normalization::normalized;
  s.image.width = s.image.height = side;
  s.image.background = {0, 0, 0, 0};
  return s;
}

}  // namespace penumbra::testing
