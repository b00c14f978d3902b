// Private to server/http: the bytes of request bodies being received at once.
//
// httplib reads a whole body into memory before its handler runs, so with many request
// threads the memory they hold is threads x --max-body-mib at worst. A request reserves its
// Content-Length (the limit for a chunked body) once its headers are read, before its body is.
// Past the budget it waits for room (back-pressure: its body stays in the client's socket,
// which TCP flow control stalls); if no room comes within the wait it is refused with 503 and
// Retry-After. A reservation is given back when the handler has run, when reading the body
// failed, or at the latest when the same request thread starts its next request (a thread
// serves one request at a time, so one reservation per thread).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>

namespace penumbra::http {

class BodyBudget {
 public:
  explicit BodyBudget(std::uint64_t limit_bytes) : limit_(limit_bytes) {}

  // Gives back this thread's reservation, then reserves `bytes` for it, waiting up to `wait`
  // for room; false (and nothing reserved) if there was none. A body larger than the whole
  // limit is admitted when nothing else is being received, so that none waits for ever.
  // `waited` counts the reservations that had to wait.
  bool reserve(std::uint64_t bytes, std::chrono::milliseconds wait,
               std::atomic<std::uint64_t>& waited) {
    release();
    if (bytes == 0) return true;
    std::unique_lock lock(mutex_);
    if (used_ != 0 && used_ + bytes > limit_) ++waited;
    const bool room =
        room_.wait_for(lock, wait, [&] { return used_ == 0 || used_ + bytes <= limit_; });
    if (!room) return false;
    used_ += bytes;
    held() = bytes;
    return true;
  }

  // Gives back this thread's reservation (none: nothing happens).
  void release() {
    std::uint64_t& bytes = held();
    if (bytes == 0) return;
    {
      std::lock_guard lock(mutex_);
      used_ -= bytes;
    }
    bytes = 0;
    room_.notify_all();
  }

  std::uint64_t used() const {
    std::lock_guard lock(mutex_);
    return used_;
  }
  std::uint64_t limit() const { return limit_; }

 private:
  // One daemon has one HttpServer, and so one budget: a thread's reservation is its own.
  static std::uint64_t& held() {
    thread_local std::uint64_t bytes = 0;
    return bytes;
  }
  const std::uint64_t limit_;
  mutable std::mutex mutex_;
  std::condition_variable room_;
  std::uint64_t used_ = 0;
};

}  // namespace penumbra::http
