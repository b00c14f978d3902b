// The `penumbra` command as a user runs it: a real process, real files, decoded frames.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>

#include "../support/compare.h"
#include "penumbra/image/frame.h"
#include "penumbra/protocol/scene.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

namespace fs = std::filesystem;

struct CliRun {
  int exit_code = -1;
  std::string stderr_text;
};

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("penumbra_cli_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  void write(const std::string& name, const std::string& text) const {
    std::ofstream(path(name)) << text;
  }

  CliRun run(const std::string& args) const {
    const std::string err = path("stderr.txt");
    std::string command = std::string(PENUMBRA_CLI) + " " + args + " 2>" + err + " >/dev/null";
    int status = std::system(command.c_str());
    CliRun r;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    std::ifstream in(err);
    std::stringstream s;
    s << in.rdbuf();
    r.stderr_text = s.str();
    return r;
  }

  image::Frame decode_file(const std::string& name) const {
    std::ifstream in(path(name), std::ios::binary);
    std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), {});
    auto frame = image::decode(bytes);
    EXPECT_TRUE(frame) << frame.error().message;
    return frame ? *frame : image::Frame{};
  }

  fs::path dir_;
};

// The frame the renderer makes in this process for a scene of the builtin cloud.
std::optional<render::RenderOutput> render_in_process(const protocol::Scene& scene) {
  auto volume = formats::make_builtin("cloud", scene.volume.size);
  if (!volume) return std::nullopt;
  auto setup = scene::make_frame_setup(scene, *volume);
  auto context = render::Context::create();
  if (!setup || !context) return std::nullopt;
  auto renderer = render::Renderer::create(**context);
  if (!renderer) return std::nullopt;
  auto out = (*renderer)->render(*setup, *volume);
  if (!out) return std::nullopt;
  return std::move(*out);
}

const char* kScene = R"({
  "volume": {"builtin": "cloud", "size": 32},
  "light": {"direction": [-0.5, 0.5, -0.7], "intensity": 3.0, "ambient": 0.1},
  "transfer_function": {"points": [{"value": 0, "opacity": 0}, {"value": 1, "opacity": 0.3}]},
  "image": {"width": 64, "height": 48}
})";

TEST_F(Cli, RendersPngAndExrOfTheSameScene) {
  write("scene.json", kScene);
  CliRun png = run("render " + path("scene.json") + " -o " + path("frame.png") + " --validation");
  ASSERT_EQ(png.exit_code, 0) << png.stderr_text;
  CliRun exr = run("render " + path("scene.json") + " -o " + path("frame.exr") + " --validation");
  ASSERT_EQ(exr.exit_code, 0) << exr.stderr_text;

  image::Frame p = decode_file("frame.png");
  image::Frame e = decode_file("frame.exr");
  ASSERT_EQ(p.width, 64);
  ASSERT_EQ(p.height, 48);
  ASSERT_EQ(e.width, 64);
  // The EXR holds what the renderer computes in-process for the same scene.
  auto scene = protocol::parse_scene_text(kScene);
  ASSERT_TRUE(scene);
  const std::optional<render::RenderOutput> direct = render_in_process(*scene);
  ASSERT_TRUE(direct);
  EXPECT_LT(testing::compare(e, direct->frame).max_abs, 1e-6);
  // The PNG is the same frame, sRGB-encoded with straight alpha (centre pixel is inside the
  // cloud, so alpha > 0).
  const float* lin = e.pixel(32, 24);
  const float* enc = p.pixel(32, 24);
  ASSERT_GT(lin[3], 0.1f);
  EXPECT_NEAR(enc[3], lin[3], 1.0 / 255);
  const double straight = std::min(1.0, double(lin[0]) / lin[3]);
  const double srgb =
      straight <= 0.0031308 ? 12.92 * straight : 1.055 * std::pow(straight, 1 / 2.4) - 0.055;
  EXPECT_NEAR(enc[0], srgb, 1.0 / 255);
}

// Provenance (issue 16): the frame says what produced it (penumbra info), and renders again
// from the scene it carries to the same pixels.
TEST_F(Cli, FramesCarryWhatProducedThemAndRenderAgainFromIt) {
  write("scene.json", kScene);
  ASSERT_EQ(run("render " + path("scene.json") + " -o " + path("frame.png")).exit_code, 0);
  const std::string out = path("info.json");
  ASSERT_EQ(
      std::system(
          (std::string(PENUMBRA_CLI) + " info " + path("frame.png") + " --json >" + out).c_str()),
      0);
  std::ifstream in(out);
  const nlohmann::json info = nlohmann::json::parse(in);
  EXPECT_EQ(info.at("format"), "png");
  EXPECT_EQ(info.at("width"), 64);
  const nlohmann::json& p = info.at("provenance");
  auto scene = protocol::parse_scene_text(kScene);
  ASSERT_TRUE(scene);
  scene->image.format = protocol::ImageFormat::png;  // the output's extension decides it
  EXPECT_EQ(p.at("scene_hash"), protocol::canonical_hash(*scene));
  EXPECT_EQ(p.at("scene"), protocol::to_json(*scene));
  EXPECT_EQ(p.at("volume"), "builtin:cloud:32");
  EXPECT_EQ(p.at("renderer"), render::kRendererVersion);
  EXPECT_FALSE(p.at("version").get<std::string>().empty());
  // The plan and the predicted error are the frame's own (the renderer in-process agrees).
  const std::optional<render::RenderOutput> direct = render_in_process(*scene);
  ASSERT_TRUE(direct);
  EXPECT_EQ(p.at("plan").at("slices"), direct->stats.plan.slices);
  EXPECT_EQ(p.at("plan").at("light_resolution"), direct->stats.plan.light_resolution);
  EXPECT_NEAR(std::stod(p.at("predicted_error").get<std::string>()), direct->stats.predicted_error,
              1e-3 * direct->stats.predicted_error);

  ASSERT_EQ(run("render " + path("frame.png") + " -o " + path("again.png")).exit_code, 0);
  EXPECT_EQ(decode_file("again.png").rgba, decode_file("frame.png").rgba);
  // A PNG penumbra did not write carries no scene: named as such.
  auto plain = image::encode(direct->frame, protocol::ImageFormat::png, 1.0);
  ASSERT_TRUE(plain);
  std::ofstream(path("plain.png"), std::ios::binary)
      .write(reinterpret_cast<const char*>(plain->data()), std::streamsize(plain->size()));
  CliRun bad = run("render " + path("plain.png") + " -o " + path("x.png"));
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.stderr_text.find("carries no scene"), std::string::npos) << bad.stderr_text;
}

TEST_F(Cli, RendersTheDemoWithoutAScene) {
  CliRun r = run("render -o " + path("demo.png"));
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  image::Frame f = decode_file("demo.png");
  ASSERT_EQ(f.width, 512);
  double lo = 1, hi = 0;
  for (int i = 0; i < f.width * f.height; ++i) {
    lo = std::min<double>(lo, f.rgba[i * 4]);
    hi = std::max<double>(hi, f.rgba[i * 4]);
  }
  EXPECT_GT(hi - lo, 0.3) << "the demo frame is blank";
}

TEST_F(Cli, BadSceneNamesTheField) {
  write("bad.json", R"({"volume": {"builtin": "cloud"}, "camera": {"fov_y_deg": 200}})");
  CliRun r = run("render " + path("bad.json") + " -o " + path("x.png"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.stderr_text.find("camera.fov_y_deg"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(fs::exists(path("x.png")));

  write("unknown.json", R"({"volume": {"builtin": "cloud"}, "lights": {}})");
  r = run("render " + path("unknown.json") + " -o " + path("x.png"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.stderr_text.find("lights"), std::string::npos) << r.stderr_text;

  r = run("render -o " + path("x.tiff"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.stderr_text.find(".png"), std::string::npos) << r.stderr_text;
}

// A NRRD file written here: `info --json` reports what the header and data say, and a scene
// naming the file by path renders.
TEST_F(Cli, InfoAndPathScenesReadNrrd) {
  std::string nrrd =
      "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 8 6 4\nspacings: 1 1 2.5\n"
      "encoding: raw\nendian: little\n\n";
  for (int i = 0; i < 8 * 6 * 4; ++i) {
    const std::uint16_t v = std::uint16_t(100 + i * 7);
    nrrd.push_back(char(v & 0xff));
    nrrd.push_back(char(v >> 8));
  }
  write("small.nrrd", nrrd);
  const std::string json_out = path("info.json");
  int status = std::system(
      (std::string(PENUMBRA_CLI) + " info " + path("small.nrrd") + " --json > " + json_out)
          .c_str());
  ASSERT_EQ(WEXITSTATUS(status), 0);
  std::ifstream in(json_out);
  auto info = nlohmann::json::parse(in);
  EXPECT_EQ(info["dims"], nlohmann::json({8, 6, 4}));
  EXPECT_EQ(info["spacing"], nlohmann::json({1.0, 1.0, 2.5}));
  EXPECT_EQ(info["dtype"], "uint16");
  EXPECT_EQ(info["range"][0], 100.0);
  EXPECT_EQ(info["range"][1], 100.0 + 191 * 7);

  write(
      "path.json",
      R"({"volume": {"path": ")" + path("small.nrrd") +
          R"("}, "transfer_function": {"points": [{"value": 100, "opacity": 0}, {"value": 1437, "opacity": 0.5}]},
                         "image": {"width": 32, "height": 32}})");
  CliRun r = run("render " + path("path.json") + " -o " + path("nrrd.png"));
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  EXPECT_EQ(decode_file("nrrd.png").width, 32);

  write("broken.nrrd",
        "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 8 6 4\nencoding: raw\n\nshort");
  r = run("info " + path("broken.nrrd"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.stderr_text.find("bytes"), std::string::npos) << r.stderr_text;
}

}  // namespace
}  // namespace penumbra
