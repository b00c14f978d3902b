// Private to server/http: the daemon's connections on top of cpp-httplib's request parsing.
//
// cpp-httplib 0.11 gives each accepted connection a pool thread for as long as the connection
// lives, and its only timeout is per read: a client that sends one byte every few seconds
// (slowloris) holds a thread forever, and every connection accepted after those waits behind
// them. ConnectionServer keeps httplib's parsing and routing but owns the connections: one
// reactor thread (epoll) holds every connection until its request line, headers and, when
// small, its body have arrived, and only then gives it to one of the request threads; between
// requests a kept-alive connection goes back to the reactor. What a client may take:
//   * headers (and a body of at most buffered_body_bytes): header_timeout from the request's
//     first byte, else 408 and the connection is closed, without ever taking a thread;
//   * a larger body, and the response: min_rate bytes per second on average once
//     read_timeout has passed (and never read_timeout without a byte), else the request
//     fails with 408 (a body) or the connection is closed (a response);
//   * an idle kept-alive connection: keep_alive between requests;
//   * at most max_connections connections: beyond, the one that has waited longest for its
//     request is closed to make room.
#pragma once

#include <httplib.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace penumbra::http {

struct ConnectionOptions {
  int threads = 16;                                 // request threads
  std::chrono::milliseconds header_timeout{10000};  // request line and headers, whole
  std::chrono::milliseconds keep_alive{5000};       // idle between two requests
  std::chrono::milliseconds read_timeout{10000};    // one read; the grace before min_rate
  std::chrono::milliseconds write_timeout{30000};   // one write
  std::uint64_t min_rate = 4096;                    // bytes/s of bodies and responses; 0: none
  std::size_t buffered_body_bytes = 64 << 10;       // bodies read before a thread is taken
  std::size_t max_header_bytes = 64 << 10;          // beyond: 431
  std::size_t max_connections = 2048;
  std::size_t keep_alive_max = 100;  // requests per connection
};

struct ConnectionStats {
  std::uint64_t open = 0;       // connections now, held by the reactor or a request thread
  std::uint64_t busy = 0;       // of which on a request thread
  std::uint64_t timed_out = 0;  // cut off: headers late, a body or a response too slow
  std::uint64_t evicted = 0;    // closed to stay within max_connections
};

class Connections;

class ConnectionServer : public httplib::Server {
 public:
  explicit ConnectionServer(const ConnectionOptions& options);
  ~ConnectionServer() override;
  ConnectionStats stats() const;

 private:
  friend class Connections;
  // httplib's accept loop calls this for each accepted socket (through the task queue, on
  // the accept thread itself): the socket goes to the reactor.
  bool process_and_close_socket(socket_t sock) override;
  bool serve_request(httplib::Stream& stream, bool close_connection, bool& connection_closed);
  std::unique_ptr<Connections> connections_;
};

// On a request thread, while a handler runs: true when the client has closed (or reset) its
// connection, so that it will never read the answer (as nginx, a half-close counts as gone).
bool client_gone();

// On a request thread: why reading the current request was cut off (a body slower than the
// minimum rate, or no byte for the read timeout), or empty when it was not.
std::string request_cut_off_reason();

}  // namespace penumbra::http
