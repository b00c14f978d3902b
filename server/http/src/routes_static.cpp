// The browser client (clients/web) at `/`: the files under HttpOptions::web_root, GET and HEAD
// only, index.html for `/`. No path leaves the root: `..`, `.` and empty segments, backslashes
// and NUL bytes are refused before the file system is asked (httplib has already decoded %2e and
// %2f by then), and the resolved path (symlinks followed, std::filesystem::weakly_canonical)
// must still lie under the canonical root. Files answer with their Content-Type, a strong ETag
// over their bytes (If-None-Match: 304) and Cache-Control: no-cache, so an edited file is
// picked up on the next load without a stale copy in between. Anything else is the JSON 404.
#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string_view>
#include <system_error>

#include "api.h"

namespace penumbra::http {
namespace {

namespace fs = std::filesystem;

// Larger files are not part of the client; refusing them bounds the memory of one request.
constexpr std::uintmax_t kMaxStaticBytes = 32ull << 20;

std::string_view content_type(const fs::path& file) {
  static constexpr std::array<std::pair<std::string_view, std::string_view>, 14> kTypes = {{
      {".html", "text/html; charset=utf-8"},
      {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},
      {".json", "application/json"},
      {".svg", "image/svg+xml"},
      {".png", "image/png"},
      {".jpg", "image/jpeg"},
      {".jpeg", "image/jpeg"},
      {".webp", "image/webp"},
      {".ico", "image/x-icon"},
      {".txt", "text/plain; charset=utf-8"},
      {".md", "text/plain; charset=utf-8"},
      {".wasm", "application/wasm"},
  }};
  const std::string ext = file.extension().string();
  for (const auto& [suffix, type] : kTypes)
    if (ext == suffix) return type;
  return "application/octet-stream";
}

// The request path as a relative path of plain segments, or empty when it names anything
// else (a parent, the current directory, an empty segment, a backslash or a NUL byte).
std::optional<fs::path> relative_request_path(const std::string& path) {
  if (path.empty() || path[0] != '/') return std::nullopt;
  if (path == "/") return fs::path("index.html");
  fs::path out;
  std::size_t start = 1;
  while (start <= path.size()) {
    std::size_t end = path.find('/', start);
    if (end == std::string::npos) end = path.size();
    const std::string_view segment(path.data() + start, end - start);
    // A trailing slash names a folder: its index.html.
    if (segment.empty() && end == path.size() && !out.empty()) {
      out /= "index.html";
      break;
    }
    if (segment.empty() || segment == "." || segment == ".." ||
        segment.find_first_of(std::string_view("\\\0", 2)) != std::string_view::npos)
      return std::nullopt;
    out /= std::string(segment);
    start = end + 1;
  }
  return out;
}

// FNV-1a over the bytes: a strong validator for files of the client's size.
std::string etag_of(const std::string& bytes) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) h = (h ^ c) * 1099511628211ull;
  char buf[24];
  std::snprintf(buf, sizeof buf, "\"%016llx\"", static_cast<unsigned long long>(h));
  return buf;
}

Error no_such_file(const std::string& path) {
  return {"not_found", "no such file or endpoint: " + path, ""};
}

// The file under `root` that `path` names, or an error (not_found for everything a client
// could have asked for wrongly: traversal attempts look the same as missing files).
Result<fs::path> resolve(const fs::path& root, const std::string& path) {
  std::error_code ec;
  const fs::path base = fs::canonical(root, ec);
  if (ec || !fs::is_directory(base, ec))
    return Error{"not_found",
                 "the browser client is not installed on this daemon (no web root; see "
                 "--web-root)",
                 ""};
  auto rel = relative_request_path(path);
  if (!rel) return no_such_file(path);
  fs::path file = fs::weakly_canonical(base / *rel, ec);
  if (ec) return no_such_file(path);
  if (fs::is_directory(file, ec)) file = fs::weakly_canonical(file / "index.html", ec);
  if (ec) return no_such_file(path);
  // Under the root: the root itself plus a separator is a prefix of the file's path.
  const std::string prefix = base.string() + (base.string().back() == '/' ? "" : "/");
  if (file.string().compare(0, prefix.size(), prefix) != 0) return no_such_file(path);
  if (!fs::is_regular_file(file, ec) || ec) return no_such_file(path);
  return file;
}

}  // namespace

bool is_static_path(const std::string& path) {
  if (path.rfind("/v1/", 0) == 0 || path == "/v1") return false;
  return path != "/healthz" && path != "/readyz" && path != "/metrics";
}

void add_static_routes(httplib::Server& server, Api& api) {
  // Registered after every API route: httplib tries handlers in order, so this only sees
  // paths no API route took.
  server.Get("/(?!v1/).*", [&api](const httplib::Request& req, httplib::Response& res) {
    if (!is_static_path(req.path)) return send_error(res, no_such_file(req.path));
    auto file = resolve(api.options.web_root, req.path);
    if (!file) return send_error(res, file.error());
    std::error_code ec;
    const auto size = fs::file_size(*file, ec);
    if (ec || size > kMaxStaticBytes) return send_error(res, no_such_file(req.path));
    std::ifstream in(*file, std::ios::binary);
    std::ostringstream bytes;
    bytes << in.rdbuf();
    if (!in.good() && !in.eof())
      return send_error(res, {"internal", "the file could not be read: " + req.path, ""});
    const std::string body = bytes.str();
    const std::string etag = etag_of(body);
    res.set_header("ETag", etag);
    res.set_header("Cache-Control", "no-cache");
    res.set_header("X-Content-Type-Options", "nosniff");
    // The client is plain files from this origin: no inline script, no other hosts.
    res.set_header("Content-Security-Policy",
                   "default-src 'self'; img-src 'self' data: blob:; object-src 'none'; "
                   "base-uri 'none'; frame-ancestors 'none'");
    if (req.get_header_value("If-None-Match") == etag) {
      res.status = 304;
      return;
    }
    res.status = 200;
    res.set_content(body, std::string(content_type(*file)));
  });
}

}  // namespace penumbra::http
