// /v1/volumes: upload (NRRD detected from content, or raw with dims/dtype/spacing/endian query
// parameters), list, metadata, delete. Ids are content hashes.
#include <optional>

#include "api.h"
#include "penumbra/protocol/api.h"
#include "penumbra/scene/loaders.h"

namespace penumbra::http {
namespace {

nlohmann::json info_json(const scene::VolumeInfo& info, bool with_histogram) {
  protocol::VolumeDescription d;
  d.id = info.id;
  d.dims = info.dims;
  d.spacing = info.spacing;
  d.dtype = scene::to_string(info.dtype);
  d.range = {info.range[0], info.range[1]};
  d.voxels = info.voxels;
  d.file_bytes = info.file_bytes;
  if (with_histogram) d.histogram = info.histogram;
  return protocol::to_json(d);
}

std::optional<std::string> param(const httplib::Request& req, const char* name) {
  if (!req.has_param(name)) return std::nullopt;
  return req.get_param_value(name);
}

}  // namespace

void add_volume_routes(httplib::Server& server, Api& api) {
  server.Post("/v1/volumes", [&api](const httplib::Request& req, httplib::Response& res) {
    for (const auto& [key, _] : req.params)
      if (key != "dims" && key != "dtype" && key != "spacing" && key != "endian")
        return send_error(
            res,
            {"unknown_field",
             "unknown query parameter '" + key + "' (allowed: dims, dtype, spacing, endian)", key});
    std::optional<scene::RawParams> raw;
    if (req.has_param("dims") || req.has_param("dtype")) {
      auto parsed = scene::parse_raw_params(param(req, "dims"), param(req, "dtype"),
                                            param(req, "spacing"), param(req, "endian"));
      if (!parsed) return send_error(res, parsed.error());
      raw = *parsed;
    }
    std::span<const std::uint8_t> body(reinterpret_cast<const std::uint8_t*>(req.body.data()),
                                       req.body.size());
    auto volume = scene::load_volume_bytes(body, raw);
    if (!volume) return send_error(res, volume.error());
    bool created = false;
    auto info = api.service.volumes().put(std::move(*volume), &created);
    if (!info) return send_error(res, info.error());
    res.set_header("Location", "/v1/volumes/" + info->id);
    send_json(res, created ? 201 : 200, info_json(*info, false));
  });

  server.Get("/v1/volumes", [&api](const httplib::Request&, httplib::Response& res) {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& info : api.service.volumes().list()) list.push_back(info_json(info, false));
    send_json(res, 200, list);
  });

  server.Get("/v1/volumes/([^/]+)", [&api](const httplib::Request& req, httplib::Response& res) {
    auto info = api.service.volumes().info(req.matches[1]);
    if (!info)
      return send_error(res,
                        {"not_found", "no volume with id " + std::string(req.matches[1]), "id"});
    send_json(res, 200, info_json(*info, true));
  });

  server.Delete("/v1/volumes/([^/]+)", [&api](const httplib::Request& req, httplib::Response& res) {
    Status st = api.service.volumes().remove(req.matches[1]);
    if (!st) return send_error(res, st.error());
    res.status = 204;
  });
}

}  // namespace penumbra::http
