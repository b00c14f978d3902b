// The HTTP/JSON API of penumbrad (DESIGN.md 2a): routes, status codes, access, CORS, the
// access log. The only module that knows HTTP status codes.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "penumbra/protocol/result.h"
#include "penumbra/service/render_service.h"

namespace penumbra::http {

struct HttpOptions {
  std::string address = "127.0.0.1";  // loopback unless told otherwise
  int port = 8080;                    // 0: any free port (see HttpServer::port)
  std::string token;                  // non-empty: every endpoint but /healthz and the
                                      // browser client's static files needs it
  std::vector<std::string> cors_origins;
  std::size_t max_body_bytes = 1ull << 30;
  // Request bodies being received at once, all threads together (body_budget.h): past it a
  // request waits before its body is read, and after body_wait is answered 503 with
  // Retry-After.
  std::uint64_t max_inflight_body_bytes = 2ull << 30;
  std::chrono::milliseconds body_wait{20000};  // how long a request waits for room in it
  // Request threads: requests handled at once (a connection holds one only while a request of
  // its own is handled, see below). More threads than render queue slots: the render queue,
  // not the threads, bounds the device work and sheds load past it.
  int threads = 128;
  std::chrono::seconds read_timeout{10};  // per read: slow clients do not hold a thread long
  // Connections (server/http/src/connections.h): a connection waits for its request off the
  // request threads, which take it only once its headers (and a body of at most 64 KiB) have
  // arrived, and it goes back between requests. Slow clients are cut off:
  std::chrono::milliseconds header_timeout{10000};  // request line and headers, whole
  std::chrono::milliseconds keep_alive{5000};       // idle between two requests
  std::uint64_t min_rate = 4096;       // bytes/s of larger bodies and of responses (0: none),
                                       // on average once read_timeout has passed
  std::size_t max_connections = 4096;  // beyond: the longest-waiting one is closed
  bool access_log = true;              // one JSON line per request on stderr
  protocol::Limits limits;             // scene limits (image size, slices, ...)
  std::string web_root;                // the browser client's files, served at `/`
};

// What the server holds now (the daemon logs it when it starts to shut down).
struct HttpActivity {
  std::uint64_t connections = 0;  // client connections open
  std::uint64_t requests = 0;     // requests being handled on request threads
};

// The status an Error code maps to.
int status_for(const Error& error);

class HttpServerImpl;

class HttpServer {
 public:
  HttpServer(service::RenderService& service, const HttpOptions& options);
  ~HttpServer();
  // Binds; returns an error naming the address if it cannot.
  Status bind();
  int port() const;
  // Serves until stop() (blocking).
  void serve();
  // Stops accepting, lets requests in flight finish: serve() returns once they have. From any
  // thread, also before serve() has started (serve() then returns at once).
  void stop();
  HttpActivity activity() const;

 private:
  std::unique_ptr<HttpServerImpl> impl_;
};

}  // namespace penumbra::http
