// The browser client's files at `/` (routes_static.cpp) as a browser sees them: a real penumbrad
// on a port it picks itself (--port 0, read back from what it prints), with a web root of files
// made here. Checked: Content-Type per kind of file, index.html for `/`, the ETag round trip,
// GET/HEAD only, the JSON 404 for unknown files and for every way out of the root (dot
// segments, percent-encoded dots, slashes and backslashes, symlinks), the token rule (files
// load without it, the API does not), and the default web root (the source tree's client).
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../support/sanitizer_report.h"

namespace penumbra {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_file(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

using testing::sanitizer_report;

const std::string kSecret = "not for the web: 7f3a";

class StaticFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("penumbra_static_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    web_ = root_ / "web";
    write_file(web_ / "index.html", "<!doctype html><title>index</title>");
    write_file(web_ / "js" / "app.js", "export const answer = 42;\n");
    write_file(web_ / "css" / "style.css", "body { margin: 0 }\n");
    write_file(web_ / "data.json", "{\"a\": 1}");
    write_file(web_ / "icon.svg", "<svg xmlns='http://www.w3.org/2000/svg'/>");
    write_file(web_ / "blob.bin", std::string("\x00\x01\x02", 3));
    write_file(web_ / "docs" / "index.html", "<p>docs</p>");
    // Outside the root, next to it: what a traversal would be after.
    write_file(root_ / "secret.txt", kSecret);
    write_file(root_ / "web-other" / "x.txt", kSecret);  // shares the root's name as a prefix
    fs::create_symlink(root_ / "secret.txt", web_ / "link-out.txt");
    fs::create_directory_symlink(root_, web_ / "dir-out");
    fs::create_symlink(web_ / "data.json", web_ / "link-in.json");  // inside: allowed
  }

  void TearDown() override {
    stop();
    EXPECT_EQ(sanitizer_report(slurp(root_ / "log")), "") << "a sanitizer reported in penumbrad";
    if (HasFailure()) std::cerr << "---- penumbrad log ----\n" << slurp(root_ / "log") << "\n";
    fs::remove_all(root_);
  }

  // Starts penumbrad on --port 0 and reads the port it prints (30 s).
  void start(std::vector<std::string> flags) {
    std::vector<std::string> args = {
        PENUMBRAD, "--port", "0", "--data-dir", (root_ / "data").string(), "--access-log", "0"};
    args.insert(args.end(), flags.begin(), flags.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const std::string log = (root_ / "log").string();
    pid_ = ::fork();
    ASSERT_GE(pid_, 0);
    if (pid_ == 0) {
      int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) ::dup2(fd, 1), ::dup2(fd, 2);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    static const std::regex listening(R"(listening on http://[0-9.]+:([0-9]+)/)");
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (std::chrono::steady_clock::now() < until) {
      std::smatch m;
      const std::string text = slurp(log);
      if (std::regex_search(text, m, listening)) {
        port_ = std::stoi(m[1]);
        return;
      }
      if (int status = 0; ::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        FAIL() << "penumbrad exited: " << text;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    FAIL() << "penumbrad printed no port in 30 s";
  }

  void stop() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGTERM);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "penumbrad did not exit cleanly";
    pid_ = -1;
  }

  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_connection_timeout(5, 0);
    c.set_read_timeout(60, 0);
    return c;
  }

  // One request line sent as it is (httplib's client would normalize some of these paths);
  // returns the whole response.
  std::string raw_get(const std::string& target) const {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = htons(std::uint16_t(port_));
    std::string out;
    if (fd >= 0 && ::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0) {
      const std::string request =
          "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
      if (::send(fd, request.data(), request.size(), MSG_NOSIGNAL) == ssize_t(request.size())) {
        char buf[4096];
        for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) out.append(buf, std::size_t(n));
      }
    }
    if (fd >= 0) ::close(fd);
    return out;
  }

  fs::path root_, web_;
  pid_t pid_ = -1;
  int port_ = -1;
};

void expect_not_found(const httplib::Result& r) {
  ASSERT_TRUE(r) << httplib::to_string(r.error());
  EXPECT_EQ(r->status, 404) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json");
  const json body = json::parse(r->body, nullptr, false);
  ASSERT_TRUE(body.is_object() && body.contains("error")) << r->body;
  EXPECT_EQ(body["error"]["code"], "not_found") << r->body;
  EXPECT_FALSE(body["error"]["message"].get<std::string>().empty());
  EXPECT_TRUE(body["error"].contains("field"));
}

TEST_F(StaticFiles, ServesEachKindWithItsContentTypeAndValidators) {
  start({"--web-root", web_.string()});
  auto c = client();
  struct Case {
    std::string path, type, body;
  };
  const std::vector<Case> cases = {
      {"/", "text/html; charset=utf-8", slurp(web_ / "index.html")},
      {"/index.html", "text/html; charset=utf-8", slurp(web_ / "index.html")},
      {"/js/app.js", "text/javascript; charset=utf-8", slurp(web_ / "js/app.js")},
      {"/css/style.css", "text/css; charset=utf-8", slurp(web_ / "css/style.css")},
      {"/data.json", "application/json", slurp(web_ / "data.json")},
      {"/icon.svg", "image/svg+xml", slurp(web_ / "icon.svg")},
      {"/blob.bin", "application/octet-stream", std::string("\x00\x01\x02", 3)},
      {"/docs/", "text/html; charset=utf-8", "<p>docs</p>"},
      {"/docs", "text/html; charset=utf-8", "<p>docs</p>"},
      {"/link-in.json", "application/json", slurp(web_ / "data.json")},
  };
  for (const auto& k : cases) {
    SCOPED_TRACE(k.path);
    auto r = c.Get(k.path);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), k.type);
    EXPECT_EQ(r->body, k.body);
    EXPECT_EQ(r->get_header_value("Cache-Control"), "no-cache");
    EXPECT_EQ(r->get_header_value("X-Content-Type-Options"), "nosniff");
    const std::string etag = r->get_header_value("ETag");
    ASSERT_FALSE(etag.empty());
    auto again = c.Get(k.path, {{"If-None-Match", etag}});
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 304);
    EXPECT_TRUE(again->body.empty());
  }
  // An edited file has a new ETag: the old one no longer answers 304.
  const std::string before = c.Get("/js/app.js")->get_header_value("ETag");
  write_file(web_ / "js" / "app.js", "export const answer = 43;\n");
  auto edited = c.Get("/js/app.js", {{"If-None-Match", before}});
  ASSERT_TRUE(edited);
  EXPECT_EQ(edited->status, 200);
  EXPECT_NE(edited->get_header_value("ETag"), before);
  EXPECT_EQ(edited->body, "export const answer = 43;\n");

  auto head = c.Head("/");
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 200);
  EXPECT_TRUE(head->body.empty());

  auto post = c.Post("/index.html", "x", "text/plain");
  ASSERT_TRUE(post);
  EXPECT_EQ(post->status, 405);
  EXPECT_EQ(post->get_header_value("Allow"), "GET,HEAD");
}

TEST_F(StaticFiles, RefusesUnknownFilesAndEveryWayOutOfTheRoot) {
  start({"--web-root", web_.string()});
  auto c = client();
  expect_not_found(c.Get("/nothing.html"));
  expect_not_found(c.Get("/js/"));  // a folder without index.html
  expect_not_found(c.Get("/link-out.txt"));
  expect_not_found(c.Get("/dir-out/secret.txt"));
  // The API's namespace is not the file namespace: /v1/... never reads a file.
  expect_not_found(c.Get("/v1/index.html"));

  const std::vector<std::string> escapes = {
      "/../secret.txt",
      "/js/../../secret.txt",
      "/%2e%2e/secret.txt",
      "/%2E%2E/secret.txt",
      "/js/%2e%2e/%2e%2e/secret.txt",
      "/..%2fsecret.txt",
      "/%2e%2e%2fsecret.txt",
      "/js%2f..%2f..%2fsecret.txt",
      "/..%5csecret.txt",
      "/%2e%2e%5c%2e%2e%5csecret.txt",
      "/./index.html",
      "//secret.txt",
      "/" + root_.string().substr(1) + "/secret.txt",  // absolute, without its leading slash
      "//" + root_.string() + "/secret.txt",
      "/../web-other/x.txt",
      "/index.html%00.txt",
      "/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
  };
  for (const auto& target : escapes) {
    SCOPED_TRACE(target);
    const std::string response = raw_get(target);
    EXPECT_EQ(response.substr(0, 12), "HTTP/1.1 404") << response;
    EXPECT_EQ(response.find(kSecret), std::string::npos) << response;
    EXPECT_EQ(response.find("root:"), std::string::npos) << response;
    EXPECT_NE(response.find("\"not_found\""), std::string::npos) << response;
  }
  // Still serving, and unknown names do not become metric labels of their own.
  auto ok = c.Get("/index.html");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200);
  auto metrics = c.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->body.find("nothing.html"), std::string::npos);
  EXPECT_NE(metrics->body.find("static"), std::string::npos);
}

TEST_F(StaticFiles, FilesNeedNoTokenButTheApiDoes) {
  start({"--web-root", web_.string(), "--token", "s3cret"});
  auto c = client();
  auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  auto script = c.Get("/js/app.js");
  ASSERT_TRUE(script);
  EXPECT_EQ(script->status, 200);
  for (const char* path : {"/v1/volumes", "/metrics", "/readyz"}) {
    auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 401) << path;
  }
  auto with = c.Get("/v1/volumes", {{"Authorization", "Bearer s3cret"}});
  ASSERT_TRUE(with);
  EXPECT_EQ(with->status, 200);
  // Only reading files is open: other methods on the same paths still need the token.
  auto post = c.Post("/index.html", "x", "text/plain");
  ASSERT_TRUE(post);
  EXPECT_EQ(post->status, 401);
}

TEST_F(StaticFiles, MissingWebRootIsAJsonNotFoundAndTheApiGoesOn) {
  start({"--web-root", (root_ / "no-such-dir").string()});
  auto c = client();
  auto r = c.Get("/");
  expect_not_found(r);
  ASSERT_TRUE(r);
  EXPECT_NE(r->body.find("web-root"), std::string::npos) << r->body;
  auto list = c.Get("/v1/volumes");
  ASSERT_TRUE(list);
  EXPECT_EQ(list->status, 200);
}

TEST_F(StaticFiles, DefaultWebRootIsTheSourceTreesClient) {
  start({});
  auto c = client();
  const fs::path client_dir = fs::path(PENUMBRA_SOURCE_DIR) / "clients" / "web";
  auto index = c.Get("/");
  ASSERT_TRUE(index);
  EXPECT_EQ(index->status, 200);
  EXPECT_EQ(index->body, slurp(client_dir / "index.html"));
  auto script = c.Get("/js/main.js");
  ASSERT_TRUE(script);
  EXPECT_EQ(script->status, 200);
  EXPECT_EQ(script->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
  EXPECT_EQ(script->body, slurp(client_dir / "js" / "main.js"));
}

}  // namespace
}  // namespace penumbra
