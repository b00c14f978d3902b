// Scenes for bench_frontier: each stresses a different part of the error model (DESIGN.md 1).
// Sizes are chosen so the full sweep fits about 15 minutes on a 2-core lavapipe machine: the
// demo cloud at the daemon's size (128^3, 512x512), the others 128^3..160^3 at 256..384 pixels.
#include "frontier_scenes.h"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../support/compare.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/reference/reference.h"

namespace penumbra::bench {
namespace {

namespace fs = std::filesystem;

const char* kNifti = "/usr/lib/python3/dist-packages/nibabel/tests/data/anatomical.nii";

protocol::Scene base_scene(int side) {
  protocol::Scene s;
  s.image.width = s.image.height = side;
  // Opaque background: the sRGB PNG then has alpha 1 everywhere, so its PSNR compares what a
  // viewer sees rather than straight colour divided by a tiny alpha at the silhouette.
  s.image.background = {0.1, 0.15, 0.25, 1.0};
  s.phase.model = protocol::PhaseModel::hg;
  return s;
}

BenchScene builtin_scene(const std::string& name, const std::string& builtin, int size, int side) {
  BenchScene b;
  b.name = name;
  b.scene = base_scene(side);
  b.scene.volume.builtin = builtin;
  b.scene.volume.size = size;
  if (auto v = formats::make_builtin(builtin, size)) b.volume = std::move(*v);
  return b;
}

// clients/cli's demo: the cloud lit from behind, HG g = 0.6, at the daemon's --demo size.
BenchScene demo_cloud(bool quick) {
  BenchScene b = builtin_scene("demo_cloud", "cloud", quick ? 48 : 128, quick ? 128 : 512);
  auto& s = b.scene;
  s.camera.position = {1.3, 0.95, 1.6};
  s.light.direction = {-0.75, 0.1, -0.65};
  s.light.intensity = 4.0;
  s.light.ambient = 0.05;
  s.light.color = {1.0, 0.97, 0.9};
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 1, 1}, 0.15, 0.0}};
  s.phase.g = 0.6;
  b.description = "clients/cli demo: builtin cloud, lit from behind, HG g = 0.6";
  return b;
}

// The cloud lit from behind, the light 8 degrees off the view axis so the g = 0.9 forward
// peak (renormalized HG is 0.1 at 10 degrees) lies inside the 30-degree view; g comes from the
// transfer function, so it is evaluated per sample (analytic or from the 2D table).
BenchScene backlit_cloud(bool quick, double g) {
  BenchScene b = builtin_scene("backlit_g09", "cloud", quick ? 48 : 128, quick ? 128 : 384);
  auto& s = b.scene;
  s.light.direction = {-0.509, -0.331, -0.794};
  s.light.intensity = 3.0;
  s.light.ambient = 0.05;
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, g}, {1.0, {1, 1, 1}, 0.15, g}};
  s.phase.g = g;
  s.phase.g_source = protocol::GSource::transfer_function;
  b.varying_g = true;
  b.description = "builtin cloud lit from behind, HG g = 0.9 per sample (transfer function g)";
  return b;
}

BenchScene constant_box(bool quick) {
  BenchScene b = builtin_scene("box", "box", quick ? 48 : 128, quick ? 128 : 256);
  auto& s = b.scene;
  s.light.direction = {0.6, 0.8, 0.3};
  s.light.intensity = 2.0;
  s.light.ambient = 0.1;
  // Optical depth ~2.6 across the box: shadows that are neither absent nor saturated.
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {0.9, 0.8, 0.7}, 0.02, 0.0}};
  s.phase.g = 0.4;
  b.description = "builtin box, constant density 1.0 (optical depth ~2.6 per side), HG g = 0.4";
  return b;
}

BenchScene thin_shell(bool quick) {
  BenchScene b = builtin_scene("shell", "shell", quick ? 64 : 160, quick ? 128 : 384);
  auto& s = b.scene;
  s.light.intensity = 2.5;
  s.light.ambient = 0.1;
  // Dense: ~0.9 opacity through the 2-voxel wall at normal incidence, more at grazing angles.
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0},
                                {0.5, {1.0, 0.7, 0.4}, 0.4, 0.0},
                                {1.0, {1.0, 0.8, 0.5}, 0.7, 0.0}};
  s.phase.g = 0.6;
  b.description = "builtin shell (2 voxels thick), dense (opacity 0.7 per voxel), HG g = 0.6";
  return b;
}

// nibabel's anatomical.nii (33x41x25, 2 mm): faint soft tissue and a denser high-value band.
BenchScene mri(bool quick, const std::string& out_dir) {
  BenchScene b;
  b.name = "mri";
  b.scene = base_scene(quick ? 96 : 384);
  // Read with the project's own NIfTI loader (server/formats/src/nifti.cpp).
  (void)out_dir;
  auto volume = formats::load_volume_file(kNifti);
  if (!volume) {
    std::fprintf(stderr, "mri: %s: %s (python3-nibabel installed?)\n", kNifti,
                 volume.error().message.c_str());
    return b;
  }
  b.volume = std::move(*volume);
  b.volume.id = formats::content_hash(b.volume);
  auto& s = b.scene;
  s.volume.kind = protocol::VolumeRef::Kind::path;  // for the cache key; the volume is loaded
  s.volume.builtin = "cloud";
  s.volume.size = 64;
  s.volume.path = "anatomical.nii";
  s.camera.position = {2.2, 1.2, 1.9};
  s.camera.up = {0.0, 0.0, 1.0};  // k is the head's long axis
  s.light.direction = {0.5, 0.3, 0.81};
  s.light.intensity = 2.0;
  s.light.ambient = 0.2;
  // Values in the scanner's units: background < 4500, soft tissue 5000..9500, a denser band
  // above 10500 (white matter on this T1 scan).
  s.transfer_function.points = {{4500, {0.8, 0.5, 0.4}, 0.0, 0.0},
                                {7000, {0.85, 0.6, 0.5}, 0.015, 0.0},
                                {9500, {0.9, 0.7, 0.6}, 0.02, 0.0},
                                {10500, {1.0, 0.95, 0.85}, 0.25, 0.0},
                                {13000, {1.0, 1.0, 0.95}, 0.35, 0.0}};
  s.phase.g = 0.3;
  b.description = "MRI (nibabel anatomical.nii, 33x41x25 at 2 mm), soft tissue faint, dense band";
  return b;
}

// The dense scene (issue 15): the same MRI under a CT bone-style preset, faint soft tissue and
// opacity 1 above the dense band (bone in every CT preset): an opaque body with a hard skin.
BenchScene mri_bone(bool quick, const std::string& out_dir) {
  BenchScene b = mri(quick, out_dir);
  b.name = "mri_bone";
  auto& s = b.scene;
  s.transfer_function.points = {{4500, {0.8, 0.5, 0.4}, 0.0, 0.0},
                                {7000, {0.85, 0.6, 0.5}, 0.01, 0.0},
                                {10000, {0.9, 0.7, 0.6}, 0.01, 0.0},
                                {10500, {1.0, 0.95, 0.85}, 1.0, 0.0},
                                {20000, {1.0, 1.0, 0.95}, 1.0, 0.0}};
  b.description =
      "MRI (anatomical.nii) under a CT bone-style preset: faint soft tissue, opacity 1 above 10500";
  // The skin where the opacity ramps to 1 converges to first order in the reference's step:
  // 1.3e-2 between 1/2 and 1/4 voxel, 2.9e-3 between 1/8 and 1/16.
  b.reference_step_voxels = 0.0625;
  return b;
}

// Inside the volume (issue 15): the camera inside the demo cloud with a 110-degree field of
// view, the light about 90 degrees off the view: rays run along the slice planes at the
// frame's edges.
BenchScene inside_cloud(bool quick) {
  BenchScene b = builtin_scene("inside_cloud", "cloud", quick ? 48 : 128, quick ? 96 : 256);
  auto& s = b.scene;
  s.camera.position = {0.12, 0.05, 0.18};
  s.camera.target = {-0.3, -0.05, -0.35};
  s.camera.fov_y_deg = 110.0;
  s.light.direction = {0.78, 0.2, -0.6};
  s.light.intensity = 3.0;
  s.light.ambient = 0.05;
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 1, 1}, 0.15, 0.0}};
  s.phase.g = 0.6;
  b.description =
      "camera inside the builtin cloud, 110-degree field of view, light ~90 degrees off";
  return b;
}

std::uint64_t fnv1a(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) h = (h ^ c) * 1099511628211ull;
  return h;
}

bool write_bytes(const fs::path& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
  return bool(out);
}

std::vector<std::uint8_t> read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

const std::vector<std::string>& scene_names() {
  static const std::vector<std::string> names = {"demo_cloud",  "mri",      "box",         "shell",
                                                 "backlit_g09", "mri_bone", "inside_cloud"};
  return names;
}

std::vector<BenchScene> make_scenes(const std::vector<std::string>& names, bool quick,
                                    const std::string& out_dir) {
  std::vector<BenchScene> scenes;
  for (const auto& name : scene_names()) {
    if (std::find(names.begin(), names.end(), name) == names.end()) continue;
    BenchScene b = name == "demo_cloud"     ? demo_cloud(quick)
                   : name == "mri"          ? mri(quick, out_dir)
                   : name == "mri_bone"     ? mri_bone(quick, out_dir)
                   : name == "box"          ? constant_box(quick)
                   : name == "shell"        ? thin_shell(quick)
                   : name == "inside_cloud" ? inside_cloud(quick)
                                            : backlit_cloud(quick, 0.9);
    if (b.volume.values.empty()) continue;
    // About 16k reference pixels per scene: a stable RMSE at a few seconds to a minute each.
    b.reference_stride = std::max(1, b.scene.image.width / 128);
    scenes.push_back(std::move(b));
  }
  return scenes;
}

ReferenceFrame reference_frame(const BenchScene& b, const scene::FrameSetup& setup,
                               double step_voxels, const std::string& out_dir, bool use_cache) {
  ReferenceFrame r;
  r.stride = b.reference_stride;
  r.step_voxels = step_voxels;
  protocol::Scene keyed = b.scene;
  keyed.quality = {};  // the reference ignores quality
  const std::string key = protocol::to_json(keyed).dump() + "|" + b.volume.id + "|" +
                          std::to_string(step_voxels) + "|" + std::to_string(r.stride) + "|v4";
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(fnv1a(key)));
  const fs::path exr = fs::path(out_dir) / ("reference-" + b.name + "-" + hex + ".exr");
  const fs::path meta = fs::path(exr).replace_extension(".json");
  // The reference is rendered over a transparent black background (cached so: the volume's
  // own radiance, r.volume) and composited over the scene's for r.frame.
  const protocol::Vec4 bg = setup.image.background;
  auto composite = [&](const image::Frame& volume) {
    image::Frame f = volume;
    for (std::size_t i = 0; i + 3 < f.rgba.size(); i += 4) {
      const float t = 1.0f - volume.rgba[i + 3];
      for (int c = 0; c < 4; ++c) f.rgba[i + c] += t * float(bg[c]);
    }
    return f;
  };
  if (use_cache && fs::exists(exr) && fs::exists(meta)) {
    auto frame = image::decode(read_bytes(exr));
    if (frame && frame->width == b.scene.image.width && frame->height == b.scene.image.height) {
      auto m = nlohmann::json::parse(std::ifstream(meta), nullptr, false);
      if (!m.is_discarded()) {
        r.volume = std::move(*frame);
        r.frame = composite(r.volume);
        r.self_check_rel_rmse = m.value("self_check_rel_rmse", 0.0);
        r.self_check_pixels = m.value("self_check_pixels", 0);
        r.cached = true;
        return r;
      }
    }
  }
  const auto start = std::chrono::steady_clock::now();
  scene::FrameSetup transparent = setup;
  transparent.image.background = {0.0, 0.0, 0.0, 0.0};
  r.volume = reference::render(transparent, b.volume,
                               {.step_voxels = step_voxels, .pixel_stride = r.stride});
  r.frame = composite(r.volume);
  // The reference's own error: half the step on a 4x sparser grid (a subset of r.stride's).
  const int check_stride = r.stride * 4;
  image::Frame fine = reference::render(
      transparent, b.volume, {.step_voxels = step_voxels / 2, .pixel_stride = check_stride});
  const auto e = testing::compare(r.volume, fine, check_stride);
  r.self_check_rel_rmse = e.relative_rmse;
  r.self_check_pixels = e.pixels;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (auto bytes = image::encode(r.volume, protocol::ImageFormat::exr, 1.0)) {
    write_bytes(exr, *bytes);
    std::ofstream(meta) << nlohmann::json{
        {"scene", b.name},
        {"key", key},
        {"self_check_rel_rmse", r.self_check_rel_rmse},
        {"self_check_pixels", r.self_check_pixels},
        {"seconds", r.seconds}}.dump(2);
  }
  return r;
}

}  // namespace penumbra::bench
