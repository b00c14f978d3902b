// penumbrad: the rendering daemon. Flags override environment variables (PENUMBRA_<FLAG>,
// e.g. PENUMBRA_PORT, PENUMBRA_TOKEN), which override the defaults.
#include <malloc.h>
#include <pthread.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <map>
#include <mutex>
#include <string>
#include <thread>

#include "penumbra/formats/loaders.h"
#include "penumbra/http/server.h"
#include "penumbra/service/render_service.h"

namespace {

using namespace penumbra;

struct Flag {
  const char* name;
  const char* help;
  std::string value;
};

int usage(const std::map<std::string, Flag>& flags) {
  std::cerr << "usage: penumbrad [--flag value ...]\n";
  for (const auto& [name, f] : flags)
    std::cerr << "  --" << name << " (env PENUMBRA_" <<
        [&] {
          std::string env;
          for (char c : name) env += c == '-' ? '_' : char(std::toupper(c));
          return env;
        }() << ", default '"
              << f.value << "'): " << f.help << "\n";
  return 2;
}

// The source tree's clients/web where it still exists (a build), else the installed copy.
std::string default_web_root() {
  std::error_code ec;
  if (std::filesystem::is_directory(PENUMBRA_DEFAULT_WEB_ROOT, ec))
    return PENUMBRA_DEFAULT_WEB_ROOT;
  return PENUMBRA_INSTALLED_WEB_ROOT;
}

// The shutdown's steps on stderr, each with the seconds since it began (the signal), so that
// the log of a daemon slow to stop says which step it was in. The first line also has the
// wall-clock time, to set beside a client's log.
class ShutdownLog {
 public:
  // The first line of the shutdown (its start), with the wall-clock time too.
  void begin(const std::string& what) {
    std::lock_guard lock(mutex_);
    if (!started_) start_ = std::chrono::steady_clock::now(), started_ = true;
    char stamp[64];
    timespec now{};
    ::clock_gettime(CLOCK_REALTIME, &now);
    tm utc{};
    ::gmtime_r(&now.tv_sec, &utc);
    const std::size_t n = std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%S", &utc);
    std::snprintf(stamp + n, sizeof stamp - n, ".%03ldZ", long(now.tv_nsec / 1000000));
    std::fprintf(stderr, "penumbrad: %s (at %s)\n", what.c_str(), stamp);
  }
  void step(const std::string& what) {
    std::lock_guard lock(mutex_);
    if (!started_) start_ = std::chrono::steady_clock::now(), started_ = true;
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    std::fprintf(stderr, "penumbrad: +%.3f s: %s\n", s, what.c_str());
  }

 private:
  std::mutex mutex_;
  bool started_ = false;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, Flag> flags = {
      {"address", {"address", "listen address (loopback by default)", "127.0.0.1"}},
      {"port", {"port", "listen port (0: any free port)", "8080"}},
      {"data-dir",
       {"data-dir", "where volumes, phase tables and computed Mie tables are stored",
        "penumbra-data"}},
      {"shared-data-dir",
       {"shared-data-dir", "1: other daemons (replicas) use the same --data-dir at once", "0"}},
      {"device-budget-mib", {"device-budget-mib", "device memory for volumes and frames", "4096"}},
      {"tile-voxels",
       {"tile-voxels",
        "hold every volume as tiles of this many voxels per side (0: one image where the device "
        "allows; for tests and benchmarks of tiled volumes)",
        "0"}},
      {"preview-voxels",
       {"preview-voxels",
        "stored volumes of more voxels get a low-resolution copy, which preview frames "
        "(quality.preview) show while the full volume is not on the device",
        "33554432"}},
      {"preview-max-dim",
       {"preview-max-dim", "voxels per axis of a low-resolution copy, at most (>= 2)", "256"}},
      {"estimate-on-copy",
       {"estimate-on-copy",
        "1: a full frame of a volume read from the store first is planned on its low-resolution "
        "copy while it is read, then verified on it (0: estimated on the volume alone, as for "
        "benchmarks' baselines)",
        "1"}},
      {"host-cache-mib",
       {"host-cache-mib",
        "volumes kept in host memory: uploaded ones, and builtin and file ones, each", "2048"}},
      {"frame-cache-mib", {"frame-cache-mib", "encoded frames kept by ETag", "256"}},
      {"mie-cache-mib",
       {"mie-cache-mib", "computed Mie tables kept on disk (least recently used go)", "256"}},
      {"queue-length", {"queue-length", "frames waiting for the device before 503", "32"}},
      {"deadline-ms", {"deadline-ms", "per-request deadline, queueing included", "30000"}},
      {"max-body-mib", {"max-body-mib", "largest request body (a volume upload)", "4096"}},
      {"inflight-body-mib",
       {"inflight-body-mib", "request bodies being received at once (past it: wait, then 503)",
        "2048"}},
      {"body-wait-ms",
       {"body-wait-ms", "how long a request waits for room in --inflight-body-mib", "20000"}},
      {"threads",
       {"threads",
        "HTTP request threads: requests handled at once (a connection takes one only once its "
        "request has arrived)",
        "128"}},
      {"header-timeout-s",
       {"header-timeout-s",
        "a request's line and headers must arrive within this many seconds of its first byte "
        "(else 408); until they have, it takes no request thread",
        "10"}},
      {"keep-alive-s",
       {"keep-alive-s", "an idle connection is closed after this many seconds", "5"}},
      {"min-rate-kib",
       {"min-rate-kib",
        "KiB/s that request bodies and responses must average after their first 10 s (else "
        "408 or closed; 0: no minimum)",
        "4"}},
      {"max-connections",
       {"max-connections", "open client connections; beyond, the longest-waiting is closed",
        "4096"}},
      {"token", {"token", "access token; empty: no token needed", ""}},
      {"cors-origins",
       {"cors-origins", "comma-separated origins allowed by CORS ('*' for any)", ""}},
      {"import-allowlist",
       {"import-allowlist", "comma-separated directories scenes may name by path", ""}},
      {"demo", {"demo", "1: store the builtin demo cloud at start and print its id", "0"}},
      {"access-log", {"access-log", "1: one JSON line per request on stderr", "1"}},
      {"validation", {"validation", "1: Vulkan validation layer on", "0"}},
      {"web-root",
       {"web-root", "the browser client's files, served at / (empty: not served)",
        default_web_root()}},
  };
  for (auto& [name, f] : flags) {
    std::string env = "PENUMBRA_";
    for (char c : name) env += c == '-' ? '_' : char(std::toupper(c));
    if (const char* v = std::getenv(env.c_str())) f.value = v;
  }
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") return usage(flags);
    if (a.rfind("--", 0) != 0 || i + 1 >= argc || !flags.count(a.substr(2))) {
      std::cerr << "penumbrad: unknown or incomplete flag '" << a << "'\n";
      return usage(flags);
    }
    flags[a.substr(2)].value = argv[++i];
  }
  auto number = [&](const char* name) -> long long {
    const std::string& v = flags[name].value;
    char* end = nullptr;
    long long n = std::strtoll(v.c_str(), &end, 10);
    if (v.empty() || *end != '\0' || n < 0) {
      std::cerr << "penumbrad: --" << name << " must be a non-negative integer, got '" << v
                << "'\n";
      std::exit(2);
    }
    return n;
  };
  auto list = [&](const char* name) {
    std::vector<std::string> out;
    std::string v = flags[name].value, item;
    for (std::size_t start = 0, end; start <= v.size(); start = end + 1) {
      end = v.find(',', start);
      if (end == std::string::npos) end = v.size();
      item = v.substr(start, end - start);
      if (!item.empty()) out.push_back(item);
    }
    return out;
  };

  // Buffers of 1 MiB and more (request bodies, volumes being converted, frames) are mapped
  // and unmapped, so their memory goes back to the system when freed. glibc's default raises
  // this threshold to the largest block freed so far (up to 32 MiB), after which such buffers
  // come from per-thread arenas that keep their pages: with 128 request threads, 24 uploads of
  // 4 MiB left 274 MiB resident against 113 MiB with the threshold fixed (test_overload.py).
  mallopt(M_MMAP_THRESHOLD, 1 << 20);

  // Signals are taken by one thread (sigwait) so they can stop the server cleanly.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  service::ServiceOptions options;
  options.data_dir = flags["data-dir"].value;
  options.shared_data_dir = flags["shared-data-dir"].value == "1";
  options.device_budget = std::uint64_t(number("device-budget-mib")) << 20;
  options.tile_voxels = int(std::max(0ll, number("tile-voxels")));
  options.host_cache_bytes = std::uint64_t(number("host-cache-mib")) << 20;
  options.previews.min_voxels = std::uint64_t(number("preview-voxels"));
  options.previews.max_dim = int(std::clamp(number("preview-max-dim"), 2ll, 1ll << 20));
  options.estimate_on_copy = flags["estimate-on-copy"].value == "1";
  options.frame_cache_bytes = std::uint64_t(number("frame-cache-mib")) << 20;
  options.mie_cache_bytes = std::uint64_t(number("mie-cache-mib")) << 20;
  options.queue_length = int(number("queue-length"));
  options.deadline = std::chrono::milliseconds(number("deadline-ms"));
  for (const auto& dir : list("import-allowlist")) options.import_allowlist.push_back(dir);
  options.device.validation = flags["validation"].value == "1";
  auto service = service::RenderService::create(options);
  if (!service) {
    std::cerr << "penumbrad: " << service.error().message << " [" << service.error().code << "]\n";
    return 1;
  }
  for (const auto& skipped : (*service)->volumes().skipped())
    std::cerr << "penumbrad: skipped damaged volume file " << skipped << "\n";
  for (const auto& skipped : (*service)->phase_tables().skipped())
    std::cerr << "penumbrad: set aside damaged phase table " << skipped << "\n";

  http::HttpOptions http_options;
  http_options.address = flags["address"].value;
  http_options.port = int(number("port"));
  http_options.token = flags["token"].value;
  http_options.cors_origins = list("cors-origins");
  http_options.max_body_bytes = std::size_t(number("max-body-mib")) << 20;
  http_options.max_inflight_body_bytes = std::uint64_t(number("inflight-body-mib")) << 20;
  http_options.body_wait = std::chrono::milliseconds(number("body-wait-ms"));
  http_options.threads = std::max(1, int(number("threads")));
  http_options.header_timeout = std::chrono::seconds(std::max(1ll, number("header-timeout-s")));
  http_options.keep_alive = std::chrono::seconds(std::max(1ll, number("keep-alive-s")));
  http_options.min_rate = std::uint64_t(number("min-rate-kib")) * 1024;
  http_options.max_connections = std::size_t(std::max(1ll, number("max-connections")));
  http_options.access_log = flags["access-log"].value == "1";
  http_options.web_root = flags["web-root"].value;
  if (std::error_code ec;
      !http_options.web_root.empty() && !std::filesystem::is_directory(http_options.web_root, ec))
    std::cerr << "penumbrad: --web-root " << http_options.web_root
              << " is not a directory; the browser client is not served\n";
  // Held by pointer so that the shutdown log can say when it and the service are released.
  auto server_owner = std::make_unique<http::HttpServer>(**service, http_options);
  http::HttpServer& server = *server_owner;
  if (Status st = server.bind(); !st) {
    std::cerr << "penumbrad: " << st.error().message << "\n";
    return 1;
  }

  if (flags["demo"].value == "1") {
    auto cloud = formats::make_builtin("cloud", 128);
    auto info = cloud ? (*service)->volumes().put(std::move(*cloud))
                      : Result<store::VolumeInfo>(cloud.error());
    if (!info) {
      std::cerr << "penumbrad: storing the demo volume failed: " << info.error().message << "\n";
      return 1;
    }
    std::cout << "demo volume: " << info->id << " (builtin cloud 128^3)\n";
  }
  std::cout << "penumbrad listening on http://" << http_options.address << ":" << server.port()
            << "/ (" << (*service)->device().chosen << ")" << std::endl;

  ShutdownLog shutdown_log;
  std::atomic<bool> served{false};
  std::thread stopper([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    if (served) return;  // woken by main below: serve() ended on its own
    const auto activity = server.activity();
    shutdown_log.begin("signal " + std::to_string(sig) +
                       ", draining: " + std::to_string(activity.requests) +
                       " requests in flight, " + std::to_string(activity.connections) +
                       " connections, " + std::to_string((*service)->queue_depth()) +
                       " frames queued" + ((*service)->rendering() ? ", a frame rendering" : ""));
    server.stop();  // stop accepting; requests in flight finish
  });
  server.serve();
  served = true;
  shutdown_log.step("requests in flight answered, connections closed");
  (*service)->shutdown();
  shutdown_log.step("render worker stopped");
  pthread_kill(stopper.native_handle(), SIGTERM);  // wake the waiter if serve() ended on its own
  stopper.join();
  server_owner.reset();
  service->reset();  // the renderer, the Vulkan device, the stores
  shutdown_log.step("device and stores released");
  std::cerr << "penumbrad: stopped\n";
  return 0;
}
