// Upload progress over HTTP (issue 17), against a real penumbrad: an upload named with
// ?upload=<name> answers GET /v1/volumes/<name> while its body arrives (bytes received of the
// body's), then as it is decoded (slices written) and once stored (its id), or failed (the
// error its own answer gave). Names are checked at the edge; a name in use by an upload in
// progress is refused; a client that goes away leaves a failed record and nothing stored.
#include <gtest/gtest.h>
#include <httplib.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "../support/daemon_process.h"
#include "penumbra/protocol/api.h"

namespace penumbra {
namespace {

using json = nlohmann::json;
using testing::connect_loopback;
using testing::expect_error;
using testing::is_hex64;
using testing::send_all;

class Daemon : public testing::DaemonProcess {
 protected:
  // GET /v1/volumes/<name> as an upload's progress; fails the test if it is not one.
  protocol::UploadProgress progress(const std::string& name) {
    auto r = client().Get("/v1/volumes/" + name);
    EXPECT_TRUE(r);
    if (!r) return {};
    EXPECT_EQ(r->status, 200) << r->body;
    auto parsed = protocol::parse_upload_progress(json::parse(r->body));
    EXPECT_TRUE(parsed) << parsed.error().message << ": " << r->body;
    return parsed ? *parsed : protocol::UploadProgress{};
  }

  // The progress, or an empty one while the daemon answers 404: it has not yet read the
  // upload's headers (a request sent is not yet a request handled).
  protocol::UploadProgress progress_or_none(const std::string& name) {
    auto r = client().Get("/v1/volumes/" + name);
    EXPECT_TRUE(r);
    if (!r || r->status == 404) return {};
    EXPECT_EQ(r->status, 200) << r->body;
    auto parsed = protocol::parse_upload_progress(json::parse(r->body));
    EXPECT_TRUE(parsed) << parsed.error().message << ": " << r->body;
    return parsed ? *parsed : protocol::UploadProgress{};
  }

  // Polls the progress until `done` holds of it (30 s at most: a busy machine under the
  // sanitizers), and returns the last one seen.
  template <class Pred>
  protocol::UploadProgress wait_for(const std::string& name, Pred done) {
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    protocol::UploadProgress p = progress_or_none(name);
    while (!done(p) && Clock::now() < deadline && !::testing::Test::HasFailure()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      p = progress_or_none(name);
    }
    EXPECT_TRUE(done(p)) << "upload " << name << " stayed " << p.state << " (" << p.received_bytes
                         << " of " << p.body_bytes << " bytes, " << p.slices_written << " of "
                         << p.slices << " slices)";
    return p;
  }
};

// 256 x 256 x 520 uint8 (34 MB: over the 32 MiB that uploads hold in memory, so the body is
// streamed to a file), a ramp along z.
constexpr int kZ = 520;
std::string big_volume() {
  std::string out(std::size_t(256) * 256 * kZ, '\0');
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = char((i / (256 * 256)) % 251);
  return out;
}

std::string post_head(const std::string& query, std::size_t length) {
  return "POST /v1/volumes?" + query +
         " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n"
         "Content-Type: application/octet-stream\r\nContent-Length: " +
         std::to_string(length) + "\r\n\r\n";
}

TEST_F(Daemon, ANamedUploadShowsItsProgressThenItsId) {
  start();
  const std::string body = big_volume();
  const int fd = connect_loopback(port());
  ASSERT_GE(fd, 0);
  ASSERT_TRUE(send_all(fd, post_head("dims=256,256,520&dtype=uint8&upload=ct-42", body.size()) +
                               body.substr(0, body.size() / 2)));
  // Half the body sent: the daemon has received part of it and waits for the rest.
  const auto half = wait_for("ct-42", [&](const protocol::UploadProgress& p) {
    return p.received_bytes >= body.size() / 2;
  });
  EXPECT_EQ(half.upload, "ct-42");
  EXPECT_EQ(half.state, "receiving");
  EXPECT_EQ(half.body_bytes, body.size());
  EXPECT_LT(half.received_bytes, body.size());
  EXPECT_TRUE(half.ids.empty());
  EXPECT_FALSE(half.error);
  EXPECT_GT(half.elapsed_ms, 0.0);

  // The name is taken while that upload goes on.
  auto again = client().Post("/v1/volumes?dims=2,2,2&dtype=uint8&upload=ct-42",
                             std::string(8, '\1'), "application/octet-stream");
  expect_error(again, 409, "conflict", "upload");
  EXPECT_EQ(progress("ct-42").body_bytes, body.size()) << "the refused upload took its record";

  ASSERT_TRUE(send_all(fd, body.substr(body.size() / 2)));
  std::string response;
  char buf[4096];
  for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) response.append(buf, std::size_t(n));
  ::close(fd);
  ASSERT_NE(response.find("201 Created"), std::string::npos) << response.substr(0, 400);
  const json answer = json::parse(response.substr(response.find("\r\n\r\n") + 4));
  const std::string id = answer.at("id");
  ASSERT_TRUE(is_hex64(id));

  const auto done = progress("ct-42");
  EXPECT_EQ(done.state, "stored");
  EXPECT_EQ(done.received_bytes, body.size());
  EXPECT_EQ(done.slices, kZ);
  EXPECT_EQ(done.slices_written, kZ);
  ASSERT_EQ(done.ids.size(), 1u);
  EXPECT_EQ(done.ids[0], id);
  // The volume itself is where it always was.
  auto info = client().Get("/v1/volumes/" + id);
  ASSERT_TRUE(info);
  EXPECT_EQ(info->status, 200);
  EXPECT_EQ(json::parse(info->body).at("dims"), json({256, 256, kZ}));

  // Once ended, the name may be used again: the new upload's record replaces the old.
  auto small = client().Post("/v1/volumes?dims=2,2,2&dtype=uint8&upload=ct-42",
                             std::string(8, '\7'), "application/octet-stream");
  ASSERT_TRUE(small);
  EXPECT_EQ(small->status, 201) << small->body;
  const auto second = progress("ct-42");
  EXPECT_EQ(second.state, "stored");
  EXPECT_EQ(second.body_bytes, 8u);
  EXPECT_EQ(second.slices, 2);
}

TEST_F(Daemon, AFailedUploadRecordsItsErrorAndStoresNothing) {
  start();
  const auto before = volume_ids();
  // Values of the wrong count for the dims: refused after its body arrived.
  auto r = client().Post("/v1/volumes?dims=4,4,4&dtype=uint8&upload=short", std::string(60, '\1'),
                         "application/octet-stream");
  expect_error(r, 422, "size_mismatch");
  const auto failed = progress("short");
  EXPECT_EQ(failed.state, "failed");
  ASSERT_TRUE(failed.error);
  EXPECT_EQ(failed.error->code, "size_mismatch");
  EXPECT_EQ(failed.error->message, json::parse(r->body)["error"]["message"]);
  EXPECT_TRUE(failed.ids.empty());

  // Refused for its query before its body was read: recorded the same way.
  r = client().Post("/v1/volumes?dims=4,4&dtype=uint8&upload=bad-dims", std::string(16, '\1'),
                    "application/octet-stream");
  expect_error(r, 422, "invalid_value", "dims");
  const auto bad_dims = progress("bad-dims");
  ASSERT_TRUE(bad_dims.error);
  EXPECT_EQ(bad_dims.error->field, "dims");

  // A client that goes away halfway: the record fails, nothing is stored, tmp/ is clean.
  const int fd = connect_loopback(port());
  ASSERT_GE(fd, 0);
  ASSERT_TRUE(send_all(
      fd, post_head("dims=64,64,64&dtype=uint8&upload=gone", 262144) + std::string(100000, '\3')));
  wait_for("gone", [](const protocol::UploadProgress& p) { return p.received_bytes >= 100000; });
  ::close(fd);
  const auto gone =
      wait_for("gone", [](const protocol::UploadProgress& p) { return p.state == "failed"; });
  ASSERT_TRUE(gone.error);
  EXPECT_EQ(gone.error->code, "client_closed");
  EXPECT_EQ(volume_ids(), before);
  EXPECT_TRUE(std::filesystem::is_empty(data_dir() / "tmp"));
}

TEST_F(Daemon, UploadNamesAreCheckedAtTheEdge) {
  start();
  const std::string bytes(8, '\1');
  const auto post = [&](const std::string& name) {
    return client().Post("/v1/volumes?dims=2,2,2&dtype=uint8&upload=" + name, bytes,
                         "application/octet-stream");
  };
  expect_error(post(std::string(65, 'a')), 422, "invalid_value", "upload");
  expect_error(post("a%2Fb"), 422, "invalid_value", "upload");
  expect_error(post(""), 422, "invalid_value", "upload");
  // A volume id's form is not a name: GET /v1/volumes/{x} names one or the other.
  expect_error(post(std::string(64, 'e')), 422, "invalid_value", "upload");
  // Nothing was stored by a refused name.
  EXPECT_TRUE(volume_ids().empty());
  // Unknown names and ids are 404s naming the id.
  expect_error(client().Get("/v1/volumes/never-uploaded"), 404, "not_found", "id");
  expect_error(client().Get("/v1/volumes/" + std::string(64, 'e')), 404, "not_found", "id");
  // A good name: the upload's record holds the id its answer gave.
  auto plain = post("first");
  ASSERT_TRUE(plain);
  EXPECT_EQ(plain->status, 201);
  EXPECT_EQ(progress("first").ids.at(0), json::parse(plain->body).at("id"));
}

}  // namespace
}  // namespace penumbra
