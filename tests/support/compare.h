// Image comparisons shared by the GPU tests and the benchmarks.
#pragma once

#include <cmath>
#include <limits>

#include "penumbra/image/frame.h"

namespace penumbra::testing {

struct FrameError {
  double relative_rmse = 0.0;        // RMSE of linear RGB / RMS of the volume's own radiance
  double max_abs = 0.0;              // largest |difference| of any RGB channel
  double alpha_max_abs = 0.0;        // largest |difference| of alpha
  double alpha_relative_rmse = 0.0;  // RMSE of alpha / RMS of the reference's alpha
  bool finite = true;                // every value of `test` is finite
  int pixels = 0;
};

// Compares `test` with `reference` on the pixels where (x % stride == 0 && y % stride == 0).
// The relative error's denominator is the RMS of the volume's own radiance (issue 15), not of a
// frame that a bright background inflates: `volume` is the reference rendered over a
// transparent black background where the frames have another one (nullptr: `reference` is).
inline FrameError compare(const image::Frame& test, const image::Frame& reference, int stride = 1,
                          const image::Frame* volume = nullptr) {
  const image::Frame& own = volume ? *volume : reference;
  FrameError e;
  double sum_sq = 0.0, ref_sq = 0.0, alpha_sq = 0.0, alpha_ref_sq = 0.0;
  for (int y = 0; y < reference.height; y += stride)
    for (int x = 0; x < reference.width; x += stride) {
      const float* t = test.pixel(x, y);
      const float* r = reference.pixel(x, y);
      for (int c = 0; c < 4; ++c)
        if (!std::isfinite(t[c])) e.finite = false;
      for (int c = 0; c < 3; ++c) {
        double d = double(t[c]) - double(r[c]);
        sum_sq += d * d;
        ref_sq += double(own.pixel(x, y)[c]) * own.pixel(x, y)[c];
        e.max_abs = std::max(e.max_abs, std::abs(d));
      }
      const double da = double(t[3]) - double(r[3]);
      e.alpha_max_abs = std::max(e.alpha_max_abs, std::abs(da));
      alpha_sq += da * da;
      alpha_ref_sq += double(r[3]) * r[3];
      ++e.pixels;
    }
  e.relative_rmse = ref_sq > 0 ? std::sqrt(sum_sq / ref_sq) : std::sqrt(sum_sq);
  e.alpha_relative_rmse =
      alpha_ref_sq > 0 ? std::sqrt(alpha_sq / alpha_ref_sq) : std::sqrt(alpha_sq);
  if (!e.finite) e.relative_rmse = e.max_abs = std::numeric_limits<double>::infinity();
  return e;
}

// PSNR in dB of two 8-bit encodings (values in [0, 1]) over RGB.
inline double psnr(const image::Frame& a, const image::Frame& b) {
  double sum = 0.0;
  for (int i = 0; i < a.width * a.height; ++i)
    for (int c = 0; c < 3; ++c) {
      double d = a.rgba[i * 4 + c] - b.rgba[i * 4 + c];
      sum += d * d;
    }
  double mse = sum / (3.0 * a.width * a.height);
  return mse > 0 ? 10.0 * std::log10(1.0 / mse) : std::numeric_limits<double>::infinity();
}

}  // namespace penumbra::testing
