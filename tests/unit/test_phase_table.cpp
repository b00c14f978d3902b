// Tabulated phase functions: the shared 1D table warp (shaders/common/phase_table.glsl) in
// double and float, parsing and rejecting users' tables (protocol), resampling them onto the
// GPU table with its error report, the HG blend, and the computed presets (server/mie).
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "penumbra/mie/gpu_table.h"
#include "penumbra/mie/lorenz_mie.h"
#include "penumbra/mie/spectral_phase.h"
#include "penumbra/mie/table_grid.h"
#include "penumbra/protocol/phase_table.h"
#include "shared_math.h"

namespace {

namespace f64 = penumbra::shared::f64;
namespace f32 = penumbra::shared::f32;
using namespace penumbra;

double omc(double theta) { return 2.0 * std::pow(std::sin(0.5 * theta), 2); }
double opc(double theta) { return 2.0 * std::pow(std::cos(0.5 * theta), 2); }

double hg_normalized(double theta, double g) {
  return f64::pen_hg_normalized(omc(theta), opc(theta), g);
}

TEST(PhaseTableWarp, RoundTripsAndIsMonotonic) {
  double previous = -1.0;
  for (int i = 0; i <= 1000; ++i) {
    const double u = i / 1000.0;
    const double theta = f64::pen_phase1d_theta(u), back = f64::pen_phase1d_theta_back(u);
    EXPECT_NEAR(back, M_PI - theta, 1e-15);
    // From the side whose angle keeps its digits (1 - cos and 1 + cos swap with theta_back).
    const double u_back = u <= 0.5 ? f64::pen_phase1d_u(omc(theta), opc(theta))
                                   : f64::pen_phase1d_u(opc(back), omc(back));
    EXPECT_NEAR(u_back, u, 1e-13);
    EXPECT_GT(theta, previous);
    previous = theta;
  }
  EXPECT_EQ(f64::pen_phase1d_u(0.0, 2.0), 0.0);
  EXPECT_EQ(f64::pen_phase1d_u(2.0, 0.0), 1.0);
  // The Jacobian against a central difference.
  for (double u : {0.1, 0.5, 0.9})
    EXPECT_NEAR(f64::pen_phase1d_dtheta_du(u),
                (f64::pen_phase1d_theta(u + 1e-6) - f64::pen_phase1d_theta(u - 1e-6)) / 2e-6, 1e-6);
}

// float32 keeps its digits at both peaks: theta = 1e-6 rad from the diffraction spike and
// from the glory, where 1 - cos theta = 5e-13.
TEST(PhaseTableWarp, FloatKeepsDigitsAtBothEnds) {
  for (double theta : {1e-6, 1e-4, 0.3, M_PI / 2, M_PI - 0.3, M_PI - 1e-4, M_PI - 1e-6}) {
    const double u = f64::pen_phase1d_u(omc(theta), opc(theta));
    const float u32 = f32::pen_phase1d_u(float(omc(theta)), float(opc(theta)));
    EXPECT_NEAR(u32, u, 2e-7 * std::max(u, 1e-3)) << "theta = " << theta;
  }
}

TEST(PhaseTableWarp, TexcoordAndBlend) {
  EXPECT_DOUBLE_EQ(f64::pen_phase1d_texcoord(0.0, 1024), 0.5 / 1024);
  EXPECT_DOUBLE_EQ(f64::pen_phase1d_texcoord(1.0, 1024), 1023.5 / 1024);
  EXPECT_DOUBLE_EQ(f64::pen_phase_blend(2.0, 4.0, 0.25), 3.5);
}

// -- parsing ---------------------------------------------------------------------------------

TEST(PhaseTableParse, CsvForms) {
  auto rgb = protocol::parse_phase_table(
      "# MiePlot export\nangle,r,g,b\n0,1,2,3\n90,0.5,0.5,0.5\n180,0.1,0.2,0.3\n");
  ASSERT_TRUE(rgb.ok()) << rgb.error().message;
  EXPECT_EQ(rgb->kind, protocol::PhaseTable::Kind::rgb);
  EXPECT_EQ(rgb->rows(), 3u);
  EXPECT_EQ(rgb->values[2][0], 3.0);

  auto bare = protocol::parse_phase_table("0\t1\t1\t1\n180\t2\t2\t2\n");
  ASSERT_TRUE(bare.ok()) << bare.error().message;
  EXPECT_EQ(bare->kind, protocol::PhaseTable::Kind::rgb);

  auto grey = protocol::parse_phase_table("0 5\n45 1e-1\n180 +2\n");
  ASSERT_TRUE(grey.ok()) << grey.error().message;
  EXPECT_EQ(grey->kind, protocol::PhaseTable::Kind::grey);

  auto spectral = protocol::parse_phase_table("theta; 450 nm; 550nm; 650\n0;1;1;1\n180;1;1;1\n");
  ASSERT_TRUE(spectral.ok()) << spectral.error().message;
  EXPECT_EQ(spectral->kind, protocol::PhaseTable::Kind::spectral);
  EXPECT_EQ(spectral->wavelengths_nm, (std::vector<double>{450, 550, 650}));

  auto json = protocol::parse_phase_table(
      R"({"header": ["angle", 450, 650], "rows": [[0, 1, 2], [30, 0.5, 0.5], [180, 1, 0]]})");
  ASSERT_TRUE(json.ok()) << json.error().message;
  EXPECT_EQ(json->kind, protocol::PhaseTable::Kind::spectral);
  EXPECT_EQ(json->values[1][0], 2.0);
}

struct BadTable {
  const char* name;
  std::string text;
  std::string message_part;  // what the message must name
  std::string field;
};

TEST(PhaseTableParse, RejectsBadTablesNamingRowAndColumn) {
  const BadTable cases[] = {
      {"unsorted", "0,1,1,1\n90,1,1,1\n60,1,1,1\n180,1,1,1\n", "line 3 (data row 3), column 1",
       "rows[2][0]"},
      {"duplicate", "0,1,1,1\n90,1,1,1\n90,1,1,1\n180,1,1,1\n", "repeats", "rows[2][0]"},
      {"negative", "0,1,1,1\n90,1,-0.5,1\n180,1,1,1\n", "line 2 (data row 2), column 3",
       "rows[1][2]"},
      {"nan", "0,1,1,1\n90,nan,1,1\n180,1,1,1\n", "is NaN", "rows[1][1]"},
      {"inf", "0,1,1,1\n90,1,1,inf\n180,1,1,1\n", "infinite", "rows[1][3]"},
      {"overflow", "0,1,1,1\n90,1,1,1e999\n180,1,1,1\n", "infinite", "rows[1][3]"},
      {"columns", "0,1,1,1\n90,1,1\n180,1,1,1\n", "2 columns... ", "rows[1]"},
      {"columns_header", "angle,r,g,b\n0,1,1,1\n180,1,1,1,1\n", "5 columns, expected 4", "rows[1]"},
      {"below_0", "-1,1,1,1\n180,1,1,1\n", "outside [0, 180]", "rows[0][0]"},
      {"above_180", "0,1,1,1\n180.5,1,1,1\n", "outside [0, 180]", "rows[1][0]"},
      {"one_row", "angle,r,g,b\n0,1,1,1\n", "at least 2 data rows", "rows"},
      {"not_a_number", "0,1,1,1\n90,1,x,1\n180,1,1,1\n", "'x' is not a number", "rows[1][2]"},
      {"not_spanning", "0,1,1,1\n170,1,1,1\n", "last angle must be 180", "rows[1][0]"},
      {"zero_column", "0,1,0,1\n180,1,0,1\n", "zero at every angle", "rows[*][2]"},
      {"bad_header", "angle,r,x,b\n0,1,1,1\n180,1,1,1\n", "header column 3", "header[2]"},
      {"json_negative", R"({"rows": [[0, 1], [90, -1], [180, 1]]})", "row 2, column 2",
       "rows[1][1]"},
      {"json_unknown", R"({"rows": [[0, 1], [180, 1]], "units": "sr"})", "unknown field", "units"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    auto table = protocol::parse_phase_table(c.text);
    ASSERT_FALSE(table.ok());
    if (std::string(c.name) == "columns") {
      EXPECT_NE(table.error().message.find("line 2 (data row 2): 3 columns, expected 4"),
                std::string::npos)
          << table.error().message;
    } else {
      EXPECT_NE(table.error().message.find(c.message_part), std::string::npos)
          << table.error().message;
    }
    EXPECT_EQ(table.error().field, c.field) << table.error().message;
  }
}

TEST(PhaseTableParse, RejectsTooLarge) {
  std::string rows = "0,1,1,1\n";
  for (int i = 1; i < 20; ++i) rows += std::to_string(i) + ",1,1,1\n";
  rows += "180,1,1,1\n";
  protocol::PhaseTableLimits limits;
  limits.max_rows = 10;
  auto many = protocol::parse_phase_table(rows, limits);
  ASSERT_FALSE(many.ok());
  EXPECT_EQ(many.error().code, "too_large");
  EXPECT_NE(many.error().message.find("line 11"), std::string::npos) << many.error().message;
  limits = {};
  limits.max_bytes = 64;
  auto big = protocol::parse_phase_table(rows, limits);
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.error().code, "too_large");
  EXPECT_NE(big.error().message.find("bytes"), std::string::npos);
}

// -- resampling ------------------------------------------------------------------------------

// A CSV table of three HG lobes (g = 0.5, 0.8, -0.3) on a non-uniform grid, dense toward 0
// where the g = 0.8 lobe is narrow, written with 17 digits: it must come back as the same
// phase functions, normalised, with a small reported error.
TEST(PhaseTableResample, CsvRoundTrip) {
  const double g[3] = {0.5, 0.8, -0.3};
  std::ostringstream csv;
  csv.precision(17);
  csv << "angle,r,g,b\n";
  const int rows = 721;
  for (int i = 0; i < rows; ++i) {
    const double t = double(i) / (rows - 1);
    const double angle = i == rows - 1 ? 180.0 : 180.0 * (0.3 * t * t + 0.7 * t);
    csv << angle;
    for (double gc : g) csv << "," << 7.0 * hg_normalized(angle * M_PI / 180.0, gc);
    csv << "\n";
  }
  auto table = protocol::parse_phase_table(csv.str());
  ASSERT_TRUE(table.ok()) << table.error().message;
  auto resampled = mie::resample_table(*table, 1024);
  ASSERT_TRUE(resampled.ok()) << resampled.error().message;
  const auto& t = resampled->table;
  for (int c = 0; c < 3; ++c) {
    SCOPED_TRACE("channel " + std::to_string(c));
    EXPECT_NEAR(mie::table_sphere_integral(t.normalized[c]), 1.0, 1e-12);
    // The input's own linear-in-theta integral differs from the exact HG one by ~1e-5.
    EXPECT_LT(resampled->error.energy[c], 1e-4);
    EXPECT_LT(resampled->error.max_relative[c], 2e-3);
    EXPECT_NEAR(t.g[c], g[c], 1e-3);
    for (int i = 0; i < 1024; i += 31)
      EXPECT_NEAR(t.normalized[c][i], hg_normalized(t.theta_rad[i], g[c]),
                  2e-3 * hg_normalized(t.theta_rad[i], g[c]))
          << "theta = " << t.theta_rad[i];
  }
  // A kink between two table entries (90 deg is no entry of an even-sized table) is reported,
  // not hidden; with an odd size 90 deg is an entry and the rows come back exactly.
  auto coarse = protocol::parse_phase_table("0,10\n90,1\n180,10\n");
  auto even = mie::resample_table(*coarse, 256);
  auto odd = mie::resample_table(*coarse, 257);
  ASSERT_TRUE(even.ok() && odd.ok());
  EXPECT_GT(even->error.max_relative[0], 0.01);
  EXPECT_EQ(even->error.max_relative_at_deg[0], 90.0);
  EXPECT_LT(odd->error.max_relative[0], 1e-9);
  EXPECT_LT(odd->error.energy[0], 1e-3);  // linear in u vs linear in theta between entries
}

TEST(PhaseTableResample, SpectralColumnsOfOneFunctionAreGrey) {
  std::ostringstream csv;
  csv.precision(17);
  csv << "angle,450,500,550,600,650\n";
  for (int i = 0; i <= 180; ++i) {
    csv << i;
    for (int j = 0; j < 5; ++j) csv << "," << hg_normalized(i * M_PI / 180.0, 0.6);
    csv << "\n";
  }
  auto table = protocol::parse_phase_table(csv.str());
  ASSERT_TRUE(table.ok()) << table.error().message;
  auto resampled = mie::resample_table(*table, 512);
  ASSERT_TRUE(resampled.ok()) << resampled.error().message;
  for (int i = 0; i < 512; ++i) {
    EXPECT_NEAR(resampled->table.normalized[0][i], resampled->table.normalized[1][i],
                1e-12 * resampled->table.normalized[1][i]);
    EXPECT_NEAR(resampled->table.normalized[2][i], resampled->table.normalized[1][i],
                1e-12 * resampled->table.normalized[1][i]);
  }
}

// -- GPU table and blend ---------------------------------------------------------------------

TEST(GpuPhaseTable, RenormalizedWithFactorsAndBlend) {
  auto params = mie::preset_params("glory").value();
  params.wavelengths = 20;  // a quick spectrum; the preset itself is checked below
  auto gpu = mie::build_table(params);
  ASSERT_TRUE(gpu.ok()) << gpu.error().message;
  ASSERT_EQ(gpu->size, 1024);
  for (int c = 0; c < 3; ++c) {
    float peak = 0.0f;
    std::vector<double> normalized(gpu->size);
    for (int i = 0; i < gpu->size; ++i) {
      peak = std::max(peak, gpu->rgb[3 * i + c]);
      normalized[i] = gpu->rgb[3 * i + c] * gpu->to_normalized[c];
    }
    EXPECT_EQ(peak, 1.0f);
    EXPECT_NEAR(mie::table_sphere_integral(normalized), 1.0, 1e-6);
  }
  // Blend: the table at w = 1, HG at w = 0, and a normalized blend still integrates to 1.
  for (double theta : {0.0, 0.5, 2.0, M_PI}) {
    const auto table = mie::blend_with_hg(*gpu, theta, 0.7, 1.0, false);
    const auto hg = mie::blend_with_hg(*gpu, theta, 0.7, 0.0, true);
    EXPECT_NEAR(hg[1], hg_normalized(theta, 0.7), 1e-12);
    EXPECT_LE(table[0], 1.0);
  }
  // 2 pi int blend sin dtheta by Simpson over 20000 intervals (the table is piecewise linear
  // in u, so a fine theta grid resolves it to ~1e-6).
  const int n = 20000;
  double sum = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double theta = M_PI * i / n;
    const double w = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    sum += w * mie::blend_with_hg(*gpu, theta, 0.5, 0.4, true)[2] * std::sin(theta);
  }
  EXPECT_NEAR(2.0 * M_PI * sum * (M_PI / n) / 3.0, 1.0, 2e-3);
}

// How well the 1024-entry warped table holds a true single-wavelength phase function: its
// linear-in-u integral of the exact samples against the exact 1 (the energy a renderer would
// gain or lose by the table alone).
TEST(GpuPhaseTable, WarpedGridHoldsForwardPeakEnergy) {
  for (double radius_um : {5.0, 500.0}) {
    const double x = 2.0 * M_PI * radius_um / 0.55;
    auto s = mie::solve_sphere(x, {1.3356, 0.0});
    ASSERT_TRUE(s.ok());
    const auto theta = mie::table_theta(1024);
    std::vector<double> p(theta.size());
    for (std::size_t i = 0; i < theta.size(); ++i) p[i] = s->phase_normalized(std::cos(theta[i]));
    EXPECT_NEAR(mie::table_sphere_integral(p), 1.0, radius_um < 100 ? 1e-3 : 2e-2)
        << "r = " << radius_um << " um";
  }
}

// -- presets ---------------------------------------------------------------------------------

double angle_of_max(const mie::RgbPhaseTable& t, int c, double lo_deg, double hi_deg) {
  double best = -1.0, at = 0.0;
  for (std::size_t i = 0; i < t.u.size(); ++i) {
    const double deg = t.theta_rad[i] * 180.0 / M_PI;
    if (deg >= lo_deg && deg <= hi_deg && t.normalized[c][i] > best) {
      best = t.normalized[c][i];
      at = deg;
    }
  }
  return at;
}

TEST(MiePresets, GloryHasItsRedRingNear176Degrees) {
  auto t = mie::compute_rgb_table(mie::preset_params("glory").value());
  ASSERT_TRUE(t.ok()) << t.error().message;
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(mie::table_sphere_integral(t->normalized[c]), 1.0, 1e-12);
  // Laven (philiplaven.com/p6.html, via shared/data/spectral.json): r = 5 um gives the inner
  // red ring ~4 degrees from the antisolar point. Red peaks farther out than blue.
  const double red = angle_of_max(*t, 0, 173.0, 178.5);
  const double blue = angle_of_max(*t, 2, 173.0, 178.5);
  EXPECT_NEAR(red, 176.0, 1.0);
  EXPECT_GT(blue, red);
}

TEST(MiePresets, RainbowPrimaryBowNear138DegreesRedOutside) {
  auto t = mie::compute_rgb_table(mie::preset_params("rainbow").value());
  ASSERT_TRUE(t.ok()) << t.error().message;
  const double red = angle_of_max(*t, 0, 130.0, 145.0);
  const double blue = angle_of_max(*t, 2, 130.0, 145.0);
  EXPECT_NEAR(red, 137.8, 1.0);
  EXPECT_GT(blue, red);  // violet bends more: smaller bow radius, larger scattering angle
  EXPECT_GT(t->g[1], 0.8);
}

TEST(MiePresets, FogIsNearlyGrey) {
  auto t = mie::compute_rgb_table(mie::preset_params("fog").value());
  ASSERT_TRUE(t.ok()) << t.error().message;
  // A broad distribution keeps colour only where every drop size puts it at the same angle:
  // the aureole (diffraction width ~ lambda / r: blue at 0, red beyond ~1 deg), the fogbow
  // (130-140 deg) and the glory. Elsewhere the channels agree to ~15% (with ~5% of it the
  // quadrature noise of 48 radii x 40 wavelengths, by comparison with 192 radii).
  double worst = 0.0;
  for (std::size_t i = 0; i < t->u.size(); ++i) {
    const double deg = t->theta_rad[i] * 180.0 / M_PI;
    if (deg < 10.0 || (deg > 125.0 && deg < 145.0) || deg > 170.0) continue;
    for (int c : {0, 2})
      worst = std::max(worst, std::abs(t->normalized[c][i] / t->normalized[1][i] - 1.0));
  }
  EXPECT_LT(worst, 0.25);
  EXPECT_GT(t->normalized[2][0], t->normalized[1][0]);  // blue forward peak is the narrowest
  for (int c : {0, 2}) EXPECT_NEAR(t->g[c], t->g[1], 0.01);
  std::printf("fog: worst channel ratio %.3f away from the coloured regions\n", worst);
}

// The channels' extinction (phase.mie.extinction "spectral") of droplets far smaller than the
// wavelength, of a fixed index (no dispersion): Rayleigh's Q_ext = (8/3) x^4 |(m^2 - 1) /
// (m^2 + 2)|^2, so C_ext goes as lambda^-4 and channel c's extinction relative to the
// luminance's is sum w_c lambda^-4 / sum w_c over sum ybar lambda^-4 / sum ybar (the table's
// own colour-matching weights w_c), to O(x^2) = 0.7% here.
TEST(MieExtinction, SmallDropletsFollowRayleighPerChannel) {
  mie::MieParams p;
  p.distribution.radius_um = 0.005;
  p.fixed_index = std::complex<double>(1.33, 0.0);
  p.wavelengths = 81;
  p.table_size = 64;
  auto t = mie::compute_rgb_table(p);
  ASSERT_TRUE(t.ok()) << t.error().message;
  std::array<double, 3> ext{}, weight{};
  double y_ext = 0.0, y_weight = 0.0;
  for (int j = 0; j < p.wavelengths; ++j) {
    const double lambda = 380.0 + 400.0 * j / (p.wavelengths - 1);
    const double dl = j == 0 || j == p.wavelengths - 1 ? 0.5 : 1.0;
    const auto xyz = mie::cie1931_xyz(lambda);
    const auto rgb = mie::xyz_to_linear_srgb(xyz);
    const double c_ext = std::pow(lambda, -4.0);
    for (int c = 0; c < 3; ++c) {
      ext[c] += dl * rgb[c] * c_ext;
      weight[c] += dl * rgb[c];
    }
    y_ext += dl * xyz[1] * c_ext;
    y_weight += dl * xyz[1];
  }
  const mie::GpuPhaseTable gpu = mie::to_gpu_table(*t);
  ASSERT_TRUE(gpu.has_extinction);
  for (int c = 0; c < 3; ++c) {
    const double expected = (ext[c] / weight[c]) / (y_ext / y_weight);
    std::printf("channel %d: extinction %.4f, Rayleigh %.4f\n", c, gpu.extinction[c], expected);
    EXPECT_NEAR(gpu.extinction[c] / expected, 1.0, 0.01) << c;
  }
  EXPECT_GT(gpu.extinction[2], 2.0 * gpu.extinction[0]);  // blue goes first: haze reddens
  // A user's table holds no extinction.
  EXPECT_FALSE(mie::to_gpu_table(mie::ResampledTable{*t, {}}).has_extinction);
}

TEST(MiePresets, CacheInMemoryAndOnDisk) {
  auto params = mie::preset_params("glory").value();
  params.wavelengths = 8;
  const auto dir =
      std::filesystem::temp_directory_path() / ("penumbra_mie_cache_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  {
    mie::PhaseTableCache cache(dir.string());
    auto first = cache.get(params);
    auto second = cache.get(params);
    ASSERT_TRUE(first.ok() && second.ok());
    EXPECT_EQ(first->get(), second->get());
    EXPECT_EQ(cache.stats().computed, 1u);
    EXPECT_EQ(cache.stats().memory_hits, 1u);
  }
  mie::PhaseTableCache fresh(dir.string());
  auto loaded = fresh.get(params);
  ASSERT_TRUE(loaded.ok());
  EXPECT_EQ(fresh.stats().disk_hits, 1u);
  auto direct = mie::compute_rgb_table(params);
  ASSERT_TRUE(direct.ok());
  EXPECT_EQ((*loaded)->normalized[0], direct->normalized[0]);  // JSON keeps every digit
  EXPECT_EQ((*loaded)->channel_qext, direct->channel_qext);
  params.wavelengths = 9;                                      // another key: computed anew
  ASSERT_TRUE(fresh.get(params).ok());
  EXPECT_EQ(fresh.stats().computed, 1u);
  std::filesystem::remove_all(dir);
}

// The disk cache stays within its bytes: the least recently used file goes, a table read back
// counts as used, and the table just written always stays.
TEST(MiePresets, DiskCacheStaysWithinItsBytes) {
  namespace fs = std::filesystem;
  const auto dir = fs::temp_directory_path() / ("penumbra_mie_prune_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  auto params = mie::preset_params("glory").value();
  const auto with = [&](int wavelengths) {
    auto p = params;
    p.wavelengths = wavelengths;
    return p;
  };
  const auto files = [&] {
    std::map<std::string, fs::path> out;  // by the key's wavelength count
    for (const auto& entry : fs::directory_iterator(dir)) {
      std::ifstream in(entry.path());
      const auto doc = nlohmann::json::parse(in);
      out[std::to_string(doc.at("wavelengths").get<int>())] = entry.path();
    }
    return out;
  };
  // File times a second apart, oldest first, whatever the clock's granularity.
  const auto age = [&](const std::string& wavelengths, int seconds) {
    fs::last_write_time(files().at(wavelengths),
                        fs::file_time_type::clock::now() - std::chrono::seconds(seconds));
  };
  std::uintmax_t one = 0;
  {
    mie::PhaseTableCache probe(dir.string());
    ASSERT_TRUE(probe.get(with(8)).ok());
    one = fs::file_size(files().at("8"));
  }
  fs::remove_all(dir);
  {
    mie::PhaseTableCache cache(dir.string(), 32, 2 * one + one / 2);  // room for two
    ASSERT_TRUE(cache.get(with(8)).ok());
    age("8", 30);
    ASSERT_TRUE(cache.get(with(9)).ok());
    age("9", 20);
    ASSERT_TRUE(cache.get(with(10)).ok());  // a third: the oldest (8) goes
    age("10", 10);
    auto held = files();
    EXPECT_EQ(held.size(), 2u);
    EXPECT_FALSE(held.count("8"));
    EXPECT_TRUE(held.count("9") && held.count("10"));
  }
  {
    mie::PhaseTableCache fresh(dir.string(), 32, 2 * one + one / 2);
    ASSERT_TRUE(fresh.get(with(9)).ok());  // read back: 9 is now the most recently used
    EXPECT_EQ(fresh.stats().disk_hits, 1u);
    ASSERT_TRUE(fresh.get(with(11)).ok());  // so 10 goes
    auto held = files();
    EXPECT_EQ(held.size(), 2u);
    EXPECT_TRUE(held.count("9") && held.count("11"));
  }
  {
    mie::PhaseTableCache tiny(dir.string(), 32, 1);  // smaller than one table: keeps the last
    ASSERT_TRUE(tiny.get(with(12)).ok());
    auto held = files();
    EXPECT_EQ(held.size(), 1u);
    EXPECT_TRUE(held.count("12"));
  }
  fs::remove_all(dir);
}

TEST(MiePresets, RejectsBadParametersAndBudget) {
  EXPECT_FALSE(mie::preset_params("smoke").ok());
  auto p = mie::preset_params("rainbow").value();
  p.wavelengths = 2000;
  auto cost = mie::validate(p);
  ASSERT_FALSE(cost.ok());
  EXPECT_EQ(cost.error().code, "too_expensive");
  p = mie::MieParams{};
  p.distribution.radius_um = -1.0;
  EXPECT_FALSE(mie::compute_rgb_table(p).ok());
}

}  // namespace
