// make_frame_setup: box, camera basis, light, transfer function, defaults and the Mie phase
// table (DESIGN.md 1).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "penumbra/scene/frame_setup.h"
#include "shared_math.h"

namespace penumbra::scene {

using formats::Volume;
namespace {

Volume make_volume(std::array<int, 3> dims, std::array<double, 3> spacing = {1, 1, 1},
                   std::array<float, 2> range = {0.0f, 1.0f}) {
  Volume volume;
  volume.dims = dims;
  volume.spacing = spacing;
  volume.range = range;
  volume.values.assign(volume.voxel_count(), range[0]);
  return volume;
}

protocol::TfPoint point(double value, protocol::Vec3 color, double opacity, double g = 0.0) {
  return protocol::TfPoint{value, color, opacity, g};
}

TransferFunctionSetup three_point_tf() {
  TransferFunctionSetup tf;
  tf.points = {point(0.0, {0, 0, 0}, 0.0, -0.5), point(1.0, {1, 0.5, 0}, 0.8, 0.5),
               point(3.0, {0, 1, 1}, 0.2, 0.0)};
  return tf;
}

TEST(FrameSetup, BoxHalfLongestSideIsOne) {
  // Extent (64, 64, 16): x and y tie for the longest side.
  auto setup = make_frame_setup(protocol::Scene{}, make_volume({64, 32, 16}, {1, 2, 1}));
  ASSERT_TRUE(setup.ok()) << setup.error().message;
  EXPECT_DOUBLE_EQ(setup->box_half.x, 0.5);
  EXPECT_DOUBLE_EQ(setup->box_half.y, 0.5);
  EXPECT_DOUBLE_EQ(setup->box_half.z, 0.125);

  // Extent (40, 20, 10): the most voxels (z) is the shortest side once spacing counts.
  auto flat = make_frame_setup(protocol::Scene{}, make_volume({10, 20, 40}, {4, 1, 0.25}));
  ASSERT_TRUE(flat.ok());
  EXPECT_DOUBLE_EQ(flat->box_half.x, 0.5);
  EXPECT_DOUBLE_EQ(flat->box_half.y, 0.25);
  EXPECT_DOUBLE_EQ(flat->box_half.z, 0.125);
}

TEST(FrameSetup, WorldToTextureSpansOuterFaces) {
  auto setup = make_frame_setup(protocol::Scene{}, make_volume({64, 32, 16}, {1, 2, 1}));
  ASSERT_TRUE(setup.ok());
  const glm::dvec3 lo = world_to_texture(*setup, -setup->box_half);
  const glm::dvec3 hi = world_to_texture(*setup, setup->box_half);
  for (int i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(lo[i], 0.0);
    EXPECT_DOUBLE_EQ(hi[i], 1.0);
  }
}

TEST(FrameSetup, CameraBasisOrthonormalRightHanded) {
  protocol::Scene scene;
  scene.camera.position = {2.0, 1.5, 2.5};
  scene.camera.target = {0.1, -0.2, 0.3};
  scene.camera.up = {0.2, 1.0, -0.1};  // not perpendicular to the view: re-orthogonalized
  scene.image.width = 640;
  scene.image.height = 480;
  scene.camera.fov_y_deg = 40.0;
  auto setup = make_frame_setup(scene, make_volume({8, 8, 8}));
  ASSERT_TRUE(setup.ok()) << setup.error().message;
  const CameraSetup& c = setup->camera;
  EXPECT_NEAR(glm::length(c.forward), 1.0, 1e-12);
  EXPECT_NEAR(glm::length(c.right), 1.0, 1e-12);
  EXPECT_NEAR(glm::length(c.up), 1.0, 1e-12);
  EXPECT_NEAR(glm::dot(c.forward, c.right), 0.0, 1e-12);
  EXPECT_NEAR(glm::dot(c.forward, c.up), 0.0, 1e-12);
  EXPECT_NEAR(glm::dot(c.right, c.up), 0.0, 1e-12);
  // right x up = -forward: a right-handed frame looking down its -z axis.
  const glm::dvec3 back = glm::cross(c.right, c.up);
  EXPECT_NEAR(glm::length(back + c.forward), 0.0, 1e-12);
  const glm::dvec3 expected_forward = glm::normalize(glm::dvec3(-1.9, -1.7, -2.2));
  EXPECT_NEAR(glm::length(c.forward - expected_forward), 0.0, 1e-12);
  EXPECT_GT(glm::dot(c.up, glm::dvec3(0.2, 1.0, -0.1)), 0.0);  // up keeps the scene's sense
  EXPECT_NEAR(c.scale, std::tan(20.0 * M_PI / 180.0), 1e-12);
  EXPECT_DOUBLE_EQ(c.aspect, 640.0 / 480.0);
  EXPECT_EQ(c.projection, protocol::Projection::perspective);
}

TEST(FrameSetup, DefaultCameraLooksAtOriginWithWorldUp) {
  protocol::Scene scene;
  scene.camera.position = {0, 0, 3};
  auto setup = make_frame_setup(scene, make_volume({8, 8, 8}));
  ASSERT_TRUE(setup.ok());
  EXPECT_NEAR(glm::length(setup->camera.forward - glm::dvec3(0, 0, -1)), 0.0, 1e-15);
  EXPECT_NEAR(glm::length(setup->camera.right - glm::dvec3(1, 0, 0)), 0.0, 1e-15);
  EXPECT_NEAR(glm::length(setup->camera.up - glm::dvec3(0, 1, 0)), 0.0, 1e-15);
}

TEST(FrameSetup, OrthographicScaleIsHalfHeight) {
  protocol::Scene scene;
  scene.camera.projection = protocol::Projection::orthographic;
  scene.camera.height = 1.8;
  auto setup = make_frame_setup(scene, make_volume({8, 8, 8}));
  ASSERT_TRUE(setup.ok());
  EXPECT_EQ(setup->camera.projection, protocol::Projection::orthographic);
  EXPECT_DOUBLE_EQ(setup->camera.scale, 0.9);
}

TEST(FrameSetup, DegenerateCameraIsAnError) {
  protocol::Scene scene;
  scene.camera.position = {0, 2, 0};
  scene.camera.up = {0, 1, 0};  // parallel to the view direction
  auto setup = make_frame_setup(scene, make_volume({8, 8, 8}));
  ASSERT_FALSE(setup.ok());
  EXPECT_EQ(setup.error().field, "camera.up");
  scene.camera.position = scene.camera.target;
  EXPECT_EQ(make_frame_setup(scene, make_volume({8, 8, 8})).error().field, "camera.target");
}

TEST(FrameSetup, LightNormalizedAndRadiance) {
  protocol::Scene scene;
  scene.light.direction = {0.0, 3.0, 4.0};
  scene.light.color = {1.0, 0.5, 0.25};
  scene.light.intensity = 2.0;
  scene.light.ambient = 0.1;
  auto setup = make_frame_setup(scene, make_volume({8, 8, 8}));
  ASSERT_TRUE(setup.ok());
  EXPECT_NEAR(glm::length(setup->light.direction - glm::dvec3(0.0, 0.6, 0.8)), 0.0, 1e-15);
  EXPECT_EQ(setup->light.radiance, glm::dvec3(2.0, 1.0, 0.5));
  EXPECT_DOUBLE_EQ(setup->light.ambient, 0.1);
  EXPECT_TRUE(setup->light.enabled());
  scene.light.intensity = 0.0;
  EXPECT_FALSE(make_frame_setup(scene, make_volume({8, 8, 8}))->light.enabled());
}

// A point or spot light: its position, the softening of its falloff (half the smallest voxel),
// its cone's cosines, and its direction toward it from the box centre.
TEST(FrameSetup, PointAndSpotLights) {
  protocol::Scene scene;
  scene.light.type = "spot";
  scene.light.position = {0.0, 2.0, 0.0};
  scene.light.direction = {0.0, 1.0, 0.0};  // as the parser sets it
  scene.light.target = {0.0, 0.0, 0.0};
  scene.light.cone_angle_deg = 60.0;
  scene.light.cone_softness = 0.5;
  auto setup = make_frame_setup(scene, make_volume({16, 32, 8}));
  ASSERT_TRUE(setup.ok());
  const LightSetup& l = setup->light;
  EXPECT_TRUE(l.positional);
  EXPECT_EQ(l.position, glm::dvec3(0.0, 2.0, 0.0));
  EXPECT_DOUBLE_EQ(l.min_distance, 0.5 / 32.0);
  EXPECT_NEAR(glm::length(l.spot_axis - glm::dvec3(0.0, -1.0, 0.0)), 0.0, 1e-15);
  EXPECT_NEAR(l.cos_outer, std::cos(30.0 * M_PI / 180.0), 1e-12);
  EXPECT_NEAR(l.cos_inner, std::cos(15.0 * M_PI / 180.0), 1e-12);
  EXPECT_EQ(l.falloff, shared::f64::PEN_POINT_INVERSE_SQUARE);
  scene.light.type = "point";
  setup = make_frame_setup(scene, make_volume({8, 8, 8}));
  ASSERT_TRUE(setup.ok());
  EXPECT_EQ(setup->light.cos_outer, -2.0);  // no cone
  scene.light.type = "directional";
  EXPECT_FALSE(make_frame_setup(scene, make_volume({8, 8, 8}))->light.positional);
}

// The falloff's mean over a straight piece (point_light.glsl) against the integral of
// 1 / (r^2 + r_min^2) by fine quadrature: pieces far from the light, through it, next to it,
// short and long, in double and in the shaders' float.
TEST(PointLightMath, FalloffMeanIsTheIntegralOverThePiece) {
  namespace f64 = shared::f64;
  namespace f32 = shared::f32;
  const double r_min2 = 1e-4;
  struct Piece {
    glm::dvec3 w;  // light minus the piece's origin
    double ta, tb;
  };
  const glm::dvec3 d = glm::normalize(glm::dvec3(0.3, -0.2, 0.93));
  for (const Piece& p :
       {Piece{{0.4, 0.9, 0.8}, 0.0, 0.05}, Piece{{0.4, 0.9, 0.8}, 0.2, 1.4},
        Piece{0.5 * d, 0.0, 1.0}, Piece{0.5 * d + glm::dvec3(0.003, 0, 0), 0.45, 0.52},
        Piece{{2.0, -1.0, 0.5}, 0.1, 0.1001}, Piece{{0.0, 0.02, 0.0}, -0.3, 0.3}}) {
    const int n = 200000;
    double sum = 0.0, moment = 0.0;
    for (int i = 0; i < n; ++i) {
      const double t = p.ta + (i + 0.5) * (p.tb - p.ta) / n;
      const glm::dvec3 r = p.w - t * d;
      const double f =
          f64::pen_point_falloff(glm::dot(r, r), r_min2, f64::PEN_POINT_INVERSE_SQUARE);
      sum += f;
      moment += f * t;
    }
    const double want = sum / n;
    // The falloff's centroid along the piece, where the direction to the light is taken (a piece
    // shorter than B/16 takes its middle: off by at most about len / 96).
    const glm::dvec2 piece =
        f64::pen_point_falloff_piece(p.w, d, p.ta, p.tb, r_min2, f64::PEN_POINT_INVERSE_SQUARE);
    EXPECT_NEAR(piece.y, moment / sum, (p.tb - p.ta) / 96.0) << p.ta << " " << p.tb;
    const double got =
        f64::pen_point_falloff_mean(p.w, d, p.ta, p.tb, r_min2, f64::PEN_POINT_INVERSE_SQUARE);
    const double single =
        f32::pen_point_falloff_mean(glm::vec3(p.w), glm::vec3(d), float(p.ta), float(p.tb),
                                    float(r_min2), f32::PEN_POINT_INVERSE_SQUARE);
    EXPECT_NEAR(got / want, 1.0, 4e-4) << p.ta << " " << p.tb;
    EXPECT_NEAR(single / want, 1.0, 2e-3) << p.ta << " " << p.tb;
    EXPECT_EQ(f64::pen_point_falloff_mean(p.w, d, p.ta, p.tb, r_min2, 0), 1.0);  // "none"
  }
}

// The cone: 1 inside its unfaded part, 0 beyond its rim, smoothstep between; a hard rim; none.
TEST(PointLightMath, SpotFactor) {
  namespace f64 = shared::f64;
  const double outer = std::cos(0.5), inner = std::cos(0.25);
  EXPECT_EQ(f64::pen_spot_factor(1.0, outer, inner), 1.0);
  EXPECT_EQ(f64::pen_spot_factor(std::cos(0.2), outer, inner), 1.0);
  EXPECT_EQ(f64::pen_spot_factor(std::cos(0.6), outer, inner), 0.0);
  EXPECT_NEAR(f64::pen_spot_factor(0.5 * (outer + inner), outer, inner), 0.5, 1e-12);
  EXPECT_EQ(f64::pen_spot_factor(std::cos(0.49), outer, outer), 1.0);
  EXPECT_EQ(f64::pen_spot_factor(std::cos(0.51), outer, outer), 0.0);
  EXPECT_EQ(f64::pen_spot_factor(-1.0, -2.0, -2.0), 1.0);  // a point light
}

TEST(FrameSetup, OpacityUnitDistanceDefaultAndExplicit) {
  protocol::Scene scene;
  auto setup = make_frame_setup(scene, make_volume({64, 200, 16}, {3, 1, 1}));
  ASSERT_TRUE(setup.ok());
  EXPECT_DOUBLE_EQ(setup->tf.opacity_unit_distance, 1.0 / 200.0);
  scene.transfer_function.opacity_unit_distance = 0.02;
  EXPECT_DOUBLE_EQ(make_frame_setup(scene, make_volume({64, 200, 16}))->tf.opacity_unit_distance,
                   0.02);
}

TEST(FrameSetup, CopiesPhaseImageQualityAndTf) {
  protocol::Scene scene;
  scene.phase.model = protocol::PhaseModel::hg;
  scene.phase.g = -0.3;
  scene.phase.g_source = protocol::GSource::one_minus_alpha;
  scene.image.width = 300;
  scene.image.format = protocol::ImageFormat::exr;
  scene.quality.slices = 77;
  // Given out of order: the setup sorts by value.
  scene.transfer_function.points = {point(5.0, {1, 1, 1}, 0.5), point(1.0, {0, 0, 0}, 0.1)};
  auto setup = make_frame_setup(scene, make_volume({8, 8, 8}));
  ASSERT_TRUE(setup.ok());
  EXPECT_DOUBLE_EQ(setup->phase.g, -0.3);
  EXPECT_EQ(setup->phase.g_source, protocol::GSource::one_minus_alpha);
  EXPECT_EQ(setup->image.width, 300);
  EXPECT_EQ(setup->image.format, protocol::ImageFormat::exr);
  EXPECT_EQ(setup->quality.slices, 77);
  ASSERT_EQ(setup->tf.points.size(), 2u);
  EXPECT_EQ(setup->tf.points[0].value, 1.0);
  EXPECT_EQ(setup->tf.points[1].value, 5.0);
}

// A cheap Mie phase (10 wavelengths, 64 entries): computed in milliseconds.
protocol::Scene cheap_mie_scene(double hg_weight = 0.0) {
  protocol::Scene scene;
  scene.phase.model = protocol::PhaseModel::mie;
  scene.phase.mie.source = protocol::MieSource::parameters;
  scene.phase.mie.radius_um = 1.0;
  scene.phase.mie.wavelengths = 10;
  scene.phase.mie.table_size = 64;
  scene.phase.hg_weight = hg_weight;
  return scene;
}

TEST(FrameSetup, MieResolvesARenormalizedRgbTable) {
  auto setup = make_frame_setup(cheap_mie_scene(0.25), make_volume({8, 8, 8}));
  ASSERT_TRUE(setup.ok()) << setup.error().message;
  ASSERT_NE(setup->phase_table, nullptr);
  const mie::GpuPhaseTable& table = *setup->phase_table;
  EXPECT_EQ(table.size, 64);
  ASSERT_EQ(table.rgb.size(), 3u * 64u);
  for (int c = 0; c < 3; ++c) {
    float peak = 0.0f;
    for (int i = 0; i < table.size; ++i) peak = std::max(peak, table.rgb[3 * i + c]);
    EXPECT_EQ(peak, 1.0f) << "channel " << c;  // renormalized
    EXPECT_GT(table.to_normalized[c], 1.0 / (4.0 * M_PI)) << "forward-peaked: peak > 1/4pi";
  }
  EXPECT_EQ(table.key.rfind("mie-v1 ", 0), 0u) << table.key;
  EXPECT_DOUBLE_EQ(setup->phase_table_weight, 0.75);
}

TEST(FrameSetup, OtherModelsHaveNoTable) {
  for (auto model : {protocol::PhaseModel::hg, protocol::PhaseModel::isotropic}) {
    protocol::Scene scene;
    scene.phase.model = model;
    auto setup = make_frame_setup(scene, make_volume({4, 4, 4}));
    ASSERT_TRUE(setup.ok());
    EXPECT_EQ(setup->phase_table, nullptr);
  }
}

TEST(FrameSetup, MieTableIdWithoutAStoreIsAnError) {
  protocol::Scene scene;
  scene.phase.model = protocol::PhaseModel::mie;
  scene.phase.mie.source = protocol::MieSource::table;
  scene.phase.mie.table = std::string(64, 'a');
  auto setup = make_frame_setup(scene, make_volume({4, 4, 4}));
  ASSERT_FALSE(setup.ok());
  EXPECT_EQ(setup.error().code, "unsupported");
  EXPECT_EQ(setup.error().field, "phase.mie.table");
  EXPECT_NE(setup.error().message.find("store"), std::string::npos);
}

TEST(FrameSetup, MieOverTheBudgetNamesTheSceneField) {
  protocol::Scene scene = cheap_mie_scene();
  scene.phase.mie.radius_um = 5000.0;  // x ~ 1.6e5 at 200 nm
  scene.phase.mie.wavelengths = 2000;
  scene.phase.mie.table_size = 16384;
  auto setup = make_frame_setup(scene, make_volume({4, 4, 4}));
  ASSERT_FALSE(setup.ok());
  EXPECT_EQ(setup.error().code, "too_expensive");
  EXPECT_EQ(setup.error().field, "phase.mie.wavelengths");
}

TEST(TransferFunction, ExactAtPoints) {
  const TransferFunctionSetup tf = three_point_tf();
  for (const protocol::TfPoint& p : tf.points) {
    const TfSample s = tf.evaluate(p.value);
    EXPECT_EQ(s.opacity, p.opacity) << "value " << p.value;
    EXPECT_EQ(s.g, p.g);
    EXPECT_EQ(s.color, glm::dvec3(p.color[0], p.color[1], p.color[2]));
  }
}

TEST(TransferFunction, LinearBetweenPoints) {
  const TransferFunctionSetup tf = three_point_tf();
  const TfSample quarter = tf.evaluate(0.25);
  EXPECT_DOUBLE_EQ(quarter.opacity, 0.2);
  EXPECT_DOUBLE_EQ(quarter.g, -0.25);
  EXPECT_NEAR(glm::length(quarter.color - glm::dvec3(0.25, 0.125, 0.0)), 0.0, 1e-15);
  const TfSample two = tf.evaluate(2.0);  // halfway between 1 and 3
  EXPECT_DOUBLE_EQ(two.opacity, 0.5);
  EXPECT_DOUBLE_EQ(two.g, 0.25);
  EXPECT_NEAR(glm::length(two.color - glm::dvec3(0.5, 0.75, 0.5)), 0.0, 1e-15);
}

// The albedo scales the colour the medium scatters with, interpolated as the product: the
// scattering albedo albedo * color is piecewise linear (protocol::TfPoint::albedo).
TEST(TransferFunction, AlbedoScalesTheScatteringColour) {
  TransferFunctionSetup tf;
  protocol::TfPoint a = point(0.0, {1.0, 0.5, 0.25}, 0.1), b = point(1.0, {1.0, 1.0, 1.0}, 0.3);
  a.albedo = 0.5;
  b.albedo = 0.9;
  tf.points = {a, b};
  EXPECT_EQ(tf.evaluate(0.0).color, glm::dvec3(0.5, 0.25, 0.125));
  EXPECT_EQ(tf.evaluate(1.0).color, glm::dvec3(0.9));
  const TfSample half = tf.evaluate(0.5);
  EXPECT_NEAR(glm::length(half.color - glm::dvec3(0.7, 0.575, 0.5125)), 0.0, 1e-15);
  EXPECT_DOUBLE_EQ(half.opacity, 0.2);  // extinction is the opacity's alone
}

TEST(TransferFunction, ConstantBeyondEnds) {
  const TransferFunctionSetup tf = three_point_tf();
  EXPECT_EQ(tf.evaluate(-10.0).opacity, 0.0);
  EXPECT_EQ(tf.evaluate(-10.0).g, -0.5);
  EXPECT_EQ(tf.evaluate(1e9).opacity, 0.2);
  EXPECT_EQ(tf.evaluate(1e9).color, glm::dvec3(0, 1, 1));
  EXPECT_EQ(tf.evaluate(std::nan("")).opacity, 0.0);  // NaN takes the first point, no NaN out
}

TEST(TransferFunction, SinglePointIsConstant) {
  TransferFunctionSetup tf;
  tf.points = {point(2.0, {0.5, 0.5, 0.5}, 0.3)};
  EXPECT_EQ(tf.evaluate(-1.0).opacity, 0.3);
  EXPECT_EQ(tf.evaluate(2.0).opacity, 0.3);
  EXPECT_EQ(tf.evaluate(9.0).opacity, 0.3);
  EXPECT_EQ(tf.max_opacity(0.0, 1.0), 0.3);
}

TEST(TransferFunction, MaxOpacityExact) {
  const TransferFunctionSetup tf = three_point_tf();
  EXPECT_EQ(tf.max_opacity(0.0, 3.0), 0.8);  // interior control point
  EXPECT_EQ(tf.max_opacity(0.5, 2.0), 0.8);
  EXPECT_DOUBLE_EQ(tf.max_opacity(0.0, 0.5), 0.4);  // rising segment: the upper end
  EXPECT_DOUBLE_EQ(tf.max_opacity(2.0, 3.0), 0.5);  // falling segment: the lower end
  EXPECT_DOUBLE_EQ(tf.max_opacity(2.0, 2.0), 0.5);  // a single value
  EXPECT_EQ(tf.max_opacity(-5.0, -1.0), 0.0);       // beyond the first point
  EXPECT_EQ(tf.max_opacity(4.0, 9.0), 0.2);         // beyond the last point
  EXPECT_EQ(tf.max_opacity(3.0, 0.0), 0.8);         // reversed bounds
  // Brute-force check on a fine grid never exceeds the exact maximum, and gets close to it.
  const double lo = 0.3, hi = 2.7;
  double sampled = 0.0;
  for (int i = 0; i <= 2400; ++i)
    sampled = std::max(sampled, tf.evaluate(lo + (hi - lo) * i / 2400).opacity);
  EXPECT_LE(sampled, tf.max_opacity(lo, hi));
  EXPECT_NEAR(sampled, tf.max_opacity(lo, hi), 1e-12);
}

TEST(TransferFunction, DefaultRampOverRange) {
  const auto points = default_transfer_function(make_volume({8, 8, 8}, {1, 1, 1}, {-2.0f, 6.0f}));
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[0].value, -2.0);
  EXPECT_EQ(points[0].opacity, 0.0);
  EXPECT_EQ(points[1].value, 6.0);
  EXPECT_EQ(points[1].opacity, 0.05);
  for (const auto& p : points) {
    EXPECT_EQ(p.color, (protocol::Vec3{1, 1, 1}));
    EXPECT_EQ(p.g, 0.0);
  }
  auto setup =
      make_frame_setup(protocol::Scene{}, make_volume({8, 8, 8}, {1, 1, 1}, {-2.0f, 6.0f}));
  ASSERT_TRUE(setup.ok());
  EXPECT_DOUBLE_EQ(setup->tf.evaluate(2.0).opacity, 0.025);
}

// A low-resolution copy (or a box-averaged volume) stands in for its full volume: averaging
// narrows the value range (a CT's 3205 became its copy's 3067), but the scene is the full
// volume's, so the default ramp, the default opacity unit distance and the surface
// gradient's unit are the full volume's.
TEST(TransferFunction, ACopyTakesItsFullVolumesConventions) {
  const Volume copy = make_volume({32, 32, 16}, {2, 2, 2}, {0.0f, 3067.0f});
  const FullVolume full{{64, 64, 32}, {0.0f, 3205.0f}};
  protocol::Scene scene;
  protocol::Surface surface;
  surface.weight = 0.5;
  surface.gradient = 0.2;
  scene.surface = surface;
  auto standing = make_frame_setup(scene, copy, nullptr, nullptr, &full);
  ASSERT_TRUE(standing.ok());
  ASSERT_EQ(standing->tf.points.size(), 2u);
  EXPECT_EQ(standing->tf.points[1].value, 3205.0);
  EXPECT_DOUBLE_EQ(standing->tf.opacity_unit_distance, 1.0 / 64.0);
  Volume whole = make_volume({64, 64, 32}, {1, 1, 1}, {0.0f, 3205.0f});
  auto own = make_frame_setup(scene, whole);
  ASSERT_TRUE(own.ok());
  EXPECT_DOUBLE_EQ(standing->surface.inv_gradient, own->surface.inv_gradient);
  // Without it, the copy's own range.
  auto alone = make_frame_setup(scene, copy);
  ASSERT_TRUE(alone.ok());
  EXPECT_EQ(alone->tf.points[1].value, 3067.0);
}

TEST(TransferFunction, DefaultForConstantVolume) {
  const auto points = default_transfer_function(make_volume({4, 4, 4}, {1, 1, 1}, {1.0f, 1.0f}));
  ASSERT_EQ(points.size(), 1u);
  EXPECT_EQ(points[0].value, 1.0);
  EXPECT_EQ(points[0].opacity, 0.05);
  auto setup = make_frame_setup(protocol::Scene{}, make_volume({4, 4, 4}, {1, 1, 1}, {1.0f, 1.0f}));
  ASSERT_TRUE(setup.ok());
  EXPECT_EQ(setup->tf.evaluate(1.0).opacity, 0.05);
  EXPECT_EQ(setup->tf.max_opacity(0.0, 2.0), 0.05);
}

}  // namespace
}  // namespace penumbra::scene
