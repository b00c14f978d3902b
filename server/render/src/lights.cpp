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

}  // namespace

Result<RenderOutput> render_lights(RendererImpl& impl, const scene::FrameSetup& setup,
                                   const scene::Volume& volume) {
  const std::size_t n = 1 + setup.more_lights.size();
  std::vector<scene::FrameSetup> setups;
  for (std::size_t i = 0; i < n; ++i) setups.push_back(scene::single_light_setup(setup, i));
  // The ambient term does not depend on the light: all of it goes with the first light's frame,
  // so that a light which is off adds nothing and is not rendered.
  for (std::size_t i = 1; i < n; ++i) {
    setups[0].light.ambient += setups[i].light.ambient;
    setups[i].light.ambient = 0.0;
  }

  RenderOutput out;
  FrameStats& total = out.stats;
  const protocol::Vec4 black{0.0, 0.0, 0.0, 0.0};
  // Each light's absolute error bound e_i RMS_i, and RMS_i (for the sum's bound below).
  double error_sum = 0.0, light_error_sum = 0.0, rms_squares = 0.0;
  bool estimated = true;
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0 && !setups[i].light.enabled()) {
      LightStats off;  // and its ambient went with the first light's frame
      off.plan.slices = 0;
      total.lights.push_back(off);
      continue;
    }
    auto one = impl.render(setups[i], volume);
    if (!one) return one.error();
    const FrameStats& st = one->stats;
    LightStats ls;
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
    estimated = estimated && st.error_estimated;
    error_sum += st.predicted_error * rms;
    light_error_sum += st.predicted_light_error * rms;
    rms_squares += rms * rms;
    if (i == 0) {
      out.frame = std::move(one->frame);
      total = st;
    } else {
      float* sum = out.frame.rgba.data();
      const float* add = one->frame.rgba.data();
      for (std::size_t k = 0; k < out.frame.rgba.size(); k += 4)
        for (int c = 0; c < 3; ++c) sum[k + c] += add[k + c];
      total.light_pass = total.light_pass || st.light_pass;
      total.upload_ms += st.upload_ms;
      total.estimate_ms += st.estimate_ms;
      total.render_ms += st.render_ms;
      total.light_ms += st.light_ms;
      total.eye_ms += st.eye_ms;
      total.device_bytes = st.device_bytes;
    }
    total.lights.push_back(ls);
  }

  // The sum's relative error: its absolute error is at most sum_i e_i RMS_i, and its RMS at
  // least sqrt(sum_i RMS_i^2), the lights' radiances being non-negative. The alpha is the first
  // light's, with that frame's predicted error.
  total.error_estimated = estimated;
  if (!estimated) {
    total.predicted_error = total.predicted_light_error = std::numeric_limits<double>::quiet_NaN();
  } else if (rms_squares > 0.0) {
    total.predicted_error = std::max(error_sum / std::sqrt(rms_squares), kErrorFloor);
    total.predicted_light_error = light_error_sum / std::sqrt(rms_squares);
  }
  return out;
}

}  // namespace penumbra::render
