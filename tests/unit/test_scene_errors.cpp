// The scene document's errors: for each rule, a document that breaks it and the code, field
// and message part the user gets back.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "penumbra/protocol/json_parse.h"
#include "penumbra/protocol/scene.h"
#include "scene_test_helpers.h"

namespace penumbra::protocol {
namespace {

using nlohmann::json;
using namespace scene_test;

// ---- Errors, one or more per rule -----------------------------------------------------------

class SceneErrors : public testing::TestWithParam<ErrorCase> {};

TEST_P(SceneErrors, NamesCodeAndField) {
  const ErrorCase& c = GetParam();
  EXPECT_TRUE(fails_with(parse_scene_text(document(c.members)), c.code, c.field, c.message_part))
      << document(c.members);
}

const ErrorCase kDocumentErrors[] = {
    {"UnknownTopLevel", R"("colour": 1)", "unknown_field", "colour", "is not a known field"},
    {"UnknownTopLevelListsAllowed", R"("lighting": {})", "unknown_field", "lighting",
     "allows volume, camera, light, lights, transfer_function, phase, image, quality"},
    {"MissingVolume", R"({"camera": {}})", "missing_field", "volume", "needs a volume"},
    {"EmptyDocument", R"({})", "missing_field", "volume", ""},
    {"NullSection", R"("camera": null)", "invalid_type", "camera", "must be a JSON object"},
};

const ErrorCase kVolumeErrors[] = {
    {"NotObject", R"({"volume": "cloud"})", "invalid_type", "volume", "got \"cloud\""},
    {"NoKind", R"({"volume": {}})", "invalid_value", "volume",
     "exactly one of id, builtin, path or series"},
    {"OnlySize", R"({"volume": {"size": 8}})", "invalid_value", "volume", "exactly one"},
    {"TwoKinds", R"({"volume": {"builtin": "cloud", "id": "abc"}})", "invalid_value", "volume",
     "got 2"},
    {"ThreeKinds", R"({"volume": {"builtin": "box", "id": "a", "path": "b"}})", "invalid_value",
     "volume", "got 3"},
    {"Unknown", R"({"volume": {"builtin": "cloud", "dims": [8, 8, 8]}})", "unknown_field",
     "volume.dims", "volume allows id, builtin, size, path"},
    {"SizeWithId", R"({"volume": {"id": "abc", "size": 8}})", "invalid_value", "volume.size",
     "only allowed with volume.builtin"},
    {"SizeWithPath", R"({"volume": {"path": "a.nrrd", "size": 8}})", "invalid_value", "volume.size",
     ""},
    {"IdWithSlash", R"({"volume": {"id": "../etc/passwd"}})", "invalid_value", "volume.id",
     "A-Z, a-z, 0-9"},
    {"IdWithDot", R"({"volume": {"id": "abc.nrrd"}})", "invalid_value", "volume.id", ""},
    {"IdWithSpace", R"({"volume": {"id": "ab c"}})", "invalid_value", "volume.id", ""},
    {"IdWithBackslash", R"({"volume": {"id": "a\\b"}})", "invalid_value", "volume.id", ""},
    {"IdNonAscii", R"({"volume": {"id": "caf\u00e9"}})", "invalid_value", "volume.id", ""},
    {"IdEmpty", R"({"volume": {"id": ""}})", "invalid_value", "volume.id", ""},
    {"IdNumber", R"({"volume": {"id": 42}})", "invalid_type", "volume.id", "must be a string"},
    {"BuiltinUnknown", R"({"volume": {"builtin": "torus"}})", "invalid_value", "volume.builtin",
     R"(one of "cloud", "box", "sphere", "shell", got "torus")"},
    {"BuiltinCase", R"({"volume": {"builtin": "Cloud"}})", "invalid_value", "volume.builtin", ""},
    {"BuiltinNotString", R"({"volume": {"builtin": ["cloud"]}})", "invalid_type", "volume.builtin",
     ""},
    {"SizeZero", R"({"volume": {"builtin": "box", "size": 0}})", "out_of_range", "volume.size",
     "[1, 512]"},
    {"SizeTooBig", R"({"volume": {"builtin": "box", "size": 513}})", "out_of_range", "volume.size",
     "got 513"},
    {"SizeNegative", R"({"volume": {"builtin": "box", "size": -4}})", "out_of_range", "volume.size",
     ""},
    {"SizeFraction", R"({"volume": {"builtin": "box", "size": 1.5}})", "invalid_type",
     "volume.size", ""},
    {"SizeBoolean", R"({"volume": {"builtin": "box", "size": true}})", "invalid_type",
     "volume.size", ""},
    {"PathEmpty", R"({"volume": {"path": ""}})", "invalid_value", "volume.path", "non-empty"},
    {"PathNul", R"({"volume": {"path": "a\u0000b"}})", "invalid_value", "volume.path", "NUL"},
    {"PathNotString", R"({"volume": {"path": {}}})", "invalid_type", "volume.path", ""},
};

const ErrorCase kCameraErrors[] = {
    {"NotObject", R"("camera": [1])", "invalid_type", "camera", "must be a JSON object"},
    {"Unknown", R"("camera": {"fov": 30})", "unknown_field", "camera.fov",
     "camera allows projection, position, target, up, fov_y_deg, height"},
    {"ProjectionBad", R"("camera": {"projection": "fisheye"})", "invalid_value",
     "camera.projection", R"(one of "perspective", "orthographic", got "fisheye")"},
    {"ProjectionType", R"("camera": {"projection": 1})", "invalid_type", "camera.projection", ""},
    {"PositionNotArray", R"("camera": {"position": 1})", "invalid_type", "camera.position",
     "an array of 3 numbers"},
    {"PositionTwo", R"("camera": {"position": [1, 2]})", "invalid_value", "camera.position",
     "an array of 3 numbers, got an array of 2 entries"},
    {"PositionFour", R"("camera": {"position": [1, 2, 3, 4]})", "invalid_value", "camera.position",
     ""},
    {"PositionElementType", R"("camera": {"position": [1, "2", 3]})", "invalid_type",
     "camera.position[1]", ""},
    {"PositionElementNull", R"("camera": {"position": [1, 2, null]})", "invalid_type",
     "camera.position[2]", "got null"},
    {"PositionTooFar", R"("camera": {"position": [2e6, 0, 0]})", "out_of_range",
     "camera.position[0]", "[-1000000, 1000000], got 2000000"},
    {"TargetTooFar", R"("camera": {"target": [0, -1.5e6, 0]})", "out_of_range", "camera.target[1]",
     ""},
    {"UpTooLong", R"("camera": {"up": [0, 1e7, 0]})", "out_of_range", "camera.up[1]", ""},
    {"PositionIsTarget", R"("camera": {"position": [1, 2, 3], "target": [1, 2, 3]})",
     "invalid_value", "camera.target", "must differ from camera.position"},
    {"PositionNearlyTarget", R"("camera": {"position": [0, 0, 1e-10], "target": [0, 0, 0]})",
     "invalid_value", "camera.target", ""},
    {"UpZero", R"("camera": {"up": [0, 0, 0]})", "invalid_value", "camera.up", "non-zero"},
    {"UpParallel", R"("camera": {"position": [0, 5, 0]})", "invalid_value", "camera.up",
     "must not be parallel"},
    {"UpAntiParallel", R"("camera": {"position": [0, 0, 3], "up": [0, 0, -2]})", "invalid_value",
     "camera.up", "parallel"},
    {"UpNearlyParallel", R"("camera": {"position": [0, 0, 3], "up": [1e-8, 0, 1]})",
     "invalid_value", "camera.up", ""},
    {"FovTooWide", R"("camera": {"fov_y_deg": 180})", "out_of_range", "camera.fov_y_deg",
     "camera.fov_y_deg must be a number in (0, 170), got 180"},
    {"FovOpenUpper", R"("camera": {"fov_y_deg": 170})", "out_of_range", "camera.fov_y_deg", ""},
    {"FovZero", R"("camera": {"fov_y_deg": 0})", "out_of_range", "camera.fov_y_deg", ""},
    {"FovNegative", R"("camera": {"fov_y_deg": -10})", "out_of_range", "camera.fov_y_deg", ""},
    {"FovString", R"("camera": {"fov_y_deg": "30"})", "invalid_type", "camera.fov_y_deg",
     "got \"30\""},
    {"FovBoolean", R"("camera": {"fov_y_deg": true})", "invalid_type", "camera.fov_y_deg", ""},
    {"HeightZero", R"("camera": {"height": 0})", "out_of_range", "camera.height", "(0, 1000000]"},
    {"HeightTooBig", R"("camera": {"height": 1.5e6})", "out_of_range", "camera.height", ""},
};

const ErrorCase kLightErrors[] = {
    {"NotObject", R"("light": "sun")", "invalid_type", "light", ""},
    {"Unknown", R"("light": {"radius": 1})", "unknown_field", "light.radius",
     "light allows type, direction, color, intensity, ambient, shadows, position, falloff"},
    {"AreaLight", R"("light": {"type": "area"})", "unsupported", "light.type",
     R"(the supported types are "directional", "point" and "spot")"},
    // Point and spot lights (issue 16).
    {"PointWithoutPosition", R"("light": {"type": "point"})", "missing_field", "light.position",
     "required for a point light"},
    {"SpotWithoutPosition", R"("light": {"type": "spot", "target": [0, 0, 0]})", "missing_field",
     "light.position", "required for a spot light"},
    {"PositionOfDirectional", R"("light": {"position": [0, 0, 1]})", "invalid_value",
     "light.position", "is for point and spot lights"},
    {"DirectionOfPoint",
     R"("light": {"type": "point", "position": [1, 1, 1], "direction": [0, 1, 0]})",
     "invalid_value", "light.direction", "lights each point from its position"},
    {"ConeOfPoint", R"("light": {"type": "point", "position": [1, 1, 1], "cone_angle_deg": 30})",
     "invalid_value", "light.cone_angle_deg", "is for spot lights"},
    {"PositionNotFinite", R"("light": {"type": "point", "position": [1, "up", 1]})", "invalid_type",
     "light.position[1]", ""},
    {"PositionFar", R"("light": {"type": "point", "position": [2e6, 0, 0]})", "out_of_range",
     "light.position[0]", ""},
    {"FalloffUnknown", R"("light": {"type": "point", "position": [1, 1, 1], "falloff": "linear"})",
     "invalid_value", "light.falloff", R"(one of "inverse_square", "none")"},
    {"ConeZero", R"("light": {"type": "spot", "position": [1, 1, 1], "cone_angle_deg": 0})",
     "out_of_range", "light.cone_angle_deg", "(0, 180]"},
    {"ConeAbove180", R"("light": {"type": "spot", "position": [1, 1, 1], "cone_angle_deg": 181})",
     "out_of_range", "light.cone_angle_deg", ""},
    {"SoftnessAbove1", R"("light": {"type": "spot", "position": [1, 1, 1], "cone_softness": 1.5})",
     "out_of_range", "light.cone_softness", "[0, 1]"},
    {"SpotAimedAtItself",
     R"("light": {"type": "spot", "position": [1, 1, 1], "target": [1, 1, 1]})", "invalid_value",
     "light.target", "must differ from light.position"},
    {"SecondLightsCone",
     R"("lights": [{}, {"type": "spot", "position": [1, 1, 1], "cone_angle_deg": -5}])",
     "out_of_range", "lights[1].cone_angle_deg", ""},
    {"TypeNotString", R"("light": {"type": 0})", "invalid_type", "light.type", ""},
    {"DirectionZero", R"("light": {"direction": [0, 0, 0]})", "invalid_value", "light.direction",
     "non-zero"},
    {"DirectionTiny", R"("light": {"direction": [1e-13, 0, 0]})", "invalid_value",
     "light.direction", ""},
    {"DirectionLength", R"("light": {"direction": [0, 1]})", "invalid_value", "light.direction",
     ""},
    {"DirectionElement", R"("light": {"direction": [0, 1, "z"]})", "invalid_type",
     "light.direction[2]", "finite number"},
    {"ColorNegative", R"("light": {"color": [-0.1, 1, 1]})", "out_of_range", "light.color[0]",
     "[0, 1000000]"},
    {"ColorTooBright", R"("light": {"color": [1, 2e6, 1]})", "out_of_range", "light.color[1]", ""},
    {"IntensityNegative", R"("light": {"intensity": -1})", "out_of_range", "light.intensity", ""},
    {"IntensityTooBig", R"("light": {"intensity": 1e7})", "out_of_range", "light.intensity", ""},
    {"AmbientNegative", R"("light": {"ambient": -0.5})", "out_of_range", "light.ambient", ""},
    {"AmbientString", R"("light": {"ambient": "none"})", "invalid_type", "light.ambient", ""},
};

const ErrorCase kTransferFunctionErrors[] = {
    {"NotObject", R"("transfer_function": [])", "invalid_type", "transfer_function", ""},
    {"Unknown", R"("transfer_function": {"ramp": true})", "unknown_field", "transfer_function.ramp",
     "points, opacity_unit_distance"},
    {"PointsNotArray", R"("transfer_function": {"points": {"value": 0}})", "invalid_type",
     "transfer_function.points", "an array of 1 to 256 points"},
    {"PointsEmpty", R"("transfer_function": {"points": []})", "out_of_range",
     "transfer_function.points", "got 0"},
    {"PointNotObject", R"("transfer_function": {"points": [{"value": 0}, 0.5]})", "invalid_type",
     "transfer_function.points[1]", "must be a JSON object"},
    {"PointUnknown", R"("transfer_function": {"points": [{"value": 0}, {"value": 1, "alpha": 1}]})",
     "unknown_field", "transfer_function.points[1].alpha", "value, color, opacity, g"},
    {"PointMissingValue", R"("transfer_function": {"points": [{"opacity": 1}]})", "missing_field",
     "transfer_function.points[0].value", "is required"},
    {"PointValueString", R"("transfer_function": {"points": [{"value": "0.5"}]})", "invalid_type",
     "transfer_function.points[0].value", "finite number"},
    {"PointValueNull", R"("transfer_function": {"points": [{"value": null}]})", "invalid_type",
     "transfer_function.points[0].value", ""},
    {"PointColor", R"("transfer_function": {"points": [{"value": 0, "color": [1, 1.5, 0]}]})",
     "out_of_range", "transfer_function.points[0].color[1]", "[0, 1]"},
    {"PointColorShape", R"("transfer_function": {"points": [{"value": 0, "color": [1, 1]}]})",
     "invalid_value", "transfer_function.points[0].color", ""},
    {"PointOpacityHigh", R"("transfer_function": {"points": [{"value": 0, "opacity": 1.5}]})",
     "out_of_range", "transfer_function.points[0].opacity", "[0, 1], got 1.5"},
    {"PointOpacityNegative", R"("transfer_function": {"points": [{"value": 0, "opacity": -0.1}]})",
     "out_of_range", "transfer_function.points[0].opacity", ""},
    {"PointGOne", R"("transfer_function": {"points": [{"value": 0}, {"value": 1, "g": 1}]})",
     "out_of_range", "transfer_function.points[1].g",
     "degenerates at |g| = 1, so the limit is 0.9999"},
    {"PointGMinusOne", R"("transfer_function": {"points": [{"value": 0, "g": -1}]})",
     "out_of_range", "transfer_function.points[0].g", "[-0.9999, 0.9999]"},
    {"DuplicateValues", R"("transfer_function": {"points": [{"value": 0.5}, {"value": 0.5}]})",
     "invalid_value", "transfer_function.points[1].value", "distinct"},
    {"UnitDistanceZero", R"("transfer_function": {"opacity_unit_distance": 0})", "out_of_range",
     "transfer_function.opacity_unit_distance", "(0, 1000]"},
    {"UnitDistanceNegative", R"("transfer_function": {"opacity_unit_distance": -0.01})",
     "out_of_range", "transfer_function.opacity_unit_distance", ""},
    {"UnitDistanceTooBig", R"("transfer_function": {"opacity_unit_distance": 1001})",
     "out_of_range", "transfer_function.opacity_unit_distance", ""},
    {"UnitDistanceString", R"("transfer_function": {"opacity_unit_distance": "auto"})",
     "invalid_type", "transfer_function.opacity_unit_distance", ""},
};

const ErrorCase kPhaseErrors[] = {
    {"NotObject", R"("phase": "hg")", "invalid_type", "phase", ""},
    {"Unknown", R"("phase": {"albedo": 0.9})", "unknown_field", "phase.albedo",
     "model, g, normalization, g_source"},
    {"ModelBad", R"("phase": {"model": "rayleigh"})", "invalid_value", "phase.model",
     R"(one of "isotropic", "hg", "mie", got "rayleigh")"},
    {"ModelCase", R"("phase": {"model": "HG"})", "invalid_value", "phase.model", ""},
    {"GOne", R"("phase": {"g": 1})", "out_of_range", "phase.g",
     "phase.g must be a number in [-0.9999, 0.9999], got 1 (Henyey-Greenstein degenerates at "
     "|g| = 1, so the limit is 0.9999)"},
    {"GJustBeyond", R"("phase": {"g": -0.99995})", "out_of_range", "phase.g", "degenerates"},
    {"GString", R"("phase": {"g": "0.5"})", "invalid_type", "phase.g", ""},
    {"NormalizationBad", R"("phase": {"normalization": "none"})", "invalid_value",
     "phase.normalization", R"("renormalized", "normalized")"},
    {"GSourceBad", R"("phase": {"g_source": "random"})", "invalid_value", "phase.g_source",
     R"("constant", "transfer_function", "one_minus_alpha")"},
    {"GSourceType", R"("phase": {"g_source": null})", "invalid_type", "phase.g_source", ""},
};

// phase.mie and phase.hg_weight (model mie only). MIE(x): a mie phase whose "mie" is x.
#define MIE(members) R"("phase": {"model": "mie", "mie": )" members "}"
const ErrorCase kMieErrors[] = {
    {"MieWithHg", R"("phase": {"model": "hg", "mie": {"preset": "glory"}})", "invalid_value",
     "phase.mie", R"(only used with phase.model "mie", got "hg")"},
    {"MieWithDefaultModel", R"("phase": {"mie": {"preset": "glory"}})", "invalid_value",
     "phase.mie", R"("mie": null)"},
    {"HgWeightWithIsotropic", R"("phase": {"model": "isotropic", "hg_weight": 0.5})",
     "invalid_value", "phase.hg_weight", "only used with"},
    {"HgWeightHigh", R"("phase": {"model": "mie", "hg_weight": 1.5})", "out_of_range",
     "phase.hg_weight", "[0, 1], got 1.5"},
    {"HgWeightNegative", R"("phase": {"model": "mie", "hg_weight": -0.1})", "out_of_range",
     "phase.hg_weight", ""},
    {"NotObject", MIE(R"("glory")"), "invalid_type", "phase.mie", "must be a JSON object"},
    {"Unknown", MIE(R"({"preset": "glory", "albedo": 1})"), "unknown_field", "phase.mie.albedo",
     "preset, table, radius_um"},
    {"NoSource", MIE(R"({})"), "invalid_value", "phase.mie", "exactly one of preset"},
    {"NoSourceButParameters", MIE(R"({"wavelengths": 10})"), "invalid_value", "phase.mie",
     "got none"},
    {"TwoSources", MIE(R"({"preset": "glory", "radius_um": 5})"), "invalid_value", "phase.mie",
     "got 2 of them"},
    {"PresetUnknown", MIE(R"({"preset": "cumulus"})"), "invalid_value", "phase.mie.preset",
     R"(one of "glory", "fog", "rainbow", got "cumulus")"},
    {"PresetType", MIE(R"({"preset": 1})"), "invalid_type", "phase.mie.preset", ""},
    {"PresetWithParameter", MIE(R"({"preset": "glory", "wavelengths": 10})"), "invalid_value",
     "phase.mie.wavelengths", "only allowed with phase.mie.radius_um"},
    {"TableWithParameter",
     MIE(R"({"table": ")"
         "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef"
         R"(", "table_size": 64})"),
     "invalid_value", "phase.mie.table_size", "a table fixes its own parameters"},
    {"TableIdShort", MIE(R"({"table": "abc"})"), "invalid_value", "phase.mie.table",
     "64 lowercase hex digits"},
    {"TableIdUpper",
     MIE(R"({"table": ")"
         "0123456789ABCDEF0123456789ABCDEF0123456789ABCDEF0123456789ABCDEF"
         R"("})"),
     "invalid_value", "phase.mie.table", ""},
    {"RadiusZero", MIE(R"({"radius_um": 0})"), "out_of_range", "phase.mie.radius_um", "(0, 5000]"},
    {"RadiusHuge", MIE(R"({"radius_um": 5001})"), "out_of_range", "phase.mie.radius_um", ""},
    {"DistributionBad", MIE(R"({"radius_um": 5, "distribution": "weibull"})"), "invalid_value",
     "phase.mie.distribution", R"("mono", "lognormal", "gamma")"},
    {"SigmaWithMono", MIE(R"({"radius_um": 5, "sigma_ln": 0.2})"), "invalid_value",
     "phase.mie.sigma_ln", R"(only used with distribution "lognormal")"},
    {"VeffWithLognormal", MIE(R"({"radius_um": 5, "distribution": "lognormal", "v_eff": 0.1})"),
     "invalid_value", "phase.mie.v_eff", R"(distribution "gamma")"},
    {"NodesWithMono", MIE(R"({"radius_um": 5, "nodes": 8})"), "invalid_value", "phase.mie.nodes",
     "one radius needs no quadrature"},
    {"SigmaZero", MIE(R"({"radius_um": 5, "distribution": "lognormal", "sigma_ln": 0})"),
     "out_of_range", "phase.mie.sigma_ln", "(0, 1.5]"},
    {"VeffHalf", MIE(R"({"radius_um": 5, "distribution": "gamma", "v_eff": 0.5})"), "out_of_range",
     "phase.mie.v_eff", "(0, 0.5)"},
    {"NodesZero", MIE(R"({"radius_um": 5, "distribution": "gamma", "nodes": 0})"), "out_of_range",
     "phase.mie.nodes", "[1, 256]"},
    {"WavelengthsZero", MIE(R"({"radius_um": 5, "wavelengths": 0})"), "out_of_range",
     "phase.mie.wavelengths", "[1, 2000]"},
    {"WavelengthsFraction", MIE(R"({"radius_um": 5, "wavelengths": 2.5})"), "invalid_type",
     "phase.mie.wavelengths", ""},
    {"TableSizeSmall", MIE(R"({"radius_um": 5, "table_size": 8})"), "out_of_range",
     "phase.mie.table_size", "[16, 16384]"},
    {"BandReversed", MIE(R"({"radius_um": 5, "wavelength_nm": [700, 400]})"), "invalid_value",
     "phase.mie.wavelength_nm", "min <= max"},
    {"BandOutsideVisible", MIE(R"({"radius_um": 5, "wavelength_nm": [800, 1000]})"),
     "invalid_value", "phase.mie.wavelength_nm", "overlap 380-780 nm"},
    {"BandPointManyWavelengths", MIE(R"({"radius_um": 5, "wavelength_nm": [550, 550]})"),
     "invalid_value", "phase.mie.wavelength_nm", "min < max when wavelengths > 1"},
    {"BandBeyondWater", MIE(R"({"radius_um": 5, "wavelength_nm": [150, 780]})"), "out_of_range",
     "phase.mie.wavelength_nm[0]", "[200, 1100]"},
    {"BandShape", MIE(R"({"radius_um": 5, "wavelength_nm": [400]})"), "invalid_value",
     "phase.mie.wavelength_nm", "an array of 2 numbers"},
    {"IndexAbsorbingNegative", MIE(R"({"radius_um": 5, "index": [1.33, -0.1]})"), "out_of_range",
     "phase.mie.index[1]", "[0, 10]"},
    {"IndexRealZero", MIE(R"({"radius_um": 5, "index": [0, 0]})"), "out_of_range",
     "phase.mie.index[0]", "(0, 10]"},
    {"TemperatureWithIndex", MIE(R"({"radius_um": 5, "index": [1.5, 0], "temperature_c": 20})"),
     "invalid_value", "phase.mie.temperature_c", "without phase.mie.index"},
    {"TemperatureBoiling", MIE(R"({"radius_um": 5, "temperature_c": 120})"), "out_of_range",
     "phase.mie.temperature_c", "[0, 100], got 120 (liquid water at 1 atm)"},
};
#undef MIE

const ErrorCase kImageErrors[] = {
    {"NotObject", R"("image": 512)", "invalid_type", "image", ""},
    {"Unknown", R"("image": {"dpi": 72})", "unknown_field", "image.dpi", ""},
    {"WidthZero", R"("image": {"width": 0})", "out_of_range", "image.width", "[1, 4096], got 0"},
    {"WidthTooBig", R"("image": {"width": 4097})", "out_of_range", "image.width", ""},
    {"HeightNegative", R"("image": {"height": -1})", "out_of_range", "image.height", ""},
    {"HeightFraction", R"("image": {"height": 100.25})", "invalid_type", "image.height", ""},
    {"FormatBad", R"("image": {"format": "bmp"})", "invalid_value", "image.format",
     R"(one of "png", "exr", "jpeg", got "bmp")"},
    {"FormatCase", R"("image": {"format": "PNG"})", "invalid_value", "image.format", ""},
    {"BackgroundThree", R"("image": {"background": [0, 0, 0]})", "invalid_value",
     "image.background", "an array of 4 numbers"},
    {"BackgroundAlpha", R"("image": {"background": [0, 0, 0, 1.5]})", "out_of_range",
     "image.background[3]", "[0, 1]"},
    {"BackgroundRed", R"("image": {"background": [2e6, 0, 0, 1]})", "out_of_range",
     "image.background[0]", "[0, 1000000]"},
    {"BackgroundNegative", R"("image": {"background": [0, -1, 0, 1]})", "out_of_range",
     "image.background[1]", ""},
    {"ExposureZero", R"("image": {"exposure": 0})", "out_of_range", "image.exposure",
     "(0, 1000000]"},
    {"ExposureTooBig", R"("image": {"exposure": 1e7})", "out_of_range", "image.exposure", ""},
};

const ErrorCase kQualityErrors[] = {
    {"NotObject", R"("quality": "high")", "invalid_type", "quality", ""},
    {"Unknown", R"("quality": {"samples": 4})", "unknown_field", "quality.samples",
     "slices, light_resolution, precision, max_error"},
    {"SlicesZero", R"("quality": {"slices": 0})", "out_of_range", "quality.slices", "[1, 4096]"},
    {"SlicesTooMany", R"("quality": {"slices": 4097})", "out_of_range", "quality.slices", ""},
    {"SlicesFraction", R"("quality": {"slices": 2.5})", "invalid_type", "quality.slices", ""},
    {"LightResolutionSmall", R"("quality": {"light_resolution": 7})", "out_of_range",
     "quality.light_resolution", "[8, 2048]"},
    {"LightResolutionBig", R"("quality": {"light_resolution": 2049})", "out_of_range",
     "quality.light_resolution", ""},
    {"PrecisionBad", R"("quality": {"precision": "float64"})", "invalid_value", "quality.precision",
     R"("float32", "float16")"},
    {"MaxErrorZero", R"("quality": {"max_error": 0})", "out_of_range", "quality.max_error",
     "(0, 1]"},
    {"MaxErrorBig", R"("quality": {"max_error": 1.5})", "out_of_range", "quality.max_error", ""},
};

std::string case_name(const testing::TestParamInfo<ErrorCase>& info) { return info.param.name; }

INSTANTIATE_TEST_SUITE_P(Document, SceneErrors, testing::ValuesIn(kDocumentErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Volume, SceneErrors, testing::ValuesIn(kVolumeErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Camera, SceneErrors, testing::ValuesIn(kCameraErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Light, SceneErrors, testing::ValuesIn(kLightErrors), case_name);
INSTANTIATE_TEST_SUITE_P(TransferFunction, SceneErrors, testing::ValuesIn(kTransferFunctionErrors),
                         case_name);
INSTANTIATE_TEST_SUITE_P(Phase, SceneErrors, testing::ValuesIn(kPhaseErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Mie, SceneErrors, testing::ValuesIn(kMieErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Image, SceneErrors, testing::ValuesIn(kImageErrors), case_name);
INSTANTIATE_TEST_SUITE_P(Quality, SceneErrors, testing::ValuesIn(kQualityErrors), case_name);

TEST(SceneErrorsMore, TopLevelMustBeAnObject) {
  for (const char* text : {"[]", R"("scene")", "42", "null", "true"}) {
    EXPECT_TRUE(fails_with(parse_scene_text(text), "invalid_type", "",
                           "the scene document must be a JSON object"))
        << text;
  }
}

TEST(SceneErrorsMore, IdLengthLimit) {
  const std::string longest(128, 'a');
  EXPECT_EQ(parse_ok(R"({"volume": {"id": ")" + longest + R"("}})").volume.id, longest);
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"volume": {"id": ")" + longest + R"(b"}})"),
                         "invalid_value", "volume.id", "1 to 128 characters"));
}

TEST(SceneErrorsMore, PathLengthLimit) {
  const std::string longest(4096, 'p');
  EXPECT_EQ(parse_ok(R"({"volume": {"path": ")" + longest + R"("}})").volume.path, longest);
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"volume": {"path": ")" + longest + R"(q"}})"),
                         "invalid_value", "volume.path", "at most 4096"));
}

TEST(SceneErrorsMore, TooManyPoints) {
  json points = json::array();
  for (int i = 0; i < 257; ++i) points.push_back({{"value", i}});
  json doc = {{"volume", {{"builtin", "cloud"}}}, {"transfer_function", {{"points", points}}}};
  EXPECT_TRUE(
      fails_with(parse_scene(doc), "out_of_range", "transfer_function.points", "1 to 256 points"));
  doc["transfer_function"]["points"].erase(256);
  EXPECT_TRUE(parse_scene(doc).ok());
}

TEST(SceneErrorsMore, NonFiniteNumbersAreRejected) {
  // JSON text cannot spell NaN or Infinity, but a json built in code can.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const json volume = {{"builtin", "cloud"}};
  EXPECT_TRUE(fails_with(parse_scene({{"volume", volume}, {"camera", {{"fov_y_deg", nan}}}}),
                         "out_of_range", "camera.fov_y_deg", "got NaN"));
  EXPECT_TRUE(
      fails_with(parse_scene({{"volume", volume}, {"camera", {{"position", {inf, 0.0, 0.0}}}}}),
                 "out_of_range", "camera.position[0]", "got Infinity"));
  EXPECT_TRUE(
      fails_with(parse_scene({{"volume", volume}, {"light", {{"direction", {0.0, nan, 1.0}}}}}),
                 "out_of_range", "light.direction[1]", "finite"));
  EXPECT_TRUE(fails_with(
      parse_scene({{"volume", volume}, {"transfer_function", {{"points", {{{"value", -inf}}}}}}}),
      "out_of_range", "transfer_function.points[0].value", ""));
  EXPECT_TRUE(fails_with(parse_scene({{"volume", volume}, {"image", {{"width", inf}}}}),
                         "out_of_range", "image.width", ""));
  EXPECT_TRUE(fails_with(parse_scene({{"volume", volume}, {"phase", {{"g", nan}}}}), "out_of_range",
                         "phase.g", ""));
}

TEST(SceneErrorsMore, FirstErrorInDocumentOrderOfSectionsWins) {
  // Volume is checked before camera, camera before image.
  EXPECT_TRUE(fails_with(parse_scene_text(R"({"image": {"width": 0}, "camera": {"fov_y_deg": 0},
                                              "volume": {}})"),
                         "invalid_value", "volume"));
  EXPECT_TRUE(fails_with(parse_scene_text(document(R"("image": {"width": 0},
                                                      "camera": {"fov_y_deg": 0})")),
                         "out_of_range", "camera.fov_y_deg"));
}

}  // namespace
}  // namespace penumbra::protocol
