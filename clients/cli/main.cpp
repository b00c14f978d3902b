// penumbra: the command line.
//   penumbra render [SCENE.json|FRAME] -o FRAME.{png,exr,jpg} [--stats] [--validation] [--cpu]
//   penumbra info FILE [--json] [--volume N]
// With no scene, renders the demo cloud. The scene document is DESIGN.md section 2a's; a frame
// penumbra wrote (PNG, EXR, JPEG) carries its scene, and renders again from it. info tells what
// a volume file holds, or what produced a frame.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "mie_command.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/image/frame.h"
#include "penumbra/protocol/scene.h"
#include "penumbra/render/renderer.h"
#include "penumbra/scene/frame_setup.h"

namespace {

using namespace penumbra;

int fail(const Error& e) {
  std::cerr << "penumbra: " << (e.field.empty() ? "" : e.field + ": ") << e.message << " ["
            << e.code << "]\n";
  return 2;
}

int usage() {
  std::cerr << "usage: penumbra render [SCENE.json|FRAME] -o FRAME.{png,exr,jpg} [--stats] "
               "[--validation] [--cpu]\n"
               "         (FRAME: a frame penumbra wrote, rendered again from its scene)\n"
               "       penumbra info FILE [--json] [--volume N]   (NRRD, NIfTI, DICOM file or\n"
               "         folder or zip, OpenVDB; --volume: which volume of a 4-D NIfTI file;\n"
               "         or a frame: what produced it)\n"
            << penumbra::cli::mie_usage();
  return 2;
}

// The demo: the builtin cloud lit from behind, so forward-scattering HG gives it a silver
// lining and the volumetric shadow darkens its core.
const char* kDemoScene = R"({
  "volume": {"builtin": "cloud", "size": 128},
  "camera": {"position": [1.3, 0.95, 1.6]},
  "light": {"direction": [-0.75, 0.1, -0.65], "intensity": 4.0, "ambient": 0.05,
            "color": [1.0, 0.97, 0.9]},
  "transfer_function": {"points": [{"value": 0.0, "opacity": 0.0, "color": [1, 1, 1]},
                                    {"value": 1.0, "opacity": 0.15, "color": [1, 1, 1]}]},
  "phase": {"model": "hg", "g": 0.6},
  "image": {"width": 512, "height": 512, "background": [0.1, 0.15, 0.25, 1.0]}
})";

Result<std::string> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{"not_found", "cannot open " + path, ""};
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

Result<formats::Volume> load_volume(const protocol::VolumeRef& ref) {
  switch (ref.kind) {
    case protocol::VolumeRef::Kind::builtin:
      return formats::make_builtin(ref.builtin, ref.size);
    case protocol::VolumeRef::Kind::id:
      return Error{"unsupported",
                   "volume ids name volumes in a daemon's store; the CLI renders "
                   "builtin volumes (\"builtin\") or files (\"path\")",
                   "volume.id"};
    case protocol::VolumeRef::Kind::series:
      return Error{"unsupported",
                   "a series names volumes in a daemon's store; the CLI renders builtin volumes "
                   "(\"builtin\") or files (\"path\")",
                   "volume.series"};
    case protocol::VolumeRef::Kind::path: {
      auto volume = formats::load_volume_file(ref.path);
      if (!volume && volume.error().field == "path") {
        return Error{volume.error().code, volume.error().message, "volume.path"};
      }
      return volume;
    }
  }
  return Error{"invalid_value", "unknown volume reference", "volume"};
}

nlohmann::json stats_json(const render::FrameStats& s, const render::DeviceReport& device) {
  nlohmann::json out = {
      {"device", device.chosen},
      {"slices", s.plan.slices},
      {"slice_spacing", s.plan.spacing},
      {"chunks", s.plan.chunks},
      {"light_pass", s.light_pass},
      {"light_resolution", s.plan.light_resolution},
      {"light_on_viewer_side", s.plan.light_on_viewer_side},
      {"phase_path", s.phase_path},
      {"precision", s.precision},
      {"preintegrated", s.preintegrated},
      {"space_skipping", s.space_skipping},
      {"surfaces", s.surfaces},
      {"light_events", s.light_events},
      {"thin_light", s.thin_light},
      {"error_estimated", s.error_estimated},
      {"predicted_error",
       s.error_estimated ? nlohmann::json(s.predicted_error) : nlohmann::json(nullptr)},
      {"predicted_light_error",
       s.error_estimated ? nlohmann::json(s.predicted_light_error) : nlohmann::json(nullptr)},
      {"predicted_alpha_error",
       s.error_estimated ? nlohmann::json(s.predicted_alpha_error) : nlohmann::json(nullptr)},
      {"early_termination", s.plan.early_termination},
      {"error_order", s.error_order},
      {"estimate_ms", s.estimate_ms},
      {"value_per_slab", s.value_per_slab},
      {"occupied_fraction", s.occupied_fraction},
      {"eye_window_fraction", s.eye_window_fraction},
      {"upload_ms", s.upload_ms},
      {"render_ms", s.render_ms},
      {"light_ms", s.light_ms},
      {"eye_ms", s.eye_ms},
      {"device_bytes", s.device_bytes}};
  if (!s.lights.empty()) {  // several lights: each one's plan and cost
    nlohmann::json lights = nlohmann::json::array();
    for (const render::LightStats& l : s.lights)
      lights.push_back({{"max_error", l.max_error},
                        {"slices", l.plan.slices},
                        {"light_resolution", l.plan.light_resolution},
                        {"light_pass", l.light_pass},
                        {"predicted_error", l.error_estimated ? nlohmann::json(l.predicted_error)
                                                              : nlohmann::json(nullptr)},
                        {"light_ms", l.light_ms},
                        {"eye_ms", l.eye_ms}});
    out["lights"] = std::move(lights);
  }
  return out;
}

// Whether the file begins like a PNG, EXR or JPEG image (a frame), from its first bytes only:
// volume files may be far larger than memory.
bool is_frame_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<std::uint8_t> head(8, 0);
  in.read(reinterpret_cast<char*>(head.data()), std::streamsize(head.size()));
  head.resize(std::size_t(std::max<std::streamsize>(in.gcount(), 0)));
  return image::is_image(head);
}

Result<image::ImageInfo> read_frame_info(const std::string& path) {
  auto text = read_file(path);
  if (!text) return text.error();
  return image::read_info(std::vector<std::uint8_t>(text->begin(), text->end()));
}

// penumbra info FRAME.{png,exr,jpg}: what produced a frame (render::frame_provenance): the
// versions, the scene's hash and document, the volume, the plan and the predicted error.
int frame_info(const std::string& path, bool json) {
  auto info = read_frame_info(path);
  if (!info) return fail(info.error());
  nlohmann::json provenance = nlohmann::json::object();
  for (const auto& [key, value] : info->provenance) {
    // The plan and the scene are JSON documents themselves.
    const nlohmann::json parsed = (key == "plan" || key == "scene")
                                      ? nlohmann::json::parse(value, nullptr, false)
                                      : nlohmann::json(value);
    provenance[key] = parsed.is_discarded() ? nlohmann::json(value) : parsed;
  }
  if (json) {
    std::cout << nlohmann::json{{"format", info->format},
                                {"width", info->width},
                                {"height", info->height},
                                {"channels", info->channels},
                                {"provenance", provenance}}
                     .dump(2)
              << "\n";
    return 0;
  }
  std::cout << path << ": " << info->format << ", " << info->width << "x" << info->height << ", "
            << info->channels << " channels\n";
  if (info->provenance.empty()) std::cout << "  no provenance (not written by penumbra)\n";
  for (const auto& [key, value] : info->provenance)
    std::cout << "  " << key << ": " << value << "\n";
  return 0;
}

// penumbra info FILE --json: what a volume file holds (DESIGN.md 2a), and, when it was larger
// than the load limits, the source dims and the box-averaging factor that made it fit; for a
// frame file (PNG, EXR, JPEG), what produced it.
int info_command(const std::vector<std::string>& args) {
  std::string path;
  bool json = false;
  formats::LoadOptions options;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--json") {
      json = true;
    } else if (a == "--volume" && i + 1 < args.size()) {
      try {
        std::size_t used = 0;
        options.volume_index = std::stoi(args[++i], &used);
        if (used != args[i].size()) return usage();
      } catch (const std::exception&) {
        return usage();
      }
    } else if (path.empty() && !a.empty() && a[0] != '-') {
      path = a;
    } else {
      return usage();
    }
  }
  if (path.empty()) return usage();
  if (is_frame_file(path)) return frame_info(path, json);
  auto volume = formats::load_volume_file(path, options);
  if (!volume) return fail(volume.error());
  const std::array<int, 3> source_dims =
      volume->source_dims[0] > 0 ? volume->source_dims : volume->dims;
  nlohmann::json out = {
      {"dims", volume->dims},
      {"spacing", volume->spacing},
      {"dtype", formats::to_string(volume->dtype)},
      {"range", volume->range},
      {"voxels", volume->voxel_count()},
      {"format", volume->format},
      {"source_dtype", volume->source_dtype.empty() ? std::string(formats::to_string(volume->dtype))
                                                    : volume->source_dtype},
      {"source_dims", source_dims},
      {"downsample", volume->downsample},
      {"id", volume->id}};
  const bool downsampled = volume->downsample != std::array<int, 3>{1, 1, 1};
  if (json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::cout << path << ": " << volume->format << ", " << volume->dims[0] << "x" << volume->dims[1]
              << "x" << volume->dims[2] << " " << formats::to_string(volume->dtype) << ", spacing "
              << out["spacing"].dump() << ", range " << out["range"].dump();
    if (downsampled) {
      std::cout << ", downsampled " << out["downsample"].dump() << " from "
                << out["source_dims"].dump();
    }
    std::cout << "\n";
  }
  return 0;
}

int render_command(const std::vector<std::string>& args) {
  std::string scene_path, output;
  bool print_stats = false;
  render::ContextOptions ctx_options;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "-o" && i + 1 < args.size())
      output = args[++i];
    else if (a == "--stats")
      print_stats = true;
    else if (a == "--validation")
      ctx_options.validation = true;
    else if (a == "--cpu")
      ctx_options.prefer_cpu = true;
    else if (!a.empty() && a[0] != '-' && scene_path.empty())
      scene_path = a;
    else
      return usage();
  }
  if (output.empty()) return usage();

  std::string text = kDemoScene;
  if (!scene_path.empty() && is_frame_file(scene_path)) {
    // A frame penumbra wrote: rendered again from the scene it carries.
    auto info = read_frame_info(scene_path);
    if (!info) return fail(info.error());
    const auto carried = std::find_if(info->provenance.begin(), info->provenance.end(),
                                      [](const auto& field) { return field.first == "scene"; });
    if (carried == info->provenance.end())
      return fail(
          {"invalid_value", scene_path + " carries no scene (not written by penumbra)", "SCENE"});
    text = carried->second;
  } else if (!scene_path.empty()) {
    auto file = read_file(scene_path);
    if (!file) return fail(file.error());
    text = std::move(*file);
  }
  auto scene = protocol::parse_scene_text(text);
  if (!scene) return fail(scene.error());
  // The output file's extension decides the format.
  std::string ext = output.substr(output.find_last_of('.') + 1);
  if (ext == "png")
    scene->image.format = protocol::ImageFormat::png;
  else if (ext == "exr")
    scene->image.format = protocol::ImageFormat::exr;
  else if (ext == "jpg" || ext == "jpeg")
    scene->image.format = protocol::ImageFormat::jpeg;
  else
    return fail({"invalid_value", "output must end in .png, .exr, .jpg or .jpeg", "-o"});

  auto volume = load_volume(scene->volume);
  if (!volume) return fail(volume.error());
  // A label map by id lives in a daemon's store; the volume itself can be its own label map.
  std::shared_ptr<const formats::Volume> labels;
  if (scene->volume.labels) {
    if (!scene->volume.labels->id.empty())
      return fail({"unsupported",
                   "volume.labels.id names a volume in a daemon's store; render the scene with "
                   "the daemon, or omit the id to use the volume itself as its label map",
                   "volume.labels.id"});
    labels = std::make_shared<const formats::Volume>(*volume);
  }
  auto setup = scene::make_frame_setup(*scene, *volume, nullptr, labels);
  if (!setup) return fail(setup.error());
  auto context = render::Context::create(ctx_options);
  if (!context) return fail(context.error());
  auto renderer = render::Renderer::create(**context);
  if (!renderer) return fail(renderer.error());
  auto frame = (*renderer)->render(*setup, *volume);
  if (!frame) return fail(frame.error());
  auto bytes = image::encode(frame->frame, scene->image.format, scene->image.exposure,
                             render::frame_provenance(*scene, volume->id, frame->stats));
  if (!bytes) return fail(bytes.error());
  std::ofstream out(output, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes->data()), std::streamsize(bytes->size()));
  if (!out) return fail({"io_error", "cannot write " + output, "-o"});
  if (print_stats) std::cout << stats_json(frame->stats, (*context)->report()).dump(2) << "\n";
  for (const auto& m : (*context)->validation_messages()) std::cerr << "validation " << m << "\n";
  return (*context)->validation_messages().empty() ? 0 : 3;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty()) return usage();
  std::string command = args.front();
  args.erase(args.begin());
  if (command == "render") return render_command(args);
  if (command == "info") return info_command(args);
  if (command == "mie") return penumbra::cli::mie_command(args);
  std::cerr << "penumbra: unknown command '" << command << "'\n";
  return usage();
}
