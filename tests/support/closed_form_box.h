// The DESIGN.md integral in closed form for a constant medium filling a convex region: a box
// cut by a crop box and clip planes (issue 16), with the light attenuated in a region of its own
// (the same, or the uncut box where a scene keeps the shadows of what it clips). Along a ray,
//   L = c E p integral_0^D sigma exp(-sigma t) exp(-sigma l(t)) dt,   alpha = 1 - exp(-sigma D),
// where D is the ray's chord through the eye's region and l(t), the light ray's path inside the
// light's region from x(t), is the least of one affine function per face or plane the light can
// leave through. The integral is exact piecewise (split where the least one changes), and
// sigma -> infinity gives the Lommel-Seeliger limit mu0 / (mu0 + mu) on every face the light
// reaches. Independent of shaders/common/slab.glsl and of the CPU reference.
#pragma once

#include <algorithm>
#include <cmath>
#include <glm/glm.hpp>
#include <limits>
#include <utility>
#include <vector>

namespace penumbra::testing {

// The box [lo, hi] cut by planes, each keeping {x : dot(n, x) + w >= 0} (xyz: n, w).
struct ClipRegion {
  glm::dvec3 lo{-0.5}, hi{0.5};
  std::vector<glm::dvec4> planes;
};

// The integral above divided by c E p, for one ray.
struct BoxRay {
  double scatter = 0.0;  // integral_0^D sigma exp(-sigma (t + l(t))) dt
  double alpha = 0.0;
};

inline BoxRay box_ray(glm::dvec3 origin, glm::dvec3 d, glm::dvec3 l, const ClipRegion& eye,
                      const ClipRegion& light, double sigma) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // Entry and exit by slabs and half-spaces, in double (camera.glsl's conventions: t >= 0).
  double t0 = 0.0, t1 = kInf;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0) {
      if (origin[a] < eye.lo[a] || origin[a] > eye.hi[a]) return {};
      continue;
    }
    double ta = (eye.lo[a] - origin[a]) / d[a], tb = (eye.hi[a] - origin[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  for (const glm::dvec4& p : eye.planes) {
    const glm::dvec3 n(p);
    const double rate = glm::dot(n, d), height = glm::dot(n, origin) + p.w;
    if (rate > 0.0) t0 = std::max(t0, -height / rate);
    if (rate < 0.0) t1 = std::min(t1, -height / rate);
    if (rate == 0.0 && height < 0.0) return {};
  }
  if (!(t0 < t1)) return {};
  const double length = t1 - t0;
  const glm::dvec3 entry = origin + t0 * d;
  // l(t) = min over faces and planes of (a_i + b_i t), t from the entry.
  std::vector<std::pair<double, double>> exits;
  for (int a = 0; a < 3; ++a) {
    if (l[a] == 0.0) continue;
    const double face = l[a] > 0.0 ? light.hi[a] : light.lo[a];
    exits.push_back({std::max(0.0, (face - entry[a]) / l[a]), -d[a] / l[a]});
  }
  for (const glm::dvec4& p : light.planes) {
    const glm::dvec3 n(p);
    const double rate = glm::dot(n, l);
    if (rate >= 0.0) continue;  // the light ray never leaves through it
    exits.push_back({std::max(0.0, (glm::dot(n, entry) + p.w) / -rate), glm::dot(n, d) / -rate});
  }
  auto exit_at = [&](double t, int& which) {
    double best = kInf;
    for (int i = 0; i < int(exits.size()); ++i) {
      const double v = exits[i].first + exits[i].second * t;
      if (v < best) best = v, which = i;
    }
    return best;
  };
  BoxRay r;
  r.alpha = sigma == kInf ? 1.0 : -std::expm1(-sigma * length);
  if (sigma == kInf) {
    // Only the skin at the entry sees light: the faces the light leaves through right at the
    // entry (exit distance 0); past it the least of them, the one growing slowest, is l(t).
    double least = kInf;
    for (const auto& e : exits)
      if (e.first < 1e-12) least = std::min(least, 1.0 + e.second);
    r.scatter = least < kInf && least > 0.0 ? 1.0 / least : 0.0;
    return r;
  }
  // Breakpoints where two exit distances meet.
  std::vector<double> cuts = {0.0, length};
  for (std::size_t i = 0; i < exits.size(); ++i)
    for (std::size_t j = i + 1; j < exits.size(); ++j) {
      const double db = exits[i].second - exits[j].second;
      if (db == 0.0) continue;
      const double t = (exits[j].first - exits[i].first) / db;
      if (t > 0.0 && t < length) cuts.push_back(t);
    }
  std::sort(cuts.begin(), cuts.end());
  for (std::size_t k = 0; k + 1 < cuts.size(); ++k) {
    const double ta = cuts[k], tb = cuts[k + 1];
    int which = 0;
    exit_at(0.5 * (ta + tb), which);
    // exp(-sigma (t + a + b t)) integrated over [ta, tb].
    const double a = exits[which].first, slope = 1.0 + exits[which].second;
    const double start = sigma * (a + slope * ta);
    const double rise = sigma * slope * (tb - ta);
    r.scatter += std::abs(rise) < 1e-12
                     ? sigma * (tb - ta) * std::exp(-start)
                     : sigma * (tb - ta) * std::exp(-start) * (-std::expm1(-rise)) / rise;
  }
  return r;
}

}  // namespace penumbra::testing
