// Speed against error of the half-angle slicer (issue 4): every scene of frontier_scenes.h under
// every configuration of frontier_configs.h, timed (median and min of N frames after a warm-up)
// and compared with the CPU reference (relative RMSE of linear HDR RGB, max abs error, PSNR of
// the sRGB PNG). Prints a row per point as it is measured and writes DIR/results.json, which
// tests/bench/report/make_report.py turns into REPORT.md and frontier.png.
//   bench_frontier [--out DIR] [--frames 5] [--quick] [--scenes demo_cloud,mri,...]
//                  [--kinds max_error,grid,...] [--no-cache]
// --kinds keeps only those configurations (for a quick look at one axis; not for the report);
// the demo cloud's feature costs run with no --kinds or with "feature" among them.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../support/compare.h"
#include "frame_timing.h"
#include "frontier_configs.h"
#include "frontier_scenes.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"
#include "shared_math.h"

using namespace penumbra;
using nlohmann::json;

namespace {

struct Options {
  std::string out = "build/bench-report";
  int frames = 5;
  bool quick = false;
  bool use_cache = true;
  double reference_step = 0.5;  // voxels; the self-check in the report shows what it costs
  std::vector<std::string> scenes = bench::scene_names();
  std::vector<std::string> kinds;  // empty: all (baseline, grid, precision, ..., max_error)
};

[[noreturn]] void die(const std::string& message) {
  std::fprintf(stderr, "bench_frontier: %s\n", message.c_str());
  std::exit(1);
}

using bench::time_frames;
using bench::Timing;

// The pixels on the reference's grid as a frame of their own, so the PNG encoder sees exactly
// the pixels the reference computed.
image::Frame on_grid(const image::Frame& frame, int stride) {
  image::Frame out;
  out.width = (frame.width + stride - 1) / stride;
  out.height = (frame.height + stride - 1) / stride;
  out.rgba.resize(std::size_t(out.width) * out.height * 4);
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x)
      std::copy_n(frame.pixel(x * stride, y * stride), 4, out.pixel(x, y));
  return out;
}

// PSNR of the 8-bit sRGB PNGs (the project's encoder, the scene's exposure) of two frames.
double png_psnr(const image::Frame& test, const image::Frame& reference, int stride,
                double exposure) {
  auto encode_decode = [&](const image::Frame& f) {
    auto png = image::encode(on_grid(f, stride), protocol::ImageFormat::png, exposure);
    if (!png) die("PNG encoding failed: " + png.error().message);
    auto decoded = image::decode(*png);
    if (!decoded) die("PNG decoding failed: " + decoded.error().message);
    return std::move(*decoded);
  };
  return testing::psnr(encode_decode(test), encode_decode(reference));
}

// The (theta, g) table's error against analytic renormalized HG, emulating the GPU lookup
// (float32 nodes filled as renderer.cpp does, bilinear at eye_pass.comp's coordinates) in
// double: what the table resolution itself costs, apart from the sampler's weight precision.
json table_function_error(int resolution, double g) {
  namespace f64 = shared::f64;
  const int n = resolution;
  auto node = [&](int i, int j) {
    const double c = f64::pen_phase_table_cos(double(i) / (n - 1));
    return double(float(
        f64::pen_hg_renormalized(1.0 - c, 1.0 + c, f64::pen_phase_table_g(double(j) / (n - 1)))));
  };
  const double y = f64::pen_phase_table_v(g) * (n - 1);
  const int j0 = std::min(int(y), n - 2);
  const double fy = y - j0;
  double max_rel = 0, max_abs = 0, sum_sq = 0, sum_ref = 0;
  const int steps = 200000;  // theta steps: ~1.6e-5 rad, far finer than the g = 0.99 peak
  for (int k = 0; k <= steps; ++k) {
    const double theta = M_PI * k / steps;
    const double one_minus_cos = 2.0 * std::pow(std::sin(theta / 2), 2);
    const double one_plus_cos = 2.0 * std::pow(std::cos(theta / 2), 2);
    const double exact = f64::pen_hg_renormalized(one_minus_cos, one_plus_cos, g);
    const double x = f64::pen_phase_table_u(one_minus_cos, one_plus_cos) * (n - 1);
    const int i0 = std::min(int(x), n - 2);
    const double fx = x - i0;
    const double table = (1 - fy) * ((1 - fx) * node(i0, j0) + fx * node(i0 + 1, j0)) +
                         fy * ((1 - fx) * node(i0, j0 + 1) + fx * node(i0 + 1, j0 + 1));
    const double d = table - exact;
    max_abs = std::max(max_abs, std::abs(d));
    max_rel = std::max(max_rel, std::abs(d) / exact);
    const double w = std::sin(theta);  // solid angle
    sum_sq += w * d * d;
    sum_ref += w * exact * exact;
  }
  return {{"resolution", resolution},
          {"g", g},
          {"max_rel_error", max_rel},
          {"max_abs_error", max_abs},
          {"rel_rms_error", std::sqrt(sum_sq / sum_ref)}};
}

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream s(text);
  for (std::string item; std::getline(s, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

Options parse_options(int argc, char** argv) {
  Options o;
  bool frames_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) die(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--out")
      o.out = value();
    else if (arg == "--frames")
      o.frames = std::max(1, std::atoi(value().c_str())), frames_given = true;
    else if (arg == "--quick")
      o.quick = true;
    else if (arg == "--no-cache")
      o.use_cache = false;
    else if (arg == "--scenes")
      o.scenes = split(value());
    else if (arg == "--kinds")
      o.kinds = split(value());
    else
      die("unknown option " + arg +
          "; usage: bench_frontier [--out DIR] [--frames N] [--quick] [--scenes a,b] "
          "[--kinds target,grid,...] [--no-cache]");
  }
  for (const auto& name : o.scenes)
    if (std::find(bench::scene_names().begin(), bench::scene_names().end(), name) ==
        bench::scene_names().end())
      die("unknown scene " + name);
  if (o.quick && !frames_given) o.frames = 2;
  return o;
}

std::string now_utc() {
  std::time_t t = std::time(nullptr);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%d %H:%M UTC", std::gmtime(&t));
  return text;
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = parse_options(argc, argv);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // rows appear as they are measured
  std::filesystem::create_directories(options.out);
  const auto run_start = std::chrono::steady_clock::now();

  auto context = render::Context::create();
  if (!context) die(context.error().message);
  // One Renderer per phase-table resolution (the table is built when a Renderer is created).
  std::map<int, std::unique_ptr<render::Renderer>> renderers;
  auto renderer_for = [&](int table_resolution) -> render::Renderer& {
    auto& r = renderers[table_resolution];
    if (!r) {
      render::RendererOptions ro;
      ro.phase_table_theta = ro.phase_table_g = table_resolution;
      auto created = render::Renderer::create(**context, ro);
      if (!created) die(created.error().message);
      r = std::move(*created);
    }
    return *r;
  };

  json results = {{"device", (*context)->report().chosen},
                  {"cpu", cpu_model()},
                  {"cores", std::thread::hardware_concurrency()},
                  {"date", now_utc()},
                  {"frames", options.frames},
                  {"quick", options.quick},
                  {"reference_step_voxels", options.reference_step},
                  {"scenes", json::array()},
                  {"points", json::array()},
                  {"table_function_error", json::array()},
                  {"table_image_error", json::array()},
                  {"feature_cost", json::array()}};
  auto save = [&] {
    std::ofstream(std::filesystem::path(options.out) / "results.json") << results.dump(1);
  };
  std::printf("device: %s; %d timed frames per point after one warm-up\n",
              (*context)->report().chosen.c_str(), options.frames);

  for (int resolution : {64, 256, 1024})
    for (double g : {0.9, 0.99})
      results["table_function_error"].push_back(table_function_error(resolution, g));

  for (bench::BenchScene& b : bench::make_scenes(options.scenes, options.quick, options.out)) {
    auto setup = scene::make_frame_setup(b.scene, b.volume);
    if (!setup) die(b.name + ": " + setup.error().message);
    const auto& image = b.scene.image;
    std::printf("\n== %s: %s; volume %dx%dx%d, frame %dx%d\n", b.name.c_str(),
                b.description.c_str(), b.volume.dims[0], b.volume.dims[1], b.volume.dims[2],
                image.width, image.height);
    const bench::ReferenceFrame ref = bench::reference_frame(
        b, *setup, b.reference_step_voxels > 0.0 ? b.reference_step_voxels : options.reference_step,
        options.out, options.use_cache);
    std::printf(
        "reference: CPU, step %.2g voxel, pixel stride %d; %s; self-check vs half step: "
        "rel_rmse %.5f (%d px)\n",
        ref.step_voxels, ref.stride,
        ref.cached ? "from the cache"
                   : ("computed in " + std::to_string(int(ref.seconds)) + " s").c_str(),
        ref.self_check_rel_rmse, ref.self_check_pixels);

    // The plain baseline's counts, from the plan of a default frame (bench_slicer's approach):
    // one slice per voxel along the slicing axis, the light buffer one texel per voxel.
    // An explicit plan: the axis and the light plane's extent do not depend on the slice
    // count, and the max_error points then pay for (and report) their own error estimates.
    render::Renderer& probe_renderer = renderer_for(1024);
    scene::FrameSetup probe_setup = *setup;
    probe_setup.quality.slices = 16;
    probe_setup.quality.light_resolution = 16;
    auto probe = probe_renderer.render(probe_setup, b.volume);
    if (!probe) die(b.name + ": " + probe.error().message);
    const auto& plan = probe->stats.plan;
    const glm::dvec3 box = 2.0 * setup->box_half;
    const double voxel =
        std::min({box.x / b.volume.dims[0], box.y / b.volume.dims[1], box.z / b.volume.dims[2]});
    const int base_slices = int(std::lround(glm::dot(glm::abs(plan.axis), box) / voxel));
    const int base_light =
        int(std::lround(std::max(plan.u_max - plan.u_min, plan.v_max - plan.v_min) / voxel));
    results["scenes"].push_back(
        {{"name", b.name},
         {"description", b.description},
         {"dims", b.volume.dims},
         {"spacing", b.volume.spacing},
         {"width", image.width},
         {"height", image.height},
         {"varying_g", b.varying_g},
         {"baseline_slices", base_slices},
         {"baseline_light_resolution", base_light},
         {"reference_stride", ref.stride},
         {"reference_step_voxels", ref.step_voxels},
         {"reference_pixels", ((image.width + ref.stride - 1) / ref.stride) *
                                  ((image.height + ref.stride - 1) / ref.stride)},
         {"reference_seconds", ref.seconds},
         {"reference_cached", ref.cached},
         {"reference_self_check_rel_rmse", ref.self_check_rel_rmse}});
    std::printf("%-34s %6s %5s %5s %-19s %4s %4s %4s %9s %8s %8s %8s %9s %8s %7s %8s %8s\n",
                "config", "slices", "light", "prec", "phase", "pre", "skip", "evts", "median_ms",
                "min_ms", "light_ms", "eye_ms", "rel_rmse", "max_abs", "psnr", "pred", "est_ms");

    for (const bench::Config& c : bench::make_configs(options.quick, b.varying_g)) {
      if (!options.kinds.empty() &&
          std::find(options.kinds.begin(), options.kinds.end(), c.kind) == options.kinds.end())
        continue;
      protocol::Scene s = b.scene;
      s.quality = {};
      s.quality.precision = c.precision;
      if (c.max_error) {
        s.quality.max_error = *c.max_error;
      } else {
        s.quality.slices = std::max(2, int(std::lround(c.slice_factor * base_slices)));
        s.quality.light_resolution = std::max(8, int(std::lround(c.light_factor * base_light)));
      }
      auto point_setup = scene::make_frame_setup(s, b.volume);
      if (!point_setup) die(b.name + " " + c.label + ": " + point_setup.error().message);
      render::Renderer& renderer = renderer_for(c.table_resolution);
      renderer.set_varying_g(c.phase);
      renderer.set_preintegration(c.preintegration);
      renderer.set_space_skipping(c.space_skipping);
      renderer.set_light_events(c.light_events);
      renderer.set_thin_light(c.thin_light);
      const Timing t = time_frames(renderer, *point_setup, b.volume, options.frames);
      const auto& st = t.last.stats;
      const auto e = testing::compare(t.last.frame, ref.frame, ref.stride, &ref.volume);
      const double psnr = png_psnr(t.last.frame, ref.frame, ref.stride, image.exposure);
      std::printf(
          "%-34s %6d %5d %5s %-19s %4s %4s %4s %9.1f %8.1f %8.1f %8.1f %9.5f %8.5f %7.2f %8.5f "
          "%8.1f\n",
          c.label.c_str(), st.plan.slices, st.plan.light_resolution,
          st.precision == "float16" ? "f16" : "f32", st.phase_path.c_str(),
          st.preintegrated ? "on" : "off", st.space_skipping ? "on" : "off",
          st.thin_light     ? "thin"
          : st.light_events ? "on"
                            : "off",
          t.median_ms, t.min_ms, st.light_ms, st.eye_ms, e.relative_rmse, e.max_abs, psnr,
          st.error_estimated ? st.predicted_error : std::nan(""), t.estimate_ms);
      json point = {
          {"scene", b.name},
          {"kind", c.kind},
          {"label", c.label},
          {"slice_factor", c.slice_factor},
          {"light_factor", c.light_factor},
          {"requested_precision", protocol::to_string(c.precision)},
          {"requested_preintegration", bench::to_string(c.preintegration)},
          {"requested_space_skipping", bench::to_string(c.space_skipping)},
          {"requested_phase", c.phase == render::PhaseEvaluation::table ? "table" : "analytic"},
          {"table_resolution", c.table_resolution},
          {"slices", st.plan.slices},
          {"light_resolution", st.plan.light_resolution},
          {"chunks", st.plan.chunks},
          {"precision", st.precision},
          {"phase_path", st.phase_path},
          {"preintegrated", st.preintegrated},
          {"space_skipping", st.space_skipping},
          {"light_events", st.light_events},
          {"thin_light", st.thin_light},
          {"median_ms", t.median_ms},
          {"min_ms", t.min_ms},
          {"first_ms", t.first_ms},        // the untimed first frame, its estimate included
          {"estimate_ms", t.estimate_ms},  // that frame's error estimate (0: none made)
          {"light_ms", st.light_ms},
          {"eye_ms", st.eye_ms},
          {"rel_rmse", e.relative_rmse},
          {"max_abs", e.max_abs},
          {"alpha_max_abs", e.alpha_max_abs},
          {"psnr", std::isfinite(psnr) ? json(psnr) : json(nullptr)},
          {"target", c.max_error ? json(*c.max_error) : json(nullptr)},
          {"predicted_error",  // null where the frame says its error is not estimated
           c.max_error && st.error_estimated ? json(st.predicted_error) : json(nullptr)}};
      results["points"].push_back(point);
      save();
      if (c.kind == "baseline") {  // what the scene looks like, for whoever reads the report
        if (auto png = image::encode(t.last.frame, protocol::ImageFormat::png, image.exposure))
          std::ofstream(std::filesystem::path(options.out) / (b.name + "-baseline.png"),
                        std::ios::binary)
              .write(reinterpret_cast<const char*>(png->data()), std::streamsize(png->size()));
      }
    }

    // The table against per-sample analytic HG in whole frames at g = 0.9 and 0.99: the same
    // plan (the renderer's default for the scene), only the phase evaluation differs. The light
    // is put exactly behind the volume on the view axis so the frame spans theta = 0..~20 deg:
    // at g = 0.99 the peak is ~1 degree wide and off-axis light would never show it.
    if (b.varying_g) {
      for (double g : {0.9, 0.99}) {
        protocol::Scene s = b.scene;
        for (auto& p : s.transfer_function.points) p.g = g;
        s.phase.g = g;
        const glm::dvec3 toward_light = glm::normalize(
            glm::dvec3(s.camera.target[0], s.camera.target[1], s.camera.target[2]) -
            glm::dvec3(s.camera.position[0], s.camera.position[1], s.camera.position[2]));
        s.light.direction = {toward_light.x, toward_light.y, toward_light.z};
        auto gs = scene::make_frame_setup(s, b.volume);
        if (!gs) die(gs.error().message);
        auto render_with = [&](int resolution, render::PhaseEvaluation evaluation) {
          render::Renderer& r = renderer_for(resolution);
          r.set_varying_g(evaluation);
          r.set_preintegration(render::Preintegration::automatic);
          r.set_space_skipping(render::SpaceSkipping::automatic);
          r.set_light_events(render::LightEvents::automatic);
          r.set_thin_light(render::ThinLight::automatic);
          auto out = r.render(*gs, b.volume);
          if (!out) die(out.error().message);
          return std::move(out->frame);
        };
        const image::Frame analytic = render_with(1024, render::PhaseEvaluation::analytic);
        for (int resolution :
             options.quick ? std::vector<int>{64} : std::vector<int>{64, 256, 1024}) {
          const auto e =
              testing::compare(render_with(resolution, render::PhaseEvaluation::table), analytic);
          std::printf(
              "table %4d vs analytic HG, g = %.2f, whole frame: rel_rmse %.6f max_abs %.6f\n",
              resolution, g, e.relative_rmse, e.max_abs);
          results["table_image_error"].push_back({{"scene", b.name},
                                                  {"g", g},
                                                  {"resolution", resolution},
                                                  {"rel_rmse", e.relative_rmse},
                                                  {"max_abs", e.max_abs}});
        }
      }
    }
    // What each scene feature costs where it is used (issue 16), against the same scene
    // without it, at the default target: the demo cloud cut by a clip plane (its light through
    // the cut, or its shadow kept) and by a crop box; chromatic attenuation whose densest
    // channel is the grey medium's (0.25, 0.5, 1: the same plan, the eye pass per channel);
    // the gradient surface term; two and four lights; the light as a point light and as a spot
    // where the sun is (its falloff making up for the distance), and a point light inside.
    // Timed alternately, several rounds.
    const bool features_wanted =
        options.kinds.empty() ||
        std::find(options.kinds.begin(), options.kinds.end(), "feature") != options.kinds.end();
    if (b.name == "demo_cloud" && features_wanted) {
      struct Feature {
        std::string label;
        protocol::Clip clip;
        std::optional<protocol::Vec3> extinction;
        std::optional<protocol::Surface> surface;
        std::vector<protocol::Light> more_lights;  // lights beyond the scene's own
        std::optional<protocol::Light> light;      // instead of the scene's own
        bool plan_of_none = false;  // at the plan the scene without features chose, explicit
        std::size_t baseline = 0;   // the feature its ratio is against
      };
      std::vector<Feature> features(15);
      features[0].label = "none";
      features[1].label = "clip plane";
      features[1].clip.planes = {{{0.0, 0.0, 0.0}, {-0.957826, 0.0, 0.287348}}};
      features[2].label = "clip plane, shadows kept";
      features[2].clip = features[1].clip;
      features[2].clip.shadows = protocol::ClipShadows::keep;
      features[3].label = "crop box";
      features[3].clip.box = protocol::ClipBox{{-0.5, -0.5, -0.5}, {0.1, 0.5, 0.5}};
      features[4].label = "chromatic (0.25, 0.5, 1)";
      features[4].extinction = protocol::Vec3{0.25, 0.5, 1.0};
      // The estimate may choose another plan for it (its red and green are thinner): the eye
      // pass's work per channel at the same plan, too.
      features[5].label = "none, its plan explicit";
      features[5].plan_of_none = true;
      features[6].label = "chromatic, that plan";
      features[6].extinction = features[4].extinction;
      features[6].plan_of_none = true;
      features[6].baseline = 5;
      features[7].label = "surface term";
      features[7].surface = protocol::Surface{.weight = 0.8, .specular = 0.3};
      // Its estimate asks for more slices (the detail it adds): its own work per piece too.
      features[8].label = "surface term, that plan";
      features[8].surface = features[7].surface;
      features[8].plan_of_none = true;
      features[8].baseline = 5;
      // More lights: a dimmer blue fill light from the other side, then a rim light behind the
      // cloud and one from below; each light is its own half-angle slicing (lights.cpp), at the
      // target's share 1/sqrt(n) each.
      protocol::Light fill, rim, below;
      fill.direction = {-0.6, 0.3, 0.74};
      fill.color = {0.5, 0.6, 1.0};
      fill.intensity = 0.5 * b.scene.light.intensity;
      rim.direction = {0.1, 0.4, -0.91};
      rim.intensity = b.scene.light.intensity;
      below.direction = {0.3, -0.9, 0.3};
      below.color = {1.0, 0.8, 0.6};
      below.intensity = 0.3 * b.scene.light.intensity;
      for (protocol::Light* l : {&fill, &rim, &below}) {
        const double n = std::hypot(l->direction[0], l->direction[1], l->direction[2]);
        for (double& x : l->direction) x /= n;
        l->ambient = 0.0;
      }
      features[9].label = "2 lights";
      features[9].more_lights = {fill};
      features[10].label = "4 lights";
      features[10].more_lights = {fill, rim, below};
      features[11].label = "2 lights, that plan";
      features[11].more_lights = {fill};
      features[11].plan_of_none = true;
      features[11].baseline = 5;
      // Point and spot lights (their light pass is the light grid): at 2 units toward the sun,
      // its intensity times 4 + r_min^2 (the same radiance at the centre), and one inside.
      protocol::Light point = b.scene.light;
      point.type = "point";
      point.position = {2.0 * point.direction[0], 2.0 * point.direction[1],
                        2.0 * point.direction[2]};
      point.intensity *= 4.0;
      features[12].label = "point light";
      features[12].light = point;
      protocol::Light spot = point;
      spot.type = "spot";
      spot.cone_angle_deg = 30.0;
      spot.cone_softness = 0.3;
      features[13].label = "spot light (30 degrees)";
      features[13].light = spot;
      protocol::Light inside = point;
      inside.position = {0.05, 0.1, 0.0};
      inside.intensity = 0.02 * b.scene.light.intensity;
      features[14].label = "point light inside";
      features[14].light = inside;
      std::vector<std::vector<double>> medians(features.size());
      std::vector<render::FrameStats> stats(features.size());
      render::Renderer& r = renderer_for(1024);
      r.set_varying_g(render::PhaseEvaluation::analytic);
      r.set_preintegration(render::Preintegration::automatic);
      r.set_space_skipping(render::SpaceSkipping::automatic);
      r.set_light_events(render::LightEvents::automatic);
      r.set_thin_light(render::ThinLight::automatic);
      const int rounds = options.quick ? 1 : 3;
      for (int round = 0; round < rounds; ++round)
        for (std::size_t i = 0; i < features.size(); ++i) {
          protocol::Scene s = b.scene;
          s.quality = {};
          s.clip = features[i].clip;
          s.transfer_function.extinction_color = features[i].extinction;
          s.surface = features[i].surface;
          s.more_lights = features[i].more_lights;
          if (features[i].light) s.light = *features[i].light;
          if (features[i].plan_of_none) {  // (features[0] was timed first in this round)
            s.quality.slices = stats[0].plan.slices;
            s.quality.light_resolution = stats[0].plan.light_resolution;
          }
          auto fs = scene::make_frame_setup(s, b.volume);
          if (!fs) die(fs.error().message);
          const Timing t = time_frames(r, *fs, b.volume, options.frames);
          medians[i].push_back(t.median_ms);
          stats[i] = t.last.stats;
        }
      auto median = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return v[v.size() / 2];
      };
      // The point and spot lights' frames against the CPU reference (on a transparent
      // background, every 4th pixel each way): the error their time comes with.
      std::vector<double> achieved(features.size(), -1.0);
      for (std::size_t i = 0; i < features.size(); ++i) {
        if (!features[i].light) continue;
        protocol::Scene s = b.scene;
        s.quality = {};
        s.light = *features[i].light;
        s.image.background = {0.0, 0.0, 0.0, 0.0};
        auto fs = scene::make_frame_setup(s, b.volume);
        if (!fs) die(fs.error().message);
        auto out = r.render(*fs, b.volume);
        if (!out) die(out.error().message);
        const int stride = options.quick ? 8 : 4;
        const image::Frame ref =
            reference::render(*fs, b.volume, {.step_voxels = 0.5, .pixel_stride = stride});
        achieved[i] = testing::compare(out->frame, ref, stride).relative_rmse;
      }
      for (std::size_t i = 0; i < features.size(); ++i) {
        const double ms = median(medians[i]);
        const double base = median(medians[features[i].baseline]);
        // Several lights: each light's slices (the first's plan is the row's).
        std::string per_light;
        nlohmann::json light_slices = nlohmann::json::array();
        for (const auto& l : stats[i].lights) {
          per_light += (per_light.empty() ? " lights " : ",") + std::to_string(l.plan.slices);
          light_slices.push_back(l.plan.slices);
        }
        char against_reference[48] = "";
        if (achieved[i] >= 0.0)
          std::snprintf(against_reference, sizeof against_reference, " achieved %.4f", achieved[i]);
        std::printf("feature %-26s %8.1f ms  %.2fx  slices %d light %d predicted %.4f%s%s\n",
                    features[i].label.c_str(), ms, ms / base, stats[i].plan.slices,
                    stats[i].plan.light_resolution, stats[i].predicted_error, against_reference,
                    per_light.c_str());
        results["feature_cost"].push_back(
            {{"scene", b.name},
             {"feature", features[i].label},
             {"median_ms", ms},
             {"ratio", ms / base},
             {"against", features[features[i].baseline].label},
             {"slices", stats[i].plan.slices},
             {"light_resolution", stats[i].plan.light_resolution},
             {"predicted_error", stats[i].predicted_error},
             {"lights", 1 + features[i].more_lights.size()},
             {"light_slices", light_slices},
             {"achieved_error",
              achieved[i] >= 0.0 ? nlohmann::json(achieved[i]) : nlohmann::json()},
             {"rounds", rounds}});
      }
    }
    save();
  }
  results["wall_seconds"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
  save();
  std::printf("\nwrote %s/results.json in %.0f s\n", options.out.c_str(),
              results["wall_seconds"].get<double>());
  return 0;
}
