// Prometheus metrics of the daemon: counters, gauges and fixed-bucket histograms, written in
// the text exposition format. Thread-safe.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>

namespace penumbra::service {

class Histogram {
 public:
  // Upper bounds in milliseconds: previews are ~10-50 ms, full frames 50-500 ms on lavapipe.
  static constexpr std::array<double, 12> kBounds = {1,   2,   5,   10,   20,   50,
                                                     100, 200, 500, 1000, 2000, 5000};
  void observe(double ms);
  std::string text(const std::string& name, const std::string& help) const;

 private:
  mutable std::mutex mutex_;
  std::array<std::uint64_t, kBounds.size() + 1> counts_{};
  double sum_ = 0.0;
  std::uint64_t count_ = 0;
};

struct Metrics {
  Histogram render_ms, encode_ms, queue_ms, request_ms, estimate_ms;
  std::atomic<std::uint64_t> frame_cache_hits{0}, frame_cache_misses{0};
  std::atomic<std::uint64_t> superseded{0}, rejected_queue_full{0}, deadline_exceeded{0};
  // Frames not rendered, or cancelled while rendering, because their request gave up (its
  // deadline passed or its client left).
  std::atomic<std::uint64_t> frames_abandoned{0};
  // Volumes uploaded to the device while the worker was idle: a series' next frames
  // (volume.series), and the full volumes behind preview copies' frames.
  std::atomic<std::uint64_t> volumes_prefetched{0};
  // Preview frames shown from a volume's low-resolution copy (quality.preview).
  std::atomic<std::uint64_t> frames_from_copy{0};
  // Low-resolution copies written for volumes stored without one (before copies were kept).
  std::atomic<std::uint64_t> copies_written{0};
  // Full frames whose error estimate was made on the volume's low-resolution copy while the
  // volume was read (Renderer::plan_on_copy), then verified on the volume.
  std::atomic<std::uint64_t> estimates_on_copy{0};
  // Requests by route and status: "route|status" -> count.
  void count_request(const std::string& route, int status);
  std::string requests_text() const;
  // Rendered frames by what they modelled (DESIGN.md: the choice is reported in /metrics).
  void count_frame(const std::string& phase_path, bool light_pass, bool preintegrated,
                   bool space_skipping, const std::string& precision);
  std::string frames_text() const;

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::uint64_t> requests_;
  std::map<std::string, std::uint64_t> frames_;  // label set -> count
};

}  // namespace penumbra::service
