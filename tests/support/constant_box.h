// The scenes of the closed-form GPU tests (test_closed_forms, test_clipping, test_chromatic): a
// constant volume under a constant transfer function, and its frame by the closed form
// (closed_form_box.h).
#pragma once

#include <string>

#include "closed_form_box.h"
#include "penumbra/formats/volume.h"
#include "penumbra/image/frame.h"
#include "penumbra/protocol/scene.h"
#include "penumbra/scene/frame_setup.h"
#include "shared_math.h"

namespace penumbra::testing {

// n^3 voxels of value 1, unit spacing.
inline formats::Volume constant_box(int n, const std::string& id) {
  formats::Volume v;
  v.dims = {n, n, n};
  v.spacing = {1.0, 1.0, 1.0};
  v.values.assign(v.voxel_count(), 1.0f);
  v.id = id;
  formats::update_range(v);
  return v;
}

// The colour of constant_scene's medium.
inline constexpr double kBoxColour[3] = {0.8, 0.6, 0.4};

// A constant medium of transfer-function opacity a (colour kBoxColour), isotropic
// renormalized phase (p = 1), light of unit colour, no ambient, black transparent background,
// 48x48 pixels.
inline protocol::Scene constant_scene(double opacity) {
  protocol::Scene s;
  const protocol::Vec3 c{kBoxColour[0], kBoxColour[1], kBoxColour[2]};
  s.transfer_function.points = {{0.0, c, opacity, 0.0}, {1.0, c, opacity, 0.0}};
  s.phase.model = protocol::PhaseModel::isotropic;
  s.light.ambient = 0.0;
  s.light.intensity = 1.0;
  s.image.width = s.image.height = 48;
  s.image.background = {0.0, 0.0, 0.0, 0.0};
  return s;
}

// The closed-form frame of a constant_scene filling the eye's region, lit through the light's,
// over the setup's (premultiplied) background, channel c of extinction sigma[c] (nepers per
// world unit; a chromatic medium, transfer_function.extinction_color, where they differ):
// alpha is 1 - T_eye(end) of the channels' mean, as DESIGN.md's model extended per channel.
inline image::Frame closed_form_chromatic_frame(const scene::FrameSetup& f, glm::dvec3 sigma,
                                                const ClipRegion& eye, const ClipRegion& light) {
  namespace sm = shared::f64;
  image::Frame out;
  out.width = f.image.width;
  out.height = f.image.height;
  out.rgba.assign(std::size_t(out.width) * out.height * 4, 0.0f);
  const auto& cam = f.camera;
  const auto& bg = f.image.background;
  const int projection = cam.projection == protocol::Projection::orthographic ? sm::PEN_ORTHOGRAPHIC
                                                                              : sm::PEN_PERSPECTIVE;
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x) {
      glm::dvec3 origin, d;
      sm::pen_camera_ray(projection, cam.position, cam.forward, cam.right, cam.up, cam.scale,
                         cam.aspect, sm::pen_pixel_ndc(x, y, out.width, out.height), origin, d);
      float* p = out.pixel(x, y);
      double t_mean = 0.0;
      for (int c = 0; c < 3; ++c) {
        const BoxRay r = box_ray(origin, d, f.light.direction, eye, light, sigma[c]);
        const double t = 1.0 - r.alpha;
        p[c] = float(kBoxColour[c] * f.light.radiance[c] * r.scatter + t * bg[c]);
        t_mean += t / 3.0;
      }
      p[3] = float(1.0 - t_mean + t_mean * bg[3]);
    }
  return out;
}

// The same for a grey medium of extinction sigma.
inline image::Frame closed_form_frame(const scene::FrameSetup& f, double sigma,
                                      const ClipRegion& eye, const ClipRegion& light) {
  return closed_form_chromatic_frame(f, glm::dvec3(sigma), eye, light);
}

}  // namespace penumbra::testing
