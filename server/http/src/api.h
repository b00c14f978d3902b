// Private to server/http: what the route files share.
#pragma once

#include <httplib.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <string>

#include "body_budget.h"
#include "penumbra/http/server.h"
#include "uploads.h"

namespace penumbra::http {

struct Api {
  service::RenderService& service;
  HttpOptions options;
  std::atomic<bool> stopping{false};
  BodyBudget bodies{options.max_inflight_body_bytes};  // request bodies being received
  std::atomic<std::uint64_t> bodies_waited{0};         // requests that waited for room
  std::atomic<std::uint64_t> bodies_refused{0};        // 503s for lack of body budget
  protocol::Limits limits;
  UploadBoard uploads;  // named uploads' progress (GET /v1/volumes/{name})
  const protocol::Limits& service_limits() const { return limits; }
};

void send_json(httplib::Response& res, int status, const nlohmann::json& body);
void send_error(httplib::Response& res, const Error& error);
// A request body as JSON (json_body.h): errors are malformed_json with the byte offset, or
// body_too_large.
Result<nlohmann::json> parse_body(const httplib::Request& req);

void add_volume_routes(httplib::Server& server, Api& api);
void add_render_routes(httplib::Server& server, Api& api);
void add_phase_routes(httplib::Server& server, Api& api);
// The browser client: files under options.web_root at `/` (routes_static.cpp). Register last.
void add_static_routes(httplib::Server& server, Api& api);
// A path in the static files' namespace (not /v1/..., /healthz, /readyz, /metrics): GET and
// HEAD of these need no token, so that the page can load and then ask for one.
bool is_static_path(const std::string& path);
// The phase function over [0, 180] degrees at `samples` angles (protocol::PhaseCurve), for
// model mie with "values_rgb" per channel (and "values" their luminance) and the table's
// description. Errors: those of scene::resolve_phase_table.
Result<nlohmann::json> phase_curve_json(Api& api, const protocol::Phase& phase, int samples);
const char* openapi_document();

}  // namespace penumbra::http
