#include "error_estimate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <vector>

namespace penumbra::render {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// The estimate's preview: about this many pixels with the frame's aspect; enough rays for a
// relative RMSE within ~10% (the error varies smoothly across the image), and an eye pass 1/64
// of a 512^2 frame's.
constexpr double kPreviewPixels = 4096.0;
// The scheme's order p is measured per scene from three previews (spacings 1, 2 and 4 times
// the model's): the differences fall as 2^p. Clamped to what the slab scheme shows between
// hard-edged (1.5) and smooth (2.2) media, with room for noise: a lower measured order means
// the coarser previews are outside the asymptotic range (the error there grows more slowly
// than it falls at the finer spacing), and taking it would overstate the fine frame's error
// 1.5-3x (bench report: the MRI and the shell).
constexpr double kOrderMin = 1.5, kOrderMax = 2.5;
// The most slices an error target may ask for (explicit quality.slices may ask for more):
// beyond it the cost of a frame on a CPU device runs to seconds for little gain.
constexpr int kMaxAutoSlices = 640;
// The light buffer's error in its texel size: bilinear reconstruction of a smooth shadow is
// second order, a shadow edge first order.
constexpr double kLightOrderMin = 1.2;
// A correction to a spacing or texel this much finer than the previews' is measured again.
constexpr double kRemeasureBelow = 0.75;
// Verifications of the chosen plan at most (see estimate_error).
constexpr int kVerifications = 2;
// Cost of a light-buffer texel per slice in eye-pass pixels per slice, and the fixed cost of a
// light slice in texels: measured on lavapipe (bench report, light ms / eye ms at 256^2 to
// 512^2 frames and 40 to 220 texel light buffers: 2.4-4 per texel without skipping, 5-8 where
// the eye pass skips empty bricks; ~1500 texels' worth per slice at small buffers).
constexpr double kLightTexelCost = 4.0;
constexpr double kLightSliceTexels = 1500.0;

// Richardson extrapolation from three previews F(h), F(kh), F(k^2 h) of a scheme whose error
// grows as k^(order/step) per step: D1 = F(kh) - F(h), D2 = F(k^2 h) - F(kh). Where the error
// keeps its pattern (smooth media) D1 = (r - 1) e(h) with r = |D2| / |D1|; where the pattern
// changes with the spacing (slab seams at other depths: hard edges, thin shells) the errors at
// two spacings are partly uncorrelated and |D1| = |e(h)| sqrt(r^2 + 1 - 2 rho r) for their
// correlation rho, which the correlation of D1 and D2 measures:
//   corr(D1, D2) = (rho r^2 - r - rho^2 r + rho) / (r^2 + 1 - 2 rho r)
// (errors r^n |e(h)| at the n-th spacing, correlation rho between neighbours, rho^2 two apart).
struct Extrapolation {
  double error = 0.0;        // relative RMSE of F(h)
  double growth = 1.0;       // r = |D2| / |D1|, clamped to the allowed orders
  double correlation = 1.0;  // rho
};
// The extrapolation from the sums of squared differences D1 . D1, D2 . D2, D1 . D2 and of the
// finest preview's squares.
Extrapolation richardson(double d11, double d22, double d12, double sum, double r_min,
                         double r_max) {
  Extrapolation x;
  if (d11 <= 0.0 || sum <= 0.0) return x;
  x.growth = d22 > 0.0 ? std::clamp(std::sqrt(d22 / d11), r_min, r_max) : r_min;
  const double r = x.growth;
  const double measured = d22 > 0.0 ? d12 / std::sqrt(d11 * d22) : 1.0;
  auto corr = [r](double rho) {
    return (rho * r * r - r - rho * rho * r + rho) / (r * r + 1.0 - 2.0 * rho * r);
  };
  // corr rises monotonically from -r / (r^2 + 1) at rho = 0 to 1 at rho = 1.
  double lo = 0.0, hi = 1.0;
  if (measured <= corr(0.0)) hi = 0.0;
  for (int i = 0; i < 40 && hi > lo; ++i) {
    const double mid = 0.5 * (lo + hi);
    (corr(mid) < measured ? lo : hi) = mid;
  }
  x.correlation = 0.5 * (lo + hi);
  x.error = std::sqrt(d11 / sum) / std::sqrt(r * r + 1.0 - 2.0 * x.correlation * r);
  return x;
}

// Previews are rendered on a transparent black background: their RGB is the volume's own
// radiance L, and the frame's is L + (1 - alpha) * background, so a difference of the frame is
// dL - d(alpha) * background. The relative error is against the volume's radiance, which a
// bright background would otherwise inflate.
Extrapolation extrapolate(const image::Frame& fine, const image::Frame& coarse,
                          const image::Frame& coarser, double r_min, double r_max,
                          const protocol::Vec4& background) {
  double d11 = 0.0, d22 = 0.0, d12 = 0.0, sum = 0.0;
  for (std::size_t i = 0; i + 3 < fine.rgba.size(); i += 4) {
    const double da = double(coarse.rgba[i + 3]) - fine.rgba[i + 3];
    const double db = double(coarser.rgba[i + 3]) - coarse.rgba[i + 3];
    for (int c = 0; c < 3; ++c) {
      const double a = double(coarse.rgba[i + c]) - fine.rgba[i + c] - da * background[c];
      const double b = double(coarser.rgba[i + c]) - coarse.rgba[i + c] - db * background[c];
      d11 += a * a;
      d22 += b * b;
      d12 += a * b;
      sum += double(fine.rgba[i + c]) * fine.rgba[i + c];
    }
  }
  return richardson(d11, d22, d12, sum, r_min, r_max);
}

// The same for alpha, relative to the RMS alpha: what a frame on a transparent background is
// composited with later. It does not depend on the light, only on the eye's quadrature of the
// extinction, and the radiance's RMSE does not bound it where a few pixels carry the radiance
// (a near-delta phase function aimed at one pixel: alpha there was 5.6e-2 off at one pixel).
Extrapolation extrapolate_alpha(const image::Frame& fine, const image::Frame& coarse,
                                const image::Frame& coarser, double r_min, double r_max) {
  double d11 = 0.0, d22 = 0.0, d12 = 0.0, sum = 0.0;
  for (std::size_t i = 3; i < fine.rgba.size(); i += 4) {
    const double a = double(coarse.rgba[i]) - fine.rgba[i];
    const double b = double(coarser.rgba[i]) - coarse.rgba[i];
    d11 += a * a;
    d22 += b * b;
    d12 += a * b;
    sum += double(fine.rgba[i]) * fine.rgba[i];
  }
  return richardson(d11, d22, d12, sum, r_min, r_max);
}

void key_number(std::string& key, double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.6g,", v);
  key += text;
}

}  // namespace

PreviewDifference preview_difference(const image::Frame& a, const image::Frame& b,
                                     const protocol::Vec4& background) {
  double d = 0.0, sum = 0.0, da = 0.0, sum_a = 0.0;
  const std::size_t n = std::min(a.rgba.size(), b.rgba.size());
  for (std::size_t i = 0; i + 3 < n; i += 4) {
    const double dalpha = double(b.rgba[i + 3]) - a.rgba[i + 3];
    for (int c = 0; c < 3; ++c) {
      const double x = double(b.rgba[i + c]) - a.rgba[i + c] - dalpha * background[c];
      d += x * x;
      sum += double(a.rgba[i + c]) * a.rgba[i + c];
    }
    da += dalpha * dalpha;
    sum_a += double(a.rgba[i + 3]) * a.rgba[i + 3];
  }
  return {sum > 0.0 ? std::sqrt(d / sum) : 0.0, sum_a > 0.0 ? std::sqrt(da / sum_a) : 0.0};
}

std::string estimate_key(const scene::FrameSetup& s, const std::string& volume_id, bool fp16,
                         bool preint, bool skipping, const PreviewWindow& window) {
  std::string key = volume_id + "|";
  for (const auto& p : s.tf.points) {
    for (double v : {p.value, p.color[0], p.color[1], p.color[2], p.opacity, p.g, p.albedo})
      key_number(key, v);
  }
  if (s.labels.on()) {  // the label map and each label's classification
    key += "labels:" + s.labels.volume->id + "|";
    for (const scene::TransferFunctionSetup& slot : s.labels.slots) {
      for (const auto& p : slot.points)
        for (double v : {p.value, p.color[0], p.color[1], p.color[2], p.opacity, p.g, p.albedo})
          key_number(key, v);
      key += ";";
    }
    for (std::size_t label = 0; label < s.labels.slot_of.size(); ++label)
      if (s.labels.slot_of[label] != 0)
        key += std::to_string(label) + "=" + std::to_string(s.labels.slot_of[label]) + ",";
  }
  key_number(key, s.tf.opacity_unit_distance);
  for (double v : {s.tf.extinction.x, s.tf.extinction.y, s.tf.extinction.z}) key_number(key, v);
  for (double v :
       {s.surface.weight, s.surface.inv_gradient, s.surface.specular, s.surface.shininess})
    key_number(key, v);
  for (double v :
       {s.light.direction.x, s.light.direction.y, s.light.direction.z, s.light.radiance.x,
        s.light.radiance.y, s.light.radiance.z, s.light.ambient, double(s.light.shadows), s.phase.g,
        double(s.phase.normalization), double(s.phase.g_source), s.image.background[0],
        s.image.background[1], s.image.background[2], s.image.background[3], s.camera.aspect,
        double(s.camera.projection)})
    key_number(key, v);
  // A point or spot light: where it is and how it falls off and is aimed.
  if (s.light.positional)
    for (double v : {s.light.position.x, s.light.position.y, s.light.position.z,
                     s.light.spot_axis.x, s.light.spot_axis.y, s.light.spot_axis.z,
                     s.light.cos_outer, s.light.cos_inner, double(s.light.falloff)})
      key_number(key, v);
  for (double v : {s.camera.forward.x, s.camera.forward.y, s.camera.forward.z})
    key_number(key, std::round(v * 8.0) + 0.0);  // + 0.0: -0 is 0
  key_number(key, std::round(s.camera.scale * 16.0));
  key_number(key, s.quality.max_error);
  key_number(key, double(s.quality.multiple_scattering));
  if (s.phase_table) {
    key += s.phase_table->key;
    key_number(key, s.phase_table_weight);
  }
  // The crop box, the clip planes and whether the light sees the cut: a face or a plane moved
  // is another frame to estimate (the window below sees the crop box only to 1/16th).
  for (double v : {s.clip.lo.x, s.clip.lo.y, s.clip.lo.z, s.clip.hi.x, s.clip.hi.y, s.clip.hi.z})
    key_number(key, v);
  for (const glm::dvec4& p : s.clip.planes)
    for (double v : {p.x, p.y, p.z, p.w}) key_number(key, v);
  key_number(key, double(s.clip.light_clipped));
  key_number(key, s.quality.slices.value_or(0));
  key_number(key, s.quality.light_resolution.value_or(0));
  for (int v : {int(fp16), int(preint), int(skipping)}) key_number(key, v);
  // The camera's distance to the box (5% steps) and the window the volume covers (in 1/16ths
  // of the frame), with the frame's size: a close-up is not a distant view.
  key_number(key, std::round(std::log(std::max(glm::length(s.camera.position), 1e-6)) / 0.05));
  for (int v :
       {window.x0 * 16 / std::max(1, s.image.width), window.x1 * 16 / std::max(1, s.image.width),
        window.y0 * 16 / std::max(1, s.image.height), window.y1 * 16 / std::max(1, s.image.height),
        s.image.width, s.image.height})
    key_number(key, v);
  return key;
}

PreviewWindow preview_window(const scene::FrameSetup& setup, glm::dvec3 clip_lo,
                             glm::dvec3 clip_hi) {
  const scene::CameraSetup& cam = setup.camera;
  const int width = setup.image.width, height = setup.image.height;
  // An empty clip box (nothing visible) is met by no ray.
  if (!glm::all(glm::lessThan(clip_lo, clip_hi))) return {};
  // The clip box's corners in normalized device coordinates; a corner at or behind the eye
  // (a camera inside or next to the volume) makes the window the whole frame.
  const double inf = std::numeric_limits<double>::infinity();
  double x_lo = inf, x_hi = -inf, y_lo = inf, y_hi = -inf;
  bool whole = false;
  for (int i = 0; i < 8 && !whole; ++i) {
    const glm::dvec3 corner(i & 1 ? clip_hi.x : clip_lo.x, i & 2 ? clip_hi.y : clip_lo.y,
                            i & 4 ? clip_hi.z : clip_lo.z);
    const glm::dvec3 v = corner - cam.position;
    double depth = 1.0;
    if (cam.projection == protocol::Projection::perspective) {
      depth = glm::dot(v, cam.forward);
      if (depth <= 1e-9) whole = true;
    }
    const double x = glm::dot(v, cam.right) / (depth * cam.scale * cam.aspect);
    const double y = glm::dot(v, cam.up) / (depth * cam.scale);
    x_lo = std::min(x_lo, x), x_hi = std::max(x_hi, x);
    y_lo = std::min(y_lo, y), y_hi = std::max(y_hi, y);
  }
  if (whole) x_lo = y_lo = -1.0, x_hi = y_hi = 1.0;
  PreviewWindow w;
  if (x_lo > 1.0 || x_hi < -1.0 || y_lo > 1.0 || y_hi < -1.0) return w;  // outside the frame
  // Frame pixels whose centres may see the box, one pixel of margin; row 0 is the top.
  w.x0 = std::clamp(int(std::floor(0.5 * (x_lo + 1.0) * width)) - 1, 0, width);
  w.x1 = std::clamp(int(std::ceil(0.5 * (x_hi + 1.0) * width)) + 1, 0, width);
  w.y0 = std::clamp(int(std::floor(0.5 * (1.0 - y_hi) * height)) - 1, 0, height);
  w.y1 = std::clamp(int(std::ceil(0.5 * (1.0 - y_lo) * height)) + 1, 0, height);
  if (w.empty()) return w;
  const double pixels = double(w.x1 - w.x0) * (w.y1 - w.y0);
  if (pixels <= kPreviewPixels) {  // the frame's own pixels: the previews see what it sees
    w.width = w.x1 - w.x0;
    w.height = w.y1 - w.y0;
  } else {
    const double shrink = std::sqrt(kPreviewPixels / pixels);
    w.width = std::max(8, int(std::lround((w.x1 - w.x0) * shrink)));
    w.height = std::max(8, int(std::lround((w.y1 - w.y0) * shrink)));
  }
  return w;
}

double frame_cost(const SlicingPlan& p, double pixels, bool light_on, double eye_cost) {
  // Every slice is drawn over the frame and, for the light, over the light buffer (plus a
  // fixed cost per slice).
  const double texels =
      light_on ? double(p.light_resolution) * p.light_resolution + kLightSliceTexels : 0.0;
  return double(p.slices) * (eye_cost * pixels + kLightTexelCost * texels);
}

Estimator::Estimator(EstimateProblem problem) : problem_(std::move(problem)) {}

Estimator Estimator::resume(EstimateProblem problem, const Measured& m) {
  Estimator resumed(std::move(problem));
  resumed.e_ = m.e;
  resumed.e_.ms = 0.0;
  resumed.e_.verifications = 0;
  resumed.e_.termination_scale = 1.0;  // chosen again on these previews
  resumed.e_.termination_error = 0.0;
  resumed.slice_error_ = m.slice_error;
  resumed.light_error_ = m.light_error;
  resumed.alpha_error_ = m.alpha_error;
  // A problem whose first round was final (no window, an explicit plan, a cap) is not
  // resumed (see RendererImpl::plan_frame); verify() then measures as after first().
  resumed.done_ = false;
  // Its plan was verified on the copy's previews: one verification on these is the last
  // (the first of a cold estimate corrects round 0's coarse previews; this one what the copy
  // cannot show).
  resumed.verifications_ = 1;
  return resumed;
}

void Estimator::set_preview(std::function<Result<image::Frame>(const SlicingPlan&)> preview) {
  problem_.preview = std::move(preview);
  rendered_.clear();
}

Result<image::Frame> Estimator::render_at(double spacing_scale, double light_scale) {
  const SlicingPlan p = problem_.plan_for(spacing_scale, light_scale);
  const std::pair<int, int> id(p.slices, p.light_resolution);
  if (auto it = rendered_.find(id); it != rendered_.end()) return it->second;
  auto f = problem_.preview(p);
  if (f) rendered_.emplace(id, *f);
  return f;
}

double Estimator::cost(const SlicingPlan& p) const {
  const double pixels = double(problem_.setup.image.width) * problem_.setup.image.height;
  return frame_cost(p, pixels, problem_.light_on, problem_.eye_cost);
}

Estimator::Choice Estimator::choose(double scale, double light_scale, bool last) const {
  // The cheapest pair of factors (by `cost`) whose error, extrapolated from the errors at
  // (scale, light_scale), is under the target; after the last verification a spacing and texel
  // at most 1/kRemeasureBelow times the verified ones.
  const double coarsest = last ? 1.0 / kRemeasureBelow : 3.0;
  const double target = kTargetShare * problem_.setup.quality.max_error;
  std::optional<Choice> best, closest;
  const std::vector<double> light_factors =
      problem_.light_free ? std::vector<double>{0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0}
                          : std::vector<double>{1.0};
  const int max_slices =
      problem_.max_slices > 0 ? std::min(problem_.max_slices, kMaxAutoSlices) : kMaxAutoSlices;
  for (double b : light_factors) {
    if (last && b > coarsest) continue;
    if (problem_.max_light_resolution > 0 && b < light_factors.back() &&
        problem_.plan_for(scale, light_scale * b).light_resolution > problem_.max_light_resolution)
      continue;  // finer than the cap: a coarser factor of the list stands for it
    const double light_part = light_error_ * std::pow(b, e_.light_order);
    const double budget =
        light_part < target ? std::sqrt(target * target - light_part * light_part) : 0.0;
    Choice c;
    c.b = b;
    double wanted = budget <= 0.0        ? 0.0
                    : slice_error_ > 0.0 ? std::pow(budget / slice_error_, 1.0 / e_.order)
                                         : coarsest;
    if (alpha_error_ > 0.0)  // alpha within the target too (it needs no share of the light's)
      wanted = std::min(wanted, std::pow(target / alpha_error_, 1.0 / e_.alpha_order));
    c.a = std::clamp(wanted, 1.0 / 3.0, coarsest);
    SlicingPlan p = problem_.plan_for(scale * c.a, light_scale * b);
    if (p.slices > max_slices) {  // never beyond: the frame then reports its error
      c.a *= double(p.slices) / max_slices;
      p = problem_.plan_for(scale * c.a, light_scale * b);
    }
    c.error = std::hypot(slice_error_ * std::pow(c.a, e_.order), light_part);
    c.alpha_error = alpha_error_ * std::pow(c.a, e_.alpha_order);
    c.cost = cost(p);
    const double worst = std::max(c.error, c.alpha_error);
    if (worst <= target * 1.0001 && (!best || c.cost < best->cost)) best = c;
    if (!closest || worst < std::max(closest->error, closest->alpha_error)) closest = c;
  }
  return best ? *best : *closest;
}

void Estimator::apply(const Choice& c) {
  e_.spacing_scale *= c.a;
  e_.light_scale *= c.b;
  slice_error_ *= std::pow(c.a, e_.order);
  light_error_ *= std::pow(c.b, e_.light_order);
  alpha_error_ *= std::pow(c.a, e_.alpha_order);
  e_.alpha_error = std::max(alpha_error_, kErrorFloor);
  e_.error = std::max(c.error, kErrorFloor);  // never exact: float32 rounds every frame
  e_.light_error = light_error_;
}

// Each knob's error at the plan (scale, light_scale = e_'s), by Richardson (see extrapolate):
// the slice spacing varied at the fixed texel (spacings 1, 2, 4 times `finest`), the texel at
// the fixed spacing (1, sqrt(2), 2 times its finest: coarser light buffers leave the
// asymptotic range quickly, the shadow's detail being the volume's, so the steps are
// smaller). Round 0 measures from the plan itself and coarser (`around` false); a
// verification from half the spacing and 1/sqrt(2) the texel (`around` true), its plan in the
// middle, whose error is then the finest's times the growth of one step.
Status Estimator::measure(double scale, bool around) {
  const double light_scale = e_.light_scale;
  const protocol::Vec4& bg = problem_.setup.image.background;
  const double s0 = around ? 0.5 * scale : scale;
  auto fine = render_at(s0, light_scale);
  if (!fine) return fine.error();
  auto coarse = render_at(2.0 * s0, light_scale);
  if (!coarse) return coarse.error();
  auto coarser = render_at(4.0 * s0, light_scale);
  if (!coarser) return coarser.error();
  const double r_min = std::pow(2.0, kOrderMin), r_max = std::pow(2.0, kOrderMax);
  const Extrapolation slices = extrapolate(*fine, *coarse, *coarser, r_min, r_max, bg);
  const Extrapolation alpha = extrapolate_alpha(*fine, *coarse, *coarser, r_min, r_max);
  e_.order = std::log2(slices.growth);
  e_.alpha_order = std::log2(alpha.growth);
  slice_error_ = slices.error * (around ? slices.growth : 1.0);
  alpha_error_ = alpha.error * (around ? alpha.growth : 1.0);
  e_.alpha_error = std::max(alpha_error_, kErrorFloor);
  if (!problem_.light_free) {
    light_error_ = 0.0;
    return Ok{};
  }
  const double root2 = std::sqrt(2.0);
  auto sharp = render_at(scale, around ? light_scale / root2 : light_scale);
  if (!sharp) return sharp.error();
  auto blurred = render_at(scale, around ? light_scale : root2 * light_scale);
  if (!blurred) return blurred.error();
  auto blurrier = render_at(scale, around ? root2 * light_scale : 2.0 * light_scale);
  if (!blurrier) return blurrier.error();
  const Extrapolation light =
      extrapolate(*sharp, *blurred, *blurrier, std::pow(2.0, 0.5 * kLightOrderMin),
                  std::pow(2.0, 0.5 * kOrderMax), bg);
  e_.light_order = 2.0 * std::log2(light.growth);
  light_error_ = light.error * (around ? light.growth : 1.0);
  return Ok{};
}

Result<Estimate> Estimator::first() {
  const scene::FrameSetup& setup = problem_.setup;
  const PreviewWindow& window = problem_.window;
  auto t0 = Clock::now();
  e_ = Estimate{};
  if (window.empty()) {  // the volume is outside the frame: nothing to be wrong about
    done_ = true;
    return e_;
  }
  const double pixels = double(setup.image.width) * setup.image.height;
  const double preview_pixels = double(window.width) * window.height;
  if (setup.quality.slices) {
    // An explicit plan: the previews (1, 1/2 and 1/4 of its slices, and two coarser light
    // buffers at its slices) must cost a bounded share of the frame.
    const SlicingPlan plan = problem_.plan_for(1.0, 1.0);
    double previews = 0.0;
    for (double s : {1.0, 2.0, 4.0})
      previews += frame_cost(problem_.plan_for(s, 1.0), preview_pixels, problem_.light_on,
                             problem_.eye_cost);
    if (problem_.light_free)
      for (double l : {std::sqrt(2.0), 2.0})
        previews += frame_cost(problem_.plan_for(1.0, l), preview_pixels, problem_.light_on,
                               problem_.eye_cost);
    if (previews > kExplicitEstimateShare * cost(plan)) {
      e_.estimated = false;
      e_.error = std::numeric_limits<double>::quiet_NaN();
      e_.light_error = std::numeric_limits<double>::quiet_NaN();
      e_.alpha_error = std::numeric_limits<double>::quiet_NaN();
      done_ = true;
      return e_;
    }
  }
  // Round 0, at the model's plan: Richardson in each knob (see extrapolate), the slice
  // spacing varied at a fixed light texel, the texel at a fixed spacing. It gives each
  // knob's order and the correlation of its errors across spacings, and a first choice.
  auto fine = render_at(1.0, 1.0);
  if (!fine) return fine.error();
  {
    double sum = 0.0;
    for (std::size_t i = 0; i + 3 < fine->rgba.size(); i += 4) {
      const double m = std::max({fine->rgba[i], fine->rgba[i + 1], fine->rgba[i + 2]});
      sum += m * m;
    }
    // Mean over the window's preview pixels, scaled to the frame (outside the window: 0).
    const double covered = double(window.x1 - window.x0) * (window.y1 - window.y0) / pixels;
    e_.radiance_rms = std::sqrt(sum / std::max(preview_pixels, 1.0) * covered);
  }
  if (Status st = measure(1.0, false); !st) return st.error();
  // The two errors have different patterns (slab seams, shadow blur): they add as RMS.
  e_.error = std::max(std::hypot(slice_error_, light_error_), kErrorFloor);
  e_.light_error = light_error_;
  if (setup.quality.slices) {
    done_ = true;  // explicit: the error of the given plan
  } else {
    apply(choose(1.0, 1.0, false));
    // A problem with a cap of its own (a label map's steps, first order at any spacing) that
    // the first round finds short of the target is not verified: each verification's previews
    // have twice the slices of its plan and cost more than the frame (a 64^3 map of opaque
    // balls: 8.6 s of estimate for a 1 s frame, a 512^2 frame of the SEG fixture past the
    // daemon's 30 s deadline). The frame is rendered at that round's plan, within the cap.
    const double target = kTargetShare * setup.quality.max_error;
    if ((problem_.max_slices > 0 || problem_.max_light_resolution > 0) &&
        std::max(e_.error, e_.alpha_error) > target * 1.0001) {
      e_.beyond_cap = true;
      done_ = true;
    }
  }
  e_.ms += ms_since(t0);
  return e_;
}

// Round 0's previews are at the model's plan and coarser: where they lie outside the
// asymptotic range (a thin dense shell, whose slab seams move with the spacing) the error
// there grows faster than it falls towards a finer chosen plan, and the extrapolation missed
// the frame's error 1.6-2.3x (bench report of e0d01d5: the shell at 0.04 and 0.02). So each
// knob is measured again where the frame will be, by Richardson over spacings 1/2, 1 and 2
// times the chosen one (texels 1/sqrt(2), 1 and sqrt(2) times): the difference to the finer
// preview, with the order and correlation these three show, is the chosen plan's error. The
// choice is then made again from the measured errors, with a second verification where it
// moved by more than kRemeasureBelow; after the last, the spacing and texel may grow by at
// most 1/kRemeasureBelow beyond the verified ones (finer is safe: the errors fall).
Result<Estimate> Estimator::verify() {
  if (done_) return e_;
  done_ = true;
  auto t0 = Clock::now();
  const int rounds = verifications_ > 0 ? verifications_ : kVerifications;
  for (int verification = 0; verification < rounds; ++verification) {
    const double scale = e_.spacing_scale, light_scale = e_.light_scale;
    if (Status st = measure(scale, true); !st) return st.error();
    const bool last = verification + 1 == rounds;
    const Choice c = choose(scale, light_scale, last);
    apply(c);
    e_.verifications = verification + 1;
    if (c.a >= kRemeasureBelow && c.a <= 1.0 / kRemeasureBelow && c.b >= kRemeasureBelow &&
        c.b <= 1.0 / kRemeasureBelow)
      break;
  }
  if ((problem_.max_slices > 0 || problem_.max_light_resolution > 0) &&
      std::max(e_.error, e_.alpha_error) > kTargetShare * problem_.setup.quality.max_error * 1.0001)
    e_.beyond_cap = true;  // verified beyond what the cap allows
  if (Status st = choose_termination(); !st) return st.error();
  e_.ms += ms_since(t0);
  return e_;
}

// Early termination (eye_pass.comp) stops a ray once its transmittance is at most a tenth of
// max_error (alpha's share, fixed) and what lies behind it could add at most the plan's budget
// of the larger of its own radiance and the frame's RMS, the rest bounded as if it were opaque
// and lit by the full light at the phase function's peak. That bound is loose by orders of
// magnitude where what lies behind is mostly shadowed or empty (a bright light behind a thick
// cloud), so the budget is loosened where the error it then makes is measured: the chosen
// plan's preview with the frame's floor at a larger budget against the same preview with
// every ray marched to its end, the loosest within kTerminationShare of max_error (radiance
// over the frame's background, and alpha) taken and its measured difference added to the
// predicted error. Explicit plans keep the plan's budget.
Status Estimator::choose_termination() {
  const scene::FrameSetup& setup = problem_.setup;
  if (setup.quality.slices || problem_.window.empty()) return Ok{};
  // At the chosen spacing with a light buffer kTerminationLightScale times coarser: the
  // cut-off's effect hardly depends on the shadows' sharpness, and a light buffer of a frame's
  // size would make each preview cost most of a frame (a thin sheet at 400 slices and 663^2
  // texels: the test took 4.4 s, two of its frames, with up to six such previews; 0.3 s so).
  SlicingPlan plan = problem_.plan_for(e_.spacing_scale, e_.light_scale * kTerminationLightScale);
  const double budget = plan.early_termination;
  if (budget <= 0.0) return Ok{};  // no cut-off to loosen
  const double preview_pixels = double(problem_.window.width) * problem_.window.height;
  const double previews =
      3.0 * frame_cost(plan, preview_pixels, problem_.light_on, problem_.eye_cost);
  if (previews > kTerminationCostShare * cost(problem_.plan_for(e_.spacing_scale, e_.light_scale)))
    return Ok{};
  plan.radiance_floor = e_.radiance_rms;
  plan.early_termination = 0.0;  // every ray to its end (or a transmittance of 0)
  auto full = problem_.preview(plan);
  if (!full) return full.error();
  const double share = kTerminationShare * setup.quality.max_error;
  // The loosest budget first; where its error is over the share, the one its error predicts
  // if the error grows at least linearly with the budget (the demo cloud: 2.3x per doubling),
  // rounded down to a power of 2; where that fails too, the plan's budget.
  double scale = kTerminationMaxScale;
  for (int round = 0; round < 2 && scale >= 2.0; ++round) {
    plan.early_termination = scale * budget;
    auto cut = problem_.preview(plan);
    if (!cut) return cut.error();
    const PreviewDifference d = preview_difference(*full, *cut, setup.image.background);
    if (d.radiance <= share && d.alpha <= share) {
      e_.termination_scale = scale;
      e_.termination_error = d.radiance;
      e_.error = std::hypot(e_.error, d.radiance);
      e_.alpha_error = std::hypot(e_.alpha_error, d.alpha);
      break;
    }
    const double over = std::max(d.radiance, d.alpha) / share;
    scale = std::exp2(std::floor(std::log2(scale / over)));
  }
  return Ok{};
}

Result<Estimate> estimate_error(const EstimateProblem& problem) {
  Estimator estimator(problem);
  auto e = estimator.first();
  if (!e) return e;
  return estimator.verify();
}

}  // namespace penumbra::render
