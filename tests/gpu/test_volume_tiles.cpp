// Volumes held as tiles (issue 17: a volume beyond one 3D image of the device): a renderer
// made to cut every volume into small tiles (RendererOptions::tile_voxels) renders what the
// one-image renderer renders, to float rounding, for frames whose every pass samples across
// the tiles' seams: the light pass, the eye pass's pieces and their hard-surface samples and
// gradients, a point light's grid, clip planes, and integer and float volumes. The tiled
// renderer also uploads in slabs of one z-slice (RendererOptions::upload_slab_bytes), so the
// same frames check slab uploads; a stopped upload stops within a slab and goes on from there.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

class VolumeTiles : public testing::GpuSuite {
 protected:
  static void SetUpTestSuite() {
    GpuSuite::SetUpTestSuite();
    // Tiles of 24 x 20 x 16 voxels: the 40 x 36 x 30 volume below is 2 x 2 x 2 of them (the
    // most a volume has), with seams at x = 24, y = 20, z = 16 and smaller tiles at its far
    // faces.
    render::RendererOptions options;
    options.tile_voxels = {24, 20, 16};
    options.upload_slab_bytes = 1;  // one z-slice per slab
    auto tiled = render::Renderer::create(*context_, options);
    ASSERT_TRUE(tiled) << tiled.error().message;
    tiled_ = std::move(*tiled).release();
  }
  static void TearDownTestSuite() {
    delete tiled_;
    tiled_ = nullptr;
    GpuSuite::TearDownTestSuite();
  }

  static protocol::Scene base_scene() {
    protocol::Scene s;
    s.camera.position = {1.5, 1.1, 2.2};
    s.light.direction = {0.3, 0.8, -0.5};
    s.light.intensity = 2.0;
    s.transfer_function.points = {{0.0, {1.0, 0.9, 0.8}, 0.0, 0.0},
                                  {1.0, {0.9, 0.95, 1.0}, 0.3, 0.0}};
    s.phase.g = 0.5;
    s.image.width = s.image.height = 64;
    s.quality.slices = 90;  // one plan for both renderers, whatever each estimates
    return s;
  }

  // The cloud resampled to 40 x 36 x 30 (not a cube, no axis a multiple of its tiles).
  static formats::Volume volume(formats::Dtype dtype) {
    auto cloud = formats::make_builtin("cloud", 40);
    EXPECT_TRUE(cloud);
    formats::Volume v;
    v.dims = {40, 36, 30};
    v.dtype = dtype;
    const double top = dtype == formats::Dtype::uint16 ? 65535.0 : 1.0;
    for (int z = 0; z < 30; ++z)
      for (int y = 0; y < 36; ++y)
        for (int x = 0; x < 40; ++x) {
          const double value = cloud->at(x, y + 2, z + 5);
          v.values.push_back(
              float(dtype == formats::Dtype::uint16 ? std::round(value * top) : value));
        }
    formats::update_range(v);
    v.id = "test:tiles:" + std::string(formats::to_string(dtype));
    return v;
  }

  // The frame of both renderers, compared; the tiled one must have used its tiles.
  static void expect_same(const char* what, const protocol::Scene& s, const formats::Volume& v,
                          double tolerance = 2e-5) {
    auto setup = scene::make_frame_setup(s, v);
    ASSERT_TRUE(setup) << setup.error().message;
    auto one = renderer_->render(*setup, v);
    auto tiles = tiled_->render(*setup, v);
    ASSERT_TRUE(one) << one.error().message;
    ASSERT_TRUE(tiles) << tiles.error().message;
    EXPECT_EQ(tiles->stats.volume_tiles, 8);
    EXPECT_EQ(one->stats.volume_tiles, 1);
    const auto e = testing::compare(tiles->frame, one->frame);
    double peak = 0.0;
    for (float c : one->frame.rgba) peak = std::max(peak, double(c));
    std::printf("    %-34s tiles vs one image: max_abs %.2e (peak %.3f) rel_rmse %.2e\n", what,
                e.max_abs, peak, e.relative_rmse);
    EXPECT_GT(peak, 0.05) << what << ": the frame must show the volume";
    EXPECT_LT(e.max_abs, tolerance) << what;
  }

  static inline render::Renderer* tiled_ = nullptr;
};

TEST_F(VolumeTiles, FramesAcrossTheSeamsAreTheOneImagesFrames) {
  for (auto dtype : {formats::Dtype::float32, formats::Dtype::uint16}) {
    const formats::Volume v = volume(dtype);
    const double top = dtype == formats::Dtype::uint16 ? 65535.0 : 1.0;
    protocol::Scene s = base_scene();
    for (auto& p : s.transfer_function.points) p.value *= top;
    SCOPED_TRACE(std::string(formats::to_string(dtype)));
    expect_same("directional light", s, v);

    protocol::Scene dense = s;  // opaque above 0.5: hard surfaces, their skins and gradients
    dense.transfer_function.points = {{0.0, {1.0, 0.9, 0.8}, 0.0, 0.0},
                                      {0.45 * top, {1.0, 0.9, 0.8}, 0.05, 0.0},
                                      {0.5 * top, {0.9, 0.9, 0.9}, 1.0, 0.0},
                                      {1.0 * top, {0.9, 0.9, 0.9}, 1.0, 0.0}};
    dense.surface = protocol::Surface{.weight = 0.5};
    expect_same("hard surfaces with a surface term", dense, v);

    protocol::Scene point = s;  // the light grid's pass samples the volume too
    point.light.type = "point";
    point.light.position = {0.1, 0.2, 0.15};
    point.light.intensity = 0.5;
    expect_same("point light inside", point, v);

    protocol::Scene cut = s;
    cut.clip.planes.push_back({{0.05, 0.0, 0.0}, {-0.6, 0.0, 0.8}});
    expect_same("clip plane", cut, v);
  }
}

// A volume past what one image may hold is tiled without being asked (tile_voxels 0): here an
// image may hold half of an 80 MiB budget, and the volume has 40.6 MiB.
TEST_F(VolumeTiles, AVolumeBeyondOneImageIsTiledByItself) {
  render::RendererOptions options;
  options.memory_budget = 80ull << 20;
  auto renderer = render::Renderer::create(*context_, options);
  ASSERT_TRUE(renderer) << renderer.error().message;
  auto big = formats::make_builtin("cloud", 220);  // 220^3 float32: 40.6 MiB
  ASSERT_TRUE(big);
  protocol::Scene s = base_scene();
  s.image.width = s.image.height = 32;
  s.quality.slices = 60;
  auto setup = scene::make_frame_setup(s, *big);
  ASSERT_TRUE(setup);
  auto small_budget = (*renderer)->render(*setup, *big);
  auto whole = renderer_->render(*setup, *big);
  ASSERT_TRUE(small_budget) << small_budget.error().message;
  ASSERT_TRUE(whole) << whole.error().message;
  EXPECT_EQ(small_budget->stats.volume_tiles, 2);
  EXPECT_EQ(whole->stats.volume_tiles, 1);
  EXPECT_LT(testing::compare(small_budget->frame, whole->frame).max_abs, 2e-5);
}

// A background upload (Renderer::prefetch) that a frame stops stops after the slab it is in and
// keeps what it uploaded: asked again for the same volume it goes on from there, and the frame
// is the one-image renderer's. An upload of another volume lets the partial one go, so that
// the volume starts over.
TEST_F(VolumeTiles, AStoppedUploadGoesOnWhereItStopped) {
  render::RendererOptions options;
  options.upload_slab_bytes = 40 * 36 * 4 * 3;  // three z-slices of float32: 10 slabs
  auto renderer = render::Renderer::create(*context_, options);
  ASSERT_TRUE(renderer) << renderer.error().message;
  formats::Volume v = volume(formats::Dtype::float32);
  v.id = "test:tiles:stopped";
  const std::uint64_t idle_bytes = (*renderer)->device_bytes();  // its own tables
  int asked = 0;
  const std::function<bool()> stop_at_third = [&] { return ++asked >= 3; };
  const std::function<bool()> count = [&] { return ++asked, false; };
  EXPECT_FALSE((*renderer)->prefetch(v, nullptr, stop_at_third, /*evict=*/true));
  EXPECT_EQ(asked, 3) << "asked before each slab after the first; stopped before the fourth";
  EXPECT_FALSE((*renderer)->is_resident(v.id));
  EXPECT_GT((*renderer)->device_bytes(), idle_bytes) << "its three slabs are kept";

  asked = 0;
  double upload_ms = -1;
  EXPECT_TRUE((*renderer)->prefetch(v, &upload_ms, count, /*evict=*/true));
  EXPECT_EQ(asked, 6) << "slabs 4 to 10, not all ten again";
  EXPECT_GT(upload_ms, 0.0);
  EXPECT_TRUE((*renderer)->is_resident(v.id));
  auto setup = scene::make_frame_setup(base_scene(), v);
  ASSERT_TRUE(setup);
  auto after = (*renderer)->render(*setup, v);
  auto whole = renderer_->render(*setup, v);
  ASSERT_TRUE(after) << after.error().message;
  ASSERT_TRUE(whole) << whole.error().message;
  EXPECT_EQ(after->stats.upload_ms, 0.0) << "resident from the prefetch";
  EXPECT_LT(testing::compare(after->frame, whole->frame).max_abs, 2e-5);

  // Stopped again for a second volume, then another upload: it starts over.
  formats::Volume w = v;
  w.id = "test:tiles:stopped:2";
  asked = 0;
  EXPECT_FALSE((*renderer)->prefetch(w, nullptr, stop_at_third, true));
  formats::Volume other = v;
  other.id = "test:tiles:other";
  EXPECT_TRUE((*renderer)->prefetch(other, nullptr, {}, true));
  asked = 0;
  EXPECT_TRUE((*renderer)->prefetch(w, nullptr, count, true));
  EXPECT_EQ(asked, 9) << "all ten slabs again";

  // Tiles (one z-slice a slab): stopped in the third tile, the frame's own upload goes on from
  // there, and the frame is the one image's.
  formats::Volume t = v;
  t.id = "test:tiles:stopped:tiled";
  asked = 0;
  const std::function<bool()> stop_at_40 = [&] { return ++asked >= 40; };
  EXPECT_FALSE(tiled_->prefetch(t, nullptr, stop_at_40, true));
  auto tiled_frame = tiled_->render(*setup, t);
  ASSERT_TRUE(tiled_frame) << tiled_frame.error().message;
  EXPECT_EQ(tiled_frame->stats.volume_tiles, 8);
  EXPECT_LT(testing::compare(tiled_frame->frame, whole->frame).max_abs, 2e-5);
}

}  // namespace
}  // namespace penumbra
