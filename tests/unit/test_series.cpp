// Time series in the scene document (issue 17, volume.series): the frames' ids and the one
// shown, written back as parsed, and each rule broken with the field it names.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "penumbra/protocol/scene.h"
#include "scene_test_helpers.h"

namespace penumbra::protocol {
namespace {

using scene_test::fails_with;

std::string ids(int n) {
  std::string out = "[";
  for (int i = 0; i < n; ++i)
    out += (i ? ", \"" : "\"") + std::string(64, char('a' + i % 6)) + "\"";
  return out + "]";
}

TEST(SeriesDocument, ParsesAndRoundTrips) {
  auto scene = parse_scene_text(R"({"volume": {"series": )" + ids(3) + R"(, "index": 2}})");
  ASSERT_TRUE(scene) << scene.error().message;
  EXPECT_EQ(scene->volume.kind, VolumeRef::Kind::series);
  ASSERT_EQ(scene->volume.series.size(), 3u);
  EXPECT_EQ(scene->volume.series[2], std::string(64, 'c'));
  EXPECT_EQ(scene->volume.index, 2);
  const nlohmann::json doc = to_json(*scene);
  EXPECT_EQ(doc["volume"]["index"], 2);
  EXPECT_FALSE(doc["volume"].contains("id"));
  auto again = parse_scene(doc);
  ASSERT_TRUE(again);
  EXPECT_EQ(*again, *scene);
  // index defaults to the first frame; labels go with a series as with an id.
  auto first = parse_scene_text(R"({"volume": {"series": )" + ids(2) + R"(, "labels": {}}})");
  ASSERT_TRUE(first) << first.error().message;
  EXPECT_EQ(first->volume.index, 0);
  EXPECT_TRUE(first->volume.labels);
}

TEST(SeriesDocument, NamesWhatIsWrong) {
  auto doc = [](const std::string& volume) { return R"({"volume": )" + volume + "}"; };
  EXPECT_TRUE(fails_with(parse_scene_text(doc(R"({"series": )" + ids(2) + R"(, "index": 2})")),
                         "out_of_range", "volume.index", "[0, 1]"));
  EXPECT_TRUE(fails_with(parse_scene_text(doc(R"({"series": []})")), "out_of_range",
                         "volume.series", "1 to 1024"));
  EXPECT_TRUE(fails_with(parse_scene_text(doc(R"({"series": )" + ids(1025) + "}")), "out_of_range",
                         "volume.series", "got 1025"));
  EXPECT_TRUE(fails_with(parse_scene_text(doc(R"({"series": "abc"})")), "invalid_type",
                         "volume.series", "an array"));
  EXPECT_TRUE(fails_with(parse_scene_text(doc(R"({"series": ["ok", "a/b"]})")), "invalid_value",
                         "volume.series[1]", "a volume id"));
  EXPECT_TRUE(fails_with(parse_scene_text(doc(R"({"series": ["ok", 7]})")), "invalid_type",
                         "volume.series[1]", "a string"));
  EXPECT_TRUE(fails_with(parse_scene_text(doc(R"({"id": "x", "index": 1})")), "invalid_value",
                         "volume.index", "only allowed with volume.series"));
  EXPECT_TRUE(fails_with(parse_scene_text(doc(R"({"id": "x", "series": ["y"]})")), "invalid_value",
                         "volume", "exactly one of id, builtin, path or series"));
}

}  // namespace
}  // namespace penumbra::protocol
