// The cost and error of label maps (issue 17, volume.labels): the demo cloud classified by a
// label map of two regions (a ball with a constant colour and a half-shell with a transfer
// function of its own over the cloud's values; elsewhere the scene's transfer function), against
// the same cloud without labels at the same plan (what the label pick costs per sample) and at
// max_error 0.01 (the plan the estimate chooses for it, and the error it predicts), each frame's
// relative RMSE against the CPU reference of its own scene. Median of several frames.
//   build/tests/bench/bench_labels [--size 128] [--side 512] [--frames 5] [--stride 4]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "../support/compare.h"
#include "frame_timing.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

using namespace penumbra;

namespace {

protocol::Scene cloud_scene(int size, int side) {
  protocol::Scene s;
  s.volume.builtin = "cloud";
  s.volume.size = size;
  s.camera.position = {1.4, 0.9, 2.1};
  s.light.direction = {-0.4, 0.8, 0.45};
  s.light.intensity = 2.5;
  s.light.ambient = 0.15;
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 1, 1}, 0.15, 0.0}};
  s.phase.g = 0.6;
  s.image.width = s.image.height = side;
  return s;
}

formats::Volume label_map(int n) {
  formats::Volume v;
  v.dims = {n, n, n};
  v.dtype = formats::Dtype::uint8;
  const double c = 0.5 * (n - 1);
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const double r = std::sqrt((x - c) * (x - c) + (y - c) * (y - c) + (z - c) * (z - c)) / n;
        v.values.push_back(r < 0.2 ? 3.f : (r < 0.34 && x > c ? 7.f : 0.f));
      }
  formats::update_range(v);
  v.id = "bench:labels:" + std::to_string(n);
  return v;
}

void with_labels(protocol::Scene& s) {
  s.volume.labels.emplace();
  protocol::LabelEntry ball, shell;
  ball.label = 3;
  ball.color = {0.95, 0.35, 0.2};
  ball.opacity = 0.1;
  shell.label = 7;
  shell.points = {{0.1, {0.2, 0.8, 0.3}, 0.0, 0.0}, {0.7, {0.1, 0.9, 0.4}, 0.3, 0.0}};
  s.volume.labels->table = {ball, shell};
}

}  // namespace

int main(int argc, char** argv) {
  int size = 128, side = 512, frames = 5, stride = 4;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--size")) size = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--side")) side = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--frames")) frames = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--stride")) stride = std::atoi(argv[i + 1]);
  }
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  auto context = render::Context::create();
  if (!context) return std::fprintf(stderr, "%s\n", context.error().message.c_str()), 1;
  auto renderer = render::Renderer::create(**context);
  if (!renderer) return std::fprintf(stderr, "%s\n", renderer.error().message.c_str()), 1;
  auto cloud = formats::make_builtin("cloud", size);
  auto labels = std::make_shared<formats::Volume>(label_map(size));
  std::printf("device: %s\n", (*context)->report().chosen.c_str());
  std::printf(
      "scene: builtin cloud %d^3 with a %d^3 uint8 label map (3 slots), %dx%d, HG g 0.6, "
      "%d timed frames each; reference: CPU, step 0.5 voxel, every %d-th pixel\n",
      size, size, side, side, frames, stride);

  auto setup_of = [&](const protocol::Scene& s) {
    auto setup = scene::make_frame_setup(s, *cloud, nullptr, s.volume.labels ? labels : nullptr);
    if (!setup) {
      std::fprintf(stderr, "%s\n", setup.error().message.c_str());
      std::exit(1);
    }
    return *setup;
  };
  protocol::Scene plain = cloud_scene(size, side), labelled = plain;
  with_labels(labelled);
  const image::Frame ref_plain =
      reference::render(setup_of(plain), *cloud, {.step_voxels = 0.5, .pixel_stride = stride});
  const image::Frame ref_labels =
      reference::render(setup_of(labelled), *cloud, {.step_voxels = 0.5, .pixel_stride = stride});

  // The labelled frame at max_error 0.01 chooses its plan; both are then timed at that plan too.
  const bench::Timing automatic =
      bench::time_frames(**renderer, setup_of(labelled), *cloud, frames);
  const bench::Timing plain_auto = bench::time_frames(**renderer, setup_of(plain), *cloud, frames);
  const render::SlicingPlan& plan = automatic.last.stats.plan;
  plain.quality.slices = labelled.quality.slices = plan.slices;
  plain.quality.light_resolution = labelled.quality.light_resolution = plan.light_resolution;
  const bench::Timing plain_fixed = bench::time_frames(**renderer, setup_of(plain), *cloud, frames);
  const bench::Timing labels_fixed =
      bench::time_frames(**renderer, setup_of(labelled), *cloud, frames);

  // Per slice as well: the same quality.slices spans each frame's own occupied box, so the two
  // fixed frames' slice counts differ a little.
  const auto per_slice = [](const bench::Timing& t) {
    return t.median_ms / t.last.stats.plan.slices;
  };
  std::printf("\n%-34s %7s %6s %10s %8s %8s %10s %9s %9s %9s %9s\n", "config", "slices", "light",
              "median_ms", "light_ms", "eye_ms", "predicted", "rel_rmse", "max_abs", "vs_plain",
              "per_slice");
  auto row = [&](const char* name, const bench::Timing& t, const image::Frame& ref) {
    const testing::FrameError e = testing::compare(t.last.frame, ref, stride);
    std::printf("%-34s %7d %6d %10.1f %8.1f %8.1f %10.2e %9.5f %9.5f %9.2f %9.2f\n", name,
                t.last.stats.plan.slices, t.last.stats.plan.light_resolution, t.median_ms,
                t.last.stats.light_ms, t.last.stats.eye_ms, t.last.stats.predicted_error,
                e.relative_rmse, e.max_abs, t.median_ms / plain_fixed.median_ms,
                per_slice(t) / per_slice(plain_fixed));
  };
  row("no labels, at the labels' plan", plain_fixed, ref_plain);
  row("labels, at the same plan", labels_fixed, ref_labels);
  row("no labels, max_error 0.01", plain_auto, ref_plain);
  row("labels, max_error 0.01", automatic, ref_labels);
  std::printf("first labelled frame (label map upload, estimate): %.0f ms, estimate %.0f ms\n",
              automatic.first_ms, automatic.estimate_ms);
  return 0;
}
