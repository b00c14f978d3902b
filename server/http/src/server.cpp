#include <sys/socket.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <mutex>
#include <optional>
#include <regex>
#include <sstream>
#include <thread>

#include "api.h"
#include "connections.h"
#include "error_status.h"
#include "json_body.h"
#include "penumbra/protocol/api.h"
#include "request_checks.h"

namespace penumbra::http {

void send_json(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  // Replace invalid UTF-8 (echoed paths and parameter names) instead of throwing.
  res.set_content(body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace),
                  "application/json");
}

void send_error(httplib::Response& res, const Error& error) {
  const int status = status_for(error);
  nlohmann::json field =
      error.field.empty() ? nlohmann::json(nullptr) : nlohmann::json(error.field);
  send_json(res, status,
            {{"error", {{"code", error.code}, {"message", error.message}, {"field", field}}}});
  if (status == 503) res.set_header("Retry-After", "1");
}

Result<nlohmann::json> parse_body(const httplib::Request& req) { return parse_json_body(req.body); }

namespace {

// Known routes and their methods, so a known path with another method answers 405.
struct Route {
  std::regex pattern;
  std::string methods;  // "GET,POST"
};
const std::vector<Route>& routes() {
  static const std::vector<Route> r = {
      {std::regex("/healthz"), "GET"},
      {std::regex("/readyz"), "GET"},
      {std::regex("/metrics"), "GET"},
      {std::regex("/v1/device"), "GET"},
      {std::regex("/v1/openapi.json"), "GET"},
      {std::regex("/v1/volumes"), "GET,POST"},
      {std::regex("/v1/volumes/[^/]+"), "GET,DELETE"},
      {std::regex("/v1/render"), "POST"},
      {std::regex("/v1/phase"), "POST"},
      {std::regex("/v1/phase-tables"), "GET,POST"},
      {std::regex("/v1/phase-tables/[^/]+"), "GET,DELETE"},
      {std::regex("/v1/scenes"), "GET,POST"},
      {std::regex("/v1/scenes/[^/]+"), "GET,PATCH,DELETE"},
      {std::regex("/v1/scenes/[^/]+/"
                  "(camera|light|lights|transfer_function|phase|image|quality|clip|surface)"),
       "PUT"},
      {std::regex("/v1/scenes/[^/]+/(frame|phase)"), "GET"},
      // The browser client's files (routes_static.cpp): every other path outside /v1/.
      {std::regex("/(?!v1/).*"), "GET,HEAD"},
  };
  return r;
}

std::string utc_now() {
  std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// Route label for metrics: the pattern, not the concrete path (bounded cardinality).
std::string route_label(const std::string& path) {
  if (is_static_path(path)) return "static";  // the browser client's files, any name
  for (const auto& r : routes())
    if (std::regex_match(path, r.pattern)) {
      std::string label = path;
      static const std::regex id("/(v1/(volumes|scenes|phase-tables))/[^/]+");
      return std::regex_replace(label, id, "/$1/{id}");
    }
  return "other";
}

// What a cross-origin client may read of an answer: every header a frame carries (README,
// "The daemon"), the ETag, where an upload went, and when to retry.
constexpr const char* kExposedHeaders =
    "ETag, Location, Retry-After, X-Penumbra-Slices, X-Penumbra-Light-Resolution, "
    "X-Penumbra-Light-Pass, X-Penumbra-Phase-Path, X-Penumbra-Precision, "
    "X-Penumbra-Preintegrated, X-Penumbra-Space-Skipping, X-Penumbra-Surfaces, "
    "X-Penumbra-Light-Events, X-Penumbra-Thin-Light, X-Penumbra-Chromatic, "
    "X-Penumbra-Surface-Term, X-Penumbra-Volume-Tiles, X-Penumbra-Volume-Copy, "
    "X-Penumbra-Label-Slots, "
    "X-Penumbra-Multiple-Scattering, "
    "X-Penumbra-Multiple-Scattering-Reason, X-Penumbra-Multiple-Ms, X-Penumbra-Model-Error, "
    "X-Penumbra-Lights, "
    "X-Penumbra-Light-Slices, "
    "X-Penumbra-Early-Termination, "
    "X-Penumbra-Predicted-Error, X-Penumbra-Predicted-Light-Error, "
    "X-Penumbra-Predicted-Alpha-Error, X-Penumbra-Chunks, X-Penumbra-Load-Ms, "
    "X-Penumbra-Queue-Ms, X-Penumbra-Upload-Ms, X-Penumbra-Estimate-Ms, "
    "X-Penumbra-Estimate-Copy-Ms, X-Penumbra-Render-Ms, "
    "X-Penumbra-Encode-Ms, X-Penumbra-Cache";

// Reserves the request's body in the body budget before httplib reads it, waiting for room
// (false: refused, `res` holds the 503).
bool admit_body(Api& api, const httplib::Request& req, httplib::Response& res) {
  std::uint64_t bytes = 0;
  if (req.has_header("Content-Length")) {  // chunked bodies were refused (request_checks.h)
    // httplib refuses a malformed or oversized length itself when it reads the body.
    bytes = std::min<std::uint64_t>(
        std::strtoull(req.get_header_value("Content-Length").c_str(), nullptr, 10),
        api.options.max_body_bytes);
  }
  // A document (a scene, a phase table: read into memory, where large volume uploads go to
  // disk) past 64 MiB is refused unread; the answer says "Connection: close", as for "busy"
  // below. (A body past --max-body-mib httplib refuses itself, draining it first.)
  constexpr std::uint64_t kMaxDocumentBytes = std::uint64_t(64) << 20;
  const bool upload = req.method == "POST" && req.path == "/v1/volumes";
  if (bytes > kMaxDocumentBytes && !upload && bytes < api.options.max_body_bytes) {
    send_error(res, {"body_too_large",
                     "the request body has " + std::to_string(bytes >> 20) +
                         " MiB; documents (scenes, phase tables) may have at most 64 MiB, only "
                         "volume uploads more (up to --max-body-mib)",
                     "body"});
    auto& headers = const_cast<httplib::Request&>(req).headers;
    headers.erase("Connection");
    headers.emplace("Connection", "close");
    return false;
  }
  if (api.bodies.reserve(bytes, api.options.body_wait, api.bodies_waited)) return true;
  ++api.bodies_refused;
  constexpr double kMiB = 1024.0 * 1024.0;
  char message[256];
  std::snprintf(message, sizeof message,
                "the daemon has been receiving %.0f MiB of request bodies for %.1f s, and this "
                "one has %.1f MiB (the limit is %.0f MiB at once, --inflight-body-mib): retry "
                "later (--body-wait-ms)",
                double(api.bodies.used()) / kMiB, double(api.options.body_wait.count()) / 1000.0,
                double(bytes) / kMiB, double(api.bodies.limit()) / kMiB);
  send_error(res, {"busy", message, "body"});
  // The body is not read, so the connection cannot carry another request: the answer says
  // "Connection: close" (a client closes it), and a client that sends its body anyway has it
  // read as a malformed request, which ends the connection by the read timeout at the latest.
  auto& headers = const_cast<httplib::Request&>(req).headers;
  headers.erase("Connection");
  headers.emplace("Connection", "close");
  return false;
}

}  // namespace

static ConnectionOptions connection_options(const HttpOptions& o) {
  ConnectionOptions c;
  c.threads = o.threads;
  c.header_timeout = o.header_timeout;
  c.keep_alive = o.keep_alive;
  c.read_timeout = o.read_timeout;
  c.min_rate = o.min_rate;
  c.max_connections = o.max_connections;
  return c;
}

class HttpServerImpl {
 public:
  HttpServerImpl(service::RenderService& service, const HttpOptions& options)
      : api{service, options} {
    api.limits = options.limits;
  }
  Api api;
  ConnectionServer server{connection_options(api.options)};
  int port = 0;
  ::socket_t listen_socket = INVALID_SOCKET;
  std::mutex run_mutex;  // guards the two flags below
  bool serving = false;  // serve() is in httplib's accept loop, or about to enter it
  bool stop_asked = false;
};

HttpServer::HttpServer(service::RenderService& service, const HttpOptions& options)
    : impl_(std::make_unique<HttpServerImpl>(service, options)) {
  auto& server = impl_->server;
  Api& api = impl_->api;
  server.set_payload_max_length(options.max_body_bytes);
  // httplib listens with a backlog of 5 (CPPHTTPLIB_LISTEN_BACKLOG, compiled into the
  // library): a burst of clients overflows it, the kernel falls back to SYN cookies, and some
  // of those connections are reset. bind() listens again on the socket with SOMAXCONN.
  //
  // Not httplib::default_socket_options: it sets SO_REUSEPORT, under which a second penumbrad
  // started on a port already served binds it too, and the kernel splits the connections
  // between two daemons with different stores (seen as a test whose volume came and went).
  // SO_REUSEADDR alone rebinds over TIME_WAIT after a restart and refuses a live listener.
  server.set_socket_options([impl = impl_.get()](::socket_t sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    impl->listen_socket = sock;
  });

  server.set_pre_routing_handler([&api](const httplib::Request& req, httplib::Response& res) {
    // curl -d / --data-binary label bodies application/x-www-form-urlencoded, which httplib
    // would parse into query parameters (and refuse past 8 KiB). No route takes form data:
    // treat such bodies as the raw bytes they are. The body has not been read yet here.
    if (req.get_header_value("Content-Type") == "application/x-www-form-urlencoded") {
      auto& headers = const_cast<httplib::Request&>(req).headers;
      headers.erase("Content-Type");
      headers.emplace("Content-Type", "application/octet-stream");
    }
    // CORS: only configured origins are answered with the allow headers.
    if (req.has_header("Origin")) {
      const std::string origin = req.get_header_value("Origin");
      for (const auto& allowed : api.options.cors_origins)
        if (allowed == origin || allowed == "*") {
          res.set_header("Access-Control-Allow-Origin", origin);
          res.set_header("Vary", "Origin");
          res.set_header("Access-Control-Expose-Headers", kExposedHeaders);
        }
    }
    if (req.method == "OPTIONS") {
      res.set_header("Access-Control-Allow-Methods", "GET, POST, PUT, PATCH, DELETE, OPTIONS");
      res.set_header("Access-Control-Allow-Headers",
                     "Authorization, Content-Type, If-None-Match, X-Penumbra-Deadline-Ms, "
                     "X-Penumbra-Volume");
      res.status = 204;
      close_if_body_unread(req);
      return httplib::Server::HandlerResponse::Handled;
    }
    // Bodies httplib would read without bound, too many headers, a Content-Length that is
    // not one number (request_checks.h): refused before the body is read.
    if (auto refused = check_framing(req)) {
      send_error(res, *refused);
      return httplib::Server::HandlerResponse::Handled;
    }
    const bool static_file =
        (req.method == "GET" || req.method == "HEAD") && is_static_path(req.path);
    if (!api.options.token.empty() && req.path != "/healthz" && !static_file) {
      // Constant-time compare: the token is a secret.
      if (!bearer_matches(req.get_header_value("Authorization"), api.options.token)) {
        send_error(res,
                   {"unauthorized", "this endpoint needs 'Authorization: Bearer <token>'", ""});
        res.set_header("WWW-Authenticate", "Bearer");
        return httplib::Server::HandlerResponse::Handled;
      }
    }
    // A path may match several patterns (/v1/scenes/{id}/phase takes PUT and GET): the
    // methods allowed are the union over all of them, compared as whole names.
    std::string allowed;
    bool matched = false;
    for (const auto& r : routes())
      if (std::regex_match(req.path, r.pattern)) {
        matched = true;
        if (("," + r.methods + ",").find("," + req.method + ",") != std::string::npos)
          return admit_body(api, req, res) ? httplib::Server::HandlerResponse::Unhandled
                                           : httplib::Server::HandlerResponse::Handled;
        allowed += (allowed.empty() ? "" : ",") + r.methods;
      }
    if (!matched) {
      send_error(res, {"not_found", "no such endpoint: " + req.path, ""});
      return httplib::Server::HandlerResponse::Handled;
    }
    send_error(res,
               {"method_not_allowed",
                req.method + " is not allowed on " + req.path + " (allowed: " + allowed + ")", ""});
    res.set_header("Allow", allowed);
    return httplib::Server::HandlerResponse::Handled;
  });

  // Errors httplib raises itself (413 for oversized bodies, 400 for broken requests) get the
  // JSON error body too.
  // The body's reservation is given back once its handler has run, or its reading failed.
  server.set_post_routing_handler(
      [&api](const httplib::Request&, httplib::Response&) { api.bodies.release(); });
  server.set_error_handler([&api](const httplib::Request& req, httplib::Response& res) {
    close_if_body_unread(req);
    api.bodies.release();
    if (!res.body.empty()) return;
    // A body slower than the minimum rate, or silent for the read timeout (connections.h).
    if (const std::string why = request_cut_off_reason(); !why.empty()) {
      send_error(res, {"request_timeout", why + "; the request was cut off", "body"});
      return;
    }
    // 400, 413, 414 and the rest: the status httplib chose, with the JSON error body.
    const int status = res.status;
    send_error(res, transport_error(status, api.options.max_body_bytes));
    res.status = status;
  });

  server.set_logger([&api](const httplib::Request& req, const httplib::Response& res) {
    api.service.metrics().count_request(route_label(req.path), res.status);
    if (!api.options.access_log) return;
    nlohmann::json line = {{"time", utc_now()},        {"method", req.method},
                           {"path", req.path},         {"status", res.status},
                           {"bytes", res.body.size()}, {"remote", req.remote_addr}};
    if (res.has_header("X-Penumbra-Render-Ms"))
      line["render_ms"] = std::stod(res.get_header_value("X-Penumbra-Render-Ms"));
    // The path may hold any bytes (%FF): replace invalid UTF-8, a throw here would terminate.
    const std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    std::fprintf(stderr, "%s\n", text.c_str());
  });

  server.Get("/healthz", [](const httplib::Request&, httplib::Response& res) {
    send_json(res, 200, {{"status", "ok"}});
  });
  server.Get("/readyz", [&api](const httplib::Request&, httplib::Response& res) {
    if (api.stopping) return send_error(res, {"shutting_down", "the daemon is shutting down", ""});
    send_json(res, 200, {{"status", "ready"}, {"queue_depth", api.service.queue_depth()}});
  });
  server.Get("/v1/device", [&api](const httplib::Request&, httplib::Response& res) {
    const auto& d = api.service.device();
    send_json(res, 200,
              {{"device", d.chosen},
               {"why", d.why},
               {"rejected", d.rejected},
               {"validation", d.validation},
               {"device_memory_used_bytes", api.service.device_bytes()},
               {"device_memory_budget_bytes", api.service.device_budget()}});
  });
  server.Get("/v1/openapi.json", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(openapi_document(), "application/json");
  });
  server.Get("/metrics", [&api, &server](const httplib::Request&, httplib::Response& res) {
    auto& m = api.service.metrics();
    std::ostringstream s;
    s << m.requests_text();
    s << m.frames_text();
    s << m.estimate_ms.text("penumbra_error_estimate_ms",
                            "Time of the error estimates (previews) behind quality.max_error.");
    s << m.render_ms.text("penumbra_render_ms",
                          "Render time per frame (device work and readback).");
    s << m.encode_ms.text("penumbra_encode_ms", "Encode time per frame.");
    s << m.queue_ms.text("penumbra_queue_ms", "Time frames waited for the device.");
    auto gauge = [&](const char* name, const char* help, double v, const char* type = "gauge") {
      s << "# HELP " << name << " " << help << "\n# TYPE " << name << " " << type << "\n"
        << name << " " << v << "\n";
    };
    gauge("penumbra_queue_depth", "Frames waiting for the device.", api.service.queue_depth());
    gauge("penumbra_device_memory_used_bytes", "Device memory in use.",
          double(api.service.device_bytes()));
    gauge("penumbra_device_memory_budget_bytes", "Device memory budget.",
          double(api.service.device_budget()));
    gauge("penumbra_frame_cache_bytes", "Encoded frames cached (--frame-cache-mib).",
          double(api.service.frame_cache_bytes()));
    gauge("penumbra_frame_cache_hits_total", "Frames served from the cache.",
          double(m.frame_cache_hits), "counter");
    gauge("penumbra_frame_cache_misses_total", "Frames rendered.", double(m.frame_cache_misses),
          "counter");
    gauge("penumbra_superseded_total", "Queued frames replaced by newer ones.",
          double(m.superseded), "counter");
    gauge("penumbra_queue_full_total", "Frames refused with 503 (queue full).",
          double(m.rejected_queue_full), "counter");
    gauge("penumbra_deadline_exceeded_total", "Frames past their deadline.",
          double(m.deadline_exceeded), "counter");
    gauge("penumbra_frames_abandoned_total",
          "Frames not rendered or cancelled mid-render: past their deadline, or their client left.",
          double(m.frames_abandoned), "counter");
    gauge("penumbra_volumes_prefetched_total",
          "Volumes uploaded to the device while the renderer was idle: a series' next frames, "
          "and the full volumes behind preview copies' frames.",
          double(m.volumes_prefetched), "counter");
    gauge("penumbra_frames_from_copy_total",
          "Preview frames shown from a volume's low-resolution copy while the full volume was "
          "not on the device (quality.preview).",
          double(m.frames_from_copy), "counter");
    gauge("penumbra_copies_written_total",
          "Low-resolution copies written for stored volumes that had none (stored before "
          "copies were kept, or under a policy that named none).",
          double(m.copies_written), "counter");
    gauge("penumbra_estimates_on_copy_total",
          "Full frames whose error estimate was made on the volume's low-resolution copy while "
          "the volume was read from the store, then verified on the volume.",
          double(m.estimates_on_copy), "counter");
    gauge("penumbra_request_body_bytes", "Request bodies being received (--inflight-body-mib).",
          double(api.bodies.used()));
    gauge("penumbra_body_budget_waits_total", "Requests that waited for room for their body.",
          double(api.bodies_waited), "counter");
    gauge("penumbra_body_budget_refused_total", "Requests refused with 503 (body budget).",
          double(api.bodies_refused), "counter");
    const ConnectionStats connections = server.stats();
    gauge("penumbra_http_connections", "Client connections open.", double(connections.open));
    gauge("penumbra_http_connections_busy", "Connections with a request on a request thread.",
          double(connections.busy));
    gauge("penumbra_http_cut_off_total",
          "Requests cut off: headers late, a body or a response slower than the minimum rate.",
          double(connections.timed_out), "counter");
    gauge("penumbra_http_evicted_total", "Connections closed to stay within --max-connections.",
          double(connections.evicted), "counter");
    gauge("penumbra_volumes", "Volumes stored.", double(api.service.volumes().size()));
    gauge("penumbra_volume_host_cache_bytes", "Volumes cached in host memory.",
          double(api.service.volumes().cached_bytes()));
    gauge("penumbra_loaded_volume_cache_bytes",
          "Builtin and imported-file volumes cached in host memory.",
          double(api.service.loaded_volume_bytes()));
    gauge("penumbra_phase_tables", "Phase tables uploaded.",
          double(api.service.phase_tables().list().size()));
    const auto mie = api.service.phase_tables().computed().stats();
    gauge("penumbra_mie_tables_computed_total", "Mie tables computed from parameters.",
          double(mie.computed), "counter");
    gauge("penumbra_mie_table_cache_hits_total", "Mie tables found in memory or on disk.",
          double(mie.memory_hits + mie.disk_hits), "counter");
    res.set_content(s.str(), "text/plain; version=0.0.4");
  });
  add_volume_routes(server, api);
  add_render_routes(server, api);
  add_phase_routes(server, api);
  add_static_routes(server, api);
}

HttpServer::~HttpServer() = default;

Status HttpServer::bind() {
  auto& s = *impl_;
  if (s.api.options.port == 0)
    s.port = s.server.bind_to_any_port(s.api.options.address);
  else
    s.port =
        s.server.bind_to_port(s.api.options.address, s.api.options.port) ? s.api.options.port : -1;
  if (s.port <= 0)
    return Error{
        "bind_failed",
        "cannot listen on " + s.api.options.address + ":" + std::to_string(s.api.options.port), ""};
  // Listening again on a listening socket only changes its backlog (Linux, POSIX).
  if (s.listen_socket != INVALID_SOCKET && ::listen(s.listen_socket, SOMAXCONN) != 0)
    return Error{"bind_failed", "cannot raise the listen backlog on " + s.api.options.address, ""};
  return Ok{};
}

int HttpServer::port() const { return impl_->port; }
void HttpServer::serve() {
  auto& s = *impl_;
  {
    std::lock_guard lock(s.run_mutex);
    if (s.stop_asked) return;
    s.serving = true;
  }
  s.server.listen_after_bind();
  std::lock_guard lock(s.run_mutex);
  s.serving = false;
}

void HttpServer::stop() {
  auto& s = *impl_;
  s.api.stopping = true;
  {
    std::lock_guard lock(s.run_mutex);
    s.stop_asked = true;
    if (!s.serving) return;  // serve() returns at once when it is called
  }
  // httplib's stop() does nothing until listen_after_bind() has marked itself running (a
  // signal in the first moments after the daemon printed that it listens was lost, and the
  // daemon then never stopped): wait for that, or for serve() to end on its own.
  while (!s.server.is_running()) {
    {
      std::lock_guard lock(s.run_mutex);
      if (!s.serving) return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  s.server.stop();
}

HttpActivity HttpServer::activity() const {
  const ConnectionStats stats = impl_->server.stats();
  return {stats.open, stats.busy};
}

}  // namespace penumbra::http
