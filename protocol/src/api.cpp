#include "penumbra/protocol/api.h"

#include <limits>
#include <stdexcept>
#include <utility>

namespace penumbra::protocol {
namespace {

// A JSON integer as T, refused when it is not an integer or does not fit. nlohmann's get<T>()
// converts with static_cast, which is undefined behaviour for a float beyond T's range (a
// "dims" entry of 6.7e67 from a broken server; found by tests/fuzz/fuzz_scene_json) and
// silently wraps a negative count into uint64.
struct NotAnInteger : std::runtime_error {
  using std::runtime_error::runtime_error;
};
template <class T>
T integer(const nlohmann::json& j, const char* name) {
  if (j.is_number_unsigned()) {
    const auto u = j.get<std::uint64_t>();
    if (std::in_range<T>(u)) return T(u);
  } else if (j.is_number_integer()) {
    const auto i = j.get<std::int64_t>();
    if (std::in_range<T>(i)) return T(i);
  }
  throw NotAnInteger(std::string(name) + " must be an integer from " +
                     std::to_string(std::numeric_limits<T>::min()) + " to " +
                     std::to_string(std::numeric_limits<T>::max()) + ", not " + j.dump());
}

}  // namespace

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
  if (!v.values.empty()) {
    nlohmann::json values = nlohmann::json::array();
    for (const auto& c : v.values) values.push_back({{"value", c.value}, {"voxels", c.voxels}});
    j["values"] = std::move(values);
  }
  j.update(to_json(v.meta));
  return j;
}

Result<VolumeDescription> parse_volume_description(const nlohmann::json& body) {
  try {
    VolumeDescription v;
    v.id = body.at("id").get<std::string>();
    const auto& dims = body.at("dims");
    if (!dims.is_array() || dims.size() != 3)
      throw NotAnInteger("dims must be an array of 3 integers");
    for (std::size_t i = 0; i < 3; ++i) v.dims[i] = integer<int>(dims[i], "dims");
    v.spacing = body.at("spacing").get<std::array<double, 3>>();
    v.dtype = body.at("dtype").get<std::string>();
    v.range = body.at("range").get<std::array<double, 2>>();
    v.voxels = integer<std::uint64_t>(body.at("voxels"), "voxels");
    v.file_bytes = integer<std::uint64_t>(body.at("file_bytes"), "file_bytes");
    if (body.contains("histogram")) {
      const auto& histogram = body["histogram"];
      if (!histogram.is_array()) throw NotAnInteger("histogram must be an array of integers");
      for (const auto& count : histogram)
        v.histogram.push_back(integer<std::uint64_t>(count, "histogram"));
    }
    if (body.contains("values")) {
      const auto& values = body["values"];
      if (!values.is_array()) throw NotAnInteger("values must be an array of {value, voxels}");
      for (const auto& c : values)
        v.values.push_back({integer<int>(c.at("value"), "values"),
                            integer<std::uint64_t>(c.at("voxels"), "values")});
    }
    auto meta = parse_volume_meta(body);
    if (!meta) return meta.error();
    v.meta = std::move(*meta);
    return v;
  } catch (const nlohmann::json::exception& ex) {
    return Error{"invalid_type", std::string("not a volume description: ") + ex.what(), ""};
  } catch (const NotAnInteger& ex) {
    return Error{"invalid_type", std::string("not a volume description: ") + ex.what(), ""};
  }
}

Status check_upload_name(std::string_view name) {
  const auto refuse = [&](const std::string& why) {
    return Error{"invalid_value",
                 "upload name \"" + std::string(name.substr(0, kMaxUploadNameBytes)) +
                     (name.size() > kMaxUploadNameBytes ? "...\" " : "\" ") + why,
                 "upload"};
  };
  if (name.empty() || name.size() > kMaxUploadNameBytes)
    return refuse("must have 1 to " + std::to_string(kMaxUploadNameBytes) + " characters");
  bool hex = name.size() == 64;
  for (const char c : name) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) return refuse("may hold only A-Z a-z 0-9 . _ -");
    hex = hex && ((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'));
  }
  if (hex) return refuse("has the form of a volume id (64 lowercase hex digits); choose another");
  return Ok{};
}

nlohmann::json to_json(const UploadProgress& p) {
  nlohmann::json j = {{"upload", p.upload},
                      {"state", p.state},
                      {"body_bytes", p.body_bytes},
                      {"received_bytes", p.received_bytes},
                      {"slices", p.slices},
                      {"slices_written", p.slices_written},
                      {"ids", p.ids},
                      {"elapsed_ms", p.elapsed_ms}};
  if (p.error) j.update(error_body(*p.error));
  return j;
}

Result<UploadProgress> parse_upload_progress(const nlohmann::json& body) {
  try {
    UploadProgress p;
    p.upload = body.at("upload").get<std::string>();
    p.state = body.at("state").get<std::string>();
    if (p.state != "receiving" && p.state != "decoding" && p.state != "finishing" &&
        p.state != "stored" && p.state != "failed")
      throw NotAnInteger("state must be receiving, decoding, finishing, stored or failed");
    p.body_bytes = integer<std::uint64_t>(body.at("body_bytes"), "body_bytes");
    p.received_bytes = integer<std::uint64_t>(body.at("received_bytes"), "received_bytes");
    p.slices = integer<int>(body.at("slices"), "slices");
    p.slices_written = integer<int>(body.at("slices_written"), "slices_written");
    p.ids = body.at("ids").get<std::vector<std::string>>();
    p.elapsed_ms = body.at("elapsed_ms").get<double>();
    if (body.contains("error")) {
      p.error = parse_error_body(body);
      if (!p.error) throw NotAnInteger("error must be {code, message, field}");
    }
    return p;
  } catch (const nlohmann::json::exception& ex) {
    return Error{"invalid_type", std::string("not an upload's progress: ") + ex.what(), ""};
  } catch (const NotAnInteger& ex) {
    return Error{"invalid_type", std::string("not an upload's progress: ") + ex.what(), ""};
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
