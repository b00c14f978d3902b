// A frame of several lights (issue 16). Half-angle slicing is defined per light: its slices
// halve the angle between the view and one light, so that the light pass and the eye pass
// advance together. Each light's frame is therefore rendered on its own (its own slicing, light
// buffer, plan and shadows) and the frames' radiance is summed: the integral of DESIGN.md is
// linear in the lights, so the sum is exact up to each frame's own discretisation, and a frame
// of one light takes none of this path.
#include <cmath>
#include <limits>

#include "renderer_impl.h"

namespace penumbra::render {
namespace {

// The previews that share the target between the lights (share_targets): at most this many
// pixels on the longest side, at a fixed coarse plan (not estimated: cheaper than a frame's
// estimate previews).
constexpr int kLightPreviewSide = 64;
constexpr int kLightPreviewSlices = 32;
constexpr int kLightPreviewTexels = 64;
// No light is planned coarser than this relative error of its own frame (a dim light's share
// may be large; the planner's coarsest plans are no better known than this).
constexpr double kMaxLightTarget = 0.25;

// RMS over the frame of the volume's radiance (all three channels), the measure the estimate's
// relative errors are taken in (error_estimate.h). The first light's frame carries the
// background: its share is taken away, (1 - alpha) * background, exact for a grey medium (a
// chromatic one composites it per channel, against which the mean-T alpha is a close bound).
double radiance_rms(const image::Frame& frame, const protocol::Vec4& background) {
  double sum = 0.0;
  const std::size_t pixels = std::size_t(frame.width) * frame.height;
  for (std::size_t i = 0; i < pixels; ++i) {
    const float* p = frame.rgba.data() + 4 * i;
    const double behind = 1.0 - double(p[3]);
    for (int c = 0; c < 3; ++c) {
      const double v = double(p[c]) - behind * background[c];
      sum += v * v;
    }
  }
  return pixels ? std::sqrt(sum / (3.0 * double(pixels))) : 0.0;
}

// The lights' shares of the frame's target. The sum's error is at most sum_i e_i RMS_i (the
// triangle inequality), so targets t_i with sum_i t_i RMS_i <= max_error RMS(sum) meet the
// frame's; of those, t_i proportional to RMS_i^(-2/3) costs least (a light's slices go as
// t_i^(-1/2) at the scheme's second order): a dim light is planned coarser than a bright one.
// RMS_i and RMS(sum) come from small previews of each light at a fixed coarse plan.
std::vector<double> share_targets(RendererImpl& impl, const formats::Volume& volume,
                                  const std::vector<scene::FrameSetup>& setups,
                                  const std::vector<bool>& rendered, double max_error,
                                  double& preview_ms) {
  const std::size_t n = setups.size();
  std::vector<double> rms(n, 0.0);
  image::Frame sum;
  const auto t0 = Clock::now();
  for (std::size_t i = 0; i < n; ++i) {
    if (!rendered[i]) continue;
    scene::FrameSetup small = setups[i];
    const double scale =
        double(kLightPreviewSide) / std::max(small.image.width, small.image.height);
    if (scale < 1.0) {
      small.image.width = std::max(8, int(std::lround(small.image.width * scale)));
      small.image.height = std::max(8, int(std::lround(small.image.height * scale)));
    }
    small.image.background = {0.0, 0.0, 0.0, 0.0};
    small.quality.slices = kLightPreviewSlices;
    small.quality.light_resolution = kLightPreviewTexels;
    auto preview = impl.render(small, volume);
    if (!preview) return {};  // the caller renders at the even shares (cancelled: it stops there)
    rms[i] = radiance_rms(preview->frame, {0.0, 0.0, 0.0, 0.0});
    if (sum.rgba.empty())
      sum = std::move(preview->frame);
    else
      image::add_radiance(sum, preview->frame);
  }
  preview_ms = ms_since(t0);
  const double total = sum.rgba.empty() ? 0.0 : radiance_rms(sum, {0.0, 0.0, 0.0, 0.0});
  double cube_roots = 0.0;
  for (double r : rms) cube_roots += std::cbrt(r);
  std::vector<double> targets(n, kMaxLightTarget);
  if (!(total > 0.0) || !(cube_roots > 0.0)) return {};
  // (The previews' RMS are a coarse plan's, a few percent off: each light's plan aims at
  // kTargetShare of its target, which covers them.)
  const double k = max_error * total / cube_roots;
  for (std::size_t i = 0; i < n; ++i) {
    if (!(rms[i] > 0.0)) continue;  // lights nothing visible: its error adds nothing
    const double t = k / std::cbrt(rms[i] * rms[i]);
    // In steps of 2^(1/4), rounded down: a view that moves a little keeps the lights' targets,
    // and so their cached estimates.
    const double steps = std::floor(4.0 * std::log2(t / max_error));
    targets[i] = std::min(kMaxLightTarget, max_error * std::exp2(steps / 4.0));
  }
  return targets;
}

}  // namespace

Result<RenderOutput> render_lights(RendererImpl& impl, const scene::FrameSetup& setup,
                                   const formats::Volume& volume) {
  const std::size_t n = 1 + setup.more_lights.size();
  const double max_error = setup.quality.max_error;
  std::vector<scene::FrameSetup> setups;
  for (std::size_t i = 0; i < n; ++i)
    setups.push_back(scene::single_light_setup(setup, i, max_error));
  // The ambient term does not depend on the light: all of it goes with the first light's frame,
  // so that a light which is off adds nothing and is not rendered.
  std::vector<bool> rendered(n, true);
  for (std::size_t i = 1; i < n; ++i) {
    setups[0].light.ambient += setups[i].light.ambient;
    setups[i].light.ambient = 0.0;
    rendered[i] = setups[i].light.enabled();
  }

  RenderOutput out;
  FrameStats& total = out.stats;
  // The targets are kept per scene and view, as the lights' estimates are (estimate_key: the
  // view direction to ~7 degrees), so that an orbit renders their previews once.
  std::string key = volume.id;
  const PreviewWindow window = preview_window(setup, setup.clip.lo, setup.clip.hi);
  for (std::size_t i = 0; i < n; ++i)
    key += "|light " + estimate_key(setups[i], volume.id, false, false, false, window);
  double preview_ms = 0.0;
  std::vector<double> targets;
  if (auto it = impl.light_targets.find(key); it != impl.light_targets.end()) {
    targets = it->second;
  } else {
    targets = share_targets(impl, volume, setups, rendered, max_error, preview_ms);
    if (!targets.empty()) {
      if (impl.light_targets.size() >= 256) impl.light_targets.clear();  // bounded
      impl.light_targets.emplace(key, targets);
    }
  }
  // (A preview that failed, cancelled or not, leaves the even shares; a cancelled frame stops
  // at its first light's first submission.)
  if (targets.empty()) targets.assign(n, max_error / std::sqrt(double(n)));  // even shares

  const protocol::Vec4 black{0.0, 0.0, 0.0, 0.0};
  // Each light's error bound e_i RMS_i, summed (for the sum's bound below).
  double error_sum = 0.0, light_error_sum = 0.0;
  bool estimated = true;
  for (std::size_t i = 0; i < n; ++i) {
    LightStats ls;
    ls.max_error = targets[i];
    if (!rendered[i]) {  // off, and its ambient went with the first light's frame
      ls.plan.slices = 0;
      total.lights.push_back(ls);
      continue;
    }
    setups[i].quality.max_error = targets[i];
    auto one = impl.render(setups[i], volume);
    if (!one) return one.error();
    const FrameStats& st = one->stats;
    ls.plan = st.plan;
    ls.light_pass = st.light_pass;
    ls.light_events = st.light_events;
    ls.thin_light = st.thin_light;
    ls.error_estimated = st.error_estimated;
    ls.predicted_error = st.predicted_error;
    ls.light_ms = st.light_ms;
    ls.eye_ms = st.eye_ms;
    ls.estimate_ms = st.estimate_ms;
    const double rms = radiance_rms(one->frame, i == 0 ? setup.image.background : black);
    error_sum += st.predicted_error * rms;
    light_error_sum += st.predicted_light_error * rms;
    estimated = estimated && st.error_estimated;
    if (i == 0) {
      out.frame = std::move(one->frame);
      total = st;
      total.estimate_ms += preview_ms;
    } else {
      image::add_radiance(out.frame, one->frame);
      total.light_pass = total.light_pass || st.light_pass;
      // Multiple scattering: on where any light's frame models it, its solves' time summed.
      total.multiple_scattering = total.multiple_scattering || st.multiple_scattering;
      total.multiple_ms += st.multiple_ms;
      if (std::isfinite(st.model_error))  // the largest light's, a bound on the sum's
        total.model_error = std::isfinite(total.model_error)
                                ? std::max(total.model_error, st.model_error)
                                : st.model_error;
      total.upload_ms += st.upload_ms;
      total.volume_tiles = st.volume_tiles;
      total.estimate_ms += st.estimate_ms;
      total.render_ms += st.render_ms;
      total.light_ms += st.light_ms;
      total.eye_ms += st.eye_ms;
      total.device_bytes = st.device_bytes;
    }
    total.lights.push_back(ls);
  }

  // The sum's relative error: at most sum_i e_i RMS_i over the sum's RMS (both measured on the
  // frames themselves). The alpha is the first light's, with that frame's predicted error.
  total.error_estimated = estimated;
  const double sum_rms = radiance_rms(out.frame, setup.image.background);
  if (!estimated) {
    total.predicted_error = total.predicted_light_error = std::numeric_limits<double>::quiet_NaN();
  } else if (sum_rms > 0.0) {
    total.predicted_error = std::max(error_sum / sum_rms, kErrorFloor);
    total.predicted_light_error = light_error_sum / sum_rms;
  }
  return out;
}

}  // namespace penumbra::render
