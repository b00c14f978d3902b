// Multiple scattering (issue 18): how far DESIGN.md's single-scattering frame is from the
// path-traced ground truth (server/reference/path_tracer.h) for a thick cloud, and what the
// ground truth costs. For each lighting: the slicer's frame at max_error 0.01 (its time, and
// its relative RMSE against the single-scattering reference and against the path tracer),
// the single-scattering reference against the path tracer (the model's own error, whatever
// the discretisation), and the path tracer's time and noise (the RMS of its per-pixel standard
// errors over the RMS of its radiance, and the time a 1% noise would take at 1 / sqrt(paths)).
//   build/tests/bench/bench_multiple_scattering [--size 64] [--side 64] [--samples 1024]
//       [--frames 3] [--opacity 0.55] [--albedo 0.99] [--g 0.8] [--json FILE] [--dump DIR]
// --json writes the figures for tests/bench/report/make_report.py (the report's
// multiple-scattering rows); --dump writes, per lighting, what
// tests/bench/multiple_scattering/formulations.py measures approximations with: DIR/<lighting>
// .sigma (the extinction per voxel, float64, x fastest), .ss, .pt and .ptvar (the
// single-scattering reference, the path tracer's means and variances: float32 RGBA) and .json
// (camera, light, albedo, g).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "frame_timing.h"
#include "penumbra/diffusion/diffusion.h"
#include "penumbra/reference/path_tracer.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

using namespace penumbra;

namespace {

struct Args {
  std::string json, dump;
  int size = 64, side = 64, samples = 1024, frames = 3;
  double opacity = 0.55, albedo = 0.99, g = 0.8;  // 0.55: optical depth 24 through the centre
};

protocol::Scene cloud(const Args& a, protocol::Vec3 light) {
  protocol::Scene s;
  s.volume.builtin = "cloud";
  s.volume.size = a.size;
  s.camera.position = {0.0, 0.0, 2.0};
  s.light.direction = light;
  s.light.intensity = 8.0;
  s.light.ambient = 0.0;
  protocol::TfPoint lo{0.0, {1, 1, 1}, 0.0, 0.0}, hi{1.0, {1, 1, 1}, a.opacity, 0.0};
  lo.albedo = hi.albedo = a.albedo;
  s.transfer_function.points = {lo, hi};
  s.phase.model = protocol::PhaseModel::hg;
  s.phase.g = a.g;
  s.phase.normalization = protocol::Normalization::normalized;
  s.image.width = s.image.height = a.side;
  s.image.background = {0, 0, 0, 0};
  s.quality.max_error = 0.01;
  return s;
}

// Relative RMSE of a's radiance against b's over all pixels (transparent background: the
// volume's own radiance).
double rel_rmse(const image::Frame& a, const image::Frame& b) {
  double d = 0.0, n = 0.0;
  for (std::size_t i = 0; i < b.rgba.size(); i += 4)
    for (int c = 0; c < 3; ++c) {
      const double e = double(a.rgba[i + c]) - b.rgba[i + c];
      d += e * e;
      n += double(b.rgba[i + c]) * b.rgba[i + c];
    }
  return n > 0.0 ? std::sqrt(d / n) : 0.0;
}

// The optical depth through the box's centre along z (densest channel).
double depth_across(const scene::FrameSetup& f, const formats::Volume& v) {
  const int n = 4000;
  double tau = 0.0;
  for (int i = 0; i < n; ++i) {
    const glm::dvec3 x(0.0, 0.0, -f.box_half.z + (i + 0.5) * 2.0 * f.box_half.z / n);
    const double a =
        f.tf.evaluate(reference::sample_trilinear(v, scene::world_to_texture(f, x))).opacity;
    tau += -std::log1p(-std::min(a, 1.0 - 1e-15)) / f.tf.opacity_unit_distance * 2.0 *
           f.box_half.z / n;
  }
  return tau;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const double v = std::atof(argv[i + 1]);
    if (k == "--json") a.json = argv[i + 1];
    if (k == "--dump") a.dump = argv[i + 1];
    if (k == "--size") a.size = int(v);
    if (k == "--side") a.side = int(v);
    if (k == "--samples") a.samples = int(v);
    if (k == "--frames") a.frames = int(v);
    if (k == "--opacity") a.opacity = v;
    if (k == "--albedo") a.albedo = v;
    if (k == "--g") a.g = v;
  }
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  auto context = render::Context::create();
  if (!context) return std::fprintf(stderr, "%s\n", context.error().message.c_str()), 1;
  auto renderer = render::Renderer::create(**context);
  if (!renderer) return std::fprintf(stderr, "%s\n", renderer.error().message.c_str()), 1;
  auto volume = formats::make_builtin("cloud", a.size);
  if (!volume) return std::fprintf(stderr, "%s\n", volume.error().message.c_str()), 1;
  std::printf("device: %s\n", (*context)->report().chosen.c_str());

  struct Lighting {
    const char* name;
    protocol::Vec3 direction;
  };
  const Lighting lightings[] = {{"back-lit", {0.3, 0.2, -1.0}}, {"front-lit", {0.3, 0.5, 1.0}}};
  bool first = true;
  nlohmann::json out = {{"device", (*context)->report().chosen},
                        {"size", a.size},
                        {"side", a.side},
                        {"samples", a.samples},
                        {"albedo", a.albedo},
                        {"g", a.g},
                        {"rows", nlohmann::json::array()}};
  for (const Lighting& l : lightings) {
    const protocol::Scene s = cloud(a, l.direction);
    auto setup = scene::make_frame_setup(s, *volume);
    if (!setup) return std::fprintf(stderr, "%s\n", setup.error().message.c_str()), 1;
    if (first) {
      out["optical_depth"] = depth_across(*setup, *volume);
      std::printf(
          "scene: builtin cloud %d^3, %dx%d, albedo %.3g, HG g = %.2f normalized, ambient 0, "
          "optical depth %.1f through the centre; path tracer %d paths per pixel\n\n",
          a.size, a.side, a.side, a.albedo, a.g, depth_across(*setup, *volume), a.samples);
      std::printf("%-10s %9s %7s %12s %12s %12s %9s %9s %10s %11s %8s %9s\n", "lighting",
                  "slicer_ms", "slices", "slicer_vs_ss", "slicer_vs_pt", "ss_vs_pt", "pt_noise",
                  "pt_ms", "pt_vs_frame", "pt_ms_at_1%", "bounces", "truncated");
      first = false;
    }
    const bench::Timing t = bench::time_frames(**renderer, *setup, *volume, a.frames);
    // The slicer with multiple scattering (quality.multiple_scattering "on"): its first frame
    // solves the field, the timed ones reuse it, as an orbit does.
    scene::FrameSetup setup_ms = *setup;
    setup_ms.quality.multiple_scattering = protocol::MultipleScattering::on;
    const bench::Timing t_ms = bench::time_frames(**renderer, setup_ms, *volume, a.frames);
    const auto t_ss = std::chrono::steady_clock::now();
    const image::Frame ss = reference::render(*setup, *volume, {.step_voxels = 0.5});
    const double ss_ms = ms_since(t_ss);
    // The multiple-scattering approximation (penumbra/diffusion) on the reference: its model's
    // error, whatever the slicer's discretisation.
    const auto t_field = std::chrono::steady_clock::now();
    const diffusion::Field field = diffusion::solve(*setup, *volume);
    const double field_ms = ms_since(t_field);
    const image::Frame ms_ref =
        reference::render(*setup, *volume, {.step_voxels = 0.5, .multiple_scattering = true});
    reference::PathOptions po;
    po.samples = a.samples;
    const auto t_pt = std::chrono::steady_clock::now();
    const reference::PathFrame pt = reference::path_trace(*setup, *volume, po);
    const double pt_ms = ms_since(t_pt);
    double var = 0.0, sum2 = 0.0;
    for (std::size_t i = 0; i < pt.frame.rgba.size(); i += 4)
      for (int c = 0; c < 3; ++c) {
        var += pt.variance[i + c];
        sum2 += double(pt.frame.rgba[i + c]) * pt.frame.rgba[i + c];
      }
    // The noise falls as 1 / sqrt(paths): the time a 1% noise would take.
    const double noise = sum2 > 0.0 ? std::sqrt(var / sum2) : 0.0;
    // An unbiased tracer's expected squared error is its variance: taken out of a frame's.
    const auto denoised = [&](const image::Frame& f) {
      const double e = rel_rmse(f, pt.frame);
      return std::sqrt(std::max(e * e - noise * noise, 0.0));
    };
    std::printf("%-10s %9.1f %7d %12.4f %12.4f %12.4f %9.4f %9.0f %10.0f %11.0f %8d %9llu\n",
                l.name, t.median_ms, t.last.stats.plan.slices, rel_rmse(t.last.frame, ss),
                rel_rmse(t.last.frame, pt.frame), rel_rmse(ss, pt.frame), noise, pt_ms,
                pt_ms / t.median_ms, pt_ms * (noise / 0.01) * (noise / 0.01), pt.stats.longest_path,
                (unsigned long long)pt.stats.truncated);
    out["rows"].push_back({{"lighting", l.name},
                           {"slicer_ms", t.median_ms},
                           {"slices", t.last.stats.plan.slices},
                           {"slicer_vs_ss", rel_rmse(t.last.frame, ss)},
                           {"slicer_vs_pt", rel_rmse(t.last.frame, pt.frame)},
                           {"ss_vs_pt", rel_rmse(ss, pt.frame)},
                           {"ms_ref_vs_pt", rel_rmse(ms_ref, pt.frame)},
                           {"ms_ref_vs_pt_denoised", denoised(ms_ref)},
                           {"field_ms", field_ms},
                           {"ms_slicer_ms", t_ms.median_ms},
                           {"ms_slicer_first_ms", t_ms.first_ms},
                           {"ms_slicer_vs_ms_ref", rel_rmse(t_ms.last.frame, ms_ref)},
                           {"ms_slicer_vs_pt", rel_rmse(t_ms.last.frame, pt.frame)},
                           {"ms_slicer_vs_pt_denoised", denoised(t_ms.last.frame)},
                           {"ms_model_error", t_ms.last.stats.model_error},
                           {"ss_vs_pt_denoised", denoised(ss)},
                           {"field_cells", field.cells.x},
                           {"pt_noise", noise},
                           {"pt_ms", pt_ms},
                           {"pt_ms_at_1pct", pt_ms * (noise / 0.01) * (noise / 0.01)},
                           {"ss_ms", ss_ms},
                           {"bounces", pt.stats.longest_path}});
    std::printf(
        "           multiple-scattering approximation on the reference: %.4f from the path "
        "tracer (%.4f with the tracer's noise taken out); its field %d^3 cells, %d CG "
        "iterations, %.0f ms\n",
        rel_rmse(ms_ref, pt.frame), denoised(ms_ref), field.cells.x, field.stats.cg_iterations,
        field_ms);
    std::printf(
        "           slicer with it: %.1f ms (%.2fx the single-scattering frame; first frame "
        "%.0f ms with the solve), %.4f from its reference, %.4f from the path tracer (%.4f "
        "without the tracer's noise; its X-Penumbra-Model-Error %.4f)\n",
        t_ms.median_ms, t_ms.median_ms / t.median_ms, t_ms.first_ms,
        rel_rmse(t_ms.last.frame, ms_ref), rel_rmse(t_ms.last.frame, pt.frame),
        denoised(t_ms.last.frame), t_ms.last.stats.model_error);
    std::printf(
        "           (single-scattering reference %.0f ms; path tracer %.3g paths, %.3g "
        "scatterings, %.3g tentative collisions)\n",
        ss_ms, double(pt.stats.paths), double(pt.stats.scatterings), double(pt.stats.collisions));
    if (!a.dump.empty()) {  // prototype data: extinction per voxel, frames, camera, light
      const std::string base = a.dump + "/" + l.name;
      std::vector<double> sig(volume->voxel_count());
      for (std::size_t i = 0; i < sig.size(); ++i) {
        const double op = setup->tf.evaluate(volume->values[i]).opacity;
        sig[i] = -std::log1p(-std::min(op, 1.0 - 1e-15)) / setup->tf.opacity_unit_distance;
      }
      std::ofstream(base + ".sigma", std::ios::binary)
          .write(reinterpret_cast<const char*>(sig.data()), sig.size() * sizeof(double));
      auto wr = [&](const std::string& n, const std::vector<float>& v) {
        std::ofstream(base + n, std::ios::binary)
            .write(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
      };
      wr(".pt", pt.frame.rgba);
      wr(".ptvar", pt.variance);
      wr(".ss", ss.rgba);
      const auto& c = setup->camera;
      nlohmann::json m = {
          {"box_half", {setup->box_half.x, setup->box_half.y, setup->box_half.z}},
          {"position", {c.position.x, c.position.y, c.position.z}},
          {"forward", {c.forward.x, c.forward.y, c.forward.z}},
          {"right", {c.right.x, c.right.y, c.right.z}},
          {"up", {c.up.x, c.up.y, c.up.z}},
          {"scale", c.scale},
          {"aspect", c.aspect},
          {"light", {setup->light.direction.x, setup->light.direction.y, setup->light.direction.z}},
          {"radiance", setup->light.radiance.x},
          {"dims", volume->dims},
          {"albedo", a.albedo},
          {"g", a.g}};
      std::ofstream(base + ".json") << m.dump(2);
    }
  }
  if (!a.json.empty()) std::ofstream(a.json) << out.dump(2) << "\n";
  return 0;
}
