// /v1/phase-tables: users' tabulated phase functions (CSV or JSON, protocol/phase_table.h),
// uploaded once and named by content hash in scenes as phase.mie.table; and the phase
// curves of /v1/phase and /v1/scenes/{id}/phase, per channel for model mie.
#include <algorithm>
#include <cmath>

#include "api.h"
#include "penumbra/protocol/api.h"
#include "shared_math.h"

namespace penumbra::http {
namespace {

using nlohmann::json;

json table_json(const store::PhaseTableInfo& info) {
  const mie::ResampleError& e = info.error;
  // The worst channel first (what a user checks), then each channel.
  const auto worst = std::max_element(e.max_relative.begin(), e.max_relative.end());
  const std::size_t worst_channel = std::size_t(worst - e.max_relative.begin());
  json out = {{"id", info.id},
              {"kind", store::to_string(info.kind)},
              {"channels", info.columns},
              {"angles", info.angles},
              {"bytes", info.bytes},
              {"g", info.g},
              {"resampling",
               {{"size", store::PhaseTableStore::kTableSize},
                {"max_rel_error", *worst},
                {"max_rel_error_at_deg", e.max_relative_at_deg[worst_channel]},
                {"energy_error", *std::max_element(e.energy.begin(), e.energy.end())},
                {"per_channel",
                 {{"max_rel_error", e.max_relative},
                  {"max_rel_error_at_deg", e.max_relative_at_deg},
                  {"energy_error", e.energy}}}}}};
  if (!info.wavelengths_nm.empty()) out["wavelengths_nm"] = info.wavelengths_nm;
  return out;
}

Error not_found(const std::string& id) {
  // Only an id of the store's alphabet is echoed; anything else could be long or hostile.
  const bool well_formed = id.size() == 64 && std::all_of(id.begin(), id.end(), [](char c) {
                             return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
                           });
  return {"not_found",
          "no phase table with id " + (well_formed ? id : std::string("(malformed id)")) +
              "; GET /v1/phase-tables lists them",
          "id"};
}

}  // namespace

Result<json> phase_curve_json(Api& api, const protocol::Phase& phase, int samples) {
  auto table = scene::resolve_phase_table(phase, &api.service.phase_tables());
  if (!table) return table.error();
  protocol::PhaseCurve curve;
  curve.model = protocol::to_string(phase.model);
  curve.g = phase.g;
  curve.normalization = protocol::to_string(phase.normalization);
  const int norm = int(phase.normalization);
  const bool normalized = phase.normalization == protocol::Normalization::normalized;
  json rgb = json::array();
  for (int i = 0; i < samples; ++i) {
    const double theta = M_PI * i / (samples - 1);
    // Stable forms of 1 -+ cos(theta): 2 sin^2(theta/2), 2 cos^2(theta/2).
    const double omc = 2.0 * std::pow(std::sin(theta / 2), 2),
                 opc = 2.0 * std::pow(std::cos(theta / 2), 2);
    curve.angles_deg.push_back(theta * 180.0 / M_PI);
    if (*table) {
      const auto p = mie::blend_with_hg(**table, theta, phase.g, 1.0 - phase.hg_weight, normalized);
      // One number for plots that show one curve: the luminance (Rec. 709 / sRGB Y).
      curve.values.push_back(0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]);
      rgb.push_back(p);
    } else {
      curve.values.push_back(phase.model == protocol::PhaseModel::isotropic
                                 ? shared::f64::pen_isotropic(norm)
                                 : shared::f64::pen_hg(omc, opc, phase.g, norm));
    }
  }
  json out = protocol::to_json(curve);
  if (*table) {
    out["values_rgb"] = std::move(rgb);
    out["hg_weight"] = phase.hg_weight;
    out["table"] = {{"source", protocol::to_string(phase.mie.source)},
                    {"key", (*table)->key},
                    {"size", (*table)->size},
                    {"g", (*table)->g},
                    {"to_normalized", (*table)->to_normalized}};
  }
  return out;
}

void add_phase_routes(httplib::Server& server, Api& api) {
  // The body is the table itself (CSV or JSON, told apart by its first character); any
  // content type. 201 for a new table, 200 when the same table was stored before.
  server.Post("/v1/phase-tables", [&api](const httplib::Request& req, httplib::Response& res) {
    if (!req.params.empty())
      return send_error(res, {"unknown_field",
                              "POST /v1/phase-tables takes no query parameters, got '" +
                                  req.params.begin()->first + "'",
                              req.params.begin()->first});
    bool created = false;
    auto info = api.service.phase_tables().put(req.body, &created);
    if (!info) return send_error(res, info.error());
    res.set_header("Location", "/v1/phase-tables/" + info->id);
    send_json(res, created ? 201 : 200, table_json(*info));
  });

  server.Get("/v1/phase-tables", [&api](const httplib::Request&, httplib::Response& res) {
    json list = json::array();
    for (const auto& info : api.service.phase_tables().list()) list.push_back(table_json(info));
    send_json(res, 200, list);
  });

  server.Get("/v1/phase-tables/([^/]+)",
             [&api](const httplib::Request& req, httplib::Response& res) {
               const std::string id = req.matches[1];
               auto info = api.service.phase_tables().info(id);
               if (!info) return send_error(res, not_found(id));
               send_json(res, 200, table_json(*info));
             });

  server.Delete("/v1/phase-tables/([^/]+)",
                [&api](const httplib::Request& req, httplib::Response& res) {
                  Status st = api.service.phase_tables().remove(req.matches[1].str());
                  if (!st) return send_error(res, st.error());
                  res.status = 204;
                });
}

}  // namespace penumbra::http
