// The error estimate and the planner it drives (issue 15): from small previews of the frame at
// several slice spacings and light-buffer texels, the error of each knob by Richardson
// extrapolation, and the cheapest plan that meets quality.max_error. No Vulkan: the previews
// are rendered through a callback, so the math is testable on its own.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <utility>

#include "penumbra/image/frame.h"
#include "penumbra/protocol/result.h"
#include "penumbra/render/slicing.h"
#include "penumbra/scene/frame_setup.h"

namespace penumbra::render {

// The target the correction aims at, as a share of quality.max_error: the estimate's own
// scatter (preview pixels, order) stays inside the target.
constexpr double kTargetShare = 0.8;
// The least error a visible volume is predicted to have: float32's rounding of a frame
// (2^-20 relative), so that a prediction is never 0.
constexpr double kErrorFloor = 1e-6;

// The part of the frame the previews cover: the frame pixels [x0, x1) x [y0, y1) onto which
// the clip box projects, rendered at width x height preview pixels (the frame's own pixels
// where the window holds few enough, else fewer with the window's aspect).
struct PreviewWindow {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width = 0, height = 0;
  bool empty() const { return x1 <= x0 || y1 <= y0; }
  // Frame pixels per preview pixel.
  double scale_x() const { return double(x1 - x0) / width; }
  double scale_y() const { return double(y1 - y0) / height; }
};
PreviewWindow preview_window(const scene::FrameSetup& setup, glm::dvec3 clip_lo,
                             glm::dvec3 clip_hi);

struct Estimate {
  double error = 0.0;          // predicted relative RMSE of the frame (volume radiance)
  double spacing_scale = 1.0;  // applied to the model's slice spacing to meet the target
  double light_scale = 1.0;    // applied to the model's light texel (the slice spacing)
  double order = 2.0;          // measured order of the error in the slice spacing
  double light_order = 2.0;    // ... and in the light texel
  double light_error = 0.0;    // the light buffer's share of `error`
  // Predicted relative RMSE of alpha (over the RMS alpha where the volume is): the plan meets
  // the target in it too. It falls with the slice spacing only, at its own order.
  double alpha_error = 0.0;
  double alpha_order = 2.0;
  double ms = 0.0;        // time spent estimating (0 when cached)
  // Time spent estimating on the volume's low-resolution copy while the full volume was read
  // (Renderer::plan_on_copy): `ms` is then the verification on the full volume's previews.
  double copy_ms = 0.0;
  int verifications = 0;  // rounds of previews at the chosen plan (see Estimator::verify)
  // RMS over the frame of each pixel's largest channel of volume radiance, from the first
  // preview: the floor of early termination's relative share (a ray whose own radiance is
  // small stops once what is left behind is the budget's share of the frame's, not its own).
  double radiance_rms = 0.0;
  // Early termination's budget as a multiple of the plan's (a tenth of max_error), and the
  // error the looser cut-off was measured to make (part of `error`); see choose_termination.
  double termination_scale = 1.0;
  double termination_error = 0.0;
  // False when the estimate was not made (an explicit plan whose previews would cost more
  // than kExplicitEstimateShare of the frame): `error` is then unknown, not 0.
  bool estimated = true;
  // True where a problem with a cap of its own (max_slices, max_light_resolution) is found
  // short of the target: after the first round (rendered at that round's plan, unverified:
  // see Estimator::first), or after the verifications. Its error is then not known:
  // extrapolated from coarse previews of steps, it overstates it many times.
  bool beyond_cap = false;
};

// An explicit plan (quality.slices) is estimated only where its previews cost at most this
// share of the frame itself; beyond, the frame is rendered as asked and says its error is not
// estimated.
constexpr double kExplicitEstimateShare = 0.25;

struct EstimateProblem {
  const scene::FrameSetup& setup;
  bool light_on = false;
  bool light_free = false;  // the light buffer's size is a knob (light on, not explicit)
  double eye_cost = 1.0;    // eye-pass work per pixel and slice (0.5 where bricks are skipped)
  PreviewWindow window;
  std::function<SlicingPlan(double spacing_scale, double light_scale)> plan_for;
  // The finest plan the target may ask for, where it is tighter than the general cap
  // (kMaxAutoSlices slices; 0: that cap alone): a frame with a label map, whose label
  // boundaries are steps the midpoint rule resolves at first order at any spacing, stops at
  // a few slices and light texels per voxel (render_frame.cpp, kLabelSamplesPerVoxel).
  int max_slices = 0;
  int max_light_resolution = 0;
  // Renders the window with the plan, on a transparent black background.
  std::function<Result<image::Frame>(const SlicingPlan&)> preview;
};

// How far preview b is from preview a (both on a transparent black background): the relative
// RMS difference of the volume's radiance (over a's RMS, all three channels, as the estimate
// measures errors) and of alpha (over a's RMS alpha). 0 where a is empty. With a background,
// the radiance's difference is the frame's over it: dL - d(alpha) * background.
struct PreviewDifference {
  double radiance = 0.0, alpha = 0.0;
};
PreviewDifference preview_difference(const image::Frame& a, const image::Frame& b,
                                     const protocol::Vec4& background = {0.0, 0.0, 0.0, 0.0});

// Early termination's budget may grow to at most kTerminationMaxScale times the plan's, by a
// power of 2 whose measured error is within kTerminationShare of max_error (else it stays at
// the plan's, whose bound holds by construction). The test's previews have a light buffer
// kTerminationLightScale times coarser than the plan's, and are made only where the three
// cost at most kTerminationCostShare of the frame.
constexpr double kTerminationMaxScale = 32.0;
constexpr double kTerminationShare = 0.2;
constexpr double kTerminationLightScale = 4.0;
constexpr double kTerminationCostShare = 0.25;

// Work of a frame of `pixels` pixels with plan p, in eye-pass pixel-slices.
double frame_cost(const SlicingPlan& p, double pixels, bool light_on, double eye_cost);

// The estimate for one scene and the plan it chooses, in two steps: first() measures the error
// at the model's plan (and, for an explicit plan, is the estimate); verify() measures it again
// at the plan first() chose and chooses again. A caller comparing two ways of rendering a scene
// (pre-integrated or not) verifies only the one it keeps. The previews are kept between the
// two steps (a verification may land on a plan already rendered). Cancellation and device
// errors of the previews come back as their errors.
class Estimator {
 public:
  explicit Estimator(EstimateProblem problem);
  Result<Estimate> first();
  Result<Estimate> verify();  // after first(); first()'s estimate where it was final
  // Renders the previews another way from now on (before verify(): the frame will be
  // rendered that way); the previews kept so far are dropped.
  void set_preview(std::function<Result<image::Frame>(const SlicingPlan&)> preview);
  // The preview at these scales of the model's spacing and texel, kept for the estimate's
  // rounds (a plan already rendered costs nothing).
  Result<image::Frame> render_at(double spacing_scale, double light_scale);

  // What the estimate has measured, to go on from in another problem: the same frame of the
  // full volume after its low-resolution copy (render_frame.cpp, RendererImpl::CopyPlan).
  struct Measured {
    Estimate e;
    double slice_error = 0.0, light_error = 0.0, alpha_error = 0.0;
  };
  Measured measured() const { return {e_, slice_error_, light_error_, alpha_error_}; }
  // An estimator of `problem` at the plan `m` chose: its verify() measures the errors there
  // again (with `problem`'s previews), chooses again and tests early termination anew; ms and
  // verifications count its own work.
  static Estimator resume(EstimateProblem problem, const Measured& m);

 private:
  struct Choice {
    double a = 1.0, b = 1.0, error = 0.0, alpha_error = 0.0, cost = 0.0;
  };
  Status measure(double scale, bool around);
  Status choose_termination();
  double cost(const SlicingPlan& p) const;
  Choice choose(double scale, double light_scale, bool last) const;
  void apply(const Choice& c);

  EstimateProblem problem_;
  std::map<std::pair<int, int>, image::Frame> rendered_;  // by (slices, light texels)
  Estimate e_;
  double slice_error_ = 0.0, light_error_ = 0.0, alpha_error_ = 0.0;  // at e_'s scales
  bool done_ = false;
  int verifications_ = 0;  // rounds of verify() at most (0: kVerifications; resumed: 1)
};

// first() and verify() in one.
Result<Estimate> estimate_error(const EstimateProblem& problem);

// Everything the error of a frame depends on: the volume, the transfer function, the light
// (its shadows too), the phase function, the clipping (crop box, planes, whether the cut
// shadows), the quality, the view direction and field of view (rounded: an orbit
// reuses estimates), and the camera's distance and the volume's footprint in the frame (a
// close-up after a distant view in the same direction is estimated anew).
std::string estimate_key(const scene::FrameSetup& s, const std::string& volume_id, bool fp16,
                         bool preint, bool skipping, const PreviewWindow& window);

}  // namespace penumbra::render
