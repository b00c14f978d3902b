// Speed against error of the half-angle slicer on the demo cloud (256^3, 512x512, shadows on,
// HG g = 0.6): median milliseconds per frame and relative RMSE against the CPU reference, for
// several slice counts, plus the 256x256 preview. Ratios are against the plain
// one-slice-per-voxel configuration measured in the same run.
//   build/tests/bench/bench_slicer [--size 256] [--frames 5] [--stride 4] [--sweep 1]
//                                  [--phase 1]   (the cost of each phase path at one plan)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "../support/compare.h"
#include "frame_timing.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

using namespace penumbra;

namespace {

protocol::Scene demo_scene(int size, int side) {
  protocol::Scene s;
  s.volume.builtin = "cloud";
  s.volume.size = size;
  s.light.direction = {0.6, 0.8, 0.3};
  s.light.intensity = 2.5;
  s.light.ambient = 0.15;
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 1, 1}, 0.15, 0.0}};
  s.phase.model = protocol::PhaseModel::hg;
  s.phase.g = 0.6;
  s.image.width = s.image.height = side;
  return s;
}

using bench::time_frames;
using bench::Timing;

}  // namespace

int main(int argc, char** argv) {
  int size = 256, frames = 5, stride = 4;
  bool sweep = false;   // --sweep 1: slices x light-resolution grid at 512x512
  bool phases = false;  // --phase 1: the cost of each phase path at one plan
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--sweep")) sweep = std::atoi(argv[i + 1]) != 0;
    if (!std::strcmp(argv[i], "--phase")) phases = std::atoi(argv[i + 1]) != 0;
    if (!std::strcmp(argv[i], "--size"))
      size = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--frames"))
      frames = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--stride"))
      stride = std::atoi(argv[i + 1]);
  }
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // rows appear as they are measured
  auto context = render::Context::create();
  if (!context) return std::fprintf(stderr, "%s\n", context.error().message.c_str()), 1;
  auto renderer = render::Renderer::create(**context);
  if (!renderer) return std::fprintf(stderr, "%s\n", renderer.error().message.c_str()), 1;
  auto volume = formats::make_builtin("cloud", size);
  std::printf("device: %s\n", (*context)->report().chosen.c_str());
  std::printf(
      "scene: builtin cloud %d^3, shadows on, HG g = 0.6 renormalized, %d timed frames each\n",
      size, frames);

  if (phases) {
    // The render cost of each phase path at one plan (96 slices, light 96, 512x512): analytic
    // HG per ray, HG per sample (g from the transfer function), the Mie RGB table per ray
    // (glory preset), and the table blended with per-sample HG. Ratios against HG per ray.
    protocol::Scene s = demo_scene(size, 512);
    s.quality.slices = 96;
    s.quality.light_resolution = 96;
    struct Path {
      const char* name;
      protocol::PhaseModel model;
      protocol::GSource g_source;
      double hg_weight;
    };
    const Path paths[] = {
        {"hg, constant g (per ray)", protocol::PhaseModel::hg, protocol::GSource::constant, 0},
        {"hg, g per sample", protocol::PhaseModel::hg, protocol::GSource::transfer_function, 0},
        {"mie glory table (per ray)", protocol::PhaseModel::mie, protocol::GSource::constant, 0},
        {"mie table + hg per sample", protocol::PhaseModel::mie,
         protocol::GSource::transfer_function, 0.5}};
    double base = 0.0;
    std::printf("\n%-28s %-34s %10s %8s %8s %8s\n", "phase", "path", "median_ms", "light_ms",
                "eye_ms", "vs_hg");
    for (const auto& path : paths) {
      s.phase.model = path.model;
      s.phase.g_source = path.g_source;
      s.phase.hg_weight = path.hg_weight;
      if (path.model == protocol::PhaseModel::mie) s.phase.mie.preset = "glory";
      for (auto& p : s.transfer_function.points) p.g = 0.6;
      auto setup = scene::make_frame_setup(s, *volume);
      if (!setup) return std::fprintf(stderr, "%s\n", setup.error().message.c_str()), 1;
      Timing t = time_frames(**renderer, *setup, *volume, frames);
      if (base == 0.0) base = t.median_ms;
      std::printf("%-28s %-34s %10.1f %8.1f %8.1f %8.2f\n", path.name,
                  t.last.stats.phase_path.c_str(), t.median_ms, t.last.stats.light_ms,
                  t.last.stats.eye_ms, t.median_ms / base);
    }
    return 0;
  }
  for (int side : {512, 256}) {
    protocol::Scene s = demo_scene(size, side);
    auto base_setup = scene::make_frame_setup(s, *volume);
    const int ref_stride = side == 512 ? stride : std::max(1, stride / 2);
    std::printf(
        "\n%dx%d frame; reference: CPU integrator, step 0.5 voxel, every %d-th pixel (%d px)\n",
        side, side, ref_stride, (side / ref_stride) * (side / ref_stride));
    image::Frame ref =
        reference::render(*base_setup, *volume, {.step_voxels = 0.5, .pixel_stride = ref_stride});
    if (side == 512) {
      // The reference's own error: step 0.5 against step 0.25 voxel on a sparser grid.
      const int check_stride = ref_stride * 4;
      image::Frame fine = reference::render(*base_setup, *volume,
                                            {.step_voxels = 0.25, .pixel_stride = check_stride});
      auto e = testing::compare(ref, fine, check_stride);
      std::printf(
          "reference self-check (step 0.5 vs 0.25 voxel, %d px): rel_rmse %.5f max_abs %.5f\n",
          e.pixels, e.relative_rmse, e.max_abs);
    }

    // The plain baseline: one slice per voxel along the slicing axis (the diagonal's voxel count),
    // light buffer at the volume's resolution.
    {
      auto probe = scene::make_frame_setup(s, *volume);
      auto out = (*renderer)->render(*probe, *volume);
      const auto& plan = out->stats.plan;
      const glm::dvec3 box = 2.0 * probe->box_half;
      const double along_s = glm::dot(glm::abs(plan.axis), box);
      const double voxel = box.x / size;
      s.quality.slices = int(std::lround(along_s / voxel));
      s.quality.light_resolution =
          int(std::lround(std::max(plan.u_max - plan.u_min, plan.v_max - plan.v_min) / voxel));
    }
    auto plain_setup = scene::make_frame_setup(s, *volume);
    Timing plain = time_frames(**renderer, *plain_setup, *volume, frames);
    std::printf("%-26s %7s %6s %10s %8s %8s %8s %9s %9s %8s\n", "config", "slices", "light",
                "median_ms", "min_ms", "light_ms", "eye_ms", "rel_rmse", "max_abs", "vs_plain");
    auto row = [&](const char* name, const Timing& t) {
      auto e = testing::compare(t.last.frame, ref, ref_stride);
      std::printf("%-26s %7d %6d %10.1f %8.1f %8.1f %8.1f %9.5f %9.5f %8.2f\n", name,
                  t.last.stats.plan.slices, t.last.stats.plan.light_resolution, t.median_ms,
                  t.min_ms, t.last.stats.light_ms, t.last.stats.eye_ms, e.relative_rmse, e.max_abs,
                  plain.median_ms / t.median_ms);
    };
    row("one slice per voxel", plain);
    if (sweep && side == 512) {
      for (int slices : {48, 64, 96, 128, 176})
        for (int light : {48, 64, 96, 128, 192}) {
          s.quality = {};
          s.quality.slices = slices;
          s.quality.light_resolution = light;
          auto setup = scene::make_frame_setup(s, *volume);
          std::string name = "sweep " + std::to_string(slices) + "x" + std::to_string(light);
          row(name.c_str(), time_frames(**renderer, *setup, *volume, frames));
        }
      continue;
    }
    for (double max_error : {0.04, 0.02, 0.01, 0.005, 0.0025}) {
      s.quality = {};
      s.quality.max_error = max_error;
      auto setup = scene::make_frame_setup(s, *volume);
      Timing t = time_frames(**renderer, *setup, *volume, frames);
      std::string name = "max_error " + std::to_string(max_error).substr(0, 5);
      row(name.c_str(), t);
    }
    for (int slices : {64, 128, 256, 512}) {
      s.quality = {};
      s.quality.slices = slices;
      s.quality.light_resolution = std::min(slices, side);
      auto setup = scene::make_frame_setup(s, *volume);
      Timing t = time_frames(**renderer, *setup, *volume, frames);
      std::string name = "slices " + std::to_string(slices);
      row(name.c_str(), t);
    }
    s.quality = {};
    s.quality.precision = protocol::Precision::float16;
    auto setup16 = scene::make_frame_setup(s, *volume);
    row("default, float16 buffers", time_frames(**renderer, *setup16, *volume, frames));
  }
  return 0;
}
