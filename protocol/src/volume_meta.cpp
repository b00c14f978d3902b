#include "penumbra/protocol/volume_meta.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "penumbra/protocol/scene.h"  // kMaxLabelValue, kMaxLabelNameLength

namespace penumbra::protocol {
namespace {

struct Invalid : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::array<double, 3> finite3(const nlohmann::json& j, const std::string& what) {
  if (!j.is_array() || j.size() != 3) throw Invalid(what + " must be an array of 3 numbers");
  std::array<double, 3> out{};
  for (std::size_t i = 0; i < 3; ++i) {
    if (!j[i].is_number() || !std::isfinite(j[i].get<double>()))
      throw Invalid(what + " must be an array of 3 finite numbers");
    out[i] = j[i].get<double>();
  }
  return out;
}

}  // namespace

nlohmann::json to_json(const PatientFrame& frame) {
  nlohmann::json j = {{"origin", frame.origin}, {"axes", frame.axes}};
  if (!frame.frame_of_reference.empty()) j["frame_of_reference"] = frame.frame_of_reference;
  return j;
}

nlohmann::json to_json(const Segment& segment) {
  nlohmann::json j = {{"label", segment.label}, {"name", segment.name}};
  if (segment.color) j["color"] = *segment.color;
  if (segment.hidden_voxels) j["hidden_voxels"] = segment.hidden_voxels;
  return j;
}

nlohmann::json to_json(const VolumeMeta& meta) {
  nlohmann::json j = nlohmann::json::object();
  if (meta.patient) j["patient"] = to_json(*meta.patient);
  if (!meta.segments.empty()) {
    nlohmann::json segments = nlohmann::json::array();
    for (const Segment& s : meta.segments) segments.push_back(to_json(s));
    j["segments"] = std::move(segments);
  }
  return j;
}

Result<VolumeMeta> parse_volume_meta(const nlohmann::json& body) {
  try {
    VolumeMeta meta;
    if (!body.is_object()) throw Invalid("volume metadata must be an object");
    if (body.contains("patient")) {
      const auto& p = body["patient"];
      if (!p.is_object()) throw Invalid("patient must be an object");
      PatientFrame frame;
      frame.origin = finite3(p.at("origin"), "patient.origin");
      const auto& axes = p.at("axes");
      if (!axes.is_array() || axes.size() != 3)
        throw Invalid("patient.axes must be an array of 3 directions");
      for (std::size_t a = 0; a < 3; ++a) frame.axes[a] = finite3(axes[a], "patient.axes");
      if (p.contains("frame_of_reference"))
        frame.frame_of_reference = p["frame_of_reference"].get<std::string>();
      meta.patient = std::move(frame);
    }
    if (body.contains("segments")) {
      const auto& segments = body["segments"];
      if (!segments.is_array() || segments.size() > std::size_t(kMaxSegments))
        throw Invalid("segments must be an array of at most " + std::to_string(kMaxSegments));
      for (const auto& s : segments) {
        Segment segment;
        const auto& label = s.at("label");
        if (!label.is_number_integer() || label.get<std::int64_t>() < 0 ||
            label.get<std::int64_t>() > kMaxLabelValue)
          throw Invalid("segments[].label must be an integer from 0 to " +
                        std::to_string(kMaxLabelValue));
        segment.label = label.get<int>();
        segment.name = s.at("name").get<std::string>();
        if (segment.name.size() > kMaxLabelNameLength)
          throw Invalid("segments[].name is longer than " + std::to_string(kMaxLabelNameLength) +
                        " bytes");
        if (s.contains("color")) {
          segment.color = finite3(s["color"], "segments[].color");
          for (double c : *segment.color)
            if (c < 0.0 || c > 1.0) throw Invalid("segments[].color must lie in [0, 1]");
        }
        if (s.contains("hidden_voxels")) {
          const auto& n = s["hidden_voxels"];
          if (!n.is_number_unsigned()) throw Invalid("segments[].hidden_voxels must be a count");
          segment.hidden_voxels = n.get<std::uint64_t>();
        }
        if (!meta.segments.empty() && segment.label <= meta.segments.back().label)
          throw Invalid("segments must be in ascending label order, each label once");
        meta.segments.push_back(std::move(segment));
      }
    }
    return meta;
  } catch (const nlohmann::json::exception& ex) {
    return Error{"invalid_type", std::string("not volume metadata: ") + ex.what(), ""};
  } catch (const Invalid& ex) {
    return Error{"invalid_type", std::string("not volume metadata: ") + ex.what(), ""};
  }
}

}  // namespace penumbra::protocol
