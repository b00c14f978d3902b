// The fixture of the HTTP tests: one real penumbrad process at a time, on a loopback port of its
// own with a fresh temporary data directory (restarts keep it), driven over HTTP as a client
// sees it (DESIGN.md 2a). start() returns once /healthz answers (not after a fixed sleep); stop()
// and TearDown wait a bounded time for a clean exit on SIGTERM, fail with the daemon's last
// shutdown step if it takes longer, and fail on any sanitizer report in its log. Also the small
// HTTP helpers these tests share: the JSON error check, raw loopback requests, frame decoding.
//
// The test program defines PENUMBRAD (the daemon's path; tests/CMakeLists.txt) and links
// penumbra::image, cpp-httplib and nlohmann_json.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "penumbra/image/frame.h"
#include "sanitizer_report.h"

namespace penumbra::testing {

// A store id: 64 lowercase hex digits.
inline bool is_hex64(const std::string& s) {
  return std::regex_match(s, std::regex("[0-9a-f]{64}"));
}

inline std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Writes the volume-format fixtures (tests/data/make_format_fixtures.py: real files' copies,
// a DICOM series and its SEG, ...) into `dir`; false if the script failed.
inline bool write_format_fixtures(const std::filesystem::path& dir) {
  const std::string command = "/usr/bin/python3 " PENUMBRA_SOURCE_DIR
                              "/tests/data/make_format_fixtures.py " +
                              dir.string() + " >/dev/null";
  return std::system(command.c_str()) == 0;
}

inline std::vector<std::uint8_t> bytes_of(const std::string& body) {
  return std::vector<std::uint8_t>(body.begin(), body.end());
}

// A raw TCP connection to the daemon, for requests httplib::Client would not send as they are
// (undecodable paths, bodies cut short). -1 if it cannot connect.
inline int connect_loopback(int port) {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = htons(std::uint16_t(port));
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

inline bool send_all(int fd, const std::string& bytes) {
  for (std::size_t sent = 0; sent < bytes.size();) {
    const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return false;
    sent += std::size_t(n);
  }
  return true;
}

// Sends one request ("Connection: close" in it) and returns the whole response.
inline std::string raw_exchange(int port, const std::string& request) {
  const int fd = connect_loopback(port);
  if (fd < 0 || !send_all(fd, request)) {
    if (fd >= 0) ::close(fd);
    return "";
  }
  std::string response;
  char buf[4096];
  for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) response.append(buf, std::size_t(n));
  ::close(fd);
  return response;
}

// A PNG, EXR or JPEG body as a frame (EXR: linear, premultiplied); an empty frame, and a
// failure of the test, if it does not decode.
inline image::Frame decode_body(const std::string& body) {
  auto frame = image::decode(bytes_of(body));
  EXPECT_TRUE(frame) << frame.error().message;
  return frame ? *frame : image::Frame{};
}

// The provenance fields a frame file carries (image::read_info), by key.
inline std::map<std::string, std::string> provenance_of(const std::string& body) {
  auto info = image::read_info(bytes_of(body));
  EXPECT_TRUE(info) << info.error().message;
  if (!info) return {};
  return {info->provenance.begin(), info->provenance.end()};
}

// A small scene of a builtin volume, lit, as most HTTP tests render it (64 x 64 pixels).
inline nlohmann::json small_scene(const std::string& builtin = "cloud", int size = 32,
                                  const std::string& format = "png") {
  return {{"volume", {{"builtin", builtin}, {"size", size}}},
          {"light", {{"direction", {-0.5, 0.5, -0.7}}, {"intensity", 3.0}, {"ambient", 0.1}}},
          {"transfer_function",
           {{"points", {{{"value", 0}, {"opacity", 0}}, {{"value", 1}, {"opacity", 0.3}}}}}},
          {"image", {{"width", 64}, {"height", 64}, {"format", format}}}};
}

// The response is the JSON error of DESIGN.md 2a with this status, code and field (an empty
// field: JSON null).
inline void expect_error(const httplib::Result& r, int status, const std::string& code,
                         std::optional<std::string> field = std::nullopt) {
  using json = nlohmann::json;
  ASSERT_TRUE(r) << httplib::to_string(r.error());
  EXPECT_EQ(r->status, status) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json");
  json body;
  try {
    body = json::parse(r->body);
  } catch (const json::exception& e) {
    FAIL() << "error body is not JSON: " << r->body;
  }
  ASSERT_TRUE(body.is_object() && body.contains("error")) << r->body;
  const json& e = body["error"];
  ASSERT_TRUE(e.is_object()) << r->body;
  EXPECT_EQ(e.value("code", ""), code) << r->body;
  ASSERT_TRUE(e.contains("message") && e["message"].is_string()) << r->body;
  EXPECT_FALSE(e["message"].get<std::string>().empty());
  ASSERT_TRUE(e.contains("field")) << r->body;
  if (field) {
    if (field->empty())
      EXPECT_TRUE(e["field"].is_null()) << r->body;
    else
      EXPECT_EQ(e["field"], *field) << r->body;
  }
}

#define EXPECT_API_ERROR(result, ...)                       \
  do {                                                      \
    SCOPED_TRACE(#result);                                  \
    ::penumbra::testing::expect_error(result, __VA_ARGS__); \
  } while (0)

// The fixture: one penumbrad process at a time, started with start(flags), on a fresh
// temporary data directory that restarts keep. A test suite derives from it (or names it).
class DaemonProcess : public ::testing::Test {
 protected:
  using Clock = std::chrono::steady_clock;
  using json = nlohmann::json;

  void SetUp() override {
    static std::atomic<int> counter{0};
    root_ = std::filesystem::temp_directory_path() /
            ("penumbra_daemon_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(root_);
    std::filesystem::create_directories(root_);
  }

  void TearDown() override {
    const int code = stop();
    if (code != -2) {
      EXPECT_EQ(code, 0) << "penumbrad did not exit cleanly on SIGTERM";
    }
    const std::string log = read_text(log_path());
    const std::string report = sanitizer_report(log);
    EXPECT_EQ(report, "") << "a sanitizer reported in penumbrad";
    if (HasFailure()) {
      std::cerr << "---- penumbrad log (last 4000 bytes) ----\n"
                << log.substr(log.size() > 4000 ? log.size() - 4000 : 0) << "\n";
    }
    std::filesystem::remove_all(root_);
  }

  std::filesystem::path data_dir() const { return root_ / "data"; }
  std::filesystem::path log_path() const { return root_ / "daemon.log"; }
  std::filesystem::path path(const std::string& name) const { return root_ / name; }

  // Starts penumbrad with these extra flags on --port 0, reads the port it prints, and waits
  // until /healthz answers (30 s each). The kernel picks the port at the daemon's own bind, so
  // two tests running side by side can never share one: a port picked here and handed over
  // could be taken by another test's daemon in between.
  void start(std::vector<std::string> flags = {}) {
    flags_ = std::move(flags);
    port_ = -1;
    std::vector<std::string> args = {PENUMBRAD, "--port", "0", "--data-dir", data_dir().string()};
    args.insert(args.end(), flags_.begin(), flags_.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const std::string log = log_path().string();
    // The log is appended to across restarts: this start's lines begin here.
    std::error_code ec;
    const auto from =
        std::filesystem::exists(log_path()) ? std::filesystem::file_size(log_path(), ec) : 0;
    pid_ = ::fork();
    ASSERT_GE(pid_, 0);
    if (pid_ == 0) {
      // Only async-signal-safe calls between fork and exec.
      int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd >= 0) {
        ::dup2(fd, 1);
        ::dup2(fd, 2);
      }
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    if (!wait_listening(from)) {
      kill_now();  // alive but silent: give up on it
      FAIL() << "penumbrad printed no port it listens on; log:\n" << read_text(log_path());
    }
    if (!wait_healthy()) {
      kill_now();
      FAIL() << "penumbrad did not become healthy on port " << port_ << "; log:\n"
             << read_text(log_path());
    }
  }

  // SIGTERM, then waits for the process to exit, at most kStopWait, then SIGKILL. Returns the
  // exit code (-1: killed by a signal, -2: no daemon was running). A daemon that takes longer
  // fails the test with the last shutdown step its log reached (server/daemon/main.cpp logs
  // each, with the seconds since the signal).
  int stop() {
    if (pid_ <= 0) return -2;
    const auto asked = Clock::now();
    ::kill(pid_, SIGTERM);
    int status = 0;
    pid_t done = 0;
    while ((done = ::waitpid(pid_, &status, WNOHANG)) == 0 && Clock::now() < asked + kStopWait)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const double took = std::chrono::duration<double>(Clock::now() - asked).count();
    if (done == 0) {
      ADD_FAILURE() << "penumbrad did not exit within " << kStopWait.count() << " s of SIGTERM; "
                    << shutdown_progress(read_text(log_path()));
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, &status, 0);
    } else if (took > 5.0) {  // not a failure, but worth seeing when one comes
      std::cerr << "note: penumbrad took " << took << " s to exit after SIGTERM; "
                << shutdown_progress(read_text(log_path())) << "\n";
    }
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  // Generous, since what it waits for is the exit itself. SIGTERM lets frames in flight finish,
  // and the exit is slow under the sanitizers: with two busy loops on 2 cores, main()'s own
  // shutdown took 0.3-0.5 s of a SIGTERM-to-exit of 3.7-4.0 s, the rest being the process exit
  // (2.5 s of it LeakSanitizer's leak check: 1.2-1.5 s with detect_leaks=0). run.sh runs the
  // tests at nice 19, beside builds at nice 0, which stretches that past the 10 s once allowed.
  static constexpr std::chrono::seconds kStopWait{60};

  // The daemon's shutdown lines from the last signal on, and what the last one means.
  static std::string shutdown_progress(const std::string& log) {
    const std::size_t from = log.rfind("penumbrad: signal ");
    if (from == std::string::npos)
      return "its log has no \"penumbrad: signal\" line: it never took the signal, or its "
             "signal thread got no CPU to say so";
    std::string lines, last;
    std::istringstream in(log.substr(from));
    for (std::string line; std::getline(in, line);)
      if (line.rfind("penumbrad: ", 0) == 0) {
        lines += "\n  " + line;
        last = line;
      }
    std::string meaning;
    if (last == "penumbrad: stopped")
      meaning =
          "main() returned: the process exit (static destructors, LeakSanitizer's leak "
          "check) took the rest";
    else if (last.find("device and stores released") != std::string::npos)
      meaning = "stalled before main() returned";
    else if (last.find("render worker stopped") != std::string::npos)
      meaning = "stalled releasing the HTTP server, the renderer or the Vulkan device";
    else if (last.find("requests in flight answered") != std::string::npos)
      meaning = "stalled stopping the render worker (a frame still rendering)";
    else
      meaning = "still draining: requests in flight (and frames they wait for) not all answered";
    return meaning + "; its shutdown lines:" + lines;
  }

  void kill9() {
    ASSERT_GT(pid_, 0);
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

  // Same data directory, same flags.
  void restart() {
    EXPECT_EQ(stop(), 0);
    start(flags_);
  }

  int port() const { return port_; }
  pid_t pid() const { return pid_; }

  // A line of the daemon's /proc/PID/status in KiB ("VmRSS", "VmHWM"); -1 if unreadable.
  long status_kib(const std::string& field) const {
    std::ifstream status("/proc/" + std::to_string(pid_) + "/status");
    std::string line;
    while (std::getline(status, line))
      if (line.rfind(field + ":", 0) == 0)
        return std::strtol(line.c_str() + field.size() + 1, nullptr, 10);
    return -1;
  }
  // Resets the daemon's peak resident memory (VmHWM) to what it holds now (clear_refs 5).
  bool reset_peak_memory() const {
    std::ofstream clear("/proc/" + std::to_string(pid_) + "/clear_refs");
    clear << "5";
    clear.close();
    return bool(clear);
  }

  // Renders take 0.05-2 s on lavapipe, and many more when queued: generous timeouts.
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_connection_timeout(5, 0);
    c.set_read_timeout(120, 0);
    c.set_write_timeout(60, 0);
    return c;
  }

  // The daemon still answers after whatever the test did to it.
  void expect_serving() {
    auto c = client();
    auto r = c.Get("/healthz");
    ASSERT_TRUE(r) << "penumbrad stopped answering: " << httplib::to_string(r.error());
    EXPECT_EQ(r->status, 200);
    auto list = c.Get("/v1/volumes");
    ASSERT_TRUE(list);
    EXPECT_EQ(list->status, 200);
  }

  json volume_list() {
    auto c = client();
    auto r = c.Get("/v1/volumes");
    EXPECT_TRUE(r);
    if (!r || r->status != 200) return json::array();
    return json::parse(r->body);
  }

  std::set<std::string> volume_ids() {
    std::set<std::string> ids;
    for (const auto& v : volume_list()) ids.insert(v.at("id").get<std::string>());
    return ids;
  }

  // POST /v1/volumes of raw samples; returns the id (empty on failure).
  std::string upload_raw(const std::string& bytes, const std::string& dims,
                         const std::string& dtype, int expected_status = 201) {
    auto c = client();
    auto r =
        c.Post("/v1/volumes?dims=" + dims + "&dtype=" + dtype, bytes, "application/octet-stream");
    EXPECT_TRUE(r);
    if (!r) return "";
    EXPECT_EQ(r->status, expected_status) << r->body;
    if (r->status != 200 && r->status != 201) return "";
    return json::parse(r->body).at("id").get<std::string>();
  }

  httplib::Result render(const json& scene, const httplib::Headers& headers = {}) {
    auto c = client();
    return c.Post("/v1/render", headers, scene.dump(), "application/json");
  }

  // SIGKILL and reap a daemon that is still running (a start that went wrong).
  void kill_now() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

  // Reads this start's "penumbrad listening on http://ADDR:PORT/" line (the log from byte
  // `from` on) into port_, for at most 30 s; false at once if the process exits first.
  bool wait_listening(std::uintmax_t from) {
    static const std::regex listening(R"(penumbrad listening on http://[0-9.]+:([0-9]+)/)");
    const auto until = Clock::now() + std::chrono::seconds(30);
    while (Clock::now() < until) {
      const std::string text = read_text(log_path());
      std::smatch m;
      const std::string mine = from < text.size() ? text.substr(from) : std::string();
      if (std::regex_search(mine, m, listening)) {
        port_ = std::stoi(m[1]);
        return port_ > 0;
      }
      if (int status = 0; ::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }

  // Polls /healthz until it answers 200, for at most 30 s; false at once if the process exits
  // first.
  bool wait_healthy() {
    httplib::Client c("127.0.0.1", port_);
    c.set_connection_timeout(0, 200000);
    c.set_read_timeout(1, 0);
    const auto until = Clock::now() + std::chrono::seconds(30);
    while (Clock::now() < until) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return false;
      }
      if (auto r = c.Get("/healthz"); r && r->status == 200) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }

  std::filesystem::path root_;
  pid_t pid_ = -1;
  int port_ = -1;
  std::vector<std::string> flags_;
};

}  // namespace penumbra::testing
