// volume.labels: a label map and its table (protocol::LabelMap, scene.h).
#include <algorithm>
#include <nlohmann/json.hpp>
#include <string>

#include "label_reader.h"
#include "point_reader.h"

namespace penumbra::protocol::detail {
namespace {

constexpr std::string_view kLabelMapFields[] = {"id", "table", "unlisted"};
constexpr std::string_view kLabelFields[] = {"label",   "name", "visible", "color",
                                             "opacity", "g",    "albedo",  "points"};
constexpr std::string_view kConstantFields[] = {"color", "opacity", "g", "albedo"};
inline constexpr EnumName<UnlistedLabels> kUnlisted[] = {
    {"transfer_function", UnlistedLabels::transfer_function}, {"hidden", UnlistedLabels::hidden}};

class LabelReader : PointReader {
 public:
  explicit LabelReader(const Limits& limits) : PointReader(limits) {}

  std::optional<Error> read(const Field& field, LabelMap& out) {
    if (!object(field, kLabelMapFields)) return error_;
    if (const Field id = at(field, "id"); id.value && string(id, out.id)) {
      // Volume ids are the store's content hashes (64 lower-case hex digits).
      const bool hex = out.id.size() == 64 && std::all_of(out.id.begin(), out.id.end(), [](char c) {
                         return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
                       });
      if (!hex)
        fail("invalid_value", id.name,
             id.name +
                 " must be a volume id from POST /v1/volumes (64 lower-case hex digits), "
                 "got " +
                 describe(*id.value) + " (omit it to use the volume itself as its label map)");
    }
    enumeration(at(field, "unlisted"), kUnlisted, out.unlisted);
    table(at(field, "table"), out.table);
    return error_;
  }

 private:
  void table(const Field& field, std::vector<LabelEntry>& out) {
    if (error_ || !field.value) return;
    const nlohmann::json& array = *field.value;
    const std::string allowed =
        "an array of at most " + std::to_string(kMaxLabelEntries) + " label entries";
    if (!array.is_array())
      return fail("invalid_type", field.name,
                  field.name + " must be " + allowed + ", got " + describe(array));
    if (array.size() > std::size_t(kMaxLabelEntries))
      return fail("out_of_range", field.name,
                  field.name + " must be " + allowed + ", got " + std::to_string(array.size()));
    std::vector<std::pair<LabelEntry, std::size_t>> entries(array.size());
    for (std::size_t i = 0; i < array.size(); ++i) {
      entries[i].second = i;
      entry({&array[i], element(field.name, i)}, entries[i].first);
    }
    if (error_) return;
    std::stable_sort(entries.begin(), entries.end(),
                     [](const auto& a, const auto& b) { return a.first.label < b.first.label; });
    for (std::size_t k = 1; k < entries.size(); ++k) {
      if (entries[k].first.label == entries[k - 1].first.label) {
        const std::string second = element(field.name, entries[k].second);
        return fail("invalid_value", second + ".label",
                    second + ".label " + std::to_string(entries[k].first.label) +
                        " repeats the label of " + element(field.name, entries[k - 1].second) +
                        "; each label has one entry");
      }
    }
    out.clear();
    for (auto& [e, index] : entries) out.push_back(std::move(e));
  }

  void entry(const Field& field, LabelEntry& e) {
    if (error_) return;
    if (!field.value->is_object())
      return fail("invalid_type", field.name,
                  field.name +
                      " must be a JSON object {\"label\": n, \"color\": [r, g, b], \"opacity\": "
                      "a, \"visible\": true, ...}, got " +
                      describe(*field.value));
    if (!object(field, kLabelFields)) return;
    const Field label = at(field, "label");
    if (!label.value)
      return fail("missing_field", label.name,
                  label.name + " is required: the label map's value this entry describes");
    integer(label, 0, kMaxLabelValue, e.label);
    if (const Field name = at(field, "name"); string(name, e.name)) {
      if (e.name.size() > kMaxLabelNameLength || e.name.find('\0') != std::string::npos)
        fail("invalid_value", name.name,
             name.name + " must be at most " + std::to_string(kMaxLabelNameLength) +
                 " bytes without NUL, got " + std::to_string(e.name.size()) + " bytes");
    }
    boolean(at(field, "visible"), e.visible);
    const Field points_field = at(field, "points");
    if (points_field.value) {
      for (std::string_view key : kConstantFields) {
        if (const Field extra = at(field, key); extra.value)
          return fail("invalid_value", extra.name,
                      extra.name + " is not used with " + points_field.name +
                          ": a label with its own transfer function takes colour, opacity, g "
                          "and albedo from its points");
      }
      return points(points_field, e.points);
    }
    vector(at(field, "color"), kUnit, e.color);
    number(at(field, "opacity"), kUnit, e.opacity);
    number(at(field, "g"), kG, e.g, kGNote);
    number(at(field, "albedo"), kUnit, e.albedo);
  }
};

}  // namespace

std::optional<Error> read_label_map(const Field& field, const Limits& limits, LabelMap& out) {
  return LabelReader(limits).read(field, out);
}

}  // namespace penumbra::protocol::detail
