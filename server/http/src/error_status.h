// Private to server/http: the HTTP status of each error code the daemon answers with.
#pragma once

#include <string>

#include "penumbra/protocol/result.h"

namespace penumbra::http {

// 4xx for what the request got wrong, 5xx for what the daemon could not do; 500 only for codes
// no part of the daemon names (a bug).
inline int status_for(const Error& e) {
  const std::string& c = e.code;
  if (c == "malformed_json" || c == "invalid_type" || c == "unknown_field" ||
      c == "missing_field" || c == "invalid_table" || c == "malformed_request")
    return 400;
  if (c == "unauthorized") return 401;
  if (c == "forbidden") return 403;
  if (c == "not_found") return 404;
  if (c == "method_not_allowed") return 405;
  if (c == "superseded" || c == "conflict") return 409;
  if (c == "too_large" || c == "volume_too_large" || c == "out_of_device_memory" ||
      c == "body_too_large")
    return 413;
  if (c == "unsupported_media_type") return 415;
  if (c == "length_required") return 411;
  if (c == "uri_too_long") return 414;
  if (c == "headers_too_large") return 431;
  if (c == "invalid_value" || c == "out_of_range" || c == "size_mismatch" || c == "unsupported" ||
      c == "too_expensive")
    return 422;
  if (c == "too_many_scenes") return 429;
  if (c == "queue_full" || c == "deadline_exceeded" || c == "shutting_down" ||
      c == "device_unavailable" || c == "busy")
    return 503;
  if (c == "storage_full") return 507;
  if (c == "request_timeout") return 408;
  if (c == "client_closed") return 499;  // nginx's code: the client left before the answer
  return 500;
}

}  // namespace penumbra::http
