// The daemon's connections (connections.h): a reactor thread that holds connections until a
// request has arrived, request threads that run httplib's parsing and routing on a Stream of
// our own (which enforces the rates), and the hand-back of kept-alive connections.
#include "connections.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>
#include <unordered_map>
#include <vector>

namespace penumbra::http {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

int ms_until(Clock::time_point t) {
  const auto ms = std::chrono::duration_cast<milliseconds>(t - Clock::now()).count();
  return int(std::clamp<long long>(ms + 1, 0, 1 << 30));  // +1: never wake just before
}

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string seconds_text(milliseconds ms) {
  const auto s = ms.count() / 1000.0;
  char text[32];
  std::snprintf(text, sizeof text, s == double(long(s)) ? "%.0f" : "%.1f", s);
  return text;
}

}  // namespace

// One client connection; owned by the reactor while it waits for a request, by a request
// thread while one is served.
struct Connection {
  int fd = -1;
  std::string buf;  // received bytes; those before `pos` are consumed
  std::size_t pos = 0;
  std::size_t scanned = 0;  // the header end was searched for up to here
  bool started = false;     // a byte of the next request has arrived
  bool peer_closed = false;
  Clock::time_point since;     // the current wait began (idle or collecting a request)
  Clock::time_point deadline;  // the reactor closes the connection then
  std::size_t requests = 0;
  std::size_t header_end = 0;  // of the request being served, an index into buf
  std::string remote_ip, local_ip;
  int remote_port = 0, local_port = 0;

  std::size_t pending() const { return buf.size() - pos; }
  void compact() {
    if (pos == 0) return;
    buf.erase(0, pos);
    scanned = scanned > pos ? scanned - pos : 0;
    header_end = header_end > pos ? header_end - pos : 0;
    pos = 0;
  }
};

namespace {

void close_connection(Connection& c) {
  if (c.fd < 0) return;
  ::shutdown(c.fd, SHUT_RDWR);
  ::close(c.fd);
  c.fd = -1;
}

void addresses(Connection& c) {
  const auto text = [](const sockaddr_storage& a, std::string& ip, int& port) {
    char host[INET6_ADDRSTRLEN] = "";
    if (a.ss_family == AF_INET) {
      const auto& in = reinterpret_cast<const sockaddr_in&>(a);
      ::inet_ntop(AF_INET, &in.sin_addr, host, sizeof host);
      port = ntohs(in.sin_port);
    } else if (a.ss_family == AF_INET6) {
      const auto& in6 = reinterpret_cast<const sockaddr_in6&>(a);
      ::inet_ntop(AF_INET6, &in6.sin6_addr, host, sizeof host);
      port = ntohs(in6.sin6_port);
    }
    ip = host;
  };
  sockaddr_storage a{};
  socklen_t length = sizeof a;
  if (::getpeername(c.fd, reinterpret_cast<sockaddr*>(&a), &length) == 0)
    text(a, c.remote_ip, c.remote_port);
  length = sizeof a;
  if (::getsockname(c.fd, reinterpret_cast<sockaddr*>(&a), &length) == 0)
    text(a, c.local_ip, c.local_port);
}

// A JSON error answer written by the reactor itself (no thread, no httplib), then closed.
void answer_and_close(Connection& c, int status, const char* reason, const std::string& code,
                      const std::string& message) {
  const std::string body =
      "{\"error\":{\"code\":\"" + code + "\",\"message\":\"" + message + "\",\"field\":null}}";
  const std::string text =
      "HTTP/1.1 " + std::to_string(status) + " " + reason +
      "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
      "\r\nConnection: close\r\n\r\n" + body;
  (void)::send(c.fd, text.data(), text.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  close_connection(c);
}

enum class Arrival { incomplete, complete, too_large };

}  // namespace

// The stream httplib reads a request from and writes its answer to: the connection's bytes
// first, then the socket, within the timeouts and the minimum rate.
class ConnectionStream : public httplib::Stream {
 public:
  ConnectionStream(Connection& c, const ConnectionOptions& o) : c_(c), o_(o) {
    begin_ = Clock::now();
  }

  bool is_readable() const override { return c_.pending() > 0 || wait(POLLIN, o_.read_timeout); }
  bool is_writable() const override { return failure_.empty() && wait(POLLOUT, o_.write_timeout); }

  ssize_t read(char* ptr, std::size_t size) override {
    if (c_.pending() == 0) {
      const ssize_t got = receive();
      if (got <= 0) return got;
    }
    const std::size_t n = std::min(size, c_.pending());
    std::memcpy(ptr, c_.buf.data() + c_.pos, n);
    const std::size_t end = c_.pos + n;
    if (end > c_.header_end) body_bytes_ += end - std::max(c_.pos, c_.header_end);
    c_.pos = end;
    if (c_.pos == c_.buf.size()) {
      c_.buf.clear();
      c_.pos = c_.scanned = c_.header_end = 0;
    }
    return ssize_t(n);
  }

  ssize_t write(const char* ptr, std::size_t size) override {
    if (!writing_) {
      writing_ = true;
      write_begin_ = Clock::now();
    }
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = ::send(c_.fd, ptr + done, size - done, MSG_NOSIGNAL);
      if (n > 0) {
        done += std::size_t(n);
        written_ += std::uint64_t(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        const auto now = Clock::now();
        auto limit = now + o_.write_timeout;
        if (o_.min_rate > 0) {
          const auto earned = write_begin_ + o_.read_timeout + rate_time(written_);
          if (now >= earned)
            return fail_write("the client read the response slower than the minimum rate");
          limit = std::min(limit, earned);
        }
        if (!wait_until(POLLOUT, limit))
          return fail_write("the client stopped reading the response");
        continue;
      }
      return -1;
    }
    return ssize_t(size);
  }

  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.remote_ip;
    port = c_.remote_port;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.local_ip;
    port = c_.local_port;
  }
  socket_t socket() const override { return c_.fd; }

  const std::string& failure() const { return failure_; }
  bool cut_off() const { return !failure_.empty(); }

 private:
  milliseconds rate_time(std::uint64_t bytes) const {
    return milliseconds(std::int64_t(bytes * 1000 / std::max<std::uint64_t>(o_.min_rate, 1)));
  }

  // Appends what the socket has to the buffer: > 0 bytes, 0 at the end of the stream, -1 on
  // an error or when the client is too slow (failure_ says which).
  ssize_t receive() {
    for (;;) {
      char chunk[64 << 10];
      const ssize_t n = ::recv(c_.fd, chunk, sizeof chunk, 0);
      if (n > 0) {
        c_.buf.append(chunk, std::size_t(n));
        return n;
      }
      if (n == 0) {
        c_.peer_closed = true;
        return 0;
      }
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) return -1;
      const auto now = Clock::now();
      auto limit = now + o_.read_timeout;
      bool by_rate = false;
      if (o_.min_rate > 0) {
        const auto earned = begin_ + o_.read_timeout + rate_time(body_bytes_);
        if (earned < limit) {
          limit = earned;
          by_rate = true;
        }
      }
      if (now < limit && wait_until(POLLIN, limit)) continue;
      char rate[32];
      std::snprintf(rate, sizeof rate, "%g", double(o_.min_rate) / 1024.0);
      failure_ = by_rate
                     ? std::string("the request body arrived slower than ") + rate +
                           " KiB/s on average (the daemon's minimum rate)"
                     : "no byte of the request arrived for " + seconds_text(o_.read_timeout) + " s";
      return -1;
    }
  }

  ssize_t fail_write(const char* why) {
    failure_ = why;
    return -1;
  }

  bool wait(short events, milliseconds timeout) const {
    return wait_until(events, Clock::now() + timeout);
  }
  bool wait_until(short events, Clock::time_point limit) const {
    for (;;) {
      pollfd p{c_.fd, events, 0};
      const int r = ::poll(&p, 1, ms_until(limit));
      if (r > 0) return true;  // readable, writable, or an error the next call reports
      if (r < 0 && errno == EINTR) continue;
      return false;
    }
  }

  Connection& c_;
  const ConnectionOptions& o_;
  Clock::time_point begin_, write_begin_;
  bool writing_ = false;
  std::uint64_t body_bytes_ = 0, written_ = 0;
  std::string failure_;
};

namespace {
thread_local Connection* current_connection = nullptr;
thread_local ConnectionStream* current_stream = nullptr;
}  // namespace

bool client_gone() {
  if (!current_connection || current_connection->fd < 0) return false;
  if (current_connection->peer_closed) return true;
  pollfd p{current_connection->fd, POLLRDHUP, 0};
  return ::poll(&p, 1, 0) > 0 && (p.revents & (POLLRDHUP | POLLHUP | POLLERR)) != 0;
}

std::string request_cut_off_reason() {
  return current_stream ? current_stream->failure() : std::string();
}

class Connections {
 public:
  Connections(ConnectionServer& server, const ConnectionOptions& options)
      : server_(server), o_(within_descriptors(options)) {
    epoll_ = ::epoll_create1(EPOLL_CLOEXEC);
    wake_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    epoll_event e{};
    e.events = EPOLLIN;
    e.data.fd = wake_;
    ::epoll_ctl(epoll_, EPOLL_CTL_ADD, wake_, &e);
    reactor_ = std::thread([this] { react(); });
    for (int i = 0; i < std::max(1, o_.threads); ++i) workers_.emplace_back([this] { work(); });
  }

  ~Connections() {
    stop();
    ::close(epoll_);
    ::close(wake_);
  }

  // From the accept thread.
  void add(int fd) {
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
    auto c = std::make_unique<Connection>();
    c->fd = fd;
    c->since = Clock::now();
    c->deadline = c->since + o_.header_timeout;  // a new connection owes a request
    addresses(*c);
    ++open_;
    to_reactor(std::move(c));
  }

  // Stops: connections waiting for a request are closed, requests being served finish.
  void stop() {
    std::call_once(stop_once_, [this] {
      {
        std::lock_guard lock(mutex_);
        stopping_ = true;
      }
      wake();
      reactor_.join();
      work_cv_.notify_all();
      for (auto& t : workers_) t.join();
    });
  }

  ConnectionStats stats() const {
    ConnectionStats s;
    s.open = open_;
    s.busy = busy_;
    s.timed_out = timed_out_;
    s.evicted = evicted_;
    return s;
  }

 private:
  void wake() {
    const std::uint64_t one = 1;
    (void)!::write(wake_, &one, sizeof one);
  }

  // Hands a connection to the reactor (closed instead once the reactor has stopped).
  void to_reactor(std::unique_ptr<Connection> c) {
    {
      std::lock_guard lock(mutex_);
      if (!reactor_done_) {
        incoming_.push_back(std::move(c));
        c = nullptr;
      }
    }
    if (c) {
      close_connection(*c);
      --open_;
      return;
    }
    wake();
  }

  void drop(Connection& c) {
    if (c.fd >= 0) ::epoll_ctl(epoll_, EPOLL_CTL_DEL, c.fd, nullptr);
    close_connection(c);
  }

  // Whether the connection holds a whole request (headers, and the body if it is small).
  Arrival arrival(Connection& c) {
    if (c.pending() == 0) return Arrival::incomplete;
    const std::size_t from = std::max(c.pos, c.scanned >= 3 ? c.scanned - 3 : 0);
    std::size_t end = std::string::npos;
    for (std::size_t i = from; i + 1 < c.buf.size(); ++i) {
      if (c.buf[i] != '\n') continue;
      if (c.buf[i + 1] == '\n') {
        end = i + 2;
        break;
      }
      if (i + 2 < c.buf.size() && c.buf[i + 1] == '\r' && c.buf[i + 2] == '\n') {
        end = i + 3;
        break;
      }
    }
    if (end == std::string::npos) {
      c.scanned = c.buf.size();
      return c.pending() > o_.max_header_bytes ? Arrival::too_large : Arrival::incomplete;
    }
    if (end - c.pos > o_.max_header_bytes) return Arrival::too_large;
    c.header_end = end;
    // Content-Length, Transfer-Encoding and Expect decide whether the body is waited for.
    std::size_t content_length = 0;
    bool stream_body = false;
    std::size_t line = c.buf.find('\n', c.pos) + 1;  // past the request line
    while (line < end) {
      std::size_t eol = c.buf.find('\n', line);
      if (eol == std::string::npos || eol >= end) break;
      const std::string text = c.buf.substr(line, eol - line);
      line = eol + 1;
      const std::size_t colon = text.find(':');
      if (colon == std::string::npos) continue;
      const std::string name = lower(text.substr(0, colon));
      std::string value = text.substr(colon + 1);
      value.erase(0, value.find_first_not_of(" \t"));
      while (!value.empty() && (value.back() == '\r' || value.back() == ' ')) value.pop_back();
      if (name == "transfer-encoding" || name == "expect") {
        stream_body = true;
      } else if (name == "content-length") {
        char* stop = nullptr;
        const unsigned long long n = std::strtoull(value.c_str(), &stop, 10);
        if (value.empty() || *stop != '\0') stream_body = true;  // httplib answers it
        content_length = std::size_t(std::min<unsigned long long>(n, SIZE_MAX / 2));
      }
    }
    if (stream_body || content_length > o_.buffered_body_bytes) return Arrival::complete;
    if (c.buf.size() - end >= content_length) return Arrival::complete;
    // A small body still on its way: the request may take its header time plus the body's.
    c.deadline = std::max(c.deadline, c.since + o_.header_timeout + rate_time(content_length));
    return Arrival::incomplete;
  }

  // At most as many connections as file descriptors allow (less some for the data files).
  static ConnectionOptions within_descriptors(ConnectionOptions o) {
    rlimit limit{};
    if (::getrlimit(RLIMIT_NOFILE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY)
      o.max_connections =
          std::min<std::size_t>(o.max_connections, std::max<rlim_t>(limit.rlim_cur, 128) - 64);
    return o;
  }

  milliseconds rate_time(std::uint64_t bytes) const {
    if (o_.min_rate == 0) return milliseconds(0);
    return milliseconds(std::int64_t(bytes * 1000 / o_.min_rate));
  }

  // The reactor's decision after bytes arrived (or a connection came back).
  void evaluate(std::unique_ptr<Connection>& owned) {
    Connection& c = *owned;
    if (!c.started && c.pending() > 0) {
      c.started = true;
      c.since = Clock::now();
      c.deadline = c.since + o_.header_timeout;
    }
    const Arrival a = arrival(c);
    if (a == Arrival::too_large) {
      ++timed_out_;
      ::epoll_ctl(epoll_, EPOLL_CTL_DEL, c.fd, nullptr);
      answer_and_close(
          c, 431, "Request Header Fields Too Large", "headers_too_large",
          "the request's headers exceed " + std::to_string(o_.max_header_bytes / 1024) + " KiB");
      owned.reset();
      --open_;
      return;
    }
    if (a == Arrival::complete) {
      ::epoll_ctl(epoll_, EPOLL_CTL_DEL, c.fd, nullptr);
      {
        std::lock_guard lock(mutex_);
        work_.push_back(std::move(owned));
      }
      work_cv_.notify_one();
      return;
    }
    if (c.peer_closed) {  // the client is gone before its request was whole
      drop(c);
      owned.reset();
      --open_;
    }
  }

  void react() {
    std::unordered_map<int, std::unique_ptr<Connection>> held;
    std::vector<epoll_event> events(256);
    for (;;) {
      int timeout = 1000;
      for (const auto& [fd, c] : held) timeout = std::min(timeout, ms_until(c->deadline));
      const int n = ::epoll_wait(epoll_, events.data(), int(events.size()), timeout);
      std::deque<std::unique_ptr<Connection>> incoming;
      bool stopping = false;
      {
        std::lock_guard lock(mutex_);
        incoming.swap(incoming_);
        stopping = stopping_;
        if (stopping) reactor_done_ = true;
      }
      if (stopping) {
        for (auto& [fd, c] : held) drop(*c), --open_;
        for (auto& c : incoming) close_connection(*c), --open_;
        return;
      }
      for (int i = 0; i < n; ++i) {
        const int fd = events[i].data.fd;
        if (fd == wake_) {
          std::uint64_t count;
          while (::read(wake_, &count, sizeof count) > 0) {
          }
          continue;
        }
        auto it = held.find(fd);
        if (it == held.end()) continue;
        Connection& c = *it->second;
        bool alive = true;
        for (;;) {  // drain the socket, within what a request may hold
          char chunk[16 << 10];
          const ssize_t got = ::recv(fd, chunk, sizeof chunk, 0);
          if (got > 0) {
            c.buf.append(chunk, std::size_t(got));
            if (c.pending() > o_.max_header_bytes + o_.buffered_body_bytes) break;
            continue;
          }
          if (got == 0)
            c.peer_closed = true;
          else if (errno == EINTR)
            continue;
          else if (errno != EAGAIN && errno != EWOULDBLOCK)
            alive = false;
          break;
        }
        if (!alive) {
          drop(c);
          held.erase(it);
          --open_;
          continue;
        }
        evaluate(it->second);
        if (!it->second) held.erase(it);
      }
      for (auto& c : incoming) {
        const int fd = c->fd;
        if (held.size() + busy_ >= o_.max_connections) evict(held);
        epoll_event e{};
        e.events = EPOLLIN | EPOLLRDHUP;
        e.data.fd = fd;
        if (::epoll_ctl(epoll_, EPOLL_CTL_ADD, fd, &e) != 0) {
          close_connection(*c);
          --open_;
          continue;
        }
        auto [it, _] = held.emplace(fd, std::move(c));
        if (it->second->pending() > 0) {  // back with the start of the next request
          evaluate(it->second);
          if (!it->second) held.erase(it);
        }
      }
      const auto now = Clock::now();
      for (auto it = held.begin(); it != held.end();) {
        Connection& c = *it->second;
        if (c.deadline > now) {
          ++it;
          continue;
        }
        ::epoll_ctl(epoll_, EPOLL_CTL_DEL, c.fd, nullptr);
        if (c.started) {
          ++timed_out_;
          answer_and_close(c, 408, "Request Timeout", "request_timeout",
                           "the request did not arrive whole within " +
                               seconds_text(milliseconds(std::chrono::duration_cast<milliseconds>(
                                   c.deadline - c.since))) +
                               " s of its first byte");
        } else {
          close_connection(c);  // idle: keep-alive over
        }
        it = held.erase(it);
        --open_;
      }
    }
  }

  // Closes the held connection that has waited longest, to make room for a new one.
  void evict(std::unordered_map<int, std::unique_ptr<Connection>>& held) {
    auto oldest = held.end();
    for (auto it = held.begin(); it != held.end(); ++it)
      if (oldest == held.end() || it->second->since < oldest->second->since) oldest = it;
    if (oldest == held.end()) return;
    drop(*oldest->second);
    held.erase(oldest);
    --open_;
    ++evicted_;
  }

  void work() {
    for (;;) {
      std::unique_ptr<Connection> c;
      {
        std::unique_lock lock(mutex_);
        work_cv_.wait(lock, [&] { return stopping_ || !work_.empty(); });
        if (work_.empty()) return;  // stopping, and every request served
        c = std::move(work_.front());
        work_.pop_front();
      }
      ++busy_;
      serve(std::move(c));
      --busy_;
    }
  }

  void serve(std::unique_ptr<Connection> c) {
    bool keep = false;
    {
      ConnectionStream stream(*c, o_);
      current_connection = c.get();
      current_stream = &stream;
      bool stopping;
      {
        std::lock_guard lock(mutex_);
        stopping = stopping_;
      }
      const bool close = stopping || c->peer_closed || c->requests + 1 >= o_.keep_alive_max;
      bool closed = false;
      const bool ok = server_.serve_request(stream, close, closed);
      ++c->requests;
      if (stream.cut_off()) ++timed_out_;
      keep = ok && !closed && !close && !stream.cut_off() && !c->peer_closed;
      current_connection = nullptr;
      current_stream = nullptr;
    }
    if (!keep) {
      close_connection(*c);
      --open_;
      return;
    }
    c->compact();
    c->header_end = c->scanned = 0;
    c->started = false;
    c->since = Clock::now();
    c->deadline = c->since + o_.keep_alive;
    to_reactor(std::move(c));
  }

  ConnectionServer& server_;
  const ConnectionOptions o_;
  int epoll_ = -1, wake_ = -1;
  std::thread reactor_;
  std::vector<std::thread> workers_;

  std::mutex mutex_;  // guards the queues and flags below
  std::condition_variable work_cv_;
  std::deque<std::unique_ptr<Connection>> incoming_;  // new, or back from a request thread
  std::deque<std::unique_ptr<Connection>> work_;      // whole requests for the threads
  bool stopping_ = false, reactor_done_ = false;
  std::once_flag stop_once_;

  std::atomic<std::uint64_t> open_{0}, busy_{0}, timed_out_{0}, evicted_{0};
};

namespace {
// httplib's accept loop hands each socket to a task queue: this one runs the task on the
// accept thread itself, where process_and_close_socket passes the socket to the reactor.
class InlineQueue : public httplib::TaskQueue {
 public:
  explicit InlineQueue(Connections& connections) : connections_(connections) {}
  void enqueue(std::function<void()> fn) override { fn(); }
  void shutdown() override { connections_.stop(); }

 private:
  Connections& connections_;
};
}  // namespace

ConnectionServer::ConnectionServer(const ConnectionOptions& options)
    : connections_(std::make_unique<Connections>(*this, options)) {
  new_task_queue = [this] { return new InlineQueue(*connections_); };
}

ConnectionServer::~ConnectionServer() { connections_->stop(); }

ConnectionStats ConnectionServer::stats() const { return connections_->stats(); }

bool ConnectionServer::process_and_close_socket(socket_t sock) {
  connections_->add(sock);
  return true;
}

bool ConnectionServer::serve_request(httplib::Stream& stream, bool close_connection,
                                     bool& connection_closed) {
  return process_request(stream, close_connection, connection_closed, nullptr);
}

}  // namespace penumbra::http
