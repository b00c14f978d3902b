// Private to server/http: how a stored scene's document changes under PUT of one part and
// under PATCH (routes_render.cpp), with no httplib here, so that tests/fuzz runs the same edits.
// The result is parsed whole by protocol::parse_scene afterwards.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace penumbra::http {

// The parts PUT /v1/scenes/{id}/{part} replaces (the route's pattern lists the same).
inline constexpr const char* kSceneParts[] = {"camera", "light", "lights",  "transfer_function",
                                              "phase",  "image", "quality", "clip",
                                              "surface"};

// PUT of a part: the part replaced by the body. `light` and `lights` are two spellings of the
// scene's lights, so either replaces the other.
inline nlohmann::json with_part(nlohmann::json doc, const std::string& part,
                                const nlohmann::json& body) {
  if (part == "light") doc.erase("lights");
  if (part == "lights") doc.erase("light");
  doc[part] = body;
  return doc;
}

// PATCH: an RFC 7386 merge patch (body an object). A patch's `lights` array replaces the
// scene's light(s) whole, a single `light` too (merge patches replace arrays); a `light` patch
// merges into a single light, and over `lights` is an error naming both unless the patch also
// sets lights to null.
inline nlohmann::json merge_patched(nlohmann::json doc, const nlohmann::json& patch) {
  if (patch.contains("lights") && !patch.contains("light")) doc.erase("light");
  doc.merge_patch(patch);
  return doc;
}

}  // namespace penumbra::http
