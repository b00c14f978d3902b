// /v1/volumes: upload (NRRD, NIfTI, DICOM file or zipped series, OpenVDB detected from content,
// or raw with dims/dtype/spacing/endian query parameters; `volume` picks a 4-D NIfTI file's
// volume), list, metadata, delete. Ids are content hashes. The upload's answer also says the
// format and, for a volume larger than the load limits, the source dims and the factor it was
// box-averaged by.
#include <charconv>
#include <optional>

#include "api.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/protocol/api.h"
#include "penumbra/store/volume_store.h"

namespace penumbra::http {
namespace {

nlohmann::json info_json(const store::VolumeInfo& info, bool with_histogram) {
  protocol::VolumeDescription d;
  d.id = info.id;
  d.dims = info.dims;
  d.spacing = info.spacing;
  d.dtype = formats::to_string(info.dtype);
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
      if (key != "dims" && key != "dtype" && key != "spacing" && key != "endian" && key != "volume")
        return send_error(res, {"unknown_field",
                                "unknown query parameter '" + key +
                                    "' (allowed: dims, dtype, spacing, endian, volume)",
                                key});
    formats::LoadOptions options;
    if (req.has_param("dims") || req.has_param("dtype")) {
      auto parsed = formats::parse_raw_params(param(req, "dims"), param(req, "dtype"),
                                              param(req, "spacing"), param(req, "endian"));
      if (!parsed) return send_error(res, parsed.error());
      options.raw = *parsed;
    }
    if (auto index = param(req, "volume")) {
      const auto* end = index->data() + index->size();
      const auto [ptr, ec] = std::from_chars(index->data(), end, options.volume_index);
      if (ec != std::errc{} || ptr != end || options.volume_index < 0)
        return send_error(
            res, {"invalid_value", "volume \"" + *index + "\" is not a volume index (0, 1, ...)",
                  "volume"});
    }
    std::span<const std::uint8_t> body(reinterpret_cast<const std::uint8_t*>(req.body.data()),
                                       req.body.size());
    auto volume = formats::load_volume_bytes(body, options);
    if (!volume) return send_error(res, volume.error());
    nlohmann::json source = {
        {"format", volume->format},
        {"source_dtype", volume->source_dtype.empty()
                             ? std::string(formats::to_string(volume->dtype))
                             : volume->source_dtype},
        {"source_dims", volume->source_dims[0] > 0 ? volume->source_dims : volume->dims},
        {"downsample", volume->downsample}};
    bool created = false;
    auto info = api.service.volumes().put(std::move(*volume), &created);
    if (!info) return send_error(res, info.error());
    res.set_header("Location", "/v1/volumes/" + info->id);
    nlohmann::json answer = info_json(*info, false);
    answer.update(source);
    send_json(res, created ? 201 : 200, answer);
  });

  server.Get("/v1/volumes", [&api](const httplib::Request&, httplib::Response& res) {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& info : api.service.volumes().list()) list.push_back(info_json(info, false));
    send_json(res, 200, list);
  });

  server.Get("/v1/volumes/([^/]+)", [&api](const httplib::Request& req, httplib::Response& res) {
    const std::string id = req.matches[1];
    auto info = api.service.volumes().info(id);
    // Only an id of the store's alphabet is echoed (as the store's own errors do).
    if (!info)
      return send_error(res, {"not_found",
                              "no volume with id " +
                                  (store::is_volume_id(id) ? id : std::string("(malformed id)")),
                              "id"});
    send_json(res, 200, info_json(*info, true));
  });

  server.Delete("/v1/volumes/([^/]+)", [&api](const httplib::Request& req, httplib::Response& res) {
    Status st = api.service.volumes().remove(req.matches[1]);
    if (!st) return send_error(res, st.error());
    res.status = 204;
  });
}

}  // namespace penumbra::http
