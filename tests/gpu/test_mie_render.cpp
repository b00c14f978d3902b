// Tabulated (Mie) phase functions on the Vulkan device: the RGB table path against the CPU
// reference, the glory preset's coloured rings around the antisolar point, and the book's
// front-lit against back-lit HG-plus-Mie cloud (RTVG Fig. 6.6). Frames are written as PNG
// artefacts (mie_*.png in the test's working directory). Validation messages fail the test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/image/frame.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

class MieRender : public testing::GpuSuite {
 protected:
  static render::RenderOutput render(const protocol::Scene& s, const formats::Volume& volume,
                                     image::Frame* reference_frame = nullptr) {
    auto setup = scene::make_frame_setup(s, volume);
    EXPECT_TRUE(setup) << setup.error().message;
    if (!setup) return {};
    EXPECT_TRUE(setup->phase_table);
    auto out = renderer_->render(*setup, volume);
    EXPECT_TRUE(out) << out.error().message;
    if (reference_frame) *reference_frame = reference::render(*setup, volume, {.step_voxels = 0.5});
    return out ? std::move(*out) : render::RenderOutput{};
  }

  // Over black, exposed so the brightest pixel is white: an artefact to look at.
  static void save(const image::Frame& frame, const char* name) {
    image::Frame over_black = frame;
    float peak = 1e-30f;
    for (std::size_t i = 0; i < over_black.rgba.size(); ++i) {
      if (i % 4 == 3)
        over_black.rgba[i] = 1.0f;
      else
        peak = std::max(peak, over_black.rgba[i]);
    }
    auto png = image::encode(over_black, protocol::ImageFormat::png, 1.0 / peak);
    ASSERT_TRUE(png) << png.error().message;
    std::ofstream(name, std::ios::binary)
        .write(reinterpret_cast<const char*>(png->data()), std::streamsize(png->size()));
  }
};

protocol::Scene mie_scene(const char* preset) {
  protocol::Scene s;
  s.volume.builtin = "cloud";
  s.volume.size = 40;
  s.camera.position = {1.6, 1.0, 2.4};
  s.light.intensity = 2.0;
  s.light.ambient = 0.05;
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 1, 1}, 0.15, 0.0}};
  s.phase.model = protocol::PhaseModel::mie;
  s.phase.mie.source = protocol::MieSource::preset;
  s.phase.mie.preset = preset;
  s.image.width = s.image.height = 48;
  return s;
}

formats::Volume builtin(const char* name, int size) {
  auto v = formats::make_builtin(name, size);
  EXPECT_TRUE(v);
  return *v;
}

// The RGB table path (one lookup per ray, per channel; HG's share per ray or per sample)
// against the reference, which evaluates the same table in double: the default 1% target.
TEST_F(MieRender, TablePathMatchesReference) {
  const formats::Volume volume = builtin("cloud", 40);
  struct Case {
    const char* preset;
    protocol::Normalization normalization;
    double hg_weight;
    protocol::GSource g_source;
    double light_z;
  };
  const Case cases[] = {
      {"glory", protocol::Normalization::renormalized, 0.0, protocol::GSource::constant, 1.0},
      {"glory", protocol::Normalization::normalized, 0.0, protocol::GSource::constant, 1.0},
      {"fog", protocol::Normalization::renormalized, 0.4, protocol::GSource::constant, -1.0},
      {"fog", protocol::Normalization::normalized, 0.4, protocol::GSource::transfer_function,
       -1.0}};
  for (const auto& c : cases) {
    protocol::Scene s = mie_scene(c.preset);
    s.phase.normalization = c.normalization;
    s.phase.hg_weight = c.hg_weight;
    s.phase.g_source = c.g_source;
    s.transfer_function.points[0].g = 0.8;
    s.transfer_function.points[1].g = 0.3;
    s.light.direction = {0.3, 0.5, c.light_z};
    if (c.normalization == protocol::Normalization::normalized) s.light.intensity = 20.0;
    image::Frame ref;
    auto out = render(s, volume, &ref);
    auto e = testing::compare(out.frame, ref);
    std::printf("    %-6s %-12s hg %.1f %-20s: %s rel_rmse %.2e max_abs %.2e\n", c.preset,
                std::string(protocol::to_string(c.normalization)).c_str(), c.hg_weight,
                std::string(protocol::to_string(c.g_source)).c_str(), out.stats.phase_path.c_str(),
                e.relative_rmse, e.max_abs);
    EXPECT_TRUE(e.finite);
    EXPECT_LT(e.relative_rmse, 0.01) << c.preset;
    EXPECT_NE(out.stats.phase_path.find("rgb_table"), std::string::npos);
  }
}

// Glory (RTVG Fig. 6.8): uniform 5 um water drops, light exactly behind the viewer, so the
// antisolar point is the image centre and each pixel's scattering angle is 180 degrees minus
// its angle from the centre. An optically thin box shows single scattering, that is the phase
// function: the rings must be coloured (red and blue normalised to their means differ by more
// than 10% in some ring) and red's first ring lie outside blue's (longer wavelength, larger
// angle: the table has red's maximum at 3.5 degrees from the antisolar point, blue's inside).
TEST_F(MieRender, GloryShowsColouredRingsAroundTheAntisolarPoint) {
  const formats::Volume volume = builtin("box", 8);
  protocol::Scene s = mie_scene("glory");
  s.volume.builtin = "box";
  s.volume.size = 8;
  s.camera.position = {0.0, 0.0, 2.5};
  s.camera.fov_y_deg = 24.0;
  s.light.direction = {0.0, 0.0, 1.0};
  s.light.ambient = 0.0;
  s.transfer_function.points = {{1.0, {1, 1, 1}, 0.02, 0.0}};
  s.image.width = s.image.height = 160;
  auto out = render(s, volume);
  save(out.frame, "mie_glory.png");

  // Mean r, g, b in 0.25-degree rings of angular distance from the centre.
  const int bins = 40;
  std::vector<double> r(bins), b(bins), n(bins);
  const double half = std::tan(0.5 * 24.0 * M_PI / 180.0);
  for (int y = 0; y < s.image.height; ++y)
    for (int x = 0; x < s.image.width; ++x) {
      const double ndc_x = (x + 0.5) / s.image.width * 2.0 - 1.0;
      const double ndc_y = (y + 0.5) / s.image.height * 2.0 - 1.0;
      const double degrees =
          std::atan(std::hypot(ndc_x, ndc_y) * half) * 180.0 / M_PI;  // from the centre
      const int bin = int(degrees / 0.25);
      if (bin >= bins) continue;
      const float* p = out.frame.pixel(x, y);
      r[bin] += p[0];
      b[bin] += p[2];
      n[bin] += 1.0;
    }
  double r_mean = 0, b_mean = 0;
  int used = 0;
  for (int i = 0; i < bins; ++i) {
    if (n[i] == 0) continue;
    r[i] /= n[i];
    b[i] /= n[i];
    r_mean += r[i];
    b_mean += b[i];
    ++used;
  }
  ASSERT_GT(used, 30);
  r_mean /= used;
  b_mean /= used;
  double max_chroma = 0.0;
  int red_peak = -1, blue_peak = -1;
  for (int i = 0; i < bins; ++i) {
    if (n[i] == 0) continue;
    max_chroma = std::max(max_chroma, std::abs(r[i] / r_mean - b[i] / b_mean));
    // First rings: between 1.5 and 5.5 degrees from the antisolar point.
    if (i >= 6 && i < 22) {
      if (red_peak < 0 || r[i] > r[red_peak]) red_peak = i;
      if (blue_peak < 0 || b[i] > b[blue_peak]) blue_peak = i;
    }
  }
  std::printf("    glory: max |r/<r> - b/<b>| = %.3f; first ring red %.2f deg, blue %.2f deg\n",
              max_chroma, 0.25 * (red_peak + 0.5), 0.25 * (blue_peak + 0.5));
  EXPECT_GT(max_chroma, 0.1);
  EXPECT_GT(red_peak, blue_peak);
}

// RTVG Fig. 6.6: a cloud with a Mie (fog drops) plus HG phase function, lit from behind
// (light beyond the cloud, theta near 0) and from the front (light behind the viewer). Lit
// from behind, the thin edges scatter the strong forward peak toward the viewer and glow far
// brighter than the dense, self-shadowed core (the silver lining); lit from the front, edge
// and core are about equally bright (the side scattering is flat). Brightness: straight
// colour (L / alpha); edge: alpha in [0.05, 0.5], core: alpha above 0.9. Measured: back-lit
// 9.9, front-lit 1.09.
TEST_F(MieRender, BackLitAndFrontLitCloudsDifferAsFig66) {
  const formats::Volume volume = builtin("cloud", 64);
  protocol::Scene s = mie_scene("fog");
  s.volume.size = 64;
  s.phase.hg_weight = 0.5;
  s.phase.g = 0.7;
  s.camera.position = {0.0, 0.0, 2.6};
  s.light.ambient = 0.02;
  s.transfer_function.points = {{0.0, {1, 1, 1}, 0.0, 0.0}, {1.0, {1, 1, 1}, 0.3, 0.0}};
  s.image.width = s.image.height = 96;
  auto edge_over_core = [&](const image::Frame& f) {
    double edge = 0, core = 0;
    int ne = 0, nc = 0;
    for (int i = 0; i < f.width * f.height; ++i) {
      const float* p = &f.rgba[std::size_t(i) * 4];
      const double a = p[3], lum = (p[0] + p[1] + p[2]) / 3.0;
      if (a >= 0.05 && a <= 0.5) edge += lum / a, ++ne;  // straight colour
      if (a > 0.9) core += lum / a, ++nc;
    }
    EXPECT_GT(ne, 20);
    EXPECT_GT(nc, 20);
    return (edge / ne) / (core / nc);
  };
  s.light.direction = {0.15, 0.1, -1.0};  // beyond the cloud
  auto back = render(s, volume);
  s.light.direction = {0.15, 0.1, 1.0};  // behind the viewer
  auto front = render(s, volume);
  save(back.frame, "mie_cloud_back_lit.png");
  save(front.frame, "mie_cloud_front_lit.png");
  const double back_ratio = edge_over_core(back.frame), front_ratio = edge_over_core(front.frame);
  std::printf("    edge / core brightness: back-lit %.2f, front-lit %.2f\n", back_ratio,
              front_ratio);
  EXPECT_GT(back_ratio, 3.0);
  EXPECT_LT(front_ratio, 1.5);
  EXPECT_GT(back_ratio, 3.0 * front_ratio);
}

}  // namespace
}  // namespace penumbra
