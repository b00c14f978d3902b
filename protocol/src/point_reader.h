// The transfer-function points of a document (transfer_function.points, and a label's own
// points in volume.labels): a FieldReader that also reads sorted point arrays within the
// scene's limits. Private to the protocol module.
#pragma once

#include <algorithm>
#include <numeric>
#include <vector>

#include "field_reader.h"

namespace penumbra::protocol::detail {

inline constexpr double kMaxG = 0.9999;  // |g|: Henyey-Greenstein degenerates at |g| = 1
inline constexpr const char* kGNote =
    " (Henyey-Greenstein degenerates at |g| = 1, so the limit is 0.9999)";
inline constexpr Range kUnit = closed(0.0, 1.0);
inline constexpr Range kG = closed(-kMaxG, kMaxG);
inline constexpr std::string_view kPointFields[] = {"value", "color", "opacity", "g", "albedo"};

class PointReader : protected FieldReader {
 protected:
  explicit PointReader(const Limits& limits) : limits_(limits) {}

  void points(const Field& field, std::vector<TfPoint>& out) {
    if (error_ || !field.value) return;
    const nlohmann::json& array = *field.value;
    const std::string allowed =
        "an array of 1 to " + std::to_string(limits_.max_tf_points) + " points";
    if (!array.is_array()) {
      return fail("invalid_type", field.name,
                  field.name + " must be " + allowed + ", got " + describe(array));
    }
    if (array.empty() || array.size() > std::size_t(std::max(limits_.max_tf_points, 0))) {
      return fail("out_of_range", field.name,
                  field.name + " must be " + allowed + " (omit it for the default ramp), got " +
                      std::to_string(array.size()));
    }
    std::vector<TfPoint> points(array.size());
    for (std::size_t i = 0; i < array.size(); ++i) {
      point({&array[i], element(field.name, i)}, points[i]);
    }
    if (error_) return;

    // A stable sort keeps equal values in document order, so the later one is named.
    std::vector<std::size_t> order(points.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return points[a].value < points[b].value;
    });
    for (std::size_t k = 1; k < order.size(); ++k) {
      if (points[order[k]].value == points[order[k - 1]].value) {
        const std::string first = element(field.name, order[k - 1]);
        const std::string second = element(field.name, order[k]);
        return fail("invalid_value", second + ".value",
                    second + ".value " + format_number(points[order[k]].value) +
                        " repeats the value of " + first + "; each point needs a distinct value");
      }
    }
    out.clear();
    for (std::size_t index : order) out.push_back(points[index]);
  }

  void point(const Field& field, TfPoint& point) {
    if (error_) return;
    if (!field.value->is_object()) {
      return fail("invalid_type", field.name,
                  field.name +
                      " must be a JSON object {\"value\": v, \"color\": [r, g, b], "
                      "\"opacity\": a, \"g\": g, \"albedo\": w}, got " +
                      describe(*field.value));
    }
    if (!object(field, kPointFields)) return;
    const Field value = at(field, "value");
    if (!value.value) {
      return fail("missing_field", value.name,
                  value.name + " is required: the scalar, in the volume's units, this point maps");
    }
    number(value, kAnyFinite, point.value);
    vector(at(field, "color"), kUnit, point.color);
    number(at(field, "opacity"), kUnit, point.opacity);
    number(at(field, "g"), kG, point.g, kGNote);
    number(at(field, "albedo"), kUnit, point.albedo);
  }

  const Limits& limits_;
};

}  // namespace penumbra::protocol::detail
