// Median and minimum device-side frame time over repeated renders of one scene, shared by the
// benchmarks. The first render builds pipelines, uploads the volume and (with an error target)
// makes the error estimate, so it is not timed.
#pragma once

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "penumbra/render/renderer.h"

namespace penumbra::bench {

struct Timing {
  double median_ms = 0, min_ms = 0;
  double first_ms = 0, estimate_ms = 0;  // the untimed first frame, and its error estimate
  render::RenderOutput last;
};

inline Timing time_frames(render::Renderer& renderer, const scene::FrameSetup& setup,
                          const formats::Volume& volume, int frames) {
  std::vector<double> ms;
  Timing t;
  for (int i = 0; i < frames + 1; ++i) {
    auto out = renderer.render(setup, volume);
    if (!out) {
      std::fprintf(stderr, "render failed: %s\n", out.error().message.c_str());
      std::exit(1);
    }
    if (i > 0) ms.push_back(out->stats.render_ms);
    if (i == 0) t.first_ms = out->stats.render_ms, t.estimate_ms = out->stats.estimate_ms;
    t.last = std::move(*out);
  }
  std::sort(ms.begin(), ms.end());
  t.median_ms =
      ms.size() % 2 ? ms[ms.size() / 2] : 0.5 * (ms[ms.size() / 2 - 1] + ms[ms.size() / 2]);
  t.min_ms = ms.front();
  return t;
}

}  // namespace penumbra::bench
