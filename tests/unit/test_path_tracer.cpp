// The Monte Carlo path tracer (server/reference/path_tracer.h), the multiple-scattering ground
// truth of issue 18, against what is known without it:
// - limited to one bounce it is DESIGN.md's single-scattering integral, which the marching
//   reference computes deterministically: equal within the tracer's own standard error;
// - the white furnace: with albedo 1, a normalized phase function and the same radiance
//   outside the medium as behind it, every pixel is that radiance, whatever the medium
//   (energy conservation, any number of bounces; also chromatic, which spectral tracking
//   reweights, and tabulated phase functions, which it samples by their table);
// - a semi-infinite medium of isotropic scatterers reflects Chandrasekhar's
//   (ϖ E / 4 pi) mu0 / (mu + mu0) H(mu) H(mu0) (Radiative Transfer, 1950, ch. IV), with H from
//   its integral equation, itself checked against the tabulated conservative H(1) = 2.9078
//   and the closed-form moment int H dmu = (2 / ϖ)(1 - sqrt(1 - ϖ)).
//   The tracer, not this test, is what the comparison checks: H is computed independently.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "../support/constant_box.h"
#include "penumbra/protocol/json_parse.h"
#include "penumbra/reference/path_tracer.h"
#include "penumbra/reference/reference.h"

namespace {

namespace ref = penumbra::reference;
namespace formats = penumbra::formats;
namespace scene = penumbra::scene;
namespace protocol = penumbra::protocol;

constexpr double kPi = std::numbers::pi;

scene::FrameSetup setup_of(const std::string& json, const formats::Volume& volume) {
  auto parsed = protocol::parse_scene_text(json);
  EXPECT_TRUE(parsed.ok()) << parsed.error().message;
  auto setup = scene::make_frame_setup(*parsed, volume);
  EXPECT_TRUE(setup.ok()) << setup.error().message;
  return *setup;
}

formats::Volume builtin(const char* name, int size) {
  auto v = formats::make_builtin(name, size);
  EXPECT_TRUE(v.ok());
  return *v;
}

// Sum over the pixels on the stride grid and channels of ((path - expected) / se)^2, and the
// count: a chi-square with `count` degrees of freedom when the tracer is unbiased.
struct ChiSquare {
  double sum = 0.0, worst = 0.0;
  int count = 0;
  void add(double value, double expected, double variance, double floor_variance) {
    const double z2 = (value - expected) * (value - expected) / (variance + floor_variance);
    sum += z2;
    worst = std::max(worst, std::sqrt(z2));
    ++count;
  }
};

// The single-scattering integral, twice: by the marching reference and by the path tracer at
// one bounce. Chi-square over 3 channels of the pixels on a 2-pixel grid that the medium
// covers; a bias of a tenth of the standard error per pixel would not show, one of a few
// standard errors would.
void expect_one_bounce_is_the_reference(const scene::FrameSetup& setup, const formats::Volume& v) {
  ref::Options options;
  options.pixel_stride = 2;
  const penumbra::image::Frame marched = ref::render(setup, v, options);
  ref::PathOptions path;
  path.max_bounces = 1;
  path.samples = 2048;
  path.pixel_stride = 2;
  const ref::PathFrame traced = ref::path_trace(setup, v, path);
  ChiSquare chi;
  double brightest = 0.0, noise2 = 0.0, value2 = 0.0;
  for (int y = 0; y < setup.image.height; y += 2)
    for (int x = 0; x < setup.image.width; x += 2)
      for (int c = 0; c < 3; ++c) {
        const std::size_t i = (std::size_t(y) * setup.image.width + x) * 4 + c;
        // Where few paths collide at all (alpha under 5%) the sample variance is no estimate
        // of the mean's: a pixel of 2048 paths with a handful of collisions is heavy-tailed.
        if (marched.rgba[i + 3 - c] < 0.05f) continue;
        brightest = std::max(brightest, double(marched.rgba[i]));
        // The reference's own error (about 1e-4 relative) as a floor under the variance.
        const double floor = std::pow(2e-4 * marched.rgba[i], 2) + 1e-14;
        chi.add(traced.frame.rgba[i], marched.rgba[i], traced.variance[i], floor);
        noise2 += traced.variance[i];
        value2 += double(marched.rgba[i]) * marched.rgba[i];
      }
  ASSERT_GT(brightest, 0.01) << "the scene must be lit";
  ASSERT_GT(chi.count, 30);
  const double dof = chi.count;
  std::printf(
      "one bounce: chi-square %.1f over %d pixel channels, worst %.2f standard errors; noise "
      "(RMS standard error over RMS radiance) %.4f at %d paths per pixel\n",
      chi.sum, chi.count, chi.worst, std::sqrt(noise2 / value2), path.samples);
  // Mean dof, standard deviation sqrt(2 dof): six of them either way.
  EXPECT_LT(chi.sum, dof + 6.0 * std::sqrt(2.0 * dof)) << "chi-square over " << dof;
  EXPECT_GT(chi.sum, std::max(0.0, dof - 6.0 * std::sqrt(2.0 * dof))) << "variance overstated";
  EXPECT_LT(chi.worst, 5.5) << "the worst pixel, in standard errors";
  EXPECT_EQ(traced.stats.truncated, 0u);
  EXPECT_EQ(traced.stats.over_majorant, 0u);
  EXPECT_EQ(traced.stats.longest_path, 1);
}

TEST(PathTracer, OneBounceIsTheSingleScatteringReference) {
  const formats::Volume v = builtin("cloud", 24);
  expect_one_bounce_is_the_reference(setup_of(R"({"volume": {"builtin": "cloud", "size": 24},
        "camera": {"position": [0.3, 0.5, 1.6]},
        "light": {"direction": [0.7, 0.4, -0.6], "intensity": 2, "ambient": 0.1},
        "transfer_function": {"points": [{"value": 0, "opacity": 0},
          {"value": 1, "opacity": 0.3, "color": [1, 0.8, 0.6], "albedo": 0.9}]},
        "phase": {"model": "hg", "g": 0.6}, "image": {"width": 20, "height": 20}})",
                                              v),
                                     v);
}

// A spot light inside the box, a directional one beside it and chromatic extinction: the
// shadow rays' ratio tracking per channel, the primary ray's spectral tracking, both lights'
// next-event estimates.
TEST(PathTracer, OneBounceMatchesWithPointLightsAndChromaticMedia) {
  const formats::Volume v = builtin("cloud", 24);
  expect_one_bounce_is_the_reference(setup_of(R"({"volume": {"builtin": "cloud", "size": 24},
        "lights": [{"type": "spot", "position": [0.1, 0.3, 0.2], "target": [0, -0.3, 0],
                    "cone_angle_deg": 120, "cone_softness": 0.5, "intensity": 0.3},
                   {"direction": [-0.3, 1, 0.2], "intensity": 1.5}],
        "transfer_function": {"points": [{"value": 0, "opacity": 0},
          {"value": 1, "opacity": 0.25}], "extinction_color": [1, 0.5, 0.25]},
        "phase": {"model": "hg", "g": -0.3, "normalization": "normalized"},
        "image": {"width": 20, "height": 20}})",
                                              v),
                                     v);
}

// The white furnace (path_tracer.h, PathOptions::environment): L = environment everywhere.
void expect_furnace(const std::string& phase, const char* extinction, double tolerance_se) {
  const formats::Volume v = builtin("cloud", 24);
  const double env = 0.7;
  const scene::FrameSetup setup =
      setup_of(std::string(R"({"volume": {"builtin": "cloud", "size": 24},
        "light": {"intensity": 0},
        "transfer_function": {"points": [{"value": 0, "opacity": 0}, {"value": 1, "opacity": 0.6}],
                              "extinction_color": )") +
                   extinction + R"(}, "phase": )" + phase + R"(,
        "image": {"width": 16, "height": 16, "background": [0.7, 0.7, 0.7, 1]}})",
               v);
  ref::PathOptions path;
  path.samples = 128;
  path.pixel_stride = 5;
  path.environment = glm::dvec3(env);
  const ref::PathFrame traced = ref::path_trace(setup, v, path);
  ChiSquare chi;
  for (int y = 0; y < 16; y += 5)
    for (int x = 0; x < 16; x += 5)
      for (int c = 0; c < 3; ++c) {
        const std::size_t i = (std::size_t(y) * 16 + x) * 4 + c;
        chi.add(traced.frame.rgba[i], env, traced.variance[i], 1e-12);
        EXPECT_NEAR(traced.frame.rgba[i + 3 - c], 1.0, 1e-6);
      }
  EXPECT_LT(chi.worst, tolerance_se) << "in standard errors (1e-6 absolute where no variance)";
  std::printf("white furnace, %s: chi-square %.1f over %d pixel channels, worst %.2f\n",
              phase.c_str(), chi.sum, chi.count, chi.worst);
  EXPECT_GT(traced.stats.longest_path, 5) << "the medium is thick: several bounces";
  EXPECT_EQ(traced.stats.truncated, 0u);
  EXPECT_EQ(traced.stats.over_majorant, 0u);
}

TEST(PathTracer, WhiteFurnaceConservesEnergy) {
  expect_furnace(R"({"model": "hg", "g": 0.8, "normalization": "normalized"})", "[1, 1, 1]", 6.0);
  expect_furnace(R"({"model": "isotropic", "normalization": "normalized"})", "[1, 0.5, 0.25]", 6.0);
  // A Mie fog (a forward peak 1000 times HG's) sampled from its table, blended with HG.
  expect_furnace(
      R"({"model": "mie", "mie": {"preset": "fog"}, "hg_weight": 0.2, "g": 0.3,
          "normalization": "normalized"})",
      "[1, 1, 1]", 6.0);
}

// ---- Semi-infinite isotropic medium -----------------------------------------------------

// Gauss-Legendre nodes and weights on [0, 1].
void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w) {
  x.assign(n, 0.0);
  w.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(kPi * (i + 0.75) / (n + 0.5)), dp = 0.0;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1.0, p1 = z;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p0) / k;
        p0 = p1, p1 = p2;
      }
      dp = n * (z * p1 - p0) / (z * z - 1.0);
      const double dz = p1 / dp;
      z -= dz;
      if (std::abs(dz) < 1e-15) break;
    }
    x[i] = 0.5 * (1.0 - z);
    w[i] = 1.0 / ((1.0 - z * z) * dp * dp);  // 2 / ((1 - z^2) P'^2), halved for [0, 1]
  }
}

// Chandrasekhar's H for isotropic scattering of albedo ϖ, from the form that converges for
// ϖ = 1 too: 1 / H(mu) = sqrt(1 - ϖ) + (ϖ / 2) int_0^1 mu' H(mu') / (mu + mu') dmu'.
struct HFunction {
  double albedo;
  std::vector<double> x, w, h;
  explicit HFunction(double a) : albedo(a) {
    gauss_legendre(96, x, w);
    h.assign(x.size(), 1.0);
    for (int it = 0; it < 2000; ++it) {
      double change = 0.0;
      for (std::size_t i = 0; i < x.size(); ++i) {
        const double next = (*this)(x[i]);
        change = std::max(change, std::abs(next - h[i]));
        h[i] = next;
      }
      if (change < 1e-13) break;
    }
  }
  double operator()(double mu) const {
    double integral = 0.0;
    for (std::size_t j = 0; j < x.size(); ++j) integral += w[j] * x[j] * h[j] / (mu + x[j]);
    return 1.0 / (std::sqrt(1.0 - albedo) + 0.5 * albedo * integral);
  }
  double moment0() const {
    double s = 0.0;
    for (std::size_t j = 0; j < x.size(); ++j) s += w[j] * h[j];
    return s;
  }
};

TEST(PathTracer, HFunctionMatchesChandrasekhar) {
  const HFunction conservative(1.0);
  EXPECT_NEAR(conservative(1.0), 2.9078, 1e-4);  // Chandrasekhar's table, conservative case
  EXPECT_NEAR(conservative.moment0(), 2.0, 1e-6);
  double moment1 = 0.0;  // 2 / sqrt(3) in the conservative case
  for (std::size_t j = 0; j < conservative.x.size(); ++j)
    moment1 += conservative.w[j] * conservative.x[j] * conservative.h[j];
  EXPECT_NEAR(moment1, 2.0 / std::sqrt(3.0), 1e-6);
  for (double a : {0.5, 0.9, 0.99}) {
    const HFunction h(a);
    EXPECT_NEAR(h.moment0(), 2.0 / a * (1.0 - std::sqrt(1.0 - a)), 1e-9) << a;
  }
}

// A box 200 mean free paths deep and wide, seen straight down its lit face near the middle:
// semi-infinite to e^-100 for the light that scatters sideways or through.
void expect_semi_infinite(double albedo, double mu0, int samples) {
  const double sigma = 200.0;  // per world unit: the box is 200 mean free paths across
  const double unit = 0.002;   // opacity_unit_distance: the opacity is 0.33 per unit
  const formats::Volume v = penumbra::testing::constant_box(8, "box");
  const double opacity = -std::expm1(-sigma * unit);
  const scene::FrameSetup setup = setup_of(
      R"({"volume": {"builtin": "box", "size": 8},
        "camera": {"projection": "orthographic", "position": [0, 0, 2], "target": [0, 0, 0],
                   "height": 0.04},
        "light": {"direction": [0, )" +
          std::to_string(std::sqrt(1.0 - mu0 * mu0)) + ", " + std::to_string(mu0) +
          R"(], "intensity": 1},
        "transfer_function": {"points": [{"value": 1, "opacity": )" +
          std::to_string(opacity) + R"(, "albedo": )" + std::to_string(albedo) + R"(}],
                              "opacity_unit_distance": )" +
          std::to_string(unit) + R"(},
        "phase": {"model": "isotropic", "normalization": "normalized"},
        "image": {"width": 4, "height": 4}})",
      v);
  ref::PathOptions path;
  path.samples = samples;
  const ref::PathFrame traced = ref::path_trace(setup, v, path);
  double sum = 0.0, var = 0.0;
  for (int i = 0; i < 16; ++i) {
    sum += traced.frame.rgba[4 * i];
    var += traced.variance[4 * i];
  }
  const double mean = sum / 16.0, se = std::sqrt(var) / 16.0;
  const HFunction h(albedo);
  const double mu = 1.0, l0 = std::hypot(std::sqrt(1.0 - mu0 * mu0), mu0);
  const double m0 = mu0 / l0;  // the parser normalizes; to_string rounded
  const double expected = albedo / (4.0 * kPi) * m0 / (mu + m0) * h(mu) * h(m0);
  std::printf(
      "semi-infinite, albedo %.2f, mu0 %.2f: %.6f +- %.6f, Chandrasekhar %.6f (%+.2f se), "
      "single scattering %.6f, %d bounces at most\n",
      albedo, mu0, mean, se, expected, (mean - expected) / se,
      albedo / (4.0 * kPi) * m0 / (mu + m0), traced.stats.longest_path);
  EXPECT_NEAR(mean, expected, 4.0 * se + 2e-4 * expected)
      << "albedo " << albedo << " mu0 " << mu0 << ": " << mean << " +- " << se << " vs " << expected
      << " (single scattering alone " << albedo / (4.0 * kPi) * m0 / (mu + m0) << ")";
  EXPECT_LT(se, 0.01 * expected) << "the test resolves 1%";
  EXPECT_EQ(traced.stats.truncated, 0u);
  EXPECT_EQ(traced.stats.over_majorant, 0u);
}

TEST(PathTracer, SemiInfiniteMediumReflectsChandrasekharsH) {
  expect_semi_infinite(0.9, 0.6, 20000);
  expect_semi_infinite(0.5, 1.0, 800);
}

TEST(PathTracer, DeterministicForASeedWhateverTheThreads) {
  const formats::Volume v = builtin("cloud", 16);
  const scene::FrameSetup setup = setup_of(
      R"({"volume": {"builtin": "cloud", "size": 16}, "image": {"width": 8, "height": 8},
          "transfer_function": {"points": [{"value": 0}, {"value": 1, "opacity": 0.4}]}})",
      v);
  ref::PathOptions a;
  a.samples = 8;
  a.threads = 1;
  ref::PathOptions b = a;
  b.threads = 3;
  EXPECT_EQ(ref::path_trace(setup, v, a).frame.rgba, ref::path_trace(setup, v, b).frame.rgba);
  b.seed = 2;
  EXPECT_NE(ref::path_trace(setup, v, a).frame.rgba, ref::path_trace(setup, v, b).frame.rgba);
  const ref::PixelEstimate one = ref::path_trace_pixel(setup, v, 3, 4, a);
  EXPECT_EQ(float(one.mean.x), ref::path_trace(setup, v, a).frame.rgba[(4 * 8 + 3) * 4]);
}

TEST(PathTracer, RefusesWhatItCannotTrace) {
  const formats::Volume v = builtin("cloud", 8);
  scene::FrameSetup setup = setup_of(R"({"volume": {"builtin": "cloud", "size": 8}})", v);
  ref::PathOptions bad;
  bad.samples = 1;
  EXPECT_THROW(ref::path_trace(setup, v, bad), std::invalid_argument);
  bad.samples = 4;
  bad.max_bounces = -1;
  EXPECT_THROW(ref::path_trace(setup, v, bad), std::invalid_argument);
  setup.surface.on = true;
  EXPECT_THROW(ref::path_trace(setup, v, {}), std::invalid_argument);
}

}  // namespace
