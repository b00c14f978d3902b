#include "penumbra/protocol/api.h"

namespace penumbra::protocol {

nlohmann::json error_body(const Error& error) {
  return {
      {"error",
       {{"code", error.code},
        {"message", error.message},
        {"field", error.field.empty() ? nlohmann::json(nullptr) : nlohmann::json(error.field)}}}};
}

std::optional<Error> parse_error_body(const nlohmann::json& body) {
  try {
    const auto& e = body.at("error");
    Error out{e.at("code").get<std::string>(), e.at("message").get<std::string>(), ""};
    if (e.contains("field") && e["field"].is_string()) out.field = e["field"].get<std::string>();
    return out;
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;
  }
}

nlohmann::json to_json(const VolumeDescription& v) {
  nlohmann::json j = {
      {"id", v.id},       {"dims", v.dims},     {"spacing", v.spacing},      {"dtype", v.dtype},
      {"range", v.range}, {"voxels", v.voxels}, {"file_bytes", v.file_bytes}};
  if (!v.histogram.empty()) j["histogram"] = v.histogram;
  return j;
}

Result<VolumeDescription> parse_volume_description(const nlohmann::json& body) {
  try {
    VolumeDescription v;
    v.id = body.at("id").get<std::string>();
    v.dims = body.at("dims").get<std::array<int, 3>>();
    v.spacing = body.at("spacing").get<std::array<double, 3>>();
    v.dtype = body.at("dtype").get<std::string>();
    v.range = body.at("range").get<std::array<double, 2>>();
    v.voxels = body.at("voxels").get<std::uint64_t>();
    v.file_bytes = body.at("file_bytes").get<std::uint64_t>();
    if (body.contains("histogram"))
      v.histogram = body["histogram"].get<std::vector<std::uint64_t>>();
    return v;
  } catch (const nlohmann::json::exception& ex) {
    return Error{"invalid_type", std::string("not a volume description: ") + ex.what(), ""};
  }
}

nlohmann::json to_json(const PhaseCurve& c) {
  return {{"model", c.model},
          {"normalization", c.normalization},
          {"g", c.g},
          {"angles_deg", c.angles_deg},
          {"values", c.values}};
}

Result<PhaseCurve> parse_phase_curve(const nlohmann::json& body) {
  try {
    PhaseCurve c;
    c.model = body.at("model").get<std::string>();
    c.normalization = body.at("normalization").get<std::string>();
    c.g = body.at("g").get<double>();
    c.angles_deg = body.at("angles_deg").get<std::vector<double>>();
    c.values = body.at("values").get<std::vector<double>>();
    return c;
  } catch (const nlohmann::json::exception& ex) {
    return Error{"invalid_type", std::string("not a phase curve: ") + ex.what(), ""};
  }
}

}  // namespace penumbra::protocol
