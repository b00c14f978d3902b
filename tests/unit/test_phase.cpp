// The shared phase-function math (shaders/common/phase.glsl), in double (what the CPU
// reference computes) and in float (what the shaders compute). Henyey-Greenstein as in RTVG
// eq. 6.1 (normalized, 1/sr) and eq. 6.2 (renormalized to a maximum of 1).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>

#include "shared_math.h"

namespace {

namespace f64 = penumbra::shared::f64;
namespace f32 = penumbra::shared::f32;

constexpr double kPi = std::numbers::pi;

// The stable angle arguments from an angle, in double: 1 - cos = 2 sin^2(theta/2) and
// 1 + cos = 2 cos^2(theta/2) keep all their digits at both peaks.
double one_minus_cos(double theta) { return 2.0 * std::pow(std::sin(0.5 * theta), 2); }
double one_plus_cos(double theta) { return 2.0 * std::pow(std::cos(0.5 * theta), 2); }

double relative_error(double value, double expected) {
  return std::abs(value - expected) / std::abs(expected);
}

// A function of the angle given as (one_minus_cos, one_plus_cos).
using AngleFunction = std::function<double(double, double)>;

// Integral over the sphere, 2 pi * int_{-1}^{1} f dmu, by composite Simpson in mu = cos theta.
// 2^20 intervals (h ~ 2e-6) resolve the HG peak, of width ~ (1-|g|)^2 / (2|g|) in mu, down to
// |g| = 0.99 (width 5e-5, 26 intervals) with a Simpson error far below 1e-6.
double sphere_integral_mu(const AngleFunction& f) {
  const int n = 1 << 20;
  const double h = 2.0 / n;
  double sum = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double mu = -1.0 + i * h;
    const double weight = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    sum += weight * f(1.0 - mu, 1.0 + mu);
  }
  return 2.0 * kPi * sum * h / 3.0;
}

// The same integral for peaks too narrow for a uniform grid (|g| = 0.999: width 5e-7;
// 0.9999: 5e-9). With x the distance of mu from the peak (x = 1 - mu for g >= 0, 1 + mu for
// g < 0) and x = e^t, dmu = x dt: the integrand is smooth in t on every scale. The part
// x < 1e-24 is left out; it is below 2 pi G(peak) 1e-24 ~ 1e-16.
double sphere_integral_log(const AngleFunction& f, bool peak_forward) {
  const int n = 1 << 16;
  const double t0 = std::log(1e-24), t1 = std::log(2.0);
  const double h = (t1 - t0) / n;
  double sum = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double x = std::exp(t0 + i * h);
    const double weight = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    const double value = peak_forward ? f(x, 2.0 - x) : f(2.0 - x, x);
    sum += weight * value * x;
  }
  return 2.0 * kPi * sum * h / 3.0;
}

double sphere_integral(const AngleFunction& f, double g) {
  return std::abs(g) <= 0.99 ? sphere_integral_mu(f) : sphere_integral_log(f, g >= 0.0);
}

const double kGs[] = {-0.9999, -0.999, -0.99, -0.9, -0.6,  -0.3,  0.0,
                      0.3,     0.6,    0.9,   0.99, 0.999, 0.9999};

TEST(Phase, KnownValues) {
  // G(theta, 0) = 1 / (4 pi) everywhere.
  EXPECT_NEAR(f64::pen_hg_normalized(0.0, 2.0, 0.0), 1.0 / (4.0 * kPi), 1e-15);
  EXPECT_NEAR(f64::pen_hg_normalized(1.0, 1.0, 0.0), 1.0 / (4.0 * kPi), 1e-15);
  // G(0, 0.8) = (1 - 0.64) / (4 pi 0.2^3) = 45 / (4 pi) = 3.580986219567645 1/sr.
  EXPECT_NEAR(f64::pen_hg_normalized(0.0, 2.0, 0.8), 45.0 / (4.0 * kPi), 1e-12);
  EXPECT_NEAR(f64::pen_hg_normalized(0.0, 2.0, 0.8), 3.58098621956, 1e-10);
  // Isotropic: 1 renormalized, 1 / (4 pi) normalized.
  EXPECT_EQ(f64::pen_isotropic(f64::PEN_NORM_RENORMALIZED), 1.0);
  EXPECT_NEAR(f64::pen_isotropic(f64::PEN_NORM_NORMALIZED), 1.0 / (4.0 * kPi), 1e-17);
}

TEST(Phase, NormalizedIntegratesToOneWithMeanCosineG) {
  for (double g : kGs) {
    const double total = sphere_integral(
        [g](double omc, double opc) { return f64::pen_hg_normalized(omc, opc, g); }, g);
    EXPECT_NEAR(total, 1.0, 1e-6) << "g = " << g;
    // <cos theta> = int G cos dOmega = g, the defining property of HG's parameter.
    const double mean_cos = sphere_integral(
        [g](double omc, double opc) {
          return f64::pen_hg_normalized(omc, opc, g) * 0.5 * (opc - omc);
        },
        g);
    EXPECT_NEAR(mean_cos, g, 1e-6) << "g = " << g;
  }
}

TEST(Phase, RenormalizedPeakIsExactlyOne) {
  for (double g : kGs) {
    // The peak: theta = 0 for g >= 0, 180 degrees for g < 0 (RTVG eq. 6.2).
    const double at_peak =
        g >= 0.0 ? f64::pen_hg_renormalized(0.0, 2.0, g) : f64::pen_hg_renormalized(2.0, 0.0, g);
    EXPECT_EQ(at_peak, 1.0) << "g = " << g;
    EXPECT_EQ(f32::pen_hg_renormalized(g >= 0 ? 0.0f : 2.0f, g >= 0 ? 2.0f : 0.0f, float(g)), 1.0f)
        << "g = " << g;
    if (g == 0.0) continue;
    for (double theta : {0.001, 0.1, 0.5, 1.0, 2.0, 3.0, 3.14}) {
      const double off_peak = g > 0.0 ? theta : kPi - theta;
      EXPECT_LT(f64::pen_hg_renormalized(one_minus_cos(off_peak), one_plus_cos(off_peak), g), 1.0)
          << "g = " << g << " theta = " << off_peak;
    }
  }
}

TEST(Phase, RenormalizedTimesPeakIsNormalized) {
  for (double g : kGs) {
    for (double theta : {0.0, 1e-3, 0.3, 1.0, 2.0, 3.0, kPi}) {
      const double omc = one_minus_cos(theta), opc = one_plus_cos(theta);
      const double normalized = f64::pen_hg_normalized(omc, opc, g);
      EXPECT_LT(
          relative_error(f64::pen_hg_renormalized(omc, opc, g) * f64::pen_hg_peak(g), normalized),
          1e-13)
          << "g = " << g << " theta = " << theta;
      // pen_hg dispatches on the shader constants.
      EXPECT_EQ(f64::pen_hg(omc, opc, g, f64::PEN_NORM_NORMALIZED), normalized);
      EXPECT_EQ(f64::pen_hg(omc, opc, g, f64::PEN_NORM_RENORMALIZED),
                f64::pen_hg_renormalized(omc, opc, g));
    }
  }
}

// The float32 path (what the GPU evaluates) against double, with the angle computed in double
// and cast to float, as the shaders receive it. Both sides use the same g, float(g): rounding g
// is the input's representation, not the evaluation (at g = 0.9999 it shifts G(0) by 3e-5).
TEST(Phase, Float32MatchesDoubleNearThePeaks) {
  for (double g_abs : {0.9, 0.99, 0.999, 0.9999}) {
    for (double sign : {1.0, -1.0}) {
      const float g = float(sign * g_abs);
      for (double theta : {0.0, 1e-4, 1e-3, 0.01, 0.1, 1.0, 3.14159}) {
        const double omc = one_minus_cos(theta), opc = one_plus_cos(theta);
        const float omc_f = float(omc), opc_f = float(opc);
        const float normalized = f32::pen_hg_normalized(omc_f, opc_f, g);
        const float renormalized = f32::pen_hg_renormalized(omc_f, opc_f, g);
        ASSERT_TRUE(std::isfinite(normalized) && std::isfinite(renormalized));
        EXPECT_LT(relative_error(normalized, f64::pen_hg_normalized(omc, opc, g)), 1e-4)
            << "g = " << g << " theta = " << theta;
        EXPECT_LT(relative_error(renormalized, f64::pen_hg_renormalized(omc, opc, g)), 1e-4)
            << "g = " << g << " theta = " << theta;
      }
    }
  }
}

// Why DESIGN.md asks for (1 - g)^2 + 2 g (1 - cos): in float32, 1 + g^2 - 2 g cos subtracts
// two numbers near 2 whose difference, (1 - g)^2 = 1e-8 at g = 0.9999, is below float's
// spacing there (2.4e-7). The naive G is infinite at theta <= 1e-4 and 9% off at 1e-3; ours
// keeps 1e-4.
TEST(Phase, NaiveFloat32FormLosesThePeak) {
  const float g = 0.9999f;
  for (double theta : {0.0, 1e-4, 1e-3}) {
    const double omc = one_minus_cos(theta), opc = one_plus_cos(theta);
    const double expected = f64::pen_hg_normalized(omc, opc, g);
    const float cos_f = float(std::cos(theta));
    const float den = 1.0f + g * g - 2.0f * g * cos_f;
    const float naive = f32::PEN_INV_4PI * (1.0f - g * g) / (den * std::sqrt(den));
    const bool naive_accurate = std::isfinite(naive) && relative_error(naive, expected) < 1e-2;
    EXPECT_FALSE(naive_accurate) << "theta = " << theta << " naive = " << naive
                                 << " expected = " << expected;
    const float ours = f32::pen_hg_normalized(float(omc), float(opc), g);
    EXPECT_LT(relative_error(ours, expected), 1e-4) << "theta = " << theta;
  }
}

// HG degenerates to a delta at |g| = 1 (0/0 at the peak); phase.glsl clamps |g| to 0.9999.
TEST(Phase, AnisotropyIsClampedToPenGMax) {
  EXPECT_EQ(f64::PEN_G_MAX, 0.9999);
  EXPECT_EQ(f64::pen_clamp_g(0.99999), 0.9999);
  EXPECT_EQ(f64::pen_clamp_g(-1.0), -0.9999);
  for (double g : {0.99999, 1.0, -0.99999, -1.0}) {
    const double clamped = g > 0 ? 0.9999 : -0.9999;
    for (double theta : {0.0, 0.5, kPi}) {
      const double omc = one_minus_cos(theta), opc = one_plus_cos(theta);
      EXPECT_EQ(f64::pen_hg_normalized(omc, opc, g), f64::pen_hg_normalized(omc, opc, clamped));
      EXPECT_EQ(f64::pen_hg_renormalized(omc, opc, g), f64::pen_hg_renormalized(omc, opc, clamped));
      EXPECT_TRUE(std::isfinite(f32::pen_hg_normalized(float(omc), float(opc), float(g))));
    }
    EXPECT_EQ(f64::pen_hg_peak(g), f64::pen_hg_peak(clamped));
  }
}

TEST(Phase, TableThetaCoordinateRoundTrips) {
  EXPECT_EQ(f64::pen_phase_table_u(0.0, 2.0), 0.0);           // theta = 0
  EXPECT_NEAR(f64::pen_phase_table_u(2.0, 0.0), 1.0, 1e-15);  // theta = 180 deg
  EXPECT_EQ(f64::pen_phase_table_cos(0.0), 1.0);
  EXPECT_NEAR(f64::pen_phase_table_cos(1.0), -1.0, 1e-15);
  // angle -> u -> cos, over the whole range including both poles.
  for (int i = 0; i <= 2000; ++i) {
    const double theta = kPi * i / 2000.0;
    const double u = f64::pen_phase_table_u(one_minus_cos(theta), one_plus_cos(theta));
    EXPECT_NEAR(f64::pen_phase_table_cos(u), std::cos(theta), 1e-9) << "theta = " << theta;
  }
  // u -> cos -> u. Near the poles cos(theta(u)) is flat to fourth order in u (1 - cos ~
  // pi^6 u^4 / 32), so a double cosine cannot carry u below u ~ 2e-3; test inside that.
  for (int i = 5; i <= 995; ++i) {
    const double u = i / 1000.0;
    const double c = f64::pen_phase_table_cos(u);
    EXPECT_NEAR(f64::pen_phase_table_u(1.0 - c, 1.0 + c), u, 1e-9) << "u = " << u;
  }
}

TEST(Phase, TableGCoordinateRoundTripsAndIsMonotone) {
  EXPECT_EQ(f64::pen_phase_table_v(0.0), 0.5);
  EXPECT_NEAR(f64::pen_phase_table_v(0.9999), 1.0, 1e-12);
  EXPECT_NEAR(f64::pen_phase_table_v(-0.9999), 0.0, 1e-12);
  double previous = -1.0;
  for (int i = 0; i <= 2000; ++i) {
    const double v = i / 2000.0;
    const double g = f64::pen_phase_table_g(v);
    EXPECT_NEAR(f64::pen_phase_table_v(g), v, 1e-9) << "v = " << v;
    EXPECT_GT(g, previous) << "v = " << v;  // strictly increasing, so v(g) is monotone too
    previous = g;
  }
  for (int i = -1000; i <= 1000; ++i) {
    const double g = 0.9999 * i / 1000.0;
    EXPECT_NEAR(f64::pen_phase_table_g(f64::pen_phase_table_v(g)), g, 1e-9) << "g = " << g;
  }
}

}  // namespace
