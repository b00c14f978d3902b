#include "uploads.h"

namespace penumbra::http {
namespace {
using Clock = std::chrono::steady_clock;
double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}
}  // namespace

UploadTicket::UploadTicket(UploadBoard& board, std::string name)
    : board_(board), name_(std::move(name)) {}

UploadTicket::~UploadTicket() {
  if (!ended_)
    failed({"client_closed",
            "the upload ended before its body arrived whole (the client went away, or the body "
            "broke a limit)",
            "body"});
}

void UploadTicket::update(const auto& change) {
  std::lock_guard lock(board_.mutex_);
  const auto it = board_.records_.find(name_);
  if (it != board_.records_.end()) change(it->second);
}

void UploadTicket::received(std::uint64_t bytes) {
  update([&](UploadBoard::Record& r) { r.progress.received_bytes += bytes; });
}

void UploadTicket::decoding(int slices) {
  update([&](UploadBoard::Record& r) {
    r.progress.state = "decoding";
    r.progress.slices = slices;
    r.progress.slices_written = 0;
  });
}

void UploadTicket::slice_written() {
  update([&](UploadBoard::Record& r) { ++r.progress.slices_written; });
}

void UploadTicket::finishing() {
  update([&](UploadBoard::Record& r) { r.progress.state = "finishing"; });
}

void UploadTicket::volume_stored(const std::string& id) {
  update([&](UploadBoard::Record& r) { r.progress.ids.push_back(id); });
}

void UploadTicket::stored() {
  ended_ = true;
  const auto now = Clock::now();
  update([&](UploadBoard::Record& r) {
    r.progress.state = "stored";
    r.active = false;
    r.ended = now;
    r.progress.elapsed_ms = ms_between(r.began, now);
  });
}

void UploadTicket::failed(const Error& error) {
  if (ended_) return;
  ended_ = true;
  const auto now = Clock::now();
  update([&](UploadBoard::Record& r) {
    r.progress.state = "failed";
    r.progress.error = error;
    r.active = false;
    r.ended = now;
    r.progress.elapsed_ms = ms_between(r.began, now);
  });
}

Status ProgressSink::begin(const std::array<int, 3>& dims, const std::array<double, 3>& spacing,
                           formats::Dtype dtype) {
  ticket_.decoding(dims[2]);
  return next_.begin(dims, spacing, dtype);
}

Status ProgressSink::write(std::span<const float> slice) {
  Status st = next_.write(slice);
  if (st) ticket_.slice_written();
  return st;
}

void UploadBoard::prune(Clock::time_point now) {
  for (auto it = records_.begin(); it != records_.end();)
    it = !it->second.active && now - it->second.ended > kKeepEnded ? records_.erase(it)
                                                                   : std::next(it);
  while (records_.size() >= kMaxRecords) {
    auto oldest = records_.end();
    for (auto it = records_.begin(); it != records_.end(); ++it)
      if (!it->second.active &&
          (oldest == records_.end() || it->second.ended < oldest->second.ended))
        oldest = it;
    if (oldest == records_.end()) return;  // every one is in progress
    records_.erase(oldest);
  }
}

Result<std::unique_ptr<UploadTicket>> UploadBoard::begin(const std::string& name,
                                                         std::uint64_t body_bytes) {
  const auto now = Clock::now();
  std::lock_guard lock(mutex_);
  prune(now);
  if (const auto it = records_.find(name); it != records_.end() && it->second.active)
    return Error{"conflict",
                 "an upload named \"" + name +
                     "\" is in progress; name this one otherwise, or wait until that one ends",
                 "upload"};
  if (records_.size() >= kMaxRecords)
    return Error{"busy",
                 std::to_string(kMaxRecords) +
                     " named uploads are in progress, the most the daemon follows; retry later",
                 "upload"};
  Record record;
  record.progress.upload = name;
  record.progress.state = "receiving";
  record.progress.body_bytes = body_bytes;
  record.began = now;
  records_[name] = std::move(record);
  return std::unique_ptr<UploadTicket>(new UploadTicket(*this, name));
}

std::optional<protocol::UploadProgress> UploadBoard::find(const std::string& name) const {
  std::lock_guard lock(mutex_);
  const auto it = records_.find(name);
  if (it == records_.end()) return std::nullopt;
  protocol::UploadProgress progress = it->second.progress;
  if (it->second.active) progress.elapsed_ms = ms_between(it->second.began, Clock::now());
  return progress;
}

std::size_t UploadBoard::in_progress() const {
  std::lock_guard lock(mutex_);
  std::size_t n = 0;
  for (const auto& [_, r] : records_) n += r.active ? 1 : 0;
  return n;
}

}  // namespace penumbra::http
