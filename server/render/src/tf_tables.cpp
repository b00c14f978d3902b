#include "tf_tables.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

#include "shared_math.h"

namespace penumbra::render {
namespace {

glm::vec2 split(double x) {
  const float hi = float(x);
  return {hi, float(x - double(hi))};
}

}  // namespace

TfTables build_tf_tables(const scene::TransferFunctionSetup& tf) {
  double v0 = tf.points.front().value, v1 = tf.points.back().value;
  if (v1 <= v0) {  // one point (or all at one value): a constant table around it
    v0 -= 0.5;
    v1 += 0.5;
  }
  return build_tf_tables(tf, v0, v1);
}

TfTables build_label_tables(const scene::LabelSetup& labels) {
  // Slot 0's whole tables (its integrals stay: unused, as frames with labels are not
  // pre-integrated), then each entry the most opaque slot's.
  TfTables t = build_tf_tables(labels.slots.front(), labels.lo, labels.hi);
  const std::size_t rows = labels.slots.size();
  t.label_rows = int(rows);
  t.label_color_opacity.resize(rows * kTfEntries);
  t.label_anisotropy.resize(rows * kTfEntries);
  for (std::size_t r = 0; r < rows; ++r) {
    const scene::TransferFunctionSetup& slot = labels.slots[r];
    TfTables row;
    if (slot.points.size() == 1) {  // constant (a label's colour and opacity): one entry
      const scene::TfSample s = slot.evaluate(labels.lo);
      row.color_opacity.assign(
          kTfEntries,
          glm::vec4(glm::vec3(s.color), float(shared::f64::pen_optical_depth_bits(s.opacity))));
      row.anisotropy.assign(kTfEntries, float(s.g));
    } else {
      row = build_tf_tables(slot, labels.lo, labels.hi);
    }
    const auto at = std::ptrdiff_t(r * kTfEntries);
    std::copy(row.color_opacity.begin(), row.color_opacity.end(),
              t.label_color_opacity.begin() + at);
    std::copy(row.anisotropy.begin(), row.anisotropy.end(), t.label_anisotropy.begin() + at);
    for (std::size_t i = 0; i < std::size_t(kTfEntries); ++i) {
      if (row.color_opacity[i].a > t.color_opacity[i].a) {
        t.color_opacity[i] = row.color_opacity[i];
        t.anisotropy[i] = row.anisotropy[i];
      }
    }
  }
  return t;
}

TfTables build_tf_tables(const scene::TransferFunctionSetup& tf, double v0, double v1) {
  TfTables t;
  t.first_value = v0;
  t.last_value = v1;
  t.color_opacity.resize(kTfEntries);
  t.anisotropy.resize(kTfEntries);
  t.integral_a.resize(kTfEntries);
  t.integral_b.resize(kTfEntries);
  std::vector<double> od(kTfEntries);
  std::vector<glm::dvec3> color(kTfEntries);
  for (int i = 0; i < kTfEntries; ++i) {
    scene::TfSample s = tf.evaluate(v0 + (v1 - v0) * i / (kTfEntries - 1));
    const double bits = shared::f64::pen_optical_depth_bits(s.opacity);
    t.color_opacity[i] = glm::vec4(glm::vec3(s.color), float(bits));
    t.anisotropy[i] = float(s.g);
    od[i] = std::min(bits, kPreintegrationOdCap);
    // The colour the GPU filters is float32; integrate that one so both paths see one table.
    color[i] = glm::dvec3(glm::vec3(s.color));
  }
  // Trapezoids of the piecewise-linear od and od * c, summed in double.
  double f = 0.0;
  glm::dvec3 g(0.0);
  for (int i = 0; i < kTfEntries; ++i) {
    if (i > 0) {
      f += 0.5 * (od[i - 1] + od[i]);
      g += 0.5 * (od[i - 1] * color[i - 1] + od[i] * color[i]);
    }
    const glm::vec2 fs = split(f), gr = split(g.r), gg = split(g.g), gb = split(g.b);
    t.integral_a[i] = glm::vec4(fs.x, fs.y, gr.x, gr.y);
    t.integral_b[i] = glm::vec4(gg.x, gg.y, gb.x, gb.y);
  }
  return t;
}

std::vector<std::uint8_t> brick_occupancy(const BrickGrid& grid, const TfTables& tables) {
  // The GPU filters the sampled table linearly, so a brick is empty when every entry its value
  // range touches (floor of its low end to ceil of its high end) is transparent: exact for the
  // function the passes evaluate. Range maxima from a sparse table: O(1) per brick.
  std::vector<std::vector<float>> levels{std::vector<float>(kTfEntries)};
  for (int i = 0; i < kTfEntries; ++i) levels[0][i] = tables.color_opacity[i].a;
  for (int w = 1; 2 * w <= kTfEntries; w *= 2) {
    const auto& prev = levels.back();
    std::vector<float> next(kTfEntries - 2 * w + 1);
    for (std::size_t i = 0; i < next.size(); ++i) next[i] = std::max(prev[i], prev[i + w]);
    levels.push_back(std::move(next));
  }
  const double scale = (kTfEntries - 1) / (tables.last_value - tables.first_value);
  auto entry = [&](double value, bool up) {
    const double x = std::clamp((value - tables.first_value) * scale, 0.0, kTfEntries - 1.0);
    return int(up ? std::ceil(x) : std::floor(x));
  };
  std::vector<std::uint8_t> occupied(grid.lo.size());
  for (std::size_t b = 0; b < grid.lo.size(); ++b) {
    const int i = entry(grid.lo[b], false), j = entry(grid.hi[b], true);
    const int level = std::bit_width(unsigned(j - i + 1)) - 1;
    const float od = std::max(levels[level][i], levels[level][j - (1 << level) + 1]);
    occupied[b] = od > 0.0f ? 1 : 0;
  }
  return occupied;
}

double narrowest_opacity_feature(const scene::TransferFunctionSetup& tf) {
  double narrowest = std::numeric_limits<double>::infinity();
  for (std::size_t i = 1; i < tf.points.size(); ++i) {
    const auto& a = tf.points[i - 1];
    const auto& b = tf.points[i];
    if (a.opacity != b.opacity) narrowest = std::min(narrowest, b.value - a.value);
  }
  return narrowest;
}

// Whether the volume holds hard surfaces: the transfer function turns denser than
// PEN_SKIN_NEPERS_PER_VOXEL (slab.glsl) at some value inside the data's range and stays so up to
// the range's top (or down to its bottom), where it is opaque (PEN_OPAQUE_NEPERS_PER_VOXEL), as
// bone is under a CT preset, so that an eye ray enters an opaque body, possibly inside one of
// its pieces. A constant dense block has none, nor has a narrow dense spike of the transfer
// function, nor a body of a few nepers per voxel.
bool has_hard_surfaces(const TfTables& tables, const BrickGrid& bricks,
                       const scene::FrameSetup& setup, const glm::ivec3& dims) {
  if (bricks.lo.empty()) return false;
  const glm::dvec3 voxel = 2.0 * setup.box_half / glm::dvec3(dims);
  const double finest = std::min({voxel.x, voxel.y, voxel.z});
  // Bits per opacity_unit_distance for n nepers per voxel.
  const double per_neper = setup.tf.opacity_unit_distance / (finest * std::log(2.0));
  const double skin_od = shared::f64::PEN_SKIN_NEPERS_PER_VOXEL * per_neper;
  const double opaque_od = shared::f64::PEN_OPAQUE_NEPERS_PER_VOXEL * per_neper;
  const int n = int(tables.color_opacity.size());
  const double span = tables.last_value - tables.first_value;
  auto entry = [&](double v) {
    const double x = span > 0.0 ? (v - tables.first_value) / span * (n - 1) : 0.0;
    return std::clamp(int(std::lround(x)), 0, n - 1);
  };
  const int lo = entry(*std::min_element(bricks.lo.begin(), bricks.lo.end()));
  const int hi = entry(*std::max_element(bricks.hi.begin(), bricks.hi.end()));
  auto od = [&](int i) { return double(tables.color_opacity[i].a); };
  auto body_towards = [&](int from, int to, int step) {  // an opaque end with a skin before it
    if (od(to) < opaque_od) return false;
    for (int i = to; i != from - step; i -= step)
      if (od(i) < skin_od) return true;
    return false;
  };
  return lo < hi && (body_towards(lo, hi, 1) || body_towards(hi, lo, -1));
}

}  // namespace penumbra::render
