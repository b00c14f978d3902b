// Scene documents as the daemon and the CLI receive them: parse_scene_text with the default
// Limits (malformed JSON, wrong types, unknown fields, out-of-range values are all fine as
// errors). On success the documented guarantees must hold, or the target aborts:
//   light.direction is a unit vector, transfer_function.points strictly increase in value,
//   and to_json round-trips: parse_scene(to_json(s)) == s (scene.h).
// The same bytes, when they are JSON, also go through the client-side response parsers
// (parse_volume_description, parse_upload_progress, parse_phase_curve, parse_error_body),
// which must not throw.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include <nlohmann/json.hpp>

#include "penumbra/protocol/api.h"
#include "penumbra/protocol/scene.h"

namespace {
[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "fuzz_scene_json: invariant broken: %s\n", what);
  std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace penumbra::protocol;
  const std::string_view text(reinterpret_cast<const char*>(data), size);

  const auto scene = parse_scene_text(text);
  if (scene) {
    const Vec3& d = scene->light.direction;
    const double length = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(std::fabs(length - 1.0) < 1e-9)) fail("light.direction is not a unit vector");
    const auto& points = scene->transfer_function.points;
    for (std::size_t i = 1; i < points.size(); ++i) {
      if (!(points[i - 1].value < points[i].value)) fail("transfer_function.points not sorted");
    }
    const nlohmann::json canonical = to_json(*scene);
    const auto again = parse_scene(canonical);
    if (!again) {
      std::fprintf(stderr, "to_json: %s\nrejected: %s: %s (%s)\n", canonical.dump().c_str(),
                   again.error().code.c_str(), again.error().message.c_str(),
                   again.error().field.c_str());
      fail("parse_scene rejects to_json of a scene it accepted");
    }
    if (!(*again == *scene)) {
      std::fprintf(stderr, "to_json: %s\nreparsed: %s\n", canonical.dump().c_str(),
                   to_json(*again).dump().c_str());
      fail("parse_scene(to_json(s)) != s");
    }
  }

  // Response bodies a client parses (api.h); exceptions here are bugs.
  const nlohmann::json document = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!document.is_discarded()) {
    (void)parse_scene(document);
    (void)parse_volume_description(document);
    (void)parse_upload_progress(document);
    (void)parse_phase_curve(document);
    (void)parse_error_body(document);
  }
  return 0;
}
