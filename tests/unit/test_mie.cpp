// The Lorenz-Mie solver (server/mie) against published values, limits and conservation laws.
//
// Tolerance: relative 1e-6 on efficiencies and g, 1e-5 on phase-function values, or the
// rounding of the published figure where that is coarser (a value printed with d significant
// digits is only known to half a unit in its last digit; "digits" below says how many).
//
// Sign convention: the solver is Bohren & Huffman's (m = n + ik); Wiscombe's MIEV0 and
// miepython use m = n - ik and print S1, S2 as complex conjugates of B&H's.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <vector>

#include "penumbra/mie/lorenz_mie.h"
#include "penumbra/mie/optics_data.h"
#include "penumbra/mie/spectral_phase.h"

namespace {

using namespace penumbra::mie;

// Half a unit in the last of `digits` significant digits of `value`.
double half_unit(double value, int digits) {
  return 0.5 * std::pow(10.0, std::floor(std::log10(std::abs(value))) - (digits - 1));
}

// Published value with its significant digits: passes within max(rel * |ref|, half a unit).
void expect_published(double value, double ref, int digits, double rel, const char* what) {
  const double tolerance = std::max(rel * std::abs(ref), half_unit(ref, digits));
  EXPECT_NEAR(value, ref, tolerance)
      << what << ": relative error " << std::abs(value - ref) / std::abs(ref);
}

// |S|^2 from published components re + i im (each `digits` significant): tolerance
// max(rel |S|^2, the spread that rounding of the components allows).
void expect_intensity(Complex s, double re, double im, int digits, double rel, const char* what) {
  const double ref = re * re + im * im;
  const double dr = re != 0.0 ? half_unit(re, digits) : 0.0;
  const double di = im != 0.0 ? half_unit(im, digits) : 0.0;
  const double rounding = 2.0 * std::abs(re) * dr + 2.0 * std::abs(im) * di + dr * dr + di * di;
  EXPECT_NEAR(std::norm(s), ref, std::max(rel * ref, rounding))
      << what << ": relative error " << std::abs(std::norm(s) - ref) / ref;
}

MieSolution solve(double x, Complex m) {
  auto s = solve_sphere(x, m);
  EXPECT_TRUE(s.ok()) << s.error().message;
  return std::move(s).value();
}

// Hong Du, "Mie-scattering calculation", Appl. Opt. 43, 1951 (2004), table 1 (Qext, Qsca;
// the MIEV0 cases of Wiscombe 1979, NCAR/TN-140+STR), as listed in ovidiopr/scattnlay
// tests/test_bulk_sphere.cc. g: Wiscombe 1979 test output as listed in scottprahl/miepython
// tests/test_nojit.py (cases 5-19), except x = 10000, m = 1.5 - i, where miepython's 0.846309
// disagrees with the 0.846310 of Prahl's mie.w Wiscombe comparison (and with this solver,
// 0.8463099583); the latter is used.
struct DuCase {
  double x;
  double n, k;
  double qext, qsca;
  int q_digits;
  double g;  // NaN: not published
  int g_digits;
};

const DuCase kDuCases[] = {
    {0.099, 0.75, 0.0, 7.417859e-06, 7.417859e-06, 7, 0.001448, 4},
    {0.101, 0.75, 0.0, 8.033538e-06, 8.033538e-06, 7, 0.001507, 4},
    {10, 0.75, 0.0, 2.232265, 2.232265, 7, 0.896473, 6},
    {1000, 0.75, 0.0, 1.997908, 1.997908, 7, 0.844944, 6},
    {100, 1.33, 1e-5, 2.101321, 2.096594, 7, 0.868959, 6},
    {10000, 1.33, 1e-5, 2.004089, 1.723857, 7, 0.907840, 6},
    {0.055, 1.5, 1.0, 0.10149104, 1.131687e-05, 7, 0.000491, 3},
    {0.056, 1.5, 1.0, 0.1033467, 1.216311e-05, 7, 0.000509, 3},
    {100, 1.5, 1.0, 2.097502, 1.283697, 7, 0.850252, 6},
    {10000, 1.5, 1.0, 2.004368, 1.236574, 7, 0.846310, 6},
    {1, 10, 10, 2.532993, 2.049405, 7, -0.110664, 6},
    {100, 10, 10, 2.071124, 1.836785, 7, 0.556215, 6},
    {10000, 10, 10, 2.005914, 1.795393, 7, 0.548194, 6},
};

TEST(LorenzMie, DuTable1AndWiscombeAsymmetry) {
  for (const auto& c : kDuCases) {
    SCOPED_TRACE("x = " + std::to_string(c.x) + ", m = " + std::to_string(c.n) + " + " +
                 std::to_string(c.k) + "i");
    const auto s = solve(c.x, {c.n, c.k});
    const auto& e = s.efficiencies();
    expect_published(e.qext, c.qext, c.q_digits, 1e-6, "qext");
    expect_published(e.qsca, c.qsca, c.q_digits, 1e-6, "qsca");
    expect_published(e.g, c.g, c.g_digits, 1e-6, "g");
    EXPECT_NEAR(e.qabs, e.qext - e.qsca, 1e-15);
  }
}

// Wiscombe 1979 MIEV0 test case 14 (m = 1.5 - 1.0i, x = 1): S1, S2 at 0, 30, ..., 180 deg,
// 6 significant digits, as listed in miepython tests/test_nojit.py (test_12_scatter_function)
// and Prahl's mie.w "Sixth Mie Test". Components are MIEV0's (complex conjugates of ours).
TEST(LorenzMie, WiscombeAmplitudesAbsorbing) {
  const double s1[7][2] = {{0.584080, 0.190515}, {0.565702, 0.187200}, {0.517525, 0.178443},
                           {0.456340, 0.167167}, {0.400212, 0.156643}, {0.362157, 0.149391},
                           {0.348844, 0.146829}};
  const double s2[7][2] = {{0.584080, 0.190515},    {0.500161, 0.145611},   {0.287964, 0.041054},
                           {0.0362285, -0.0618265}, {-0.174875, -0.122959}, {-0.305682, -0.143846},
                           {-0.348844, -0.146829}};
  const auto s = solve(1.0, {1.5, 1.0});
  for (int i = 0; i < 7; ++i) {
    SCOPED_TRACE("theta = " + std::to_string(30 * i));
    const Amplitudes a = s.amplitudes(std::cos(M_PI * i / 6.0));
    expect_intensity(a.s1, s1[i][0], s1[i][1], 6, 1e-5, "|S1|^2");
    expect_intensity(a.s2, s2[i][0], s2[i][1], 6, 1e-5, "|S2|^2");
    // The components themselves, conjugated, to the published rounding.
    EXPECT_NEAR(a.s1.real(), s1[i][0], half_unit(s1[i][0], 6));
    EXPECT_NEAR(-a.s1.imag(), s1[i][1], half_unit(s1[i][1], 6));
    EXPECT_NEAR(a.s2.real(), s2[i][0], half_unit(s2[i][0], 6));
    EXPECT_NEAR(-a.s2.imag(), s2[i][1], half_unit(s2[i][1], 6));
  }
}

// Backscatter amplitudes S1(180 deg) of Wiscombe's MIEV0 test output (6 significant digits),
// as listed in Prahl's mie.w "Test Backscattering" and miepython's tests; qback follows.
TEST(LorenzMie, WiscombeBackscatter) {
  struct Case {
    double x, n, k, re, im;  // MIEV0 components (conjugate convention)
  };
  const Case cases[] = {
      {0.099, 0.75, 0.0, 1.81756e-8, -1.64810e-4}, {0.101, 0.75, 0.0, 2.04875e-8, -1.74965e-4},
      {10.0, 0.75, 0.0, -1.07857, -3.60881e-2},    {1000.0, 0.75, 0.0, 1.70578e1, 4.84251e2},
      {1.0, 1.33, 1e-5, 2.24362e-2, 1.43711e-1},   {100.0, 1.33, 1e-5, 5.65921e1, 4.65097e1},
      {0.055, 1.5, 1.0, 7.66140e-5, 8.33814e-5},   {0.056, 1.5, 1.0, 8.08721e-5, 8.80098e-5},
      {1.0, 1.5, 1.0, 3.48844e-1, 1.46829e-1},     {100.0, 1.5, 1.0, 2.02936e1, 4.38444},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE("x = " + std::to_string(c.x) + ", m = " + std::to_string(c.n) + " + " +
                 std::to_string(c.k) + "i");
    const auto s = solve(c.x, {c.n, c.k});
    const Amplitudes back = s.amplitudes(-1.0);
    // Only |S1(180)| is comparable: MIEV0's sign of S1 differs for some cases.
    expect_intensity(back.s1, c.re, c.im, 6, 1e-5, "|S1(180)|^2");
    EXPECT_NEAR(s.efficiencies().qback, 4.0 * std::norm(back.s1) / (c.x * c.x),
                1e-12 * s.efficiencies().qback);
  }
}

// Many-digit references. scattnlay 2.4 (x = 2 pi, m = 1.5 and 1.5 + 0.1i) as quoted in
// miepython tests/test_scattnlay_reference.py; miepython's own (m = 1.5 - 0.5i, x = 2.5 and
// m = 1.55 - 0.1i, x = 2 pi 0.525 / 0.6328) in its tests/test_nojit.py.
TEST(LorenzMie, ManyDigitReferences) {
  struct Case {
    double x, n, k, qext, qsca, qback, g;
  };
  const Case cases[] = {
      {2 * M_PI, 1.5, 0.0, 2.351382357157882, 2.351382357157882, 2.53277025110356,
       0.583423159613144},
      {2 * M_PI, 1.5, 0.1, 2.5837269073859774, 1.3566707303067342, 0.1707308516638513,
       0.8266873213103347},
      {2.5, 1.5, 0.5, 2.562873497454734, 1.097071819088392, 0.123586468179818, 0.748905978948507},
      {2 * M_PI * 0.525 / 0.6328, 1.55, 0.1, 2.86165188243, 1.66424911991, 0.20599534080,
       0.80128972639},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE("x = " + std::to_string(c.x) + ", m = " + std::to_string(c.n) + " + " +
                 std::to_string(c.k) + "i");
    const auto e = solve(c.x, {c.n, c.k}).efficiencies();
    EXPECT_NEAR(e.qext, c.qext, 1e-9 * c.qext);
    EXPECT_NEAR(e.qsca, c.qsca, 1e-9 * c.qsca);
    // qback is an alternating series; the references carry ~1e-10 of it (miepython's note).
    EXPECT_NEAR(e.qback, c.qback, 1e-8 * c.qback);
    EXPECT_NEAR(e.g, c.g, 1e-9);
  }
}

// Bohren & Huffman 1983, appendix A, output of BHMIE for m = 1.55, x = 5.213 (a 0.525 um
// sphere at 0.6328 um): S11 / S11(0) and POL = -S12 / S11 every 9 degrees (6 significant
// digits), as transcribed in miepython tests/test_nojit.py (test_mie_phase_matrix_bohren).
TEST(LorenzMie, BohrenHuffmanAppendix) {
  const double s11[21] = {1.0,        0.785390,   0.356897,   0.0766119,  0.0355355, 0.0701845,
                          0.0574313,  0.0219660,  0.0125959,  0.0173750,  0.0124601, 0.00679093,
                          0.00954239, 0.00863419, 0.00227421, 0.00543998, 0.0160243, 0.0188852,
                          0.0195254,  0.0301676,  0.0383189};
  const double pol[21] = {0.0,       -0.00459811, -0.0458541, -0.364744, -0.534997, 0.00959953,
                          0.0477927, -0.440604,   -0.831996,  0.0341670, 0.230462,  -0.713472,
                          -0.756255, -0.281215,   -0.239612,  -0.850804, -0.706334, -0.891081,
                          -0.783319, -0.196194,   0.0};
  // BH ran x = 2 pi 0.525 / 0.6328 = 5.21282 (printed 5.213); the printed x misses by 1e-4.
  const auto s = solve(2.0 * M_PI * 0.525 / 0.6328, {1.55, 0.0});
  expect_published(s.efficiencies().qext, 3.10543, 6, 1e-6, "qext");
  expect_published(s.efficiencies().qback, 2.92534, 6, 1e-6, "qback");
  expect_published(s.efficiencies().g, 0.63314, 5, 1e-6, "g");
  const double forward = MieSolution::intensity(s.amplitudes(1.0));
  for (int i = 0; i < 21; ++i) {
    SCOPED_TRACE("theta = " + std::to_string(9 * i));
    const Amplitudes a = s.amplitudes(std::cos(M_PI * i / 20.0));
    const double i11 = MieSolution::intensity(a);
    expect_published(i11 / forward, s11[i], 6, 1e-5, "S11 / S11(0)");
    const double p = (std::norm(a.s1) - std::norm(a.s2)) / (std::norm(a.s1) + std::norm(a.s2));
    EXPECT_NEAR(p, pol[i], pol[i] != 0.0 ? half_unit(pol[i], 6) : 1e-9) << "POL";
  }
}

// Nearly matched spheres, where a_n, b_n ~ (m - 1) and every digit lost to cancellation
// shows. No published table was found at these indices; the references are an independent
// 40-digit evaluation of B&H eqs. 4.53, 4.61, 4.62, 4.74 with mpmath 1.3 Bessel functions
// (besselj/bessely of half-integer order, no recurrences), N_stop + 10 terms.
TEST(LorenzMie, NearlyMatchedIndex) {
  struct Case {
    double x, n, k, qext, qsca, qback, g;
    double p[7];  // normalized phase function at 0, 30, ..., 180 deg, 1/sr
  };
  const Case cases[] = {
      {10.0,
       1.05,
       0.0,
       0.48352872571767482,
       0.48352872571767482,
       0.0010922804043942235,
       0.9697065357451297,
       {7.49379113403749, 0.0474695611779775, 0.00177756584488704, 0.000469089147010466,
        0.000404830688992847, 4.92894488059427e-6, 0.000179763700019819}},
      {100.0,
       1.0001,
       0.0,
       0.0001999098376542046,
       0.0001999098376542046,
       2.5850513501962992e-9,
       0.99949290779035391,
       {707.797339316875, 1.90471616408288e-6, 3.03315166686299e-5, 7.91989924086435e-6,
        3.62026928716919e-6, 1.09851596349188e-11, 1.02902314702937e-6}},
      {50.0,
       1.05,
       0.001,
       2.9491802266491816,
       2.8130502753216932,
       0.00033108471716818878,
       0.99160299887165556,
       {156.07579219232, 0.00337841410989855, 0.000421741113088519, 0.000122528074295025,
        4.97661134711419e-5, 3.49858780986329e-5, 9.36594873219488e-6}},
      {1.0,
       1.0001,
       0.0,
       8.0902312653684321e-9,
       8.0902312653684321e-9,
       7.5830703838612442e-9,
       0.16693613390825982,
       {0.17487339209566, 0.145000305367503, 0.0892210492552885, 0.0579019972465494,
        0.0583095095288504, 0.0693536732449573, 0.0745889144462121}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE("x = " + std::to_string(c.x) + ", m = " + std::to_string(c.n) + " + " +
                 std::to_string(c.k) + "i");
    const auto s = solve(c.x, {c.n, c.k});
    const auto& e = s.efficiencies();
    EXPECT_NEAR(e.qext, c.qext, 1e-9 * c.qext);
    EXPECT_NEAR(e.qsca, c.qsca, 1e-9 * c.qsca);
    // qback and the deep minima (1.1e-11 /sr at 150 deg for m = 1.0001, 1e-14 of the forward
    // peak) are sums that cancel to ~1e-8 of their terms: double keeps ~1e-7 of them.
    EXPECT_NEAR(e.qback, c.qback, 1e-6 * c.qback);
    EXPECT_NEAR(e.g, c.g, 1e-9);
    for (int i = 0; i < 7; ++i)
      EXPECT_NEAR(s.phase_normalized(std::cos(M_PI * i / 6.0)), c.p[i], 1e-6 * c.p[i])
          << "theta = " << 30 * i;
  }
}

// Rayleigh limit, x = 1e-3: B&H eqs. 5.7-5.8 with the x^3 correction of Qabs (Penndorf
// 1962), Qsca = (8/3) x^4 |(m^2-1)/(m^2+2)|^2 (+ O(x^2) relative), p = 3 (1 + mu^2) / (16 pi).
TEST(LorenzMie, RayleighLimit) {
  const double x = 1e-3;
  for (Complex m : {Complex(1.33, 0.0), Complex(1.5, 1.0), Complex(0.75, 0.0), Complex(10, 10)}) {
    SCOPED_TRACE("m = " + std::to_string(m.real()) + " + " + std::to_string(m.imag()) + "i");
    const auto s = solve(x, m);
    const Complex m2 = m * m, alpha = (m2 - 1.0) / (m2 + 2.0);
    const double qsca = 8.0 / 3.0 * std::pow(x, 4) * std::norm(alpha);
    const double qabs =
        4.0 * x *
        (alpha * (1.0 + x * x / 15.0 * alpha * (m2 * m2 + 27.0 * m2 + 38.0) / (2.0 * m2 + 3.0)))
            .imag();
    const auto& e = s.efficiencies();
    EXPECT_NEAR(e.qsca, qsca, 1e-5 * qsca);
    if (m.imag() > 0.0) {
      EXPECT_NEAR(e.qabs, qabs, 1e-9 * qabs);
    }
    EXPECT_NEAR(e.g, 0.0, 1e-5);
    for (double mu : {1.0, 0.5, 0.0, -0.3, -1.0})
      EXPECT_NEAR(s.phase_normalized(mu), 3.0 * (1.0 + mu * mu) / (16.0 * M_PI), 1e-5)
          << "mu = " << mu;
  }
}

// Energy: |S1|^2 + |S2|^2 is a polynomial of degree 2 N in mu, so Gauss-Legendre with N + 1
// nodes integrates it exactly; the normalized phase function must give 1 and its first
// moment the series g, over the whole size range and for absorbing spheres.
TEST(LorenzMie, PhaseFunctionConservesEnergy) {
  for (Complex m : {Complex(1.33, 1e-8), Complex(1.5, 1.0), Complex(1.0001, 0.0)}) {
    for (double x : {0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0}) {
      SCOPED_TRACE("x = " + std::to_string(x) + ", m = " + std::to_string(m.real()));
      const auto s = solve(x, m);
      std::vector<double> mu, w;
      gauss_legendre(s.terms() + 1, mu, w);
      double total = 0.0, first = 0.0;
      for (std::size_t i = 0; 2 * i < mu.size(); ++i) {
        Amplitudes at, mirror;
        s.amplitudes_pair(mu[i], at, mirror);
        const double norm = M_PI * x * x * s.efficiencies().qsca;
        const double p = MieSolution::intensity(at) / norm;
        const double q = MieSolution::intensity(mirror) / norm;  // at -mu[i] = mu[n-1-i]
        const bool middle = mu.size() - 1 - i == i;
        total += w[i] * (middle ? p : p + q);
        first += w[i] * (middle ? 0.0 : mu[i] * (p - q));
      }
      // Rounding over 10^4 nodes and terms leaves ~1e-9 at x = 10^4.
      EXPECT_NEAR(2.0 * M_PI * total, 1.0, 1e-8);
      EXPECT_NEAR(2.0 * M_PI * first, s.efficiencies().g, 1e-8);
    }
  }
}

TEST(LorenzMie, RejectsOutOfRange) {
  EXPECT_FALSE(solve_sphere(0.0, {1.33, 0.0}).ok());
  EXPECT_FALSE(solve_sphere(NAN, {1.33, 0.0}).ok());
  EXPECT_FALSE(solve_sphere(1e6, {1.33, 0.0}).ok());
  EXPECT_FALSE(solve_sphere(1.0, {1.33, -0.1}).ok());
  EXPECT_FALSE(solve_sphere(1.0, {1.0, 0.0}).ok());
  EXPECT_EQ(terms_needed(10000.0), 10089);  // Wiscombe 1980 eq. 4
}

// Water: IAPWS R9-97 check values (Caleb Bell's chemicals library and jjgomera/iapws
// docstrings, via shared/data/spectral.json) and its 5 C table; Kell 1975 density.
TEST(OpticsData, WaterRefractiveIndex) {
  EXPECT_NEAR(water_refractive_index(589.3, {25.0, 997.047435}).real(), 1.3328581926471605, 1e-9);
  EXPECT_NEAR(water_refractive_index(226.5, {25.0, 997.047435}).real(), 1.39277824, 1e-8);
  const WaterState cold{5.0, 999.9668};
  EXPECT_NEAR(water_refractive_index(380.0, cold).real(), 1.346583, 5e-7);
  EXPECT_NEAR(water_refractive_index(550.0, cold).real(), 1.335602, 5e-7);
  EXPECT_NEAR(water_refractive_index(780.0, cold).real(), 1.329844, 5e-7);
  // With the density from the temperature the 5 C index moves by < 1e-6.
  EXPECT_NEAR(water_refractive_index(550.0, {5.0, 0.0}).real(), 1.335602, 2e-6);
  // Kell's formula against the densities spectral.json's table used: 3e-6 relative, which
  // moves n by < 1e-6.
  EXPECT_NEAR(water_density_kg_m3(5.0), 999.9668, 5e-3);
  EXPECT_NEAR(water_density_kg_m3(20.0), 998.2067, 5e-3);
  EXPECT_NEAR(water_density_kg_m3(25.0), 997.047, 5e-3);
  // Hale & Querry k at a tabulated wavelength and between two.
  EXPECT_DOUBLE_EQ(water_refractive_index(550.0).imag(), 1.96e-9);
  const double k = water_refractive_index(562.5).imag();
  EXPECT_GT(k, 1.96e-9);
  EXPECT_LT(k, 3.6e-9);
}

// CIE 1931 at 555 nm (the table's own row) and D65 white -> sRGB (1, 1, 1).
TEST(OpticsData, ColourMatching) {
  const auto xyz = cie1931_xyz(555.0);
  EXPECT_DOUBLE_EQ(xyz[0], 0.51205);
  EXPECT_DOUBLE_EQ(xyz[1], 1.0);
  EXPECT_DOUBLE_EQ(xyz[2], 0.00575);
  EXPECT_EQ(cie1931_xyz(300.0)[1], 0.0);
  const auto white = xyz_to_linear_srgb({0.95045593, 1.0, 1.08905775});
  for (double c : white) EXPECT_NEAR(c, 1.0, 2e-6);
}

}  // namespace
