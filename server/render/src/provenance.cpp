// What produced a frame, for its file (renderer.h: frame_provenance; issue 16).
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "penumbra/render/renderer.h"

namespace penumbra::render {
namespace {

// Three significant digits, as the X-Penumbra-Predicted-Error header has them.
std::string three_digits(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", v);
  return text;
}

}  // namespace

image::Provenance frame_provenance(const protocol::Scene& scene, const std::string& volume_id,
                                   const FrameStats& stats) {
  nlohmann::json plan = {
      {"slices", stats.plan.slices},          {"light_resolution", stats.plan.light_resolution},
      {"chunks", stats.plan.chunks},          {"light_pass", stats.light_pass},
      {"phase_path", stats.phase_path},       {"precision", stats.precision},
      {"preintegrated", stats.preintegrated}, {"space_skipping", stats.space_skipping},
      {"surfaces", stats.surfaces},           {"light_events", stats.light_events},
      {"thin_light", stats.thin_light},       {"early_termination", stats.plan.early_termination}};
  // Only where it is on: a grey frame keeps the bytes it had before chromatic media existed.
  if (stats.chromatic) plan["chromatic"] = true;
  if (stats.surface_term) plan["surface_term"] = true;
  if (stats.multiple_scattering) plan["multiple_scattering"] = true;
  if (!stats.multiple_scattering_reason.empty())
    plan["multiple_scattering_reason"] = stats.multiple_scattering_reason;
  if (std::isfinite(stats.model_error)) plan["model_error"] = stats.model_error;
  const auto grid = [](const SlicingPlan& p) {
    return nlohmann::json::array({p.grid_nodes.x, p.grid_nodes.y, p.grid_nodes.z});
  };
  if (stats.plan.grid_nodes.x > 0) plan["light_grid"] = grid(stats.plan);  // a point light's
  if (!stats.lights.empty()) {  // several lights: each one's own plan (lights.cpp)
    nlohmann::json lights = nlohmann::json::array();
    for (const LightStats& l : stats.lights) {
      lights.push_back({{"max_error", l.max_error},
                        {"slices", l.plan.slices},
                        {"light_resolution", l.plan.light_resolution},
                        {"light_pass", l.light_pass},
                        {"light_events", l.light_events},
                        {"thin_light", l.thin_light}});
      if (l.plan.grid_nodes.x > 0) lights.back()["light_grid"] = grid(l.plan);
    }
    plan["lights"] = std::move(lights);
  }
  const auto predicted = [&](double v) {
    return stats.error_estimated ? three_digits(v) : std::string("not_estimated");
  };
  return {{"version", PENUMBRA_VERSION},
          {"renderer", kRendererVersion},
          {"scene_hash", protocol::canonical_hash(scene)},
          {"volume", volume_id},
          {"plan", plan.dump()},
          {"predicted_error", predicted(stats.predicted_error)},
          {"predicted_light_error", predicted(stats.predicted_light_error)},
          {"predicted_alpha_error", predicted(stats.predicted_alpha_error)},
          {"scene", protocol::to_json(scene).dump(-1, ' ', false,
                                                  nlohmann::json::error_handler_t::replace)}};
}

}  // namespace penumbra::render
