// The scenes of the speed-against-error benchmark (bench_frontier) and their CPU reference
// frames, cached on disk because the reference is by far the slowest part of a run.
#pragma once

#include <string>
#include <vector>

#include "penumbra/formats/volume.h"
#include "penumbra/image/frame.h"
#include "penumbra/protocol/scene.h"
#include "penumbra/scene/frame_setup.h"

namespace penumbra::bench {

struct BenchScene {
  std::string name;         // "demo_cloud", "mri", "box", "shell", "backlit_g09"
  std::string description;  // one line for the report
  protocol::Scene scene;    // quality left at its defaults; the sweep sets it per point
  formats::Volume volume;
  bool varying_g = false;    // g comes from the transfer function: the phase-table axis applies
  int reference_stride = 1;  // CPU reference on every n-th pixel in x and y
  // The reference's step in voxels where the run's (--reference-step, 0.5) is too coarse: a
  // scene whose error converges only to first order (a graded skin) needs a finer one.
  double reference_step_voxels = 0.0;  // 0: the run's
};

// Every scene name bench_frontier knows, in report order.
const std::vector<std::string>& scene_names();

// Builds the named scenes. quick: small volumes and frames for a smoke run. The MRI scene
// converts nibabel's anatomical.nii into out_dir/anatomical.nrrd with /usr/bin/python3 once;
// a scene that cannot be built is skipped with a message on stderr, not fatal.
std::vector<BenchScene> make_scenes(const std::vector<std::string>& names, bool quick,
                                    const std::string& out_dir);

struct ReferenceFrame {
  image::Frame frame;  // full size; only the pixels on the stride grid are filled
  // The same over a transparent black background: the volume's own radiance, the relative
  // error's denominator (testing::compare).
  image::Frame volume;
  int stride = 1;
  double step_voxels = 0.5;
  // The reference's own error: step_voxels against step_voxels / 2 on a 4x sparser grid.
  double self_check_rel_rmse = 0.0;
  int self_check_pixels = 0;
  double seconds = 0.0;  // time to compute it (0 when read from the cache)
  bool cached = false;
};

// The CPU reference for a scene, read from out_dir/reference-<hash>.exr when a previous run
// left one for the same scene document, volume and reference options (use_cache false: always
// recompute, and overwrite the cache).
ReferenceFrame reference_frame(const BenchScene& scene, const scene::FrameSetup& setup,
                               double step_voxels, const std::string& out_dir, bool use_cache);

}  // namespace penumbra::bench
