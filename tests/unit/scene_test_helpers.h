// Helpers of the scene document's unit tests (test_protocol.cpp, test_scene_json_features.cpp):
// a document from its members, a parse that must succeed, and an assertion that one fails
// with a code on a field.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <ostream>
#include <string>
#include <string_view>

#include "penumbra/protocol/json_parse.h"
#include "penumbra/protocol/scene.h"

namespace penumbra::protocol::scene_test {

inline constexpr std::string_view kMinimal = R"({"volume": {"builtin": "cloud"}})";

// A document: `members` as written when it is a whole document ('{...'), else the top-level
// members to add beside a builtin cloud volume.
inline std::string document(std::string_view members) {
  if (members.starts_with('{')) return std::string(members);
  return R"({"volume": {"builtin": "cloud"}, )" + std::string(members) + "}";
}

inline Scene parse_ok(std::string_view members, const Limits& limits = {}) {
  Result<Scene> scene = parse_scene_text(document(members), limits);
  EXPECT_TRUE(scene.ok()) << document(members) << "\n-> " << scene.error().code << " "
                          << scene.error().field << ": " << scene.error().message;
  return scene.ok() ? scene.value() : Scene{};
}

// Passes when parsing fails with `code` on `field` and the message contains `message_part`.
template <class T>
testing::AssertionResult fails_with(const Result<T>& scene, std::string_view code,
                                    std::string_view field, std::string_view message_part = {}) {
  if (scene.ok()) return testing::AssertionFailure() << "parsed, expected " << code;
  const Error& e = scene.error();
  if (e.code != code || e.field != field || e.message.find(message_part) == std::string::npos) {
    return testing::AssertionFailure()
           << "got " << e.code << " on '" << e.field << "': " << e.message << "\nwant " << code
           << " on '" << field << "' with \"" << message_part << "\"";
  }
  return testing::AssertionSuccess();
}

inline double norm(const Vec3& v) { return std::hypot(v[0], v[1], v[2]); }

// A document that breaks a rule, and what the user gets back.
struct ErrorCase {
  const char* name;
  const char* members;  // see document()
  const char* code;
  const char* field;
  const char* message_part;
};
// The case's name in gtest's messages (found by argument-dependent lookup).
inline std::ostream& operator<<(std::ostream& os, const ErrorCase& c) { return os << c.name; }

}  // namespace penumbra::protocol::scene_test
