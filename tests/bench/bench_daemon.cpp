// The service's overhead over a direct render, and preview frames per second under concurrent
// clients, against a real penumbrad on loopback. Ratios are against the direct render measured
// in the same run.
//   build/tests/bench/bench_daemon [--seconds 8]
#include <httplib.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "penumbra/image/frame.h"
#include "penumbra/render/renderer.h"

using namespace penumbra;
using Clock = std::chrono::steady_clock;

namespace {

double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}
double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[std::min(v.size() - 1, std::size_t(p * v.size()))];
}

// The demo cloud at preview size, camera orbiting by `angle` so no two frames share an ETag.
nlohmann::json scene_json(double angle, int side, const char* format) {
  return {{"volume", {{"builtin", "cloud"}, {"size", 128}}},
          {"camera", {{"position", {2.6 * std::sin(angle), 1.2, 2.6 * std::cos(angle)}}}},
          {"light", {{"direction", {-0.75, 0.1, -0.65}}, {"intensity", 4.0}, {"ambient", 0.05}}},
          {"transfer_function",
           {{"points", {{{"value", 0.0}, {"opacity", 0.0}}, {{"value", 1.0}, {"opacity", 0.15}}}}}},
          {"image", {{"width", side}, {"height", side}, {"format", format}}}};
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  double seconds = 8;
  for (int i = 1; i + 1 < argc; i += 2)
    if (!std::strcmp(argv[i], "--seconds")) seconds = std::atof(argv[i + 1]);

  // Direct, in-process renders of the same scenes: the baseline.
  auto context = render::Context::create();
  auto renderer = render::Renderer::create(**context);
  auto volume = formats::make_builtin("cloud", 128);
  auto direct_ms = [&](int side) {
    std::vector<double> ms;
    for (int i = 0; i < 8; ++i) {
      auto scene = protocol::parse_scene(scene_json(0.1 * i, side, "png"));
      auto setup = scene::make_frame_setup(*scene, *volume);
      auto out = (*renderer)->render(*setup, *volume);
      if (i > 0) ms.push_back(out->stats.render_ms);
    }
    return median(ms);
  };
  const double direct_preview = direct_ms(256), direct_full = direct_ms(512);

  // Parse and encode costs, in-process.
  std::vector<double> parse_ms;
  const std::string text = scene_json(0.3, 256, "png").dump();
  for (int i = 0; i < 200; ++i) {
    auto t = Clock::now();
    auto scene = protocol::parse_scene_text(text);
    parse_ms.push_back(ms_since(t));
  }
  auto scene512 = protocol::parse_scene(scene_json(0.2, 512, "png"));
  auto frame512 = (*renderer)->render(*scene::make_frame_setup(*scene512, *volume), *volume);
  std::printf("device: %s\n", (*context)->report().chosen.c_str());
  std::printf("direct render: 256x256 %.1f ms, 512x512 %.1f ms (median of 7)\n", direct_preview,
              direct_full);
  std::printf("scene parse + validate: %.3f ms (median of 200)\n", median(parse_ms));
  for (auto format :
       {protocol::ImageFormat::png, protocol::ImageFormat::jpeg, protocol::ImageFormat::exr}) {
    std::vector<double> ms;
    std::size_t bytes = 0;
    for (int i = 0; i < 9; ++i) {
      auto t = Clock::now();
      auto encoded = image::encode(frame512->frame, format, 1.0);
      ms.push_back(ms_since(t));
      bytes = encoded->size();
    }
    std::printf("encode 512x512 %-4s: %.1f ms, %zu bytes (median of 9)\n",
                std::string(protocol::to_string(format)).c_str(), median(ms), bytes);
  }
  renderer->reset();
  context->reset();

  // The daemon, on a free loopback port with a scratch data directory.
  const auto data_dir =
      std::filesystem::temp_directory_path() / ("penumbra_bench_" + std::to_string(getpid()));
  const int port = 18000 + getpid() % 1000;
  pid_t pid = fork();
  if (pid == 0) {
    std::string p = std::to_string(port), d = data_dir.string();
    execl(PENUMBRAD, PENUMBRAD, "--port", p.c_str(), "--data-dir", d.c_str(), "--access-log", "0",
          "--queue-length", "64", "--threads", "32", static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  httplib::Client probe("127.0.0.1", port);
  for (int i = 0; i < 300 && !probe.Get("/healthz"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));

  // Sequential: end-to-end latency against the daemon's own render time.
  for (int side : {256, 512}) {
    httplib::Client client("127.0.0.1", port);
    client.set_read_timeout(60, 0);
    std::vector<double> total, render, encode;
    for (int i = 0; i < 12; ++i) {
      const std::string body = scene_json(1.0 + 0.01 * i, side, "png").dump();
      auto t = Clock::now();
      auto res = client.Post("/v1/render", body, "application/json");
      double e2e = ms_since(t);
      if (!res || res->status != 200) {
        std::printf("render failed\n");
        break;
      }
      if (i < 2) continue;  // warm-up: pipelines, volume upload
      total.push_back(e2e);
      render.push_back(std::stod(res->get_header_value("X-Penumbra-Render-Ms")));
      encode.push_back(std::stod(res->get_header_value("X-Penumbra-Encode-Ms")));
    }
    const double direct = side == 256 ? direct_preview : direct_full;
    std::printf(
        "daemon %dx%d png, one client: end-to-end %.1f ms = render %.1f + encode %.1f + other "
        "%.1f; "
        "end-to-end / direct render = %.2f\n",
        side, side, median(total), median(render), median(encode),
        median(total) - median(render) - median(encode), median(total) / direct);
  }

  // Concurrent preview clients (JPEG, 256x256), each with its own orbit.
  std::printf("\n%8s %8s %9s %9s %9s %9s\n", "clients", "frames", "fps", "p50_ms", "p95_ms",
              "non_200");
  for (int clients : {1, 4, 16, 64}) {
    std::atomic<bool> stop{false};
    std::vector<std::vector<double>> latencies(clients);
    std::vector<int> failures(clients, 0);
    std::vector<std::thread> threads;
    auto t0 = Clock::now();
    for (int c = 0; c < clients; ++c)
      threads.emplace_back([&, c] {
        httplib::Client client("127.0.0.1", port);
        client.set_read_timeout(60, 0);
        for (int i = 0; !stop; ++i) {
          // Distinct per round, client and frame: no frame-cache hits.
          const std::string body =
              scene_json(clients * 10.0 + c * 0.37 + i * 0.013, 256, "jpeg").dump();
          auto t = Clock::now();
          auto res = client.Post("/v1/render", body, "application/json");
          if (res && res->status == 200)
            latencies[c].push_back(ms_since(t));
          else
            ++failures[c];
        }
      });
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    stop = true;
    for (auto& t : threads) t.join();
    const double elapsed = ms_since(t0) / 1000.0;
    std::vector<double> all;
    int failed = 0;
    for (int c = 0; c < clients; ++c) {
      all.insert(all.end(), latencies[c].begin(), latencies[c].end());
      failed += failures[c];
    }
    std::printf("%8d %8zu %9.1f %9.1f %9.1f %9d\n", clients, all.size(), all.size() / elapsed,
                percentile(all, 0.5), percentile(all, 0.95), failed);
  }
  // The same scene again: answered from the frame cache (ETag of the canonical scene).
  {
    httplib::Client client("127.0.0.1", port);
    const std::string body = scene_json(2.0, 256, "jpeg").dump();
    client.Post("/v1/render", body, "application/json");
    std::vector<double> ms;
    for (int i = 0; i < 50; ++i) {
      auto t = Clock::now();
      auto res = client.Post("/v1/render", body, "application/json");
      if (res && res->get_header_value("X-Penumbra-Cache") == "hit") ms.push_back(ms_since(t));
    }
    std::printf("\nrepeated scene (frame cache hit): %.2f ms median, %zu of 50 hits\n", median(ms),
                ms.size());
  }
  kill(pid, SIGTERM);
  waitpid(pid, nullptr, 0);
  std::filesystem::remove_all(data_dir);
  return 0;
}
