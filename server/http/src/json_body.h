// Private to server/http: JSON request bodies as every JSON route reads them, their bounds
// and their parse. No httplib here, so that tests/fuzz can run the routes' edge as it is.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "penumbra/protocol/json_parse.h"
#include "penumbra/protocol/result.h"

namespace penumbra::http {

constexpr std::size_t kMaxJsonBodyBytes = 8u << 20;  // scenes are a few KiB
constexpr int kMaxJsonDepth = 64;                    // a scene document nests 5 deep

// A JSON request body the daemon does not parse: larger than kMaxJsonBodyBytes, or nested
// deeper than kMaxJsonDepth (nlohmann parses iteratively, but copies and merge patches of a
// value recurse once per level: a body of 100000 '{' would overflow a request thread's stack).
inline std::optional<Error> check_json_body(std::string_view body) {
  if (body.size() > kMaxJsonBodyBytes)
    return Error{"body_too_large",
                 "the JSON body has " + std::to_string(body.size()) + " bytes; at most " +
                     std::to_string(kMaxJsonBodyBytes >> 20) + " MiB are accepted",
                 "body"};
  int depth = 0;
  bool in_string = false, escaped = false;
  for (std::size_t i = 0; i < body.size(); ++i) {
    const char c = body[i];
    if (in_string) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth)
        return Error{"malformed_json",
                     "the body nests arrays and objects more than " +
                         std::to_string(kMaxJsonDepth) + " deep (at byte " + std::to_string(i) +
                         ")",
                     ""};
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return std::nullopt;
}

// A JSON request body's document: the bounds above, then protocol::parse_json_text. Every
// failure is a 400 (malformed_json, with its byte offset) or a 413, never an exception.
inline Result<nlohmann::json> parse_json_body(std::string_view body) {
  if (auto refused = check_json_body(body)) return *refused;
  return protocol::parse_json_text(body, "the body");
}

}  // namespace penumbra::http
