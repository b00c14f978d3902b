// The CPU reference integrator against closed-form solutions of the DESIGN.md radiance
// integral for a homogeneous box, plus its limits (opaque, empty, degenerate light angles),
// trilinear sampling, the pixel grid, and tabulated (mie) phase functions per channel.
//
// The slab: a 16^3 volume of 1.0 on the box [-0.5, 0.5]^3, a one-point transfer function
// (colour c, opacity a per u = 1/16 world units), an orthographic camera at z = 2 looking down
// -z. Every ray crosses depth D = 1 of constant extinction sigma = -ln(1 - a) / u, optical depth
// tau = sigma D. With s the depth below the front face z = 0.5, T_eye(s) = e^{-sigma s}.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>

#include "penumbra/reference/reference.h"
#include "shared_math.h"

namespace {

namespace ref = penumbra::reference;
namespace formats = penumbra::formats;
namespace scene = penumbra::scene;
namespace protocol = penumbra::protocol;
namespace sm = penumbra::shared::f64;

constexpr int kSide = 9;                  // image side, pixels
constexpr double kOrthoHalfHeight = 0.4;  // world units: every ray stays inside the box
constexpr double kUnit = 1.0 / 16.0;      // opacity_unit_distance = one voxel, world units
constexpr double kOpacity = 0.1;          // per kUnit
const glm::dvec3 kColor(0.9, 0.6, 0.3);
const double kSigma = -std::log(1.0 - kOpacity) / kUnit;  // 1.686 per world unit
const double kTau = kSigma * 1.0;                         // depth D = 1

formats::Volume constant_volume(int n, float value) {
  formats::Volume v;
  v.dims = {n, n, n};
  v.values.assign(v.voxel_count(), value);
  v.range = {value, value};
  return v;
}

scene::FrameSetup slab_setup(double opacity = kOpacity) {
  scene::FrameSetup f;
  f.box_half = glm::dvec3(0.5);
  f.camera.projection = protocol::Projection::orthographic;
  f.camera.position = {0, 0, 2};
  f.camera.forward = {0, 0, -1};
  f.camera.right = {1, 0, 0};
  f.camera.up = {0, 1, 0};
  f.camera.scale = kOrthoHalfHeight;
  f.camera.aspect = 1.0;
  f.light.radiance = glm::dvec3(0.0);
  f.light.ambient = 0.0;
  f.tf.points = {protocol::TfPoint{1.0, {kColor.r, kColor.g, kColor.b}, opacity, 0.0}};
  f.tf.opacity_unit_distance = kUnit;
  f.phase.model = protocol::PhaseModel::isotropic;
  f.phase.normalization = protocol::Normalization::renormalized;
  f.image.width = f.image.height = kSide;
  f.image.background = {0, 0, 0, 0};
  return f;
}

void light(scene::FrameSetup& f, glm::dvec3 direction, double radiance) {
  f.light.direction = glm::normalize(direction);
  f.light.radiance = glm::dvec3(radiance);
}

// World x of pixel column px (orthographic: x = ndc_x * half height * aspect).
double pixel_world_x(int px) { return (2.0 * (px + 0.5) / kSide - 1.0) * kOrthoHalfHeight; }

double relative_error(double value, double expected) {
  return std::abs(value - expected) / std::abs(expected);
}

// Largest relative error of rgb over a few pixels against expected(px) * kColor.
template <class Expected>
double max_rgb_error(const scene::FrameSetup& f, const ref::Options& options, Expected expected) {
  const formats::Volume volume = constant_volume(16, 1.0f);
  double worst = 0.0;
  for (int px : {0, 4, 8}) {
    for (int py : {0, 4, 8}) {
      const glm::dvec4 c = ref::trace_pixel(f, volume, px, py, options);
      for (int k = 0; k < 3; ++k)
        worst = std::max(worst, relative_error(c[k], expected(px) * kColor[k]));
    }
  }
  return worst;
}

// 1. Light off, ambient A: L = int_0^D e^{-sigma s} sigma A c ds = A c (1 - e^{-tau}),
// alpha = 1 - e^{-tau}. The midpoint rule telescopes to this exactly for constant sigma.
TEST(Reference, AmbientOnlySlab) {
  scene::FrameSetup f = slab_setup();
  f.light.ambient = 0.7;
  const double expected = 0.7 * (1.0 - std::exp(-kTau));
  EXPECT_LT(max_rgb_error(f, {}, [&](int) { return expected; }), 1e-12);
  const glm::dvec4 c = ref::trace_pixel(f, constant_volume(16, 1.0f), 4, 4, {});
  EXPECT_NEAR(c.a, 1.0 - std::exp(-kTau), 1e-12);

  // The premultiplied background shows through the remaining transmittance e^{-tau}.
  f.image.background = {0.2, 0.1, 0.05, 0.5};
  const glm::dvec4 b = ref::trace_pixel(f, constant_volume(16, 1.0f), 4, 4, {});
  EXPECT_NEAR(b.r, expected * kColor.r + std::exp(-kTau) * 0.2, 1e-12);
  EXPECT_NEAR(b.a, (1.0 - std::exp(-kTau)) + std::exp(-kTau) * 0.5, 1e-12);
}

// 2. Light behind the viewer, direction (0,0,1) (theta = 180 deg), isotropic renormalized p = 1,
// radiance E. The light crosses depth s to reach the sample: T_light = e^{-sigma s}, so
// L = c E int_0^D sigma e^{-2 sigma s} ds = c E (1 - e^{-2 tau}) / 2. Each step is integrated
// in closed form for its extinction with the light's optical depth at its ends (slab.glsl),
// which in a constant medium is exact at any step (a midpoint rule would be off by
// (sigma h)^2 / 8 = 8.7e-5 at h = 1/64).
TEST(Reference, LightBehindViewerSlab) {
  scene::FrameSetup f = slab_setup();
  light(f, {0, 0, 1}, 2.0);
  auto expected = [](int) { return 2.0 * (1.0 - std::exp(-2.0 * kTau)) / 2.0; };
  for (double step : {0.125, 0.25, 4.0})
    EXPECT_LT(max_rgb_error(f, {.step_voxels = step}, expected), 1e-12) << "step " << step;
}

// 3. Light behind the volume, direction (0,0,-1) (theta = 0, forward scattering). The light
// crosses D - s: L = c E p int_0^D sigma e^{-sigma s} e^{-sigma (D - s)} ds = c E p tau e^{-tau}.
TEST(Reference, LightBehindVolumeSlab) {
  const double e = 1.5;
  struct Case {
    protocol::PhaseModel model;
    protocol::Normalization normalization;
    double p;  // phase value at theta = 0, g = 0.6
  };
  const double g = 0.6;
  const Case cases[] = {
      {protocol::PhaseModel::isotropic, protocol::Normalization::renormalized, 1.0},
      {protocol::PhaseModel::isotropic, protocol::Normalization::normalized,
       1.0 / (4.0 * std::numbers::pi)},
      {protocol::PhaseModel::hg, protocol::Normalization::renormalized, 1.0},
      // G(0, g) = (1 - g^2) / (4 pi (1 - g)^3) = 10 / (4 pi) at g = 0.6 (RTVG eq. 6.1).
      {protocol::PhaseModel::hg, protocol::Normalization::normalized,
       (1.0 - g * g) / (4.0 * std::numbers::pi * std::pow(1.0 - g, 3))},
  };
  for (const Case& c : cases) {
    scene::FrameSetup f = slab_setup();
    light(f, {0, 0, -1}, e);
    f.phase.model = c.model;
    f.phase.normalization = c.normalization;
    f.phase.g = g;
    auto expected = [&](int) { return e * c.p * kTau * std::exp(-kTau); };
    // Exact at any step (a midpoint rule: tau e^{-tau} sinh(x)/x, x = sigma h / 2).
    for (double step : {0.125, 0.25, 4.0})
      EXPECT_LT(max_rgb_error(f, {.step_voxels = step}, expected), 1e-12 * e * c.p)
          << "p = " << c.p << " step " << step;
  }
}

// 4. Light from the side, direction (1,0,0) (theta = 90 deg). At pixel world x the light
// crosses 0.5 - x at every depth: L = c E e^{-sigma (0.5 - x)} (1 - e^{-tau}) p(cos = 0), exact
// for the midpoint rule. HG renormalized at 90 deg: ((1 - g)^2 / (1 + g^2))^1.5.
TEST(Reference, SideLightSlab) {
  const double e = 1.0, g = 0.6;
  scene::FrameSetup f = slab_setup();
  light(f, {1, 0, 0}, e);
  f.phase.model = protocol::PhaseModel::hg;
  f.phase.g = g;
  const double p = std::pow((1.0 - g) * (1.0 - g) / (1.0 + g * g), 1.5);
  auto expected = [&](int px) {
    return e * std::exp(-kSigma * (0.5 - pixel_world_x(px))) * (1.0 - std::exp(-kTau)) * p;
  };
  EXPECT_LT(max_rgb_error(f, {}, expected), 1e-10);

  // g from the transfer function and from 1 - a: the same closed form with that g.
  f.phase.g_source = protocol::GSource::transfer_function;
  f.tf.points[0].g = g;
  EXPECT_LT(max_rgb_error(f, {}, expected), 1e-10);
  f.phase.g_source = protocol::GSource::one_minus_alpha;
  f.phase.g = 0.0;
  f.tf.points[0].opacity = 1.0 - g;  // a = 0.4 changes sigma: compare with the phase only
  f.light.direction = {0, 0, -1};    // theta = 0: renormalized p = 1 for any g
  const double sigma = -std::log(g) / kUnit;
  auto forward = [&](int) { return e * sigma * std::exp(-sigma); };
  EXPECT_LT(max_rgb_error(f, {.step_voxels = 0.0625}, forward), 1e-4);
}

// Perspective: the centre pixel of an odd image looks straight down the forward axis.
TEST(Reference, PerspectiveCentreRayMatchesSlab) {
  scene::FrameSetup f = slab_setup();
  f.camera.projection = protocol::Projection::perspective;
  f.camera.scale = std::tan(0.5 * 30.0 * std::numbers::pi / 180.0);
  f.light.ambient = 1.0;
  const glm::dvec4 c = ref::trace_pixel(f, constant_volume(16, 1.0f), 4, 4, {});
  EXPECT_NEAR(c.r, kColor.r * (1.0 - std::exp(-kTau)), 1e-12);
  EXPECT_NEAR(c.a, 1.0 - std::exp(-kTau), 1e-12);
}

// 6. A graded skin: empty above, then over four voxels the opacity ramps from 0 to 1 (the
// extinction grows without bound, as at a CT preset's bone edge), opaque below. The medium is
// plane-parallel, so below any depth the light's optical depth is mu / mu0 times the eye's
// whatever the profile sigma(z): L = c E int e^{-tau} e^{-tau mu / mu0} dtau = c E mu0 /
// (mu0 + mu), the Lommel-Seeliger limit, for an eye looking straight down (mu = 1) and a
// light at mu0 = 0.8. In the skin the extinction changes by orders of magnitude within one
// step of bounded optical depth, and an eye ray and the shadow rays from its steps cross it in
// differently placed steps. Each step's depth by its middle sample was off by 2.6e-3 at half a
// voxel (4.0e-4 at a quarter); by Simpson's rule over its three samples, 2.3e-4, 6.5e-5 and
// 1.2e-5 at 1/2, 1/4 and 1/8 voxel. (On the MRI under a bone preset, whose skin is not plane,
// the middle sample's error did not shrink with the step at all: pixels moved by +-5% from one
// step to the next, down to 1/64 voxel.)
TEST(Reference, GradedSkinMeetsTheLommelSeeligerLimit) {
  const int n = 32;
  formats::Volume v;
  v.dims = {n, n, n};
  v.values.resize(v.voxel_count());
  for (int z = 0; z < n; ++z)
    for (int i = 0; i < n * n; ++i) v.values[std::size_t(z) * n * n + i] = float(n - 1 - z);
  v.range = {0.0f, float(n - 1)};
  scene::FrameSetup f = slab_setup();
  f.tf.points = {protocol::TfPoint{8.0, {kColor.r, kColor.g, kColor.b}, 0.0, 0.0},
                 protocol::TfPoint{12.0, {kColor.r, kColor.g, kColor.b}, 1.0, 0.0}};
  f.tf.opacity_unit_distance = 1.0 / n;
  light(f, {0.6, 0.0, 0.8}, 1.5);
  const double expected = 1.5 * 0.8 / (0.8 + 1.0);
  double previous = 1.0;
  for (double step : {0.5, 0.25, 0.125}) {
    double worst = 0.0;
    // Columns whose shadow rays leave through the top face (x + 0.75 depth < 0.5).
    for (int px : {0, 2, 4})
      for (int py : {0, 4, 8}) {
        const glm::dvec4 c = ref::trace_pixel(f, v, px, py, {.step_voxels = step});
        for (int k = 0; k < 3; ++k)
          worst = std::max(worst, relative_error(c[k], expected * kColor[k]));
        EXPECT_NEAR(c.a, 1.0, 1e-9);
      }
    std::printf("    step %.3f voxel: worst relative error %.2e\n", step, worst);
    EXPECT_LT(worst, 5e-4) << "step " << step;
    EXPECT_LT(worst, previous * 0.75 + 1e-6) << "step " << step << ": no convergence";
    previous = worst;
  }
}

// Opacity 1 is infinite extinction: alpha exactly 1, finite radiance, whatever the light.
// Opacity 0 is empty: the background, exactly. Light along +-view with |g| at the clamp.
TEST(Reference, LimitsStayFinite) {
  const formats::Volume volume = constant_volume(16, 1.0f);
  const glm::dvec3 directions[] = {{0, 0, 1}, {0, 0, -1}, {1, 0, 0}, {0.3, -0.4, 0.866}};
  for (double opacity : {0.0, 1e-9, 0.5, 1.0 - 1e-12, 1.0}) {
    for (glm::dvec3 direction : directions) {
      for (double g : {-0.9999, 0.0, 0.9999, 1.0}) {
        scene::FrameSetup f = slab_setup(opacity);
        light(f, direction, 3.0);
        f.light.ambient = 0.25;
        f.phase.model = protocol::PhaseModel::hg;
        f.phase.g = g;
        f.image.background = {0.1, 0.2, 0.3, 0.4};
        for (auto normalization :
             {protocol::Normalization::renormalized, protocol::Normalization::normalized}) {
          f.phase.normalization = normalization;
          const glm::dvec4 c = ref::trace_pixel(f, volume, 4, 4, {});
          for (int k = 0; k < 4; ++k) ASSERT_TRUE(std::isfinite(c[k])) << opacity << " " << g;
          if (opacity == 1.0) {
            EXPECT_EQ(c.a, 1.0);
          }
          if (opacity == 0.0) {
            EXPECT_EQ(c, glm::dvec4(0.1, 0.2, 0.3, 0.4));
          }
        }
      }
    }
  }
}

// ---- Tabulated (mie) phase functions --------------------------------------------------------
// On the slab with the orthographic camera every ray has d = (0, 0, -1), so the light
// direction (sin t, 0, -cos t) gives theta = t for every pixel, and the phase value is one
// constant per channel along each ray: radiance is linear in it. So a mie frame must equal an
// isotropic or HG frame scaled per channel by the phase ratio.

// A table of `size` entries holding renormalized(theta(u_i)) per channel, as server/mie
// builds them.
template <class Renormalized>
std::shared_ptr<penumbra::mie::GpuPhaseTable> make_table(int size, Renormalized renormalized,
                                                         glm::dvec3 to_normalized) {
  auto table = std::make_shared<penumbra::mie::GpuPhaseTable>();
  table->size = size;
  table->rgb.resize(3 * size);
  for (int i = 0; i < size; ++i) {
    const glm::dvec3 v = renormalized(sm::pen_phase1d_theta(double(i) / (size - 1)));
    for (int c = 0; c < 3; ++c) table->rgb[3 * i + c] = float(v[c]);
  }
  table->to_normalized = {to_normalized.x, to_normalized.y, to_normalized.z};
  return table;
}

scene::FrameSetup mie_setup(std::shared_ptr<const penumbra::mie::GpuPhaseTable> table,
                            double hg_weight = 0.0) {
  scene::FrameSetup f = slab_setup();
  f.phase.model = protocol::PhaseModel::mie;
  f.phase_table = std::move(table);
  f.phase.hg_weight = hg_weight;
  f.phase_table_weight = 1.0 - hg_weight;
  return f;
}

glm::dvec3 light_at_angle(double theta_deg) {
  const double t = theta_deg * std::numbers::pi / 180.0;
  return {std::sin(t), 0.0, -std::cos(t)};
}

constexpr double kAngles[] = {0.0, 1.0, 10.0, 45.0, 90.0, 120.0, 170.0, 179.0, 180.0};
constexpr protocol::Normalization kNormalizations[] = {protocol::Normalization::renormalized,
                                                       protocol::Normalization::normalized};

// Largest relative difference per channel, over a few pixels, between mie_frame and
// scale * other_frame.
double max_ratio_error(const scene::FrameSetup& mie_frame, const scene::FrameSetup& other,
                       glm::dvec3 scale) {
  const formats::Volume volume = constant_volume(16, 1.0f);
  double worst = 0.0;
  for (int px : {0, 4, 8}) {
    const glm::dvec4 a = ref::trace_pixel(mie_frame, volume, px, 4, {});
    const glm::dvec4 b = ref::trace_pixel(other, volume, px, 4, {});
    for (int c = 0; c < 3; ++c) worst = std::max(worst, relative_error(a[c], scale[c] * b[c]));
    worst = std::max(worst, std::abs(a.a - b.a));
  }
  return worst;
}

TEST(ReferenceMie, ConstantTableIsIsotropic) {
  const auto table = make_table(
      64, [](double) { return glm::dvec3(1.0); }, glm::dvec3(1.0 / (4.0 * std::numbers::pi)));
  for (auto normalization : kNormalizations) {
    for (double angle : kAngles) {
      scene::FrameSetup m = mie_setup(table), iso = slab_setup();
      for (scene::FrameSetup* f : {&m, &iso}) {
        light(*f, light_at_angle(angle), 2.0);
        f->phase.normalization = normalization;
      }
      EXPECT_LT(max_ratio_error(m, iso, glm::dvec3(1.0)), 1e-14) << angle;
    }
  }
}

TEST(ReferenceMie, EachChannelHasItsOwnTable) {
  const glm::dvec3 values(1.0, 0.5, 0.25), to_normalized(0.1, 0.2, 0.3);
  const auto table = make_table(
      16, [&](double) { return values; }, to_normalized);
  for (auto normalization : kNormalizations) {
    scene::FrameSetup m = mie_setup(table), iso = slab_setup();
    for (scene::FrameSetup* f : {&m, &iso}) {
      light(*f, light_at_angle(60.0), 1.0);
      f->phase.normalization = protocol::Normalization::renormalized;
    }
    m.phase.normalization = normalization;
    const bool normalized = normalization == protocol::Normalization::normalized;
    const glm::dvec3 scale = normalized ? values * to_normalized : values;
    EXPECT_LT(max_ratio_error(m, iso, scale), 1e-14);
    EXPECT_GT(max_ratio_error(m, iso, glm::dvec3(1.0)), 0.1);  // the test can tell channels apart
  }
}

// A table sampled from HG matches HG within the table's interpolation error (linear in u over
// 1024 entries: ~1e-5 for g = 0.6); a 16-entry table does not.
TEST(ReferenceMie, TableOfHgSamplesMatchesHg) {
  const double g = 0.6;
  const auto hg = [&](double theta) {
    const double omc = 2.0 * std::pow(std::sin(theta / 2), 2);
    const double opc = 2.0 * std::pow(std::cos(theta / 2), 2);
    return glm::dvec3(sm::pen_hg_renormalized(omc, opc, g));
  };
  const glm::dvec3 peak(sm::pen_hg_peak(g));
  const auto fine = make_table(1024, hg, peak), coarse = make_table(16, hg, peak);
  double coarse_worst = 0.0;
  for (auto normalization : kNormalizations) {
    for (double angle : kAngles) {
      scene::FrameSetup m = mie_setup(fine), c = mie_setup(coarse), h = slab_setup();
      for (scene::FrameSetup* f : {&m, &c, &h}) {
        light(*f, light_at_angle(angle), 1.0);
        f->phase.normalization = normalization;
        f->phase.g = g;
      }
      h.phase.model = protocol::PhaseModel::hg;
      EXPECT_LT(max_ratio_error(m, h, glm::dvec3(1.0)), 1e-4) << angle;
      coarse_worst = std::max(coarse_worst, max_ratio_error(c, h, glm::dvec3(1.0)));
    }
  }
  EXPECT_GT(coarse_worst, 1e-3);
}

// hg_weight w: p = (1 - w) table + w HG(g), so the frame is the same blend of the two frames.
TEST(ReferenceMie, BlendWithHg) {
  const glm::dvec3 values(1.0, 0.5, 0.25);
  const auto table = make_table(
      32, [&](double) { return values; }, glm::dvec3(0.05));
  const double w = 0.3;
  const formats::Volume volume = constant_volume(16, 1.0f);
  for (auto normalization : kNormalizations) {
    for (double angle : {5.0, 90.0, 175.0}) {
      scene::FrameSetup m = mie_setup(table, w), pure = mie_setup(table), h = slab_setup();
      for (scene::FrameSetup* f : {&m, &pure, &h}) {
        light(*f, light_at_angle(angle), 1.0);
        f->phase.normalization = normalization;
        f->phase.g = 0.8;
      }
      h.phase.model = protocol::PhaseModel::hg;
      const glm::dvec4 a = ref::trace_pixel(m, volume, 4, 4, {});
      const glm::dvec4 t = ref::trace_pixel(pure, volume, 4, 4, {});
      const glm::dvec4 b = ref::trace_pixel(h, volume, 4, 4, {});
      for (int c = 0; c < 3; ++c)
        EXPECT_LT(relative_error(a[c], (1.0 - w) * t[c] + w * b[c]), 1e-13) << angle;
    }
  }
}

// A table from make_frame_setup (computed by server/mie) against server/mie's own CPU blend.
TEST(ReferenceMie, ComputedTableMatchesTheMieModule) {
  protocol::Scene scene;
  scene.phase.model = protocol::PhaseModel::mie;
  scene.phase.mie.source = protocol::MieSource::parameters;
  scene.phase.mie.radius_um = 2.0;
  scene.phase.mie.wavelengths = 12;
  scene.phase.mie.table_size = 256;
  scene.phase.hg_weight = 0.2;
  scene.phase.g = 0.5;
  const formats::Volume volume = constant_volume(16, 1.0f);
  auto built = scene::make_frame_setup(scene, volume);
  ASSERT_TRUE(built.ok()) << built.error().message;
  ASSERT_NE(built->phase_table, nullptr);
  for (auto normalization : kNormalizations) {
    for (double angle : {3.0, 30.0, 100.0, 150.0, 178.0}) {
      scene::FrameSetup m = mie_setup(built->phase_table, 0.2), iso = slab_setup();
      for (scene::FrameSetup* f : {&m, &iso}) {
        light(*f, light_at_angle(angle), 1.0);
        f->phase.normalization = normalization;
        f->phase.g = 0.5;
      }
      const bool normalized = normalization == protocol::Normalization::normalized;
      const auto p = penumbra::mie::blend_with_hg(
          *built->phase_table, angle * std::numbers::pi / 180.0, 0.5, 0.8, normalized);
      const double p_iso = normalized ? 1.0 / (4.0 * std::numbers::pi) : 1.0;
      EXPECT_LT(max_ratio_error(m, iso, glm::dvec3(p[0], p[1], p[2]) / p_iso), 1e-9) << angle;
    }
  }
}

TEST(ReferenceMie, MieWithoutATableIsRejected) {
  scene::FrameSetup f = slab_setup();
  f.phase.model = protocol::PhaseModel::mie;
  EXPECT_THROW(ref::render(f, constant_volume(4, 1.0f)), std::invalid_argument);
  auto broken = std::make_shared<penumbra::mie::GpuPhaseTable>();
  broken->size = 8;  // but no values
  f.phase_table = broken;
  EXPECT_THROW(ref::trace_pixel(f, constant_volume(4, 1.0f), 0, 0, {}), std::invalid_argument);
}

// A 3 x 2 x 4 volume (one axis of each parity and a two-voxel axis).
TEST(Reference, TrilinearSampling) {
  formats::Volume v;
  v.dims = {3, 2, 4};
  v.values.resize(v.voxel_count());
  for (int z = 0; z < 4; ++z)
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 3; ++x)
        v.values[x + 3 * (y + 2 * z)] = float((x * 7 + y * 13 + z * 5) % 11);
  auto centre = [&](double x, double y, double z) {  // voxel coordinates -> texture
    return glm::dvec3((x + 0.5) / 3.0, (y + 0.5) / 2.0, (z + 0.5) / 4.0);
  };
  // Exact at voxel centres.
  for (int z = 0; z < 4; ++z)
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 3; ++x)
        EXPECT_NEAR(ref::sample_trilinear(v, centre(x, y, z)), v.at(x, y, z), 1e-12);
  // Linear between centres, along each axis and in the cell interior.
  EXPECT_NEAR(ref::sample_trilinear(v, centre(0.25, 1, 2)),
              0.75 * v.at(0, 1, 2) + 0.25 * v.at(1, 1, 2), 1e-12);
  EXPECT_NEAR(ref::sample_trilinear(v, centre(1, 0.5, 3)), 0.5 * (v.at(1, 0, 3) + v.at(1, 1, 3)),
              1e-12);
  EXPECT_NEAR(ref::sample_trilinear(v, centre(2, 1, 2.8)),
              0.2 * v.at(2, 1, 2) + 0.8 * v.at(2, 1, 3), 1e-12);
  double cell = 0.0;  // the centre of the cell between voxels (1..2, 0..1, 1..2): the mean
  for (int k = 0; k < 8; ++k) cell += v.at(1 + (k & 1), (k >> 1) & 1, 1 + (k >> 2)) / 8.0;
  EXPECT_NEAR(ref::sample_trilinear(v, centre(1.5, 0.5, 1.5)), cell, 1e-12);
  // Clamp to edge: constant from the outer voxel centre to the box face and beyond.
  EXPECT_NEAR(ref::sample_trilinear(v, {0.0, 0.0, 0.0}), v.at(0, 0, 0), 1e-12);
  EXPECT_NEAR(ref::sample_trilinear(v, {1.0, 1.0, 1.0}), v.at(2, 1, 3), 1e-12);
  EXPECT_NEAR(ref::sample_trilinear(v, {-3.0, 0.75, 7.0}), v.at(0, 1, 3), 1e-12);
  EXPECT_NEAR(ref::sample_trilinear(v, centre(1e12, -1e12, 0)), v.at(2, 0, 0), 1e-12);
}

TEST(Reference, PixelStrideLeavesOtherPixelsZero) {
  scene::FrameSetup f = slab_setup();
  f.light.ambient = 1.0;
  light(f, {0.3, 0.5, 0.8}, 1.0);
  const formats::Volume volume = constant_volume(16, 1.0f);
  const penumbra::image::Frame frame = ref::render(f, volume, {.pixel_stride = 3, .threads = 2});
  ASSERT_EQ(frame.width, kSide);
  ASSERT_EQ(frame.height, kSide);
  ASSERT_EQ(frame.rgba.size(), std::size_t(kSide * kSide * 4));
  for (int y = 0; y < kSide; ++y) {
    for (int x = 0; x < kSide; ++x) {
      const float* p = frame.pixel(x, y);
      if (x % 3 == 0 && y % 3 == 0) {
        const glm::dvec4 c = ref::trace_pixel(f, volume, x, y, {});
        for (int k = 0; k < 4; ++k) EXPECT_EQ(p[k], float(c[k])) << x << "," << y;
        EXPECT_GT(p[3], 0.0f);
      } else {
        for (int k = 0; k < 4; ++k) EXPECT_EQ(p[k], 0.0f) << x << "," << y;
      }
    }
  }
  // The thread count changes nothing.
  EXPECT_EQ(ref::render(f, volume, {.threads = 1}).rgba,
            ref::render(f, volume, {.threads = 3}).rgba);
}

// Not a correctness test: reports the reference's cost (one thread) on a 64^3 Gaussian blob
// at step 0.25 voxel with an oblique light, so benchmarks can size their pixel grids.
TEST(Reference, ReportsSpeed) {
  formats::Volume v = constant_volume(64, 0.0f);
  for (int z = 0; z < 64; ++z)
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x) {
        const glm::dvec3 p = (glm::dvec3(x, y, z) + 0.5) / 64.0 - 0.5;
        v.values[x + 64 * (y + 64 * z)] = float(std::exp(-glm::dot(p, p) / 0.05));
      }
  v.range = {0.0f, 1.0f};
  scene::FrameSetup f = slab_setup();
  f.tf.points = {protocol::TfPoint{0.0, {1, 1, 1}, 0.0, 0.0},
                 protocol::TfPoint{1.0, {1, 0.8, 0.6}, 0.05, 0.0}};
  f.tf.opacity_unit_distance = 1.0 / 64.0;
  f.camera.scale = 0.5;  // the box fills the frame
  light(f, {0.6, 0.8, 0.3}, 1.0);
  f.phase.model = protocol::PhaseModel::hg;
  f.image.width = f.image.height = 16;
  const auto start = std::chrono::steady_clock::now();
  const penumbra::image::Frame frame = ref::render(f, v, {.step_voxels = 0.25, .threads = 1});
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double us_per_pixel = 1e6 * seconds / (16 * 16);
  std::printf("reference: %.0f us/pixel (64^3, step 0.25 voxel, 1 thread)\n", us_per_pixel);
  RecordProperty("us_per_pixel", std::to_string(us_per_pixel));
  EXPECT_GT(frame.pixel(8, 8)[3], 0.0f);
}

}  // namespace
