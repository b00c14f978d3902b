// The CPU reference integrator (DESIGN.md section 1, "Radiance"), by direct ray marching in
// double precision, with steps adaptive in optical depth. Every optical formula (camera rays, box
// clipping, opacity correction, phase functions, g source) comes from the GLSL/C++ shared headers,
// so this file and the shaders cannot disagree on the model, only on the discretisation.
#include "penumbra/reference/reference.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "medium.h"
#include "penumbra/diffusion/diffusion.h"

namespace penumbra::reference {
namespace {

using detail::Medium;
namespace sm = detail::sm;

// Marching stops once the remaining transmittance cannot change a float32 result.
constexpr double kTransmittanceCutoff = 1e-12;
// Shadow rays stop once their optical depth (nepers) leaves no light a float32 frame could hold
// next to anything the eye sees: e^-60 = 9e-27.
constexpr double kShadowDepthCutoff = 60.0;
// The largest optical depth of one step (nepers) at the default step_voxels, in proportion to
// it otherwise. Each step is integrated in closed form for its extinction (slab.glsl), so
// constant media are exact at any step; this bounds the error of Simpson's rule for a varying
// extinction where the medium is dense.
constexpr double kMaxStepDepth = 0.25;
// Clamp-to-edge voxel index.
int clamp_index(int i, int n) { return std::clamp(i, 0, n - 1); }

// Precomputed per frame: what every ray needs.
struct Marcher {
  const scene::FrameSetup& setup;
  const formats::Volume& volume;
  Medium medium;
  double target_step;  // world units: the longest step, in thin media
  // The largest optical depth of one step: kMaxStepDepth at the default step, in proportion
  // to step_voxels otherwise, so that a finer reference is finer in dense media too.
  double max_step_depth;
  // The light's diffuse field where the frame models multiple scattering (Options), else null.
  const diffusion::Field* multiple;

  Marcher(const scene::FrameSetup& s, const formats::Volume& v, const Options& options,
          const diffusion::Field* field)
      : setup(s), volume(v), medium(s, v), multiple(field) {
    // step_voxels of the smallest voxel side in world units (box side / voxel count).
    double voxel = 2.0 * s.box_half.x / v.dims[0];
    voxel = std::min(voxel, 2.0 * s.box_half.y / v.dims[1]);
    voxel = std::min(voxel, 2.0 * s.box_half.z / v.dims[2]);
    target_step = options.step_voxels * voxel;
    max_step_depth = kMaxStepDepth * options.step_voxels / Options{}.step_voxels;
    const glm::dvec3& extinction = medium.extinction;
    const double least = std::min({extinction.x, extinction.y, extinction.z});
    shadow_depth_cutoff = kShadowDepthCutoff / least;
  }

  // Chromatic attenuation (Medium::extinction): a shadow ray goes on until the least dense
  // channel has no light left either.
  double shadow_depth_cutoff = kShadowDepthCutoff;

  scene::TfSample classify(glm::dvec3 x) const { return medium.classify(x); }
  double sigma(double opacity) const { return medium.sigma(opacity); }

  // One step of at most `longest` from x along dir, short enough that its optical depth is
  // at most max_step_depth by the extinction at its start, middle and end (steps shrink where
  // the medium is dense, so hard surfaces are resolved in optical depth, not in voxels, whether
  // the step enters the medium or leaves it). `hint`: twice the last step (steps grow back
  // gradually). `start` is the sample at x, the previous step's `end`. Returns the length;
  // `middle` is the middle's sample (the step's colour), `end` the sample at its end, and
  // `depth` the step's optical depth by Simpson's rule over the three extinctions: in a skin,
  // where the extinction grows by orders of magnitude within one step, the midpoint rule's
  // error is a fixed fraction of each step's depth, and a shadow ray and an eye ray that cross
  // the same skin in differently placed steps would disagree by several percent.
  double step_from(glm::dvec3 x, glm::dvec3 dir, double longest, double hint,
                   const scene::TfSample& start, scene::TfSample& middle, scene::TfSample& end,
                   double& depth) const {
    double h = std::min(longest, hint);
    const double at_start = sigma(start.opacity);
    for (int tries = 0;; ++tries) {
      middle = classify(x + 0.5 * h * dir);
      end = classify(x + h * dir);
      const double at_middle = sigma(middle.opacity), at_end = sigma(end.opacity);
      const double most = std::max({at_start, at_middle, at_end}) * h;
      if (most <= max_step_depth || tries == 60 || h < 1e-15) {
        const double weight = at_start + 4.0 * at_middle + at_end;
        depth = h * weight / 6.0;
        // The colour that the step's scattering sees, by the same rule: weighted by extinction.
        if (weight > 0.0)
          middle.color =
              (at_start * start.color + 4.0 * at_middle * middle.color + at_end * end.color) /
              weight;
        return h;
      }
      h = std::max(0.5 * h * max_step_depth / most, 1e-3 * h);
    }
  }

  // Optical depth (nepers) from x toward the light to the exit of the light's region (the box
  // the light is attenuated in, and its clip planes): T_light(x) = e^-depth.
  // A point or spot light's path ends at the light where it lies inside that region.
  double light_depth(glm::dvec3 x) const {
    const scene::LightSetup& light = setup.light;
    glm::dvec3 l = light.direction;
    double reach = std::numeric_limits<double>::infinity();
    if (light.positional) {
      const glm::dvec3 to = light.position - x;
      reach = glm::length(to);
      if (!(reach > 0.0)) return 0.0;
      l = to / reach;
    }
    const double exit = medium.light_exit(x, l, reach);
    double depth = 0.0, hint = target_step;
    scene::TfSample at = classify(x), mid, end;
    for (double w = 0.0; w < exit && depth < shadow_depth_cutoff;) {
      double step_depth = 0.0;
      const double h =
          step_from(x + w * l, l, std::min(target_step, exit - w), hint, at, mid, end, step_depth);
      at = end;
      depth += step_depth;
      w += h;
      hint = 2.0 * h;
    }
    return depth;
  }

  // The gradient surface term (surface.glsl): the phase function blended with the surface's
  // by the share its gradient gives, at the step's middle x (the eye's direction d).
  glm::dvec3 surface_blend(const glm::dvec3& p, const glm::dvec3& x, const glm::dvec3& d,
                           const glm::dvec3& l) const {
    const scene::SurfaceSetup& sf = setup.surface;
    const glm::dvec3 h = sf.step;
    auto value = [&](glm::dvec3 q) {
      return sample_trilinear(volume, scene::world_to_texture(setup, q));
    };
    const glm::dvec3 gradient = sm::pen_tetra_gradient(
        value(x + h), value(x + h * glm::dvec3(1, -1, -1)), value(x + h * glm::dvec3(-1, 1, -1)),
        value(x + h * glm::dvec3(-1, -1, 1)), h);
    const double share = sm::pen_surface_share(sf.weight, glm::length(gradient) * sf.inv_gradient);
    const glm::dvec3 n = sm::pen_facing_normal(gradient, d);
    const double surface =
        sm::pen_surface_phase(n, l, -d, sf.specular, sf.shininess, int(setup.phase.normalization));
    return (1.0 - share) * p + share * glm::dvec3(surface);
  }

  glm::dvec4 trace(int px, int py) const {
    glm::dvec3 origin, d;
    medium.camera_ray(px, py, origin, d);

    const scene::LightSetup& light = setup.light;
    const bool lit = light.enabled();
    // cos theta = dot(d, l) in the cancellation-free form phase.glsl expects; per step for a
    // point or spot light (l and its radiance are those at the step's middle).
    double omc = 0.0, opc = 0.0;
    glm::dvec3 table(0.0);
    const auto toward = [&](const glm::dvec3& l) {
      detail::cosines(d, l, omc, opc);
      if (setup.phase_table) table = medium.table_phase(omc, opc);
    };
    if (!light.positional) toward(light.direction);

    // Steps of at most target_step and max_step_depth, each integrated in closed form for its
    // extinction with the light's optical depth at its two ends (slab.glsl: exact where the
    // medium is constant, the opaque limit included).
    glm::dvec3 radiance(0.0);
    glm::dvec3 t_eye(1.0);  // per channel (chromatic attenuation)
    const glm::dvec3 k = medium.extinction;
    const glm::dvec2 span = medium.eye_span(origin, d);
    // Positions from the entry point, so that steps far smaller than ulp(t) still advance.
    const glm::dvec3 entry = origin + span.x * d;
    const double chord = span.y - span.x;
    // An unshadowed light (light.shadows false) reaches every point: its optical depth is 0.
    const bool shadowed = lit && light.shadows;
    double depth_a = shadowed && chord > 0.0 ? light_depth(entry) : 0.0;
    scene::TfSample at = classify(entry), s, end;
    const auto most = [](const glm::dvec3& v) { return std::max({v.x, v.y, v.z}); };
    for (double t = 0.0, hint = target_step; t < chord && most(t_eye) >= kTransmittanceCutoff;) {
      double step_depth = 0.0;
      // A point light's direction turns along a ray that passes it: steps at most an eighth of
      // their distance from it (eye_pass.comp's pieces, which take the phase function once each).
      double longest = std::min(target_step, chord - t);
      if (lit && light.positional)
        longest = std::min(longest, 0.125 * std::max(glm::distance(light.position, entry + t * d),
                                                     light.min_distance));
      const double h = step_from(entry + t * d, d, longest, hint, at, s, end, step_depth);
      at = end;
      hint = 2.0 * h;
      const double depth_b = shadowed ? light_depth(entry + (t + h) * d) : 0.0;
      const glm::dvec3 middle = entry + (t + 0.5 * h) * d;
      t += h;
      if (!(step_depth > 0.0)) {
        depth_a = depth_b;
        continue;
      }
      glm::dvec3 alpha, scatter;
      for (int c = 0; c < 3; ++c) {
        alpha[c] = -std::expm1(-k[c] * step_depth);
        scatter[c] = sm::pen_affine_scatter(k[c] * step_depth, k[c] * depth_a,
                                            k[c] * (step_depth + depth_b));
      }
      glm::dvec3 l = light.direction, radiance_here = light.radiance;
      if (lit && light.positional) {
        // The falloff's mean over the step, and the direction at its centroid (point_light.glsl).
        const glm::dvec2 piece =
            sm::pen_point_falloff_piece(light.position - entry, d, t - h, t,
                                        light.min_distance * light.min_distance, light.falloff);
        const glm::dvec3 to = light.position - (entry + piece.y * d);
        const double r2 = glm::dot(to, to);
        l = r2 > 0.0 ? to / std::sqrt(r2) : light.direction;
        radiance_here *= piece.x * sm::pen_spot_factor(-glm::dot(l, light.spot_axis),
                                                       light.cos_outer, light.cos_inner);
        toward(l);
      }
      glm::dvec3 p = lit ? medium.phase(omc, opc, s, table) : glm::dvec3(0.0);
      if (lit && setup.surface.on) p = surface_blend(p, middle, d, l);
      const glm::dvec3 direct = lit ? radiance_here * (scatter * p) : glm::dvec3(0.0);
      // Multiple scattering's diffuse light stands in for the ambient term (diffusion.h).
      const glm::dvec3 around =
          multiple ? diffusion::source(*multiple, middle, d, l) : glm::dvec3(light.ambient);
      radiance += t_eye * s.color * (direct + alpha * around);
      t_eye *= 1.0 - alpha;
      depth_a = depth_b;
    }
    // Below the cut-off the rest of the ray cannot change a float32 result: it is opaque.
    for (int c = 0; c < 3; ++c)
      if (t_eye[c] < kTransmittanceCutoff) t_eye[c] = 0.0;

    // Alpha is 1 - T_eye(end), of the channels' mean where they differ (chromatic media).
    const double t_mean = (t_eye.x + t_eye.y + t_eye.z) / 3.0;
    const protocol::Vec4& bg = setup.image.background;  // premultiplied
    return {radiance + t_eye * glm::dvec3(bg[0], bg[1], bg[2]), (1.0 - t_mean) + t_mean * bg[3]};
  }
};

}  // namespace

double sample_trilinear(const formats::Volume& volume, glm::dvec3 texture_coordinate) {
  // Voxel i has its centre at texture coordinate (i + 0.5) / n.
  int lo[3], hi[3];
  double w[3];
  for (int a = 0; a < 3; ++a) {
    const int n = volume.dims[a];
    const double p = texture_coordinate[a] * n - 0.5;
    const double base = std::floor(p);
    w[a] = p - base;
    // Clamp in double first: far-away coordinates must not overflow the int conversion.
    const int i = int(std::clamp(base, -1.0, double(n)));
    lo[a] = clamp_index(i, n);
    hi[a] = clamp_index(i + 1, n);
  }
  auto v = [&](int x, int y, int z) { return double(volume.at(x, y, z)); };
  auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
  const double c00 = lerp(v(lo[0], lo[1], lo[2]), v(hi[0], lo[1], lo[2]), w[0]);
  const double c10 = lerp(v(lo[0], hi[1], lo[2]), v(hi[0], hi[1], lo[2]), w[0]);
  const double c01 = lerp(v(lo[0], lo[1], hi[2]), v(hi[0], lo[1], hi[2]), w[0]);
  const double c11 = lerp(v(lo[0], hi[1], hi[2]), v(hi[0], hi[1], hi[2]), w[0]);
  return lerp(lerp(c00, c10, w[1]), lerp(c01, c11, w[1]), w[2]);
}

namespace {

// One marcher per light (scene::single_light_setup: the first over the background, the others
// over transparent black): the integral is linear in the lights, each with its own shadows.
struct Lights {
  std::vector<scene::FrameSetup> setups;
  std::vector<diffusion::Field> fields;  // per light, with Options::multiple_scattering
  std::vector<Marcher> marchers;
  Lights(const scene::FrameSetup& setup, const formats::Volume& volume, const Options& options) {
    const std::size_t n = 1 + setup.more_lights.size();
    setups.reserve(n);
    for (std::size_t i = 0; i < n; ++i)
      setups.push_back(scene::single_light_setup(setup, i, setup.quality.max_error));
    if (options.multiple_scattering)
      for (const scene::FrameSetup& one : setups)
        fields.push_back(diffusion::solve(one, volume, options.diffusion));
    marchers.reserve(n);
    for (std::size_t i = 0; i < n; ++i)
      marchers.emplace_back(setups[i], volume, options, fields.empty() ? nullptr : &fields[i]);
  }
  glm::dvec4 trace(int px, int py) const {
    glm::dvec4 c = marchers[0].trace(px, py);
    for (std::size_t i = 1; i < marchers.size(); ++i)
      c += glm::dvec4(glm::dvec3(marchers[i].trace(px, py)), 0.0);
    return c;
  }
};

}  // namespace

glm::dvec4 trace_pixel(const scene::FrameSetup& setup, const formats::Volume& volume, int px,
                       int py, const Options& options) {
  detail::check_supported(setup, volume);
  return Lights(setup, volume, options).trace(px, py);
}

image::Frame render(const scene::FrameSetup& setup, const formats::Volume& volume,
                    const Options& options) {
  detail::check_supported(setup, volume);  // before any thread starts: workers must not throw
  if (options.multiple_scattering)
    if (auto why = diffusion::unsupported(setup))
      throw std::invalid_argument("multiple scattering: " + *why);
  image::Frame frame;
  frame.width = setup.image.width;
  frame.height = setup.image.height;
  frame.rgba.assign(std::size_t(frame.width) * frame.height * 4, 0.0f);

  const Lights marcher(setup, volume, options);
  const int stride = std::max(1, options.pixel_stride);
  const int rows = (frame.height + stride - 1) / stride;  // rows on the stride grid
  detail::parallel_rows(rows, options.threads, [&](int, int r) {
    const int y = r * stride;
    for (int x = 0; x < frame.width; x += stride) {
      const glm::dvec4 c = marcher.trace(x, y);
      float* out = frame.pixel(x, y);
      for (int k = 0; k < 4; ++k) out[k] = float(c[k]);
    }
  });
  return frame;
}

}  // namespace penumbra::reference
