// volume.labels resolved against the volume and its label map (scene::LabelSetup).
#include "label_setup.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "shared_math.h"

namespace penumbra::scene {
namespace {

std::string dims_text(const std::array<int, 3>& d) {
  return std::to_string(d[0]) + "x" + std::to_string(d[1]) + "x" + std::to_string(d[2]);
}

bool integer_source(const formats::Volume& v) {
  if (v.dtype == formats::Dtype::uint8 || v.dtype == formats::Dtype::uint16) return true;
  // Other integer types arrive as float32, exact below 2^24; the range check bounds them.
  static constexpr std::string_view kIntegers[] = {"int8",  "uint8",  "int16", "uint16",
                                                   "int32", "uint32", "int64", "uint64"};
  return std::find(std::begin(kIntegers), std::end(kIntegers), v.source_dtype) !=
         std::end(kIntegers);
}

// A constant classification: one point (evaluate() is constant beyond its points).
TransferFunctionSetup constant(const TransferFunctionSetup& like, const protocol::Vec3& color,
                               double opacity, double g, double albedo) {
  TransferFunctionSetup tf = like;
  protocol::TfPoint p;
  p.color = color;
  p.opacity = opacity;
  p.g = g;
  p.albedo = albedo;
  tf.points = {p};
  return tf;
}

}  // namespace

Result<LabelSetup> make_label_setup(const protocol::LabelMap& map, const TransferFunctionSetup& tf,
                                    const formats::Volume& volume,
                                    std::shared_ptr<const formats::Volume> labels) {
  const std::string field = "volume.labels.id";
  if (!labels)
    return Error{"invalid_value", "volume.labels: the scene's label map was not found", field};
  const formats::Volume& l = *labels;
  const std::string what = map.id.empty() ? "the volume (its own label map)" : "the label map";
  if (l.dims != volume.dims)
    return Error{"invalid_value",
                 what + " has " + dims_text(l.dims) + " voxels and the volume " +
                     dims_text(volume.dims) + "; a label map needs the volume's dims",
                 field};
  if (l.downsample != std::array<int, 3>{1, 1, 1})
    return Error{"invalid_value",
                 what + " was box-averaged on load (its source, " + dims_text(l.source_dims) +
                     ", is beyond the load limits); averaged labels are no labels",
                 field};
  if (!integer_source(l))
    return Error{
        "invalid_value",
        what + " holds " +
            (l.source_dtype.empty() ? std::string(formats::to_string(l.dtype)) : l.source_dtype) +
            " values; labels are integers (uint8, uint16, or another integer type)",
        field};
  if (l.range[0] < 0.0f || l.range[1] > float(protocol::kMaxLabelValue))
    return Error{"invalid_value",
                 what + "'s labels span [" + std::to_string(long(l.range[0])) + ", " +
                     std::to_string(long(l.range[1])) + "]; labels must lie in [0, " +
                     std::to_string(protocol::kMaxLabelValue) + "]",
                 field};

  LabelSetup out;
  out.volume = std::move(labels);
  const bool hidden_others = map.unlisted == protocol::UnlistedLabels::hidden;
  out.slots.push_back(hidden_others ? constant(tf, {0.0, 0.0, 0.0}, 0.0, 0.0, 1.0) : tf);
  for (const protocol::LabelEntry& e : map.table) {
    TransferFunctionSetup slot = tf;
    if (!e.points.empty()) {
      slot.points = e.points;
      std::stable_sort(
          slot.points.begin(), slot.points.end(),
          [](const protocol::TfPoint& a, const protocol::TfPoint& b) { return a.value < b.value; });
      if (!e.visible)
        for (protocol::TfPoint& p : slot.points) p.opacity = 0.0;
    } else {
      slot = constant(tf, e.color, e.visible ? e.opacity : 0.0, e.g, e.albedo);
    }
    out.slots.push_back(std::move(slot));
  }
  out.slot_of.assign(std::size_t(protocol::kMaxLabelValue) + 1, 0);
  for (std::size_t i = 0; i < map.table.size(); ++i)
    out.slot_of[std::size_t(map.table[i].label)] = std::uint8_t(i + 1);

  // The GPU's tables span one value domain for every slot: the union of the slots' points
  // where they vary (constant slots are constant anywhere), or the volume's range.
  double lo = std::numeric_limits<double>::max(), hi = std::numeric_limits<double>::lowest();
  for (const TransferFunctionSetup& s : out.slots) {
    if (s.points.size() < 2) continue;
    lo = std::min(lo, s.points.front().value);
    hi = std::max(hi, s.points.back().value);
  }
  out.lo = lo <= hi ? lo : double(volume.range[0]);
  out.hi = lo <= hi ? hi : double(volume.range[1]);
  if (!(out.hi > out.lo)) {  // one value: a table around it
    out.lo -= 0.5;
    out.hi += 0.5;
  }
  return out;
}

int label_slot(const LabelSetup& labels, glm::dvec3 texture_coordinate) {
  const formats::Volume& l = *labels.volume;
  int lo[3], hi[3];
  glm::dvec3 f;
  for (int a = 0; a < 3; ++a) {
    const int n = l.dims[a];
    const double p = texture_coordinate[a] * n - 0.5;
    const double base = std::floor(p);
    f[a] = p - base;
    const int i = int(std::clamp(base, -1.0, double(n)));
    lo[a] = std::clamp(i, 0, n - 1);
    hi[a] = std::clamp(i + 1, 0, n - 1);
  }
  auto slot = [&](int x, int y, int z) {
    return int(labels.slot_of[std::size_t(std::lround(l.at(x, y, z)))]);
  };
  return shared::f64::pen_label_pick(slot(lo[0], lo[1], lo[2]), slot(hi[0], lo[1], lo[2]),
                                     slot(lo[0], hi[1], lo[2]), slot(hi[0], hi[1], lo[2]),
                                     slot(lo[0], lo[1], hi[2]), slot(hi[0], lo[1], hi[2]),
                                     slot(lo[0], hi[1], hi[2]), slot(hi[0], hi[1], hi[2]), f);
}

}  // namespace penumbra::scene
