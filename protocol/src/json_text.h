// How a scene document's JSON appears in messages, and the pre-pass over its text. Private to
// the protocol module: the reader (scene.cpp) names fields and values with these, so that
// every error reads the same way.
#pragma once

#include <cstddef>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "penumbra/protocol/result.h"

namespace penumbra::protocol::detail {

// A number for a message: integral values without a decimal point ("170"), others in the
// shortest form that reads back exactly, NaN and the infinities by name.
std::string format_number(double value);

// The offending value as a user would recognise it in their document.
std::string describe(const nlohmann::json& value);

// Dotted field paths: child("camera", "up") is "camera.up", element("points", 2) "points[2]".
// The root's children have no leading dot.
std::string child(std::string_view parent, std::string_view key);
std::string element(std::string_view parent, std::size_t index);

// "a, b, c" with each item between `quote`s.
template <class Items>
std::string join(const Items& items, std::string_view quote) {
  std::string text;
  for (const auto& item : items) {
    if (!text.empty()) text += ", ";
    text += std::string(quote) + std::string(item) + std::string(quote);
  }
  return text;
}

}  // namespace penumbra::protocol::detail
