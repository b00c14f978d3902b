// Every volume format renders: real NIfTI (nibabel's) and DICOM (pydicom's) files, a DICOM
// series built from a real slice, NRRD and OpenVDB files from the fixture script, and a
// downsampled volume, each loaded through the path dispatcher, rendered on the Vulkan device
// (lavapipe here, validation on) and compared with the CPU reference integrator.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include "../support/compare.h"
#include "../support/gpu_suite.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/reference/reference.h"
#include "penumbra/render/renderer.h"

namespace penumbra {
namespace {

namespace fs = std::filesystem;

// Same bound as the slicer's own tests against the reference (tests/gpu/test_slicer.cpp).
constexpr double kTolerance = 0.01;

class FormatsRender : public testing::GpuSuite {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::path(::testing::TempDir()) /
                        ("penumbra_formats_render_" + std::to_string(::getpid())));
    const std::string command = "/usr/bin/python3 " PENUMBRA_SOURCE_DIR
                                "/tests/data/make_format_fixtures.py " +
                                dir_->string();
    ASSERT_EQ(std::system(command.c_str()), 0) << command;
    GpuSuite::SetUpTestSuite();
  }
  static void TearDownTestSuite() {
    GpuSuite::TearDownTestSuite();
    fs::remove_all(*dir_);
    delete dir_;
  }

  // A lit, shadowed view whose transfer function spans the volume's own range.
  static void expect_renders(const formats::Volume& volume) {
    protocol::Scene s;
    s.camera.position = {1.5, 1.1, 2.2};
    s.light.direction = {0.3, 1.0, 0.2};
    s.light.intensity = 2.0;
    s.light.ambient = 0.1;
    const double lo = volume.range[0], hi = volume.range[1];
    s.transfer_function.points = {{lo, {1.0, 0.9, 0.8}, 0.0, 0.0}, {hi, {0.8, 0.9, 1.0}, 0.3, 0.0}};
    s.phase.model = protocol::PhaseModel::hg;
    s.phase.g = 0.5;
    s.image.width = s.image.height = 40;
    // Thin slabs (one CT slice, six in the series) need more slices than the default error
    // model picks for the reference's 1% bound; this test is about loading, not the planner.
    s.quality.slices = 768;
    auto setup = scene::make_frame_setup(s, volume);
    ASSERT_TRUE(setup) << setup.error().message;
    auto gpu = renderer_->render(*setup, volume);
    ASSERT_TRUE(gpu) << gpu.error().message;
    const image::Frame reference = reference::render(*setup, volume, {.step_voxels = 0.5});
    const auto e = testing::compare(gpu->frame, reference);
    EXPECT_TRUE(e.finite);
    EXPECT_LT(e.relative_rmse, kTolerance);
    std::printf("    %-12s %4dx%4dx%4d rel_rmse %.5f\n", volume.format.c_str(), volume.dims[0],
                volume.dims[1], volume.dims[2], e.relative_rmse);
    EXPECT_LT(e.alpha_max_abs, 0.05);
    double alpha = 0.0;
    for (std::size_t i = 3; i < gpu->frame.rgba.size(); i += 4) alpha += gpu->frame.rgba[i];
    EXPECT_GT(alpha, 1.0) << "nothing was drawn";
  }

  static fs::path* dir_;
};

fs::path* FormatsRender::dir_ = nullptr;

TEST_F(FormatsRender, EachFormat) {
  const std::string nibabel = "/usr/lib/python3/dist-packages/nibabel/tests/data/";
  const std::string pydicom = "/usr/lib/python3/dist-packages/pydicom/data/test_files/";
  for (const fs::path& path :
       {fs::path(nibabel + "anatomical.nii"), fs::path(nibabel + "example4d.nii.gz"),
        fs::path(nibabel + "example_nifti2.nii.gz"), fs::path(pydicom + "CT_small.dcm"),
        *dir_ / "ct_series", *dir_ / "ct_series.zip", *dir_ / "attached.nrrd",
        *dir_ / "detached.nhdr", *dir_ / "density.vdb"}) {
    SCOPED_TRACE(path.string());
    auto volume = formats::load_volume_file(path);
    ASSERT_TRUE(volume) << volume.error().message;
    expect_renders(*volume);
  }
}

TEST_F(FormatsRender, DownsampledVolume) {
  formats::LoadOptions options;
  options.limits.max_voxels = 16 * 16 * 16;
  auto volume = formats::load_volume_file(
      "/usr/lib/python3/dist-packages/nibabel/tests/data/example4d.nii.gz", options);
  ASSERT_TRUE(volume) << volume.error().message;
  EXPECT_NE(volume->downsample, (std::array<int, 3>{1, 1, 1}));
  expect_renders(*volume);
}

}  // namespace
}  // namespace penumbra
