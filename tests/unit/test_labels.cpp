// Label maps (issue 17, volume.labels): the document (parsed, validated, written back), the
// label map resolved against its volume (scene::LabelSetup, with its errors), and the
// label-aware pick both renderers sample by (shaders/common/labels.glsl): one label per
// sample, never a blend, with boundaries smoother than the voxels' staircase.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "penumbra/protocol/scene.h"
#include "penumbra/scene/frame_setup.h"
#include "scene_test_helpers.h"

namespace penumbra {
namespace {

using nlohmann::json;
using protocol::scene_test::fails_with;

const std::string kId(64, 'a');

std::string with_labels(const std::string& labels) {
  return R"({"volume": {"builtin": "sphere", "size": 16, "labels": )" + labels + "}}";
}

// ---- The document ---------------------------------------------------------------------------

TEST(LabelDocument, ParsesSortsAndRoundTrips) {
  auto scene = protocol::parse_scene_text(with_labels(R"({"id": ")" + kId + R"(", "table": [
      {"label": 7, "name": "tumour", "color": [1, 0, 0], "opacity": 0.5, "g": 0.3, "albedo": 0.9},
      {"label": 2, "visible": false},
      {"label": 4, "points": [{"value": 0.8, "opacity": 1}, {"value": 0.2, "opacity": 0}]}],
      "unlisted": "hidden"})"));
  ASSERT_TRUE(scene) << scene.error().message;
  const protocol::LabelMap& m = *scene->volume.labels;
  EXPECT_EQ(m.id, kId);
  EXPECT_EQ(m.unlisted, protocol::UnlistedLabels::hidden);
  ASSERT_EQ(m.table.size(), 3u);
  EXPECT_EQ(m.table[0].label, 2);  // sorted by label
  EXPECT_FALSE(m.table[0].visible);
  EXPECT_EQ(m.table[0].opacity, 1.0);  // the defaults: opaque white
  EXPECT_EQ(m.table[1].label, 4);
  ASSERT_EQ(m.table[1].points.size(), 2u);
  EXPECT_EQ(m.table[1].points[0].value, 0.2);  // points sorted as transfer_function's
  EXPECT_EQ(m.table[2].name, "tumour");
  EXPECT_EQ(m.table[2].g, 0.3);
  EXPECT_EQ(m.table[2].albedo, 0.9);

  const json doc = protocol::to_json(*scene);
  EXPECT_EQ(doc["volume"]["labels"]["unlisted"], "hidden");
  EXPECT_EQ(doc["volume"]["labels"]["table"][1].count("color"), 0u);  // points only
  auto again = protocol::parse_scene(doc);
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_EQ(*again, *scene);
  // Without a label map the canonical document (and so the hash and ETag) is unchanged.
  auto plain = protocol::parse_scene_text(R"({"volume": {"builtin": "sphere", "size": 16}})");
  EXPECT_FALSE(protocol::to_json(*plain)["volume"].contains("labels"));
  // The volume as its own label map: no id.
  auto own = protocol::parse_scene_text(with_labels(R"({"table": [{"label": 1}]})"));
  ASSERT_TRUE(own);
  EXPECT_TRUE(own->volume.labels->id.empty());
  EXPECT_FALSE(protocol::to_json(*own)["volume"]["labels"].contains("id"));
}

struct Bad {
  const char* labels;
  const char* code;
  const char* field;
  const char* message_part;
};

TEST(LabelDocument, NamesWhatIsWrong) {
  const Bad cases[] = {
      {R"([1])", "invalid_type", "volume.labels", "must be a JSON object"},
      {R"({"table": [], "colours": 1})", "unknown_field", "volume.labels.colours", "allows id"},
      {R"({"id": "abc"})", "invalid_value", "volume.labels.id", "64 lower-case hex"},
      {R"({"unlisted": "grey"})", "invalid_value", "volume.labels.unlisted", "\"hidden\""},
      {R"({"table": {"label": 1}})", "invalid_type", "volume.labels.table", "an array"},
      {R"({"table": [{"color": [1, 0, 0]}]})", "missing_field", "volume.labels.table[0].label",
       "is required"},
      {R"({"table": [{"label": 70000}]})", "out_of_range", "volume.labels.table[0].label",
       "[0, 65535]"},
      {R"({"table": [{"label": 1.5}]})", "invalid_type", "volume.labels.table[0].label",
       "an integer"},
      {R"({"table": [{"label": 3}, {"label": 3}]})", "invalid_value",
       "volume.labels.table[1].label", "repeats the label of volume.labels.table[0]"},
      {R"({"table": [{"label": 1, "colour": [1, 0, 0]}]})", "unknown_field",
       "volume.labels.table[0].colour", "is not a known field"},
      {R"({"table": [{"label": 1, "opacity": 2}]})", "out_of_range",
       "volume.labels.table[0].opacity", "[0, 1]"},
      {R"({"table": [{"label": 1, "g": 1}]})", "out_of_range", "volume.labels.table[0].g",
       "0.9999"},
      {R"({"table": [{"label": 1, "visible": 1}]})", "invalid_type",
       "volume.labels.table[0].visible", "true or false"},
      {R"({"table": [{"label": 1, "color": [1, 0, 0], "points": [{"value": 0}]}]})",
       "invalid_value", "volume.labels.table[0].color", "not used with"},
      {R"({"table": [{"label": 1, "points": []}]})", "out_of_range",
       "volume.labels.table[0].points", "1 to 256 points"},
      {R"({"table": [{"label": 1, "points": [{"value": 1}, {"value": 1}]}]})", "invalid_value",
       "volume.labels.table[0].points[1].value", "repeats the value"},
  };
  for (const Bad& c : cases) {
    SCOPED_TRACE(c.labels);
    EXPECT_TRUE(fails_with(protocol::parse_scene_text(with_labels(c.labels)), c.code, c.field,
                           c.message_part));
  }
  std::string table = R"({"table": [)";
  for (int i = 0; i < 256; ++i)
    table += (i ? "," : "") + std::string(R"({"label": )") + std::to_string(i) + "}";
  EXPECT_TRUE(fails_with(protocol::parse_scene_text(with_labels(table + "]}")), "out_of_range",
                         "volume.labels.table", "at most 255"));
  // The diffusion solve classifies by the transfer function alone.
  EXPECT_TRUE(fails_with(
      protocol::parse_scene_text(
          R"({"volume": {"builtin": "cloud", "labels": {}}, "phase": {"normalization": "normalized"},
              "quality": {"multiple_scattering": "on"}})"),
      "unsupported", "quality.multiple_scattering", "a label map"));
}

// ---- The label map resolved -----------------------------------------------------------------

formats::Volume volume_of(std::array<int, 3> dims, formats::Dtype dtype, float value) {
  formats::Volume v;
  v.dims = dims;
  v.dtype = dtype;
  v.values.assign(std::size_t(dims[0]) * dims[1] * dims[2], value);
  formats::update_range(v);
  v.id = "test";
  return v;
}

protocol::Scene labelled(std::vector<protocol::LabelEntry> table, bool hide_others = false) {
  protocol::Scene s;
  s.volume.labels.emplace();
  s.volume.labels->id = kId;
  s.volume.labels->table = std::move(table);
  if (hide_others) s.volume.labels->unlisted = protocol::UnlistedLabels::hidden;
  return s;
}

TEST(LabelSetup, SlotsFollowTheTable) {
  const formats::Volume v = volume_of({8, 8, 8}, formats::Dtype::float32, 0.5f);
  auto map = std::make_shared<formats::Volume>(volume_of({8, 8, 8}, formats::Dtype::uint16, 3.f));
  protocol::LabelEntry a, b;
  a.label = 3;
  a.color = {1.0, 0.0, 0.0};
  a.opacity = 0.4;
  b.label = 900;
  b.visible = false;
  b.points = {{0.0, {0.0, 1.0, 0.0}, 0.2, 0.0}, {2.0, {0.0, 1.0, 0.0}, 0.9, 0.0}};
  auto setup = scene::make_frame_setup(labelled({a, b}), v, nullptr, map);
  ASSERT_TRUE(setup) << setup.error().message;
  const scene::LabelSetup& l = setup->labels;
  ASSERT_TRUE(l.on());
  ASSERT_EQ(l.slots.size(), 3u);
  EXPECT_EQ(l.slot_of[3], 1);
  EXPECT_EQ(l.slot_of[900], 2);
  EXPECT_EQ(l.slot_of[0], 0);
  EXPECT_EQ(l.slot_of[65535], 0);
  // Slot 0: the scene's transfer function (unlisted "transfer_function"), here the default.
  EXPECT_EQ(l.slots[0].points, setup->tf.points);
  EXPECT_EQ(l.slots[1].evaluate(0.5).opacity, 0.4);
  EXPECT_EQ(l.slots[1].evaluate(100.0).color, glm::dvec3(1.0, 0.0, 0.0));
  EXPECT_EQ(l.slots[2].evaluate(1.0).opacity, 0.0);  // hidden
  EXPECT_EQ(l.slots[1].opacity_unit_distance, setup->tf.opacity_unit_distance);
  // The tables span the varying slots' points.
  EXPECT_EQ(l.lo, std::min(0.0, setup->tf.points.front().value));
  EXPECT_EQ(l.hi, 2.0);
  auto hidden = scene::make_frame_setup(labelled({a}, true), v, nullptr, map);
  ASSERT_TRUE(hidden);
  EXPECT_EQ(hidden->labels.slots[0].evaluate(0.5).opacity, 0.0);
}

TEST(LabelSetup, RefusesWhatIsNoLabelMap) {
  const formats::Volume v = volume_of({8, 8, 8}, formats::Dtype::float32, 0.5f);
  auto expect_error = [&](std::shared_ptr<formats::Volume> map, const char* part) {
    auto setup = scene::make_frame_setup(labelled({}), v, nullptr, map);
    ASSERT_FALSE(setup) << part;
    EXPECT_EQ(setup.error().code, "invalid_value");
    EXPECT_EQ(setup.error().field, "volume.labels.id");
    EXPECT_NE(setup.error().message.find(part), std::string::npos) << setup.error().message;
  };
  expect_error(nullptr, "not found");
  expect_error(std::make_shared<formats::Volume>(volume_of({8, 8, 9}, formats::Dtype::uint8, 1.f)),
               "8x8x9 voxels and the volume 8x8x8");
  expect_error(
      std::make_shared<formats::Volume>(volume_of({8, 8, 8}, formats::Dtype::float32, 1.f)),
      "float32 values");
  auto wide =
      std::make_shared<formats::Volume>(volume_of({8, 8, 8}, formats::Dtype::float32, 7e4f));
  wide->source_dtype = "int32";
  expect_error(wide, "must lie in [0, 65535]");
  auto averaged =
      std::make_shared<formats::Volume>(volume_of({8, 8, 8}, formats::Dtype::uint8, 1.f));
  averaged->downsample = {2, 2, 2};
  averaged->source_dims = {16, 16, 16};
  expect_error(averaged, "box-averaged");
  auto int16 =
      std::make_shared<formats::Volume>(volume_of({8, 8, 8}, formats::Dtype::float32, 5.f));
  int16->source_dtype = "int16";  // integers that arrived as float32 are labels
  EXPECT_TRUE(scene::make_frame_setup(labelled({}), v, nullptr, int16));
}

// ---- The label-aware pick -------------------------------------------------------------------

// A ball of label 1 (radius 9.3 voxels) in label 2. Along rays from its centre, swept through
// 3000 directions on an arc, the picked boundary (the filtered indicator's 0.5 level) is a
// continuous surface (between neighbouring rays, 0.003 voxels apart on it, it moves by
// thousandths of a voxel) and lies half as far from the sphere as the nearest voxel's
// staircase does (0.17 voxels RMS against 0.34). Every sample is one of the two labels' slots.
TEST(LabelPick, BoundariesAreSmootherThanTheVoxels) {
  constexpr int n = 24;
  const double radius = 9.3;
  const glm::dvec3 centre(11.7, 12.2, 11.9);
  formats::Volume map = volume_of({n, n, n}, formats::Dtype::uint8, 0.f);
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        map.values[std::size_t(x + n * (y + n * z))] =
            glm::length(glm::dvec3(x, y, z) - centre) < radius ? 1.f : 2.f;
  formats::update_range(map);
  scene::LabelSetup labels;
  labels.volume = std::make_shared<formats::Volume>(map);
  labels.slot_of.assign(65536, 0);
  labels.slot_of[1] = 1;
  labels.slot_of[2] = 2;
  auto slot_at = [&](glm::dvec3 voxel) {  // voxel coordinates: centres at integers
    return scene::label_slot(labels, (voxel + 0.5) / double(n));
  };
  auto nearest_at = [&](glm::dvec3 voxel) {
    const glm::ivec3 i =
        glm::clamp(glm::ivec3(glm::round(voxel)), glm::ivec3(0), glm::ivec3(n - 1));
    return int(labels.slot_of[std::size_t(map.at(i.x, i.y, i.z))]);
  };
  struct Sweep {
    double largest_jump = 0.0, rms_offset = 0.0;
  };
  auto sweep = [&](auto&& slot) {
    Sweep out;
    double previous = -1.0, sum = 0.0;
    constexpr int kRays = 3000;
    for (int i = 0; i < kRays; ++i) {
      const double a = 0.3 + 1.0 * i / kRays;  // a 1-radian arc, tilted off the axes
      const glm::dvec3 d = glm::normalize(glm::dvec3(std::cos(a), std::sin(a), 0.37));
      double lo = 0.0, hi = radius + 2.0;  // slot 1 at lo, 2 at hi
      EXPECT_EQ(slot(centre + lo * d), 1);
      EXPECT_EQ(slot(centre + hi * d), 2);
      for (int k = 0; k < 40; ++k) {
        const double m = 0.5 * (lo + hi);
        (slot(centre + m * d) == 1 ? lo : hi) = m;
      }
      if (previous >= 0.0) out.largest_jump = std::max(out.largest_jump, std::abs(lo - previous));
      previous = lo;
      sum += (lo - radius) * (lo - radius);
      for (double t = 0.0; t < radius + 2.0; t += 0.37) {
        const int s = slot(centre + t * d);
        EXPECT_TRUE(s == 1 || s == 2);
      }
    }
    out.rms_offset = std::sqrt(sum / kRays);
    return out;
  };
  const Sweep pick = sweep(slot_at), nearest = sweep(nearest_at);
  std::printf(
      "    boundary: label-aware pick largest jump %.4f, rms offset %.3f voxels; "
      "nearest voxel %.4f, %.3f\n",
      pick.largest_jump, pick.rms_offset, nearest.largest_jump, nearest.rms_offset);
  EXPECT_LT(pick.largest_jump, 0.02);
  EXPECT_LT(pick.rms_offset, 0.6 * nearest.rms_offset);
}

}  // namespace
}  // namespace penumbra
