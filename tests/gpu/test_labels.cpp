// Label maps (issue 17, volume.labels): each sample is classified by the label at its place
// (scene::LabelSetup, pass_common.glsl SPEC_LABELS), never by a blend of labels. Checked on
// frames whose every pixel sees one label (its colour and no other), on hidden labels (seen
// nowhere and casting no shadow: the frame of a label map without them), and against the CPU
// reference, which classifies by the same label-aware pick (shaders/common/labels.glsl).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

constexpr int kN = 32;

// A kN^3 volume, value(x, y, z) per voxel.
formats::Volume make_volume(const std::string& id, formats::Dtype dtype,
                            const std::function<float(int, int, int)>& value) {
  formats::Volume v;
  v.dims = {kN, kN, kN};
  v.dtype = dtype;
  for (int z = 0; z < kN; ++z)
    for (int y = 0; y < kN; ++y)
      for (int x = 0; x < kN; ++x) v.values.push_back(value(x, y, z));
  formats::update_range(v);
  v.id = id;
  return v;
}

protocol::LabelEntry entry(int label, protocol::Vec3 color, double opacity, bool visible = true) {
  protocol::LabelEntry e;
  e.label = label;
  e.color = color;
  e.opacity = opacity;
  e.visible = visible;
  return e;
}

class Labels : public testing::GpuSuite {
 protected:
  // Looking down -z, orthographic: every ray runs at one x and y through the volume.
  static protocol::Scene base_scene() {
    protocol::Scene s;
    s.camera.projection = protocol::Projection::orthographic;
    s.camera.position = {0.0, 0.0, 3.0};
    s.camera.height = 1.2;
    s.image.width = s.image.height = 48;
    s.phase.model = protocol::PhaseModel::isotropic;
    s.transfer_function.points = {{0.0, {0.5, 0.5, 0.5}, 0.0, 0.0},
                                  {1.0, {0.5, 0.5, 0.5}, 0.2, 0.0}};
    s.volume.labels.emplace();
    s.volume.labels->unlisted = protocol::UnlistedLabels::hidden;
    return s;
  }

  static render::RenderOutput render(const protocol::Scene& s, const formats::Volume& volume,
                                     const formats::Volume& labels) {
    auto setup =
        scene::make_frame_setup(s, volume, nullptr, std::make_shared<formats::Volume>(labels));
    EXPECT_TRUE(setup) << setup.error().message;
    if (!setup) return {};
    auto out = renderer_->render(*setup, volume);
    EXPECT_TRUE(out) << out.error().message;
    return out ? std::move(*out) : render::RenderOutput{};
  }
};

const formats::Volume& ones() {
  static const formats::Volume v =
      make_volume("test:labels:ones", formats::Dtype::float32, [](int, int, int) { return 1.0f; });
  return v;
}

// Two labels side by side (x < 16: 1, red; x >= 16: 2, green), lit through each other from the
// +x side, with ambient light: every pixel is red or green, never both, and each covers its
// half of the box (a shader that blended the labels' classifications across the boundary, or
// sampled the label map filtered, would colour the pixels there with both).
TEST_F(Labels, EachLabelsColourAppearsOnlyWhereTheLabelIs) {
  const formats::Volume labels =
      make_volume("test:labels:halves", formats::Dtype::uint8,
                  [](int x, int, int) { return x < kN / 2 ? 1.f : 2.f; });
  protocol::Scene s = base_scene();
  s.light.direction = {0.8, 0.3, 0.52};
  s.light.intensity = 2.0;
  s.light.ambient = 0.3;
  s.volume.labels->table = {entry(1, {1.0, 0.0, 0.0}, 0.15), entry(2, {0.0, 1.0, 0.0}, 0.15)};
  const render::RenderOutput out = render(s, ones(), labels);
  EXPECT_EQ(out.stats.label_slots, 3);
  EXPECT_FALSE(out.stats.preintegrated);
  const image::Frame& f = out.frame;
  int red = 0, green = 0, mixed = 0;
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x) {
      const float* p = f.pixel(x, y);
      if (p[3] < 1e-3f) continue;  // outside the box's footprint
      EXPECT_EQ(p[2], 0.0f) << x << "," << y;
      const float hi = std::max(p[0], p[1]), lo = std::min(p[0], p[1]);
      if (lo > 1e-6f * hi) {
        ++mixed;
        continue;
      }
      // The box spans world x in [-0.5, 0.5]: the left half is label 1's.
      const double wx = (x + 0.5 - f.width / 2.0) * 1.2 / f.height;
      if (p[0] > p[1]) {
        ++red;
        EXPECT_LT(wx, 0.0) << "red at x " << x;
      } else {
        ++green;
        EXPECT_GT(wx, 0.0) << "green at x " << x;
      }
    }
  std::printf("    red %d green %d mixed %d pixels\n", red, green, mixed);
  EXPECT_EQ(mixed, 0);
  EXPECT_GT(red, 500);
  EXPECT_EQ(red, green);  // the image is symmetric about x = 0
}

// The occluder (label 1, y >= 24) lies between a directional light straight above and the
// target (label 2, 8 <= y < 16). Hidden, it is seen nowhere and the target is lit as in a label
// map without it; shown, the target lies in its shadow.
TEST_F(Labels, HiddenLabelsAreNotSeenAndCastNoShadow) {
  auto band = [](bool with_occluder) {
    return [with_occluder](int, int y, int) {
      if (y >= 24) return with_occluder ? 1.f : 0.f;
      return y >= 8 && y < 16 ? 2.f : 0.f;
    };
  };
  const formats::Volume labels =
      make_volume("test:labels:occluded", formats::Dtype::uint16, band(true));
  const formats::Volume without =
      make_volume("test:labels:unoccluded", formats::Dtype::uint16, band(false));
  protocol::Scene s = base_scene();
  s.light.direction = {0.0, 1.0, 0.0};
  s.light.intensity = 3.0;
  s.transfer_function.points.clear();
  // One plan for the three frames (the claim holds at any; the automatic one of these sharp
  // bands costs ~10 s on lavapipe).
  s.quality.slices = 128;
  s.quality.light_resolution = 128;
  auto scene_with = [&](bool occluder_visible) {
    protocol::Scene t = s;
    t.volume.labels->table = {entry(1, {0.2, 0.2, 1.0}, 0.4, occluder_visible),
                              entry(2, {1.0, 0.5, 0.2}, 0.2)};
    return t;
  };
  const render::RenderOutput hidden_out = render(scene_with(false), ones(), labels);
  const image::Frame& hidden = hidden_out.frame;
  std::printf("    slices %d light %d predicted %.2e estimate %.0f ms render %.0f ms\n",
              hidden_out.stats.plan.slices, hidden_out.stats.plan.light_resolution,
              hidden_out.stats.predicted_error, hidden_out.stats.estimate_ms,
              hidden_out.stats.render_ms);
  const image::Frame shown = render(scene_with(true), ones(), labels).frame;
  const image::Frame absent = render(scene_with(false), ones(), without).frame;
  const testing::FrameError same = testing::compare(hidden, absent);
  std::printf("    hidden occluder vs none: max_abs %.2e alpha %.2e\n", same.max_abs,
              same.alpha_max_abs);
  EXPECT_LT(same.max_abs, 1e-6);
  EXPECT_LT(same.alpha_max_abs, 1e-6);
  // Rows by world y: the occluder's band shows it only when visible; the target's is darker in
  // its shadow (the occluder's optical depth, 8 voxels at opacity 0.4: T = 0.6^8 = 0.017).
  double target_hidden = 0.0, target_shown = 0.0;
  for (int y = 0; y < hidden.height; ++y) {
    const double wy = (hidden.height / 2.0 - (y + 0.5)) * 1.2 / hidden.height;
    for (int x = 16; x < 32; ++x) {
      if (wy > 0.27 && wy < 0.48) {  // voxels 25 .. 31: the occluder
        EXPECT_EQ(hidden.pixel(x, y)[3], 0.0f) << "hidden label seen at " << x << "," << y;
        EXPECT_GT(shown.pixel(x, y)[3], 0.5f);
      }
      if (wy > -0.23 && wy < -0.02) {  // voxels 9 .. 14: the target
        target_hidden += hidden.pixel(x, y)[0];
        target_shown += shown.pixel(x, y)[0];
      }
    }
  }
  std::printf("    target radiance: occluder hidden %.4f, shown %.4f\n", target_hidden,
              target_shown);
  EXPECT_GT(target_hidden, 0.0);
  EXPECT_LT(target_shown, 0.05 * target_hidden);
}

// A cloud classified by three slots (the scene's transfer function where no label is listed, a
// constant label, and a label with a transfer function of its own over the cloud's values), lit
// obliquely with shadows: the slicer matches the CPU reference, which picks the label of each
// sample by the same rule.
TEST_F(Labels, MatchTheReference) {
  auto cloud = formats::make_builtin("cloud", kN);
  ASSERT_TRUE(cloud);
  const formats::Volume labels =
      make_volume("test:labels:nested", formats::Dtype::uint8, [](int x, int y, int z) {
        const double dx = x - 13.3, dy = y - 17.1, dz = z - 15.2;
        const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
        return r < 6.5 ? 3.f : (r < 11.0 && x > 14 ? 7.f : 0.f);
      });
  protocol::Scene s = base_scene();
  s.camera.projection = protocol::Projection::perspective;
  s.camera.position = {1.4, 0.9, 2.1};
  s.image.width = s.image.height = 64;
  s.light.direction = {-0.4, 0.8, 0.45};
  s.light.intensity = 2.0;
  s.light.ambient = 0.1;
  s.phase.model = protocol::PhaseModel::hg;
  s.phase.g = 0.4;
  s.transfer_function.points = {{0.0, {0.9, 0.9, 0.9}, 0.0, 0.0},
                                {1.0, {0.9, 0.9, 0.9}, 0.08, 0.0}};
  s.volume.labels->unlisted = protocol::UnlistedLabels::transfer_function;
  protocol::LabelEntry own = entry(7, {}, 0.0);
  own.points = {{0.1, {0.2, 0.8, 0.3}, 0.0, 0.0}, {0.6, {0.1, 0.9, 0.4}, 0.35, 0.0}};
  s.volume.labels->table = {entry(3, {0.95, 0.3, 0.2}, 0.25), own};
  auto setup =
      scene::make_frame_setup(s, *cloud, nullptr, std::make_shared<formats::Volume>(labels));
  ASSERT_TRUE(setup) << setup.error().message;
  render::FrameStats stats;
  const image::Frame gpu_frame = gpu(*setup, *cloud, &stats);
  const image::Frame ref = reference::render(*setup, *cloud, {.step_voxels = 0.1});
  const testing::FrameError e = report("labels vs reference", gpu_frame, ref, &stats);
  EXPECT_LT(e.relative_rmse, 0.02);
  EXPECT_LT(e.alpha_max_abs, 0.03);
  // Without the label map the frame is another one (the test sees the labels).
  protocol::Scene plain = s;
  plain.volume.labels.reset();
  const image::Frame unlabelled = gpu(setup_of(plain, *cloud), *cloud);
  EXPECT_GT(testing::compare(unlabelled, ref).relative_rmse, 0.1);
}

}  // namespace
}  // namespace penumbra
