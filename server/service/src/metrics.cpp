#include "penumbra/service/metrics.h"

#include <sstream>

namespace penumbra::service {

void Histogram::observe(double ms) {
  std::lock_guard lock(mutex_);
  std::size_t i = 0;
  while (i < kBounds.size() && ms > kBounds[i]) ++i;
  ++counts_[i];
  sum_ += ms;
  ++count_;
}

std::string Histogram::text(const std::string& name, const std::string& help) const {
  std::lock_guard lock(mutex_);
  std::ostringstream s;
  s << "# HELP " << name << " " << help << "\n# TYPE " << name << " histogram\n";
  std::uint64_t cumulative = 0;
  for (std::size_t i = 0; i < kBounds.size(); ++i) {
    cumulative += counts_[i];
    s << name << "_bucket{le=\"" << kBounds[i] << "\"} " << cumulative << "\n";
  }
  cumulative += counts_[kBounds.size()];
  s << name << "_bucket{le=\"+Inf\"} " << cumulative << "\n";
  s << name << "_sum " << sum_ << "\n" << name << "_count " << count_ << "\n";
  return s.str();
}

void Metrics::count_request(const std::string& route, int status) {
  std::lock_guard lock(mutex_);
  ++requests_[route + "|" + std::to_string(status)];
}

void Metrics::count_frame(const std::string& phase_path, bool light_pass, bool preintegrated,
                          bool space_skipping, const std::string& precision) {
  const auto on = [](bool b) { return b ? "on" : "off"; };
  std::lock_guard lock(mutex_);
  ++frames_["phase_path=\"" + phase_path + "\",light_pass=\"" + on(light_pass) +
            "\",preintegrated=\"" + on(preintegrated) + "\",space_skipping=\"" +
            on(space_skipping) + "\",precision=\"" + precision + "\""];
}

std::string Metrics::frames_text() const {
  std::lock_guard lock(mutex_);
  std::ostringstream s;
  s << "# HELP penumbra_frames_total Rendered frames by what they modelled.\n"
    << "# TYPE penumbra_frames_total counter\n";
  for (const auto& [labels, count] : frames_)
    s << "penumbra_frames_total{" << labels << "} " << count << "\n";
  return s.str();
}

std::string Metrics::requests_text() const {
  std::lock_guard lock(mutex_);
  std::ostringstream s;
  s << "# HELP penumbra_http_requests_total HTTP requests by route and status.\n"
    << "# TYPE penumbra_http_requests_total counter\n";
  for (const auto& [key, count] : requests_) {
    auto bar = key.find('|');
    s << "penumbra_http_requests_total{route=\"" << key.substr(0, bar) << "\",status=\""
      << key.substr(bar + 1) << "\"} " << count << "\n";
  }
  return s.str();
}

}  // namespace penumbra::service
