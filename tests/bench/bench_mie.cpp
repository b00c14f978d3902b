// bench_mie: Lorenz-Mie solver cost per wavelength and size parameter, and the preset RGB
// tables' compute time. Median of several runs; a program that prints, not a timed test.
//   bench_mie [--runs N] [--threads N]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "penumbra/mie/lorenz_mie.h"
#include "penumbra/mie/spectral_phase.h"

namespace {

using namespace penumbra::mie;
using Clock = std::chrono::steady_clock;

template <class F>
double median_ms(int runs, F&& f) {
  std::vector<double> ms;
  for (int r = 0; r < runs; ++r) {
    const auto start = Clock::now();
    f();
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 5, threads = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--runs")) runs = std::max(1, std::atoi(argv[i + 1]));
    if (!std::strcmp(argv[i], "--threads")) threads = std::max(0, std::atoi(argv[i + 1]));
  }
  // One wavelength of a water drop: the coefficients and efficiencies, then the phase function
  // at the 1024 angles of a GPU table (512 symmetric pairs).
  const Complex water(1.3336, 1.96e-9);
  std::printf("solver, m = 1.3336 + 1.96e-9i, median of %d runs\n", runs);
  std::printf("%10s %8s %14s %20s\n", "x", "terms", "solve_ms", "phase_1024_angles_ms");
  for (double x : {1.0, 10.0, 100.0, 1000.0, 10000.0}) {
    int terms = 0;
    const double solve = median_ms(runs, [&] {
      auto s = solve_sphere(x, water);
      terms = s->terms();
    });
    auto s = solve_sphere(x, water);
    double sink = 0.0;
    const double phase = median_ms(runs, [&] {
      for (int i = 0; i < 512; ++i) {
        Amplitudes a, b;
        s->amplitudes_pair(std::cos(M_PI * i / 1023.0), a, b);
        sink += MieSolution::intensity(a) + MieSolution::intensity(b);
      }
    });
    std::printf("%10g %8d %14.4f %20.4f%s\n", x, terms, solve, phase, sink < 0 ? "!" : "");
  }

  std::printf("\npreset tables (1024 entries), median of %d runs, threads %s\n", runs,
              threads ? std::to_string(threads).c_str() : "= hardware");
  std::printf("%10s %12s %8s %10s %12s\n", "preset", "wavelengths", "sizes", "max_terms",
              "compute_ms");
  for (const auto& name : preset_names()) {
    auto params = preset_params(name).value();
    params.threads = threads;
    RgbPhaseTable table;
    const double ms = median_ms(runs, [&] { table = compute_rgb_table(params).value(); });
    std::printf("%10s %12d %8d %10d %12.1f\n", name.c_str(), table.wavelengths, table.size_nodes,
                table.max_terms, ms);
  }
  return 0;
}
