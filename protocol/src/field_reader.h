// Typed reads of one JSON field at a time, for the scene reader (scene.cpp). The reader
// records the first error it meets (code, field path, a message naming the allowed values)
// and turns every later read into a no-op. Private to the protocol module.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "json_text.h"
#include "penumbra/protocol/result.h"
#include "scene_names.h"

namespace penumbra::protocol::detail {

// An interval of allowed numbers, printed the way the messages show it: "(0, 170)", "[0, 1]".
struct Range {
  double low;
  double high;
  bool low_open = false;
  bool high_open = false;

  bool contains(double v) const {
    return (low_open ? v > low : v >= low) && (high_open ? v < high : v <= high);
  }
  bool unbounded() const {
    return low == std::numeric_limits<double>::lowest() &&
           high == std::numeric_limits<double>::max();
  }
  // "a number in [0, 1]", "an integer in [1, 4096]" or, without bounds, "a finite number".
  std::string allowed(std::string_view what) const {
    if (unbounded()) return "a finite number";
    return std::string(what) + " in " + (low_open ? "(" : "[") + format_number(low) + ", " +
           format_number(high) + (high_open ? ")" : "]");
  }
};

constexpr Range closed(double low, double high) { return {low, high, false, false}; }
constexpr Range open(double low, double high) { return {low, high, true, true}; }
constexpr Range open_closed(double low, double high) { return {low, high, true, false}; }
inline constexpr Range kAnyFinite =
    closed(std::numeric_limits<double>::lowest(), std::numeric_limits<double>::max());

// A value in the document and its dotted path; value is null when the key is absent.
struct Field {
  const nlohmann::json* value;
  std::string name;
};

inline Field at(const Field& object, std::string_view key) {
  const auto it = object.value->find(key);
  return {it == object.value->end() ? nullptr : &*it, child(object.name, key)};
}

// Each read is a no-op once an error is recorded or when the field is absent; a read that
// fails records the error unless one is recorded already. Reads return true when they stored
// a value.
class FieldReader {
 protected:
  void fail(std::string code, std::string field, std::string message) {
    if (!error_) error_ = Error{std::move(code), std::move(message), std::move(field)};
  }

  // True when the field is present, is an object and holds only the allowed keys.
  bool object(const Field& field, std::span<const std::string_view> allowed) {
    if (error_ || !field.value) return false;
    const std::string label = field.name.empty() ? "the scene document" : field.name;
    if (!field.value->is_object()) {
      fail("invalid_type", field.name,
           label + " must be a JSON object, got " + describe(*field.value));
      return false;
    }
    for (const auto& [key, value] : field.value->items()) {
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
        fail("unknown_field", child(field.name, key),
             child(field.name, key) + " is not a known field; " + label + " allows " +
                 join(allowed, "") + " (unknown fields are errors, not ignored)");
        return false;
      }
    }
    return true;
  }

  // Reads a JSON number in `range`; `note` explains the range where it is not obvious.
  bool number(const Field& field, Range range, double& out, std::string_view note = {}) {
    if (error_ || !field.value) return false;
    const nlohmann::json& value = *field.value;
    const auto complain = [&](const char* code) {
      fail(code, field.name,
           field.name + " must be " + range.allowed("a number") + ", got " + describe(value) +
               std::string(note));
    };
    if (!value.is_number()) {
      complain("invalid_type");
      return false;
    }
    const double parsed = value.get<double>();
    if (!std::isfinite(parsed) || !range.contains(parsed)) {
      complain("out_of_range");
      return false;
    }
    out = parsed;
    return true;
  }

  void number(const Field& field, Range range, std::optional<double>& out) {
    double parsed = 0.0;
    if (number(field, range, parsed)) out = parsed;
  }

  // Reads a count. A float with an integral value (64.0) is accepted: JSON does not tell the
  // two apart and some encoders write every number with a decimal point.
  bool integer(const Field& field, int low, int high, int& out) {
    if (error_ || !field.value) return false;
    const nlohmann::json& value = *field.value;
    const auto complain = [&](const char* code) {
      fail(code, field.name,
           field.name + " must be " + closed(low, high).allowed("an integer") + ", got " +
               describe(value));
    };
    const double parsed = value.is_number() ? value.get<double>() : 0.0;
    if (!value.is_number() || (std::isfinite(parsed) && parsed != std::trunc(parsed))) {
      complain("invalid_type");
      return false;
    }
    if (!std::isfinite(parsed) || parsed < low || parsed > high) {
      complain("out_of_range");
      return false;
    }
    out = static_cast<int>(parsed);
    return true;
  }

  void integer(const Field& field, int low, int high, std::optional<int>& out) {
    int parsed = 0;
    if (integer(field, low, high, parsed)) out = parsed;
  }

  template <std::size_t N>
  bool vector(const Field& field, const std::array<Range, N>& ranges, std::array<double, N>& out) {
    if (error_ || !field.value) return false;
    const nlohmann::json& value = *field.value;
    const std::string shape = "an array of " + std::to_string(N) + " numbers";
    if (!value.is_array()) {
      fail("invalid_type", field.name,
           field.name + " must be " + shape + ", got " + describe(value));
      return false;
    }
    if (value.size() != N) {
      fail("invalid_value", field.name,
           field.name + " must be " + shape + ", got " + describe(value));
      return false;
    }
    for (std::size_t i = 0; i < N; ++i) {
      if (!number({&value[i], element(field.name, i)}, ranges[i], out[i])) return false;
    }
    return true;
  }

  template <std::size_t N>
  bool vector(const Field& field, Range range, std::array<double, N>& out) {
    std::array<Range, N> ranges;
    ranges.fill(range);
    return vector(field, ranges, out);
  }

  bool string(const Field& field, std::string& out) {
    if (error_ || !field.value) return false;
    if (!field.value->is_string()) {
      fail("invalid_type", field.name,
           field.name + " must be a string, got " + describe(*field.value));
      return false;
    }
    out = field.value->get<std::string>();
    return true;
  }

  bool boolean(const Field& field, bool& out) {
    if (error_ || !field.value) return false;
    if (!field.value->is_boolean()) {
      fail("invalid_type", field.name,
           field.name + " must be true or false, got " + describe(*field.value));
      return false;
    }
    out = field.value->get<bool>();
    return true;
  }

  template <class E, std::size_t N>
  void enumeration(const Field& field, const EnumName<E> (&names)[N], E& out) {
    std::string text;
    if (!string(field, text)) return;
    for (const EnumName<E>& entry : names) {
      if (entry.name == text) {
        out = entry.value;
        return;
      }
    }
    std::vector<std::string_view> listed;
    for (const EnumName<E>& entry : names) {
      if (!entry.alias) listed.push_back(entry.name);
    }
    fail("invalid_value", field.name,
         field.name + " must be one of " + join(listed, "\"") + ", got " + describe(*field.value));
  }

  std::optional<Error> error_;
};

}  // namespace penumbra::protocol::detail
