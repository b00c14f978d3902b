// Private to server/http: the bounds on JSON request bodies (server.cpp's parse_body).
#pragma once

#include <httplib.h>

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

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

}  // namespace penumbra::http
