// /v1/volumes: upload (NRRD, NIfTI, DICOM file or zipped series, OpenVDB detected from content,
// or raw with dims/dtype/spacing/endian query parameters; `volume` picks a 4-D NIfTI file's
// volume), list, metadata, delete. Ids are content hashes. The upload's answer also says the
// format and, for a volume larger than the load limits, the source dims and the factor it was
// box-averaged by.
//
// An upload never holds its volume in memory: its values are written into the store as they
// are decoded (store::PendingVolume). A body over 32 MiB is not held either: it is streamed to
// a file in the store's tmp/ as it arrives and read back through a memory mapping whose pages
// are let go as the loaders pass them. Resident memory stays at a few slices of the volume,
// whatever its size (gzip NRRD and .nii.gz inflate their samples in memory; DICOM and OpenVDB
// are assembled in memory: GDCM and OpenVDB read whole slices and grids). A smaller body is
// read into memory, within the body budget, so that it needs no disk but its stored file.
//
// A DICOM SEG is a label map (formats::load_dicom_seg); ?grid=<id> places it into the grid of
// the volume it was drawn on. The answer and the metadata endpoint carry what a file says
// beyond its voxels (protocol::VolumeMeta: patient, segments).
//
// An upload named by ?upload=<name> has its progress on the UploadBoard: GET
// /v1/volumes/{name} answers it (protocol::UploadProgress) while it loads and after it ends.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>

#include "api.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/formats/mapped_file.h"
#include "penumbra/protocol/api.h"
#include "penumbra/protocol/scene.h"
#include "penumbra/store/volume_store.h"
#include "request_checks.h"

namespace penumbra::http {
namespace {

nlohmann::json info_json(const store::VolumeInfo& info, bool with_histogram) {
  protocol::VolumeDescription d;
  d.id = info.id;
  d.dims = info.dims;
  d.spacing = info.spacing;
  d.dtype = formats::to_string(info.dtype);
  d.range = {info.range[0], info.range[1]};
  d.voxels = info.voxels;
  d.file_bytes = info.file_bytes;
  if (with_histogram) {
    d.meta = info.meta;
    d.histogram = info.histogram;
    for (const auto& [value, voxels] : store::present_values(info))
      d.values.push_back({value, voxels});
  }
  return protocol::to_json(d);
}

std::optional<std::string> param(const httplib::Request& req, const char* name) {
  if (!req.has_param(name)) return std::nullopt;
  return req.get_param_value(name);
}

// Bodies up to this size are read into memory; larger ones are streamed to disk (BodyFile).
constexpr std::uint64_t kBodyInMemoryBytes = std::uint64_t(32) << 20;

// The upload's body, streamed into a file of its own (removed when this goes).
class BodyFile {
 public:
  BodyFile(std::filesystem::path path, std::uint64_t length)
      : path_(std::move(path)), length_(length) {}
  ~BodyFile() { ::unlink(path_.c_str()); }
  BodyFile(const BodyFile&) = delete;
  BodyFile& operator=(const BodyFile&) = delete;
  const std::filesystem::path& path() const { return path_; }

  // Reads the whole body into the file. false: the client went away, or the body broke a
  // limit (httplib answers those itself), or the disk failed (`error` says how).
  // `ticket`, where the upload is named, counts the bytes as they arrive.
  bool receive(const httplib::ContentReader& content, UploadTicket* ticket,
               std::optional<Error>& error) {
    const int fd = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd < 0) {
      error = io_error("cannot create", errno);
      return false;
    }
    // The whole length first: a full disk is one clean error before the body is read.
    const int reserved = ::posix_fallocate(fd, 0, off_t(length_));
    if (reserved != 0 && reserved != EOPNOTSUPP && reserved != EINVAL) {
      error = io_error("cannot reserve space for", reserved);
      ::close(fd);
      return false;
    }
    std::uint64_t bytes = 0;
    const bool read = content([&](const char* data, std::size_t length) {
      while (length > 0) {
        const ssize_t n = ::write(fd, data, length);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
          error = io_error("cannot write", n < 0 ? errno : EIO, bytes);
          return false;
        }
        data += n;
        length -= std::size_t(n);
        bytes += std::uint64_t(n);
        if (ticket) ticket->received(std::uint64_t(n));
      }
      return true;
    });
    if (::close(fd) != 0 && !error) error = io_error("cannot close", errno);
    return read && !error;
  }

 private:
  Error io_error(const char* what, int err, std::uint64_t received = 0) const {
    if (err == ENOSPC || err == EDQUOT) {
      char mib[64];
      std::snprintf(mib, sizeof mib, "%.2f MiB (%.2f MiB received)", double(length_) / 1048576.0,
                    double(received) / 1048576.0);
      return {"storage_full",
              std::string("the data directory has no space for the upload's body of ") + mib +
                  ": " + std::strerror(err),
              "body"};
    }
    return {"io_error", std::string(what) + " " + path_.string() + ": " + std::strerror(err),
            "body"};
  }
  std::filesystem::path path_;
  std::uint64_t length_;
};

}  // namespace

void add_volume_routes(httplib::Server& server, Api& api) {
  server.Post("/v1/volumes", [&api](const httplib::Request& req, httplib::Response& res,
                                    const httplib::ContentReader& content) {
    // A named upload's progress, from here on (a bad name is refused first, unrecorded).
    std::unique_ptr<UploadTicket> ticket;
    const auto fail = [&](const Error& error) {
      if (ticket) ticket->failed(error);
      send_error(res, error);
    };
    // A request refused before its body is read still has its body read (and dropped, as
    // httplib did when it read every body before the handler), so that the client, still
    // sending, gets the answer rather than a reset connection.
    const auto refuse = [&](const Error& error) {
      const auto drop = [](const char*, std::size_t) { return true; };
      if (req.is_multipart_form_data())
        (void)content([](const httplib::MultipartFormData&) { return true; }, drop);
      else
        (void)content(drop);
      fail(error);
    };
    // A body past --max-body-mib is refused before the query is looked at, as for every other
    // route (httplib drains it without passing it on).
    const std::uint64_t length =
        std::strtoull(req.get_header_value("Content-Length").c_str(), nullptr, 10);
    if (auto name = param(req, "upload")) {
      if (Status valid = protocol::check_upload_name(*name); !valid) return refuse(valid.error());
      auto began = api.uploads.begin(*name, length);
      if (!began) return refuse(began.error());
      ticket = std::move(*began);
    }
    if (length > api.options.max_body_bytes)
      return refuse(transport_error(413, api.options.max_body_bytes));
    for (const auto& [key, _] : req.params)
      if (key != "dims" && key != "dtype" && key != "spacing" && key != "endian" &&
          key != "volume" && key != "upload" && key != "grid")
        return refuse({"unknown_field",
                       "unknown query parameter '" + key +
                           "' (allowed: dims, dtype, spacing, endian, volume, upload, grid)",
                       key});
    formats::LoadOptions options;
    options.limits = api.service.load_limits();
    if (req.has_param("dims") || req.has_param("dtype")) {
      auto parsed =
          formats::parse_raw_params(param(req, "dims"), param(req, "dtype"), param(req, "spacing"),
                                    param(req, "endian"), options.limits);
      if (!parsed) return refuse(parsed.error());
      options.raw = *parsed;
    }
    // volume=all: every volume of a 4-D NIfTI, each stored, answered as a series (the ids in
    // order: a scene's volume.series).
    bool all = false;
    if (auto index = param(req, "volume")) {
      const auto* end = index->data() + index->size();
      const auto [ptr, ec] = std::from_chars(index->data(), end, options.volume_index);
      all = *index == "all";
      if (!all && (ec != std::errc{} || ptr != end || options.volume_index < 0))
        return refuse({"invalid_value",
                       "volume \"" + *index +
                           "\" is not a volume index (0, 1, ...) or \"all\" (a 4-D NIfTI's "
                           "volumes as a series)",
                       "volume"});
      if (all) options.volume_index = 0;
    }
    // grid=<id>: a DICOM SEG placed into the grid of the volume it was drawn on, which must say
    // where it lies in the patient (a DICOM series stored before).
    if (auto grid = param(req, "grid")) {
      const auto target = store::is_volume_id(*grid) ? api.service.volumes().info(*grid)
                                                     : std::optional<store::VolumeInfo>{};
      if (!target)
        return refuse({"not_found",
                       store::is_volume_id(*grid)
                           ? "grid names volume " + *grid + ", which this store does not hold"
                           : std::string("grid must be a volume id (64 lowercase hex)"),
                       "grid"});
      if (!target->meta.patient)
        return refuse({"invalid_value",
                       "grid volume " + *grid +
                           " does not say where it lies in the patient (it was not loaded from a "
                           "DICOM series or image with ImagePositionPatient)",
                       "grid"});
      options.grid =
          formats::SegmentationGrid{target->dims, target->spacing, *target->meta.patient};
    }
    if (req.is_multipart_form_data())
      return refuse({"unsupported_media_type",
                     "send the volume file itself as the body, not a multipart form", "body"});
    store::VolumeStore& volumes = api.service.volumes();
    auto first = volumes.begin_put();
    if (!first) return refuse(first.error());
    // A small body is read into memory (within the body budget, as every other body), so that
    // an upload needs no more disk than its stored file; a large one goes to a file of its own.
    std::string in_memory;
    std::optional<BodyFile> on_disk;
    std::optional<formats::MappedFile> mapped;
    if (length <= kBodyInMemoryBytes) {
      in_memory.reserve(std::size_t(length));
      if (!content([&](const char* data, std::size_t n) {
            in_memory.append(data, n);
            if (ticket) ticket->received(n);
            return true;
          }))
        return;  // httplib answers (limits), or the client has gone
    } else {
      on_disk.emplace(volumes.temp_path("upload"), length);
      std::optional<Error> failed;
      if (!on_disk->receive(content, ticket.get(), failed)) {
        if (failed) fail(*failed);
        return;  // otherwise httplib answers (limits) or the client has gone
      }
      auto file = formats::MappedFile::open(on_disk->path(), "body");
      if (!file) return fail(file.error());
      mapped.emplace(std::move(*file));
    }
    const std::span<const std::uint8_t> bytes =
        mapped
            ? mapped->bytes()
            : std::span(reinterpret_cast<const std::uint8_t*>(in_memory.data()), in_memory.size());
    // One volume of the body into the store: its pages let go as it is read, where mapped.
    const auto store_one = [&](std::unique_ptr<store::PendingVolume> pending, int index,
                               bool& created, nlohmann::json& source) -> Result<store::VolumeInfo> {
      std::optional<formats::ReleasingSink> releasing;
      if (mapped) releasing.emplace(*pending, *mapped);
      formats::VolumeSink* sink =
          mapped ? static_cast<formats::VolumeSink*>(&*releasing) : pending.get();
      std::optional<ProgressSink> counted;
      if (ticket) sink = &counted.emplace(*sink, *ticket);
      options.sink = sink;
      options.volume_index = index;
      auto volume = formats::load_volume_bytes(bytes, options);
      if (!volume) return volume.error();
      if (all && volume->format.rfind("nifti", 0) != 0)
        return Error{"invalid_value",
                     "volume=all reads the volumes of a 4-D NIfTI; this body is " + volume->format +
                         " (leave volume out)",
                     "volume"};
      source = {{"format", volume->format},
                {"source_dtype", volume->source_dtype.empty()
                                     ? std::string(formats::to_string(volume->dtype))
                                     : volume->source_dtype},
                {"source_dims", volume->source_dims[0] > 0 ? volume->source_dims : volume->dims},
                {"downsample", volume->downsample}};
      if (ticket) ticket->finishing();
      pending->set_meta(volume->meta);
      auto stored = volumes.commit(std::move(pending), &created);
      if (stored && ticket) ticket->volume_stored(stored->id);
      return stored;
    };
    bool created = false;
    nlohmann::json source;
    auto info = store_one(std::move(*first), options.volume_index, created, source);
    if (!info) return fail(info.error());
    if (!all) {
      if (ticket) ticket->stored();
      res.set_header("Location", "/v1/volumes/" + info->id);
      nlohmann::json answer = info_json(*info, false);
      answer.update(protocol::to_json(info->meta));
      answer.update(source);
      return send_json(res, created ? 201 : 200, answer);
    }
    nlohmann::json series = nlohmann::json::array({info->id});
    nlohmann::json frames = nlohmann::json::array({info_json(*info, false)});
    bool any_created = created;
    for (int index = 1;; ++index) {
      auto pending = volumes.begin_put();
      if (!pending) return fail(pending.error());
      auto next = store_one(std::move(*pending), index, created, source);
      if (!next && next.error().code == "out_of_range" && next.error().field == "volume") break;
      if (!next) return fail(next.error());
      if (index >= protocol::kMaxSeriesFrames)
        return fail({"too_large",
                     "the file holds more than " + std::to_string(protocol::kMaxSeriesFrames) +
                         " volumes, the most a series has",
                     "volume"});
      series.push_back(next->id);
      frames.push_back(info_json(*next, false));
      any_created = any_created || created;
    }
    source.erase("source_dims");
    nlohmann::json answer = {{"series", std::move(series)}, {"volumes", std::move(frames)}};
    answer.update(source);
    if (ticket) ticket->stored();
    send_json(res, any_created ? 201 : 200, answer);
  });

  server.Get("/v1/volumes", [&api](const httplib::Request&, httplib::Response& res) {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& info : api.service.volumes().list()) list.push_back(info_json(info, false));
    send_json(res, 200, list);
  });

  server.Get("/v1/volumes/([^/]+)", [&api](const httplib::Request& req, httplib::Response& res) {
    const std::string id = req.matches[1];
    // Not a volume id: an upload's name, whose progress this answers (upload names and
    // volume ids never share a form: protocol::check_upload_name).
    if (!store::is_volume_id(id)) {
      if (auto progress = api.uploads.find(id)) return send_json(res, 200, to_json(*progress));
      // Only a name of the allowed alphabet is echoed.
      return send_error(res,
                        {"not_found",
                         protocol::check_upload_name(id)
                             ? "no upload named \"" + id + "\" in progress or ended in the last " +
                                   std::to_string(UploadBoard::kKeepEnded.count()) +
                                   " minutes, and it is not a volume id (64 lowercase hex)"
                             : std::string("no volume with id (malformed id)"),
                         "id"});
    }
    auto info = api.service.volumes().info(id);
    if (!info) return send_error(res, {"not_found", "no volume with id " + id, "id"});
    send_json(res, 200, info_json(*info, true));
  });

  server.Delete("/v1/volumes/([^/]+)", [&api](const httplib::Request& req, httplib::Response& res) {
    Status st = api.service.volumes().remove(req.matches[1]);
    if (!st) return send_error(res, st.error());
    res.status = 204;
  });
}

}  // namespace penumbra::http
