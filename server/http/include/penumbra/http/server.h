// The HTTP/JSON API of penumbrad (DESIGN.md 2a): routes, status codes, access, CORS, the
// access log. The only module that knows HTTP status codes.
#pragma once

#include <chrono>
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
  // Request threads: httplib gives each connection a thread for its whole keep-alive life, so
  // fewer threads than clients starves the rest (p99 of seconds at 64 clients with 16); the
  // render queue, not the threads, bounds the device work and sheds load past it.
  int threads = 128;
  std::chrono::seconds read_timeout{10};  // per read: slow clients do not hold a thread long
  bool access_log = true;                 // one JSON line per request on stderr
  protocol::Limits limits;                // scene limits (image size, slices, ...)
  std::string web_root;                   // the browser client's files, served at `/`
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
  // Stops accepting, lets requests in flight finish.
  void stop();

 private:
  std::unique_ptr<HttpServerImpl> impl_;
};

}  // namespace penumbra::http
