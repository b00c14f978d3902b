// Response bodies of the /v1 API round-trip through the shared protocol types.
#include <gtest/gtest.h>

#include <tuple>

#include "penumbra/protocol/api.h"

namespace penumbra::protocol {
namespace {

TEST(Api, ErrorBodyHasCodeMessageAndField) {
  auto body = error_body({"out_of_range", "phase.g must be in [-0.9999, 0.9999]", "phase.g"});
  EXPECT_EQ(body["error"]["code"], "out_of_range");
  EXPECT_EQ(body["error"]["field"], "phase.g");
  auto back = parse_error_body(body);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->message, "phase.g must be in [-0.9999, 0.9999]");
  // No field: JSON null, parsed back as empty.
  auto no_field = error_body({"queue_full", "full", ""});
  EXPECT_TRUE(no_field["error"]["field"].is_null());
  EXPECT_EQ(parse_error_body(no_field)->field, "");
  EXPECT_FALSE(parse_error_body(nlohmann::json{{"id", 1}}));
}

TEST(Api, VolumeDescriptionRoundTrips) {
  VolumeDescription v{"ab",      {64, 32, 16}, {1, 2, 0.5}, "uint16",
                      {0, 4095}, 32768,        65700,       {1, 2, 3}};
  auto parsed = parse_volume_description(to_json(v));
  ASSERT_TRUE(parsed) << parsed.error().message;
  EXPECT_EQ(*parsed, v);
  v.histogram.clear();
  EXPECT_FALSE(to_json(v).contains("histogram"));  // only the metadata endpoint sends it
  auto bad = parse_volume_description(nlohmann::json{{"id", "x"}});
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, "invalid_type");
}

// Numbers that do not fit the fields are errors, not casts (a dims entry of 6.7e67 was
// undefined behaviour; tests/fuzz/regressions/fuzz_scene_json/).
TEST(Api, VolumeDescriptionRefusesNumbersThatDoNotFit) {
  VolumeDescription v{"ab", {64, 32, 16}, {1, 2, 0.5}, "uint16", {0, 4095}, 32768, 65700, {1}};
  const nlohmann::json good = to_json(v);
  for (const auto& [key, value] : std::vector<std::pair<std::string, nlohmann::json>>{
           {"dims", {6.7e67, 3, 2}},
           {"dims", {4294967296LL, 3, 2}},
           {"dims", {64.5, 3, 2}},
           {"dims", {64, 32}},
           {"voxels", -1},
           {"voxels", 1e300},
           {"file_bytes", "12"},
           {"histogram", {1, -2}}}) {
    nlohmann::json body = good;
    body[key] = value;
    auto parsed = parse_volume_description(body);
    ASSERT_FALSE(parsed) << key << " = " << value.dump();
    EXPECT_EQ(parsed.error().code, "invalid_type");
  }
}

// A volume's meta (a DICOM volume's place in the patient, a SEG's segments) round-trips, and
// what no loader writes is refused with what was wrong.
TEST(Api, VolumeMetaRoundTripsAndRefusesWhatDoesNotFit) {
  VolumeDescription v{"ab", {64, 32, 16}, {1, 2, 0.5}, "uint8", {0, 3}, 32768, 65700, {1}};
  v.meta.patient =
      PatientFrame{{-158.1, -179.0, -75.7}, {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}, "1.2.3"};
  v.meta.segments = {{1, "Tumour", std::array<double, 3>{0.6, 0.2, 0.1}, 12}, {3, "Vessel", {}, 0}};
  auto parsed = parse_volume_description(to_json(v));
  ASSERT_TRUE(parsed) << parsed.error().message;
  EXPECT_EQ(*parsed, v);
  EXPECT_FALSE(to_json(v)["segments"][1].contains("color"));
  EXPECT_FALSE(to_json(v)["segments"][1].contains("hidden_voxels"));
  const nlohmann::json good = to_json(v.meta);
  for (const auto& [pointer, value, words] :
       std::vector<std::tuple<std::string, nlohmann::json, std::string>>{
           {"/patient/origin", {1, 2}, "patient.origin"},
           {"/patient/origin/0", "x", "patient.origin"},
           {"/patient/axes", {{1, 0, 0}}, "patient.axes"},
           {"/segments/0/label", 70000, "label"},
           {"/segments/0/label", 1.5, "label"},
           {"/segments/1/label", 1, "ascending"},
           {"/segments/0/color/2", 1.5, "[0, 1]"},
           {"/segments/0/name", std::string(200, 'n'), "longer"},
           {"/segments/0/hidden_voxels", -3, "hidden_voxels"}}) {
    nlohmann::json body = good;
    body[nlohmann::json::json_pointer(pointer)] = value;
    auto bad = parse_volume_meta(body);
    ASSERT_FALSE(bad) << pointer << " = " << value.dump();
    EXPECT_EQ(bad.error().code, "invalid_type");
    EXPECT_NE(bad.error().message.find(words), std::string::npos) << bad.error().message;
  }
  EXPECT_TRUE(parse_volume_meta(nlohmann::json::object())->empty());
}

TEST(Api, PhaseCurveRoundTrips) {
  PhaseCurve c{"hg", "renormalized", 0.6, {0, 90, 180}, {1, 0.03, 0.01}};
  auto parsed = parse_phase_curve(to_json(c));
  ASSERT_TRUE(parsed);
  EXPECT_EQ(parsed->values, c.values);
  EXPECT_EQ(parsed->g, 0.6);
}

TEST(Api, UploadNamesAreNeverVolumeIds) {
  for (const std::string& good : {std::string("a"), std::string("ct-2026.12.25_scan"),
                                  std::string("A"), std::string(64, 'z')})
    EXPECT_TRUE(check_upload_name(good)) << good;
  // 63 and 65 hex digits are names; 64 lowercase hex digits are a volume id, uppercase not.
  EXPECT_TRUE(check_upload_name(std::string(63, 'a')));
  EXPECT_TRUE(check_upload_name(std::string(64, 'A')));
  for (const std::string& bad :
       {std::string(), std::string(65, 'a'), std::string(64, 'a'), std::string("a/b"),
        std::string("a b"), std::string(".."), std::string("x\x01"), std::string("\xc3\xa9")}) {
    Status st = check_upload_name(bad);
    if (bad == "..") {
      EXPECT_TRUE(st) << "dots alone are a name: it never reaches a path";
      continue;
    }
    ASSERT_FALSE(st) << bad;
    EXPECT_EQ(st.error().code, "invalid_value");
    EXPECT_EQ(st.error().field, "upload");
  }
}

TEST(Api, UploadProgressRoundTrips) {
  UploadProgress p{
      "ct", "failed", 1000, 600, 12, 3, {"ab"}, 12.5, Error{"client_closed", "gone", "body"}};
  auto parsed = parse_upload_progress(to_json(p));
  ASSERT_TRUE(parsed) << parsed.error().message;
  EXPECT_EQ(parsed->upload, "ct");
  EXPECT_EQ(parsed->state, "failed");
  EXPECT_EQ(parsed->received_bytes, 600u);
  EXPECT_EQ(parsed->slices_written, 3);
  EXPECT_EQ(parsed->ids, std::vector<std::string>{"ab"});
  ASSERT_TRUE(parsed->error);
  EXPECT_EQ(parsed->error->code, "client_closed");
  EXPECT_EQ(parsed->error->field, "body");
  nlohmann::json body = to_json(p);
  body["state"] = "done";
  EXPECT_FALSE(parse_upload_progress(body));
  body = to_json(p);
  body["received_bytes"] = -1;
  EXPECT_FALSE(parse_upload_progress(body));
}

}  // namespace
}  // namespace penumbra::protocol
