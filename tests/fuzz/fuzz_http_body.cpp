// JSON request bodies as the daemon's JSON routes receive them from httplib: the body's parse
// (server/http/src/json_body.h, the routes' parse_body), then what each route does with the
// document before it reaches the service: POST /v1/render and /v1/scenes read a scene, PATCH
// /v1/scenes/{id} merges it into one, PUT /v1/scenes/{id}/{part} replaces a part, POST
// /v1/phase reads a phase request (routes_render.cpp). Nothing may throw (an exception is the
// daemon's 500 "internal"), every refusal must be a 4xx with a message, and the message must
// be encodable as the JSON of the error answer.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "error_status.h"
#include "json_body.h"
#include "penumbra/protocol/scene.h"
#include "scene_edit.h"

namespace {

using nlohmann::json;
using penumbra::Error;

[[noreturn]] void fail(const char* what, const Error& e) {
  std::fprintf(stderr, "fuzz_http_body: %s: %s: %s (%s)\n", what, e.code.c_str(), e.message.c_str(),
               e.field.c_str());
  std::abort();
}

void expect_client_error(const Error& e) {
  const int status = penumbra::http::status_for(e);
  if (status < 400 || status >= 500) fail("a refusal that is not a 4xx", e);
  if (e.message.empty()) fail("a refusal without a message", e);
  // send_json's encoding (server.cpp): invalid UTF-8 replaced, never thrown.
  (void)json({{"message", e.message}, {"field", e.field}})
      .dump(-1, ' ', false, json::error_handler_t::replace);
}

template <class R>
void check(const R& result) {
  if (!result) expect_client_error(result.error());
}

const json& stored_scene() {  // a scene as GET /v1/scenes/{id} returns it
  static const json doc = [] {
    auto s = penumbra::protocol::parse_scene(json{{"volume", {{"builtin", "box"}}}});
    if (!s) std::abort();
    return penumbra::protocol::to_json(*s);
  }();
  return doc;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace penumbra;
  const std::string body(reinterpret_cast<const char*>(data), size);
  auto document = http::parse_json_body(body);
  if (!document) {
    expect_client_error(document.error());
    return 0;
  }
  const json& doc = *document;
  check(protocol::parse_scene(doc));  // POST /v1/render, POST /v1/scenes

  if (doc.is_object())  // PATCH /v1/scenes/{id}: an RFC 7386 merge patch
    check(protocol::parse_scene(http::merge_patched(stored_scene(), doc)));
  for (const char* part : http::kSceneParts)  // PUT /v1/scenes/{id}/{part}
    check(protocol::parse_scene(http::with_part(stored_scene(), part, doc)));
  if (doc.is_object() && doc.contains("phase")) {  // POST /v1/phase
    json request = {{"volume", {{"builtin", "box"}}}, {"phase", doc["phase"]}};
    check(protocol::parse_scene(request));
  }
  return 0;
}
