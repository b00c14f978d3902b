// Private to server/http: the progress of named uploads (POST /v1/volumes?upload=name), which
// GET /v1/volumes/{name} answers while each loads and for a while after it ends.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "penumbra/formats/loaders.h"  // VolumeSink
#include "penumbra/protocol/api.h"

namespace penumbra::http {

class UploadBoard;

// One upload's record, written by the request that carries it. Dropped without stored() or
// failed() (the client went away, or httplib refused the body), it is recorded as failed.
class UploadTicket {
 public:
  ~UploadTicket();
  UploadTicket(const UploadTicket&) = delete;
  UploadTicket& operator=(const UploadTicket&) = delete;
  void received(std::uint64_t bytes);  // more of the body arrived
  void decoding(int slices);           // a volume of `slices` slices begins
  void slice_written();
  void finishing();
  void volume_stored(const std::string& id);  // one more volume stored; the upload goes on
  void stored();                              // the upload ended well
  void failed(const Error& error);

 private:
  friend class UploadBoard;
  UploadTicket(UploadBoard& board, std::string name);
  void update(const auto& change);
  UploadBoard& board_;
  std::string name_;
  bool ended_ = false;
};

// Passes a volume's slices on to `next`, counting them on the ticket.
class ProgressSink : public formats::VolumeSink {
 public:
  ProgressSink(formats::VolumeSink& next, UploadTicket& ticket) : next_(next), ticket_(ticket) {}
  Status begin(const std::array<int, 3>& dims, const std::array<double, 3>& spacing,
               formats::Dtype dtype) override;
  Status write(std::span<const float> slice) override;

 private:
  formats::VolumeSink& next_;
  UploadTicket& ticket_;
};

// Thread-safe. Holds every upload in progress and, for kKeepEnded after it ends, the record of
// each that ended, at most kMaxRecords in all (the oldest ended ones go first).
class UploadBoard {
 public:
  static constexpr std::chrono::minutes kKeepEnded{10};
  static constexpr std::size_t kMaxRecords = 1024;
  // A ticket for a new upload named `name` (protocol::check_upload_name holds). Errors:
  // "conflict" while another upload of that name is in progress; "busy" when kMaxRecords
  // uploads are in progress.
  Result<std::unique_ptr<UploadTicket>> begin(const std::string& name, std::uint64_t body_bytes);
  std::optional<protocol::UploadProgress> find(const std::string& name) const;
  std::size_t in_progress() const;

 private:
  friend class UploadTicket;
  struct Record {
    protocol::UploadProgress progress;
    std::chrono::steady_clock::time_point began, ended;
    bool active = true;
  };
  void prune(std::chrono::steady_clock::time_point now);  // mutex_ held
  mutable std::mutex mutex_;
  std::map<std::string, Record> records_;
};

}  // namespace penumbra::http
