#include "medium.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>
#include <vector>

#include "penumbra/reference/reference.h"

namespace penumbra::reference::detail {

Medium::Medium(const scene::FrameSetup& s, const formats::Volume& v)
    : setup(s),
      volume(v),
      inv_unit(1.0 / s.tf.opacity_unit_distance),
      extinction(s.tf.extinction) {}

scene::TfSample Medium::classify(glm::dvec3 x) const {
  const glm::dvec3 uvw = scene::world_to_texture(setup, x);
  const double value = sample_trilinear(volume, uvw);
  if (!setup.labels.on()) return setup.tf.evaluate(value);
  // A label map: the slot of the label there classifies the value (scene::LabelSetup).
  return setup.labels.slots[std::size_t(scene::label_slot(setup.labels, uvw))].evaluate(value);
}

double Medium::max_opacity(double lo, double hi) const {
  if (!setup.labels.on()) return setup.tf.max_opacity(lo, hi);
  double most = 0.0;
  for (const scene::TransferFunctionSetup& slot : setup.labels.slots)
    most = std::max(most, slot.max_opacity(lo, hi));
  return most;
}

double Medium::sigma(double opacity) const {
  if (!(opacity > 0.0)) return 0.0;
  if (opacity >= 1.0) return kOpaqueDepthPerUnit * inv_unit;
  return std::min(-std::log1p(-opacity), kOpaqueDepthPerUnit) * inv_unit;
}

glm::dvec2 Medium::eye_span(glm::dvec3 origin, glm::dvec3 d) const {
  const glm::dvec3 centre = 0.5 * (setup.clip.lo + setup.clip.hi);
  glm::dvec2 span = sm::pen_ray_box(origin - centre, d, 0.5 * (setup.clip.hi - setup.clip.lo));
  for (const glm::dvec4& p : setup.clip.planes) {
    const double rate = glm::dot(glm::dvec3(p), d), height = glm::dot(glm::dvec3(p), origin) + p.w;
    if (rate > 0.0) span.x = std::max(span.x, -height / rate);
    if (rate < 0.0) span.y = std::min(span.y, -height / rate);
    if (rate == 0.0 && height < 0.0) span = glm::dvec2(1.0, 0.0);
  }
  return span;
}

double Medium::light_exit(glm::dvec3 x, glm::dvec3 l, double reach) const {
  // x is inside the region or on it (on a face parallel to l it is inside: l runs along it).
  const glm::dvec3 lo = light_lo(), hi = light_hi();
  double exit = std::min(sm::pen_light_exit(x - 0.5 * (lo + hi), l, 0.5 * (hi - lo)), reach);
  if (setup.clip.light_clipped) {
    for (const glm::dvec4& p : setup.clip.planes) {
      const double rate = glm::dot(glm::dvec3(p), l);
      if (rate < 0.0)
        exit = std::min(exit, std::max((glm::dot(glm::dvec3(p), x) + p.w) / -rate, 0.0));
    }
  }
  return exit;
}

void Medium::camera_ray(int px, int py, glm::dvec3& origin, glm::dvec3& d) const {
  const scene::CameraSetup& cam = setup.camera;
  const int projection = cam.projection == protocol::Projection::orthographic ? sm::PEN_ORTHOGRAPHIC
                                                                              : sm::PEN_PERSPECTIVE;
  const glm::dvec2 ndc = sm::pen_pixel_ndc(px, py, setup.image.width, setup.image.height);
  sm::pen_camera_ray(projection, cam.position, cam.forward, cam.right, cam.up, cam.scale,
                     cam.aspect, ndc, origin, d);
}

glm::dvec3 Medium::table_phase(double omc, double opc) const {
  const mie::GpuPhaseTable& table = *setup.phase_table;
  const double u = sm::pen_phase1d_u(omc, opc);
  const double x = sm::pen_phase1d_texcoord(u, table.size) * table.size - 0.5;  // texel space
  const int i = std::clamp(int(std::floor(x)), 0, table.size - 2);
  const double f = std::clamp(x - i, 0.0, 1.0);
  const bool normalized = setup.phase.normalization == protocol::Normalization::normalized;
  glm::dvec3 value;
  for (int c = 0; c < 3; ++c) {
    value[c] = (1.0 - f) * double(table.rgb[3 * i + c]) + f * double(table.rgb[3 * (i + 1) + c]);
    if (normalized) value[c] *= table.to_normalized[c];
  }
  return value;
}

glm::dvec3 Medium::phase(double omc, double opc, const scene::TfSample& s,
                         const glm::dvec3& table) const {
  const protocol::Phase& ph = setup.phase;
  const int norm = int(ph.normalization);
  if (ph.model == protocol::PhaseModel::isotropic) return glm::dvec3(sm::pen_isotropic(norm));
  const double weight = setup.phase_table_weight;
  if (ph.model == protocol::PhaseModel::mie && weight >= 1.0) return table;
  const double g = sm::pen_sample_g(int(ph.g_source), ph.g, s.g, s.opacity);
  const double hg = sm::pen_hg(omc, opc, g, norm);
  if (ph.model != protocol::PhaseModel::mie) return glm::dvec3(hg);
  return {sm::pen_phase_blend(table.x, hg, weight), sm::pen_phase_blend(table.y, hg, weight),
          sm::pen_phase_blend(table.z, hg, weight)};
}

glm::dvec3 Medium::phase_between(const glm::dvec3& d, const glm::dvec3& l,
                                 const scene::TfSample& s) const {
  double omc = 0.0, opc = 0.0;
  cosines(d, l, omc, opc);
  return phase(omc, opc, s, setup.phase_table ? table_phase(omc, opc) : glm::dvec3(0.0));
}

LightAt Medium::light_at(const scene::LightSetup& light, glm::dvec3 x) const {
  LightAt at;
  if (!light.positional) {
    at.l = light.direction;
    at.reach = std::numeric_limits<double>::infinity();
    at.radiance = light.radiance;
    return at;
  }
  const glm::dvec3 to = light.position - x;
  const double r2 = glm::dot(to, to);
  at.reach = std::sqrt(r2);
  at.l = at.reach > 0.0 ? to / at.reach : light.direction;
  at.radiance =
      light.radiance *
      sm::pen_point_falloff(r2, light.min_distance * light.min_distance, light.falloff) *
      sm::pen_spot_factor(-glm::dot(at.l, light.spot_axis), light.cos_outer, light.cos_inner);
  return at;
}

int worker_count(int threads, int rows) {
  const int n = threads > 0 ? threads : int(std::thread::hardware_concurrency());
  return std::clamp(n, 1, std::max(1, rows));
}

void parallel_rows(int rows, int threads, const std::function<void(int, int)>& work) {
  const int n = worker_count(threads, rows);
  auto run = [&](int worker) {
    for (int r = worker; r < rows; r += n) work(worker, r);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < n; ++t) pool.emplace_back(run, t);
  run(0);
  for (std::thread& t : pool) t.join();
}

void check_supported(const scene::FrameSetup& setup, const formats::Volume& volume) {
  // make_frame_setup resolves phase.mie into the table; a hand-built setup may lack it.
  if (setup.phase.model == protocol::PhaseModel::mie) {
    const mie::GpuPhaseTable* table = setup.phase_table.get();
    if (!table || table->size < 2 || table->rgb.size() != 3 * std::size_t(table->size))
      throw std::invalid_argument(
          "reference: phase model mie needs FrameSetup::phase_table (size >= 2, 3 floats each)");
  }
  if (volume.dims[0] < 1 || volume.dims[1] < 1 || volume.dims[2] < 1 ||
      volume.values.size() != volume.voxel_count())
    throw std::invalid_argument("reference: volume dims and values disagree");
}

}  // namespace penumbra::reference::detail
