// penumbra mie ... (mie_command.h). One sphere:
//   penumbra mie --x X --n N [--k K] [--json] [--angles a,b,c | --angles-step D]
//                [--normalization normalized|renormalized]
// A droplet cloud or a table (RGB phase functions on the GPU table grid, or at --angles):
//   penumbra mie --preset glory|fog|rainbow [--json] [...]
//   penumbra mie --radius-um R [--distribution mono|lognormal|gamma] [--sigma S] [--veff V]
//                [--nodes K] [--wavelengths N] [--wavelength-min NM] [--wavelength-max NM]
//                [--n N --k K (fixed index; default water)] [--temperature-c T]
//   penumbra mie --table FILE.{csv,json}
// Common: --table-size N, --threads N, --cache-dir DIR.
#include "mie_command.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "penumbra/mie/gpu_table.h"
#include "penumbra/mie/lorenz_mie.h"
#include "penumbra/mie/spectral_phase.h"
#include "penumbra/mie/table_grid.h"
#include "penumbra/protocol/phase_table.h"

namespace penumbra::cli {
namespace {

using nlohmann::json;

int fail(const Error& e) {
  std::cerr << "penumbra mie: " << (e.field.empty() ? "" : e.field + ": ") << e.message << " ["
            << e.code << "]\n";
  return 2;
}

Result<double> number(const std::string& flag, const std::string& text) {
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(v))
    return Error{"invalid_value", "'" + text + "' is not a finite number", flag};
  return v;
}

Result<std::vector<double>> angle_list(const std::string& text) {
  std::vector<double> angles;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    auto v = number("--angles", item);
    if (!v) return v.error();
    if (*v < 0.0 || *v > 180.0)
      return Error{"invalid_value", "angles are degrees in [0, 180]", "--angles"};
    angles.push_back(*v);
  }
  if (angles.empty()) return Error{"invalid_value", "no angles given", "--angles"};
  return angles;
}

Result<std::vector<double>> angle_steps(double step) {
  if (!(step > 0.0 && step <= 180.0) || 180.0 / step > 1e6)
    return Error{"invalid_value", "the step must be in (1.8e-4, 180] degrees", "--angles-step"};
  std::vector<double> angles;
  const int n = static_cast<int>(std::floor(180.0 / step + 1e-9));
  for (int i = 0; i <= n; ++i) angles.push_back(i * step);
  if (angles.back() < 180.0 - 1e-9) angles.push_back(180.0);
  return angles;
}

int sphere(const std::map<std::string, std::string>& opt, const std::vector<double>& angles,
           bool as_json, bool renormalized) {
  auto x = number("--x", opt.at("--x"));
  auto n = number("--n", opt.count("--n") ? opt.at("--n") : "");
  auto k = number("--k", opt.count("--k") ? opt.at("--k") : "0");
  if (!x) return fail(x.error());
  if (!n) return fail({"invalid_value", "--n (real part of the index) is required", "--n"});
  if (!k) return fail(k.error());
  auto solution = mie::solve_sphere(*x, {*n, *k});
  if (!solution) return fail(solution.error());
  const auto& e = solution->efficiencies();
  // Renormalized: divided by the maximum over the requested angles and a fine grid.
  double peak = 1.0;
  if (renormalized) {
    peak = 0.0;
    const std::vector<double> fine = angle_steps(0.05).value();
    for (double a : fine)
      peak = std::max(peak, solution->phase_normalized(std::cos(a * M_PI / 180.0)));
    for (double a : angles)
      peak = std::max(peak, solution->phase_normalized(std::cos(a * M_PI / 180.0)));
  }
  json out = {{"x", *x},          {"m", {*n, *k}},  {"terms", solution->terms()},
              {"qext", e.qext},   {"qsca", e.qsca}, {"qabs", e.qabs},
              {"qback", e.qback}, {"g", e.g},       {"albedo", e.qsca / e.qext}};
  json phase = json::array();
  for (double a : angles) {
    const auto s = solution->amplitudes(std::cos(a * M_PI / 180.0));
    const double p = mie::MieSolution::intensity(s) / (M_PI * *x * *x * e.qsca) / peak;
    phase.push_back({{"angle_deg", a},
                     {"s1", {s.s1.real(), s.s1.imag()}},
                     {"s2", {s.s2.real(), s.s2.imag()}},
                     {"p", p}});
  }
  if (!angles.empty()) {
    out["normalization"] = renormalized ? "renormalized" : "normalized";
    out["phase"] = phase;
  }
  if (as_json) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::cout.precision(10);
  std::cout << "x " << *x << ", m " << *n << " + " << *k << "i, " << solution->terms()
            << " terms\nqext " << e.qext << "  qsca " << e.qsca << "  qabs " << e.qabs << "  qback "
            << e.qback << "  g " << e.g << "\n";
  for (const auto& row : phase)
    std::cout << "  " << row["angle_deg"].get<double>() << " deg: p = " << row["p"].get<double>()
              << "\n";
  return 0;
}

// Fills the cloud parameters from --preset and the explicit flags (explicit ones win).
Result<mie::MieParams> cloud_params(const std::map<std::string, std::string>& opt) {
  mie::MieParams p;
  if (opt.count("--preset")) {
    auto preset = mie::preset_params(opt.at("--preset"));
    if (!preset) return preset.error();
    p = *preset;
  }
  auto get = [&](const char* flag, double& target) -> Status {
    if (!opt.count(flag)) return Ok{};
    auto v = number(flag, opt.at(flag));
    if (!v) return v.error();
    target = *v;
    return Ok{};
  };
  auto get_int = [&](const char* flag, int& target) -> Status {
    double v = target;
    if (auto s = get(flag, v); !s) return s;
    if (v != std::floor(v)) return Error{"invalid_value", "an integer is needed", flag};
    target = static_cast<int>(v);
    return Ok{};
  };
  if (opt.count("--distribution")) {
    const std::string d = opt.at("--distribution");
    if (d == "mono" || d == "monodisperse")
      p.distribution.kind = mie::DistributionKind::monodisperse;
    else if (d == "lognormal")
      p.distribution.kind = mie::DistributionKind::lognormal;
    else if (d == "gamma")
      p.distribution.kind = mie::DistributionKind::gamma;
    else
      return Error{"invalid_value", "distributions are mono, lognormal, gamma", "--distribution"};
  }
  for (Status s :
       {get("--radius-um", p.distribution.radius_um), get("--sigma", p.distribution.sigma_ln),
        get("--veff", p.distribution.v_eff), get_int("--nodes", p.distribution.nodes),
        get_int("--wavelengths", p.wavelengths), get("--wavelength-min", p.wavelength_min_nm),
        get("--wavelength-max", p.wavelength_max_nm), get("--temperature-c", p.water.temperature_c),
        get_int("--table-size", p.table_size), get_int("--threads", p.threads)})
    if (!s) return s.error();
  if (opt.count("--wavelength-nm")) {
    double l = 0.0;
    if (auto s = get("--wavelength-nm", l); !s) return s.error();
    p.wavelengths = 1;
    p.wavelength_min_nm = p.wavelength_max_nm = l;
  }
  if (opt.count("--n")) {
    double n = 0.0, k = 0.0;
    if (auto s = get("--n", n); !s) return s.error();
    if (auto s = get("--k", k); !s) return s.error();
    p.fixed_index = std::complex<double>(n, k);
  }
  return p;
}

int print_table(const mie::RgbPhaseTable& t, const std::vector<double>& angles, bool as_json,
                bool renormalized, json out) {
  json rows = json::array();
  auto value = [&](int c, double v) { return renormalized ? v / t.peak[c] : v; };
  if (angles.empty()) {
    for (std::size_t i = 0; i < t.u.size(); ++i)
      rows.push_back({{"angle_deg", t.theta_rad[i] * 180.0 / M_PI},
                      {"r", value(0, t.normalized[0][i])},
                      {"g", value(1, t.normalized[1][i])},
                      {"b", value(2, t.normalized[2][i])}});
  } else {
    for (double a : angles) {
      // u of phase_table.glsl: (2/pi) atan(sqrt(theta), sqrt(pi - theta)).
      const double theta = a * M_PI / 180.0;
      const double u = (2.0 / M_PI) * std::atan2(std::sqrt(theta), std::sqrt(M_PI - theta));
      json row = {{"angle_deg", a}};
      const char* names[3] = {"r", "g", "b"};
      for (int ch = 0; ch < 3; ++ch)
        row[names[ch]] = value(ch, mie::table_lookup(t.normalized[ch], u));
      rows.push_back(row);
    }
  }
  out["normalization"] = renormalized ? "renormalized" : "normalized";
  out["g"] = t.g;
  out["to_normalized"] = t.peak;
  out["clamped_fraction"] = t.clamped_fraction;
  out["table_size"] = t.u.size();
  out["table"] = rows;
  if (as_json) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::cout.precision(6);
  for (const auto& [key, v] : out.items())
    if (key != "table") std::cout << key << ": " << v.dump() << "\n";
  std::cout << "angle_deg r g b\n";
  for (const auto& row : rows)
    std::cout << row["angle_deg"].get<double>() << " " << row["r"].get<double>() << " "
              << row["g"].get<double>() << " " << row["b"].get<double>() << "\n";
  return 0;
}

}  // namespace

const char* mie_usage() {
  return "       penumbra mie --x X --n N [--k K] [--json] [--angles a,b,c | --angles-step D]\n"
         "       penumbra mie --preset glory|fog|rainbow | --radius-um R [--distribution "
         "mono|lognormal|gamma] | --table FILE [--json] [--angles ...]\n";
}

int mie_command(const std::vector<std::string>& args) {
  std::map<std::string, std::string> opt;
  bool as_json = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--json") {
      as_json = true;
    } else if (a.starts_with("--") && i + 1 < args.size()) {
      opt[a] = args[++i];
    } else {
      std::cerr << "penumbra mie: unexpected argument '" << a << "'\nusage:\n" << mie_usage();
      return 2;
    }
  }
  static const char* known[] = {"--x",
                                "--n",
                                "--k",
                                "--angles",
                                "--angles-step",
                                "--normalization",
                                "--preset",
                                "--radius-um",
                                "--distribution",
                                "--sigma",
                                "--veff",
                                "--nodes",
                                "--wavelengths",
                                "--wavelength-min",
                                "--wavelength-max",
                                "--wavelength-nm",
                                "--temperature-c",
                                "--table-size",
                                "--threads",
                                "--cache-dir",
                                "--table"};
  for (const auto& [flag, value] : opt)
    if (std::find(std::begin(known), std::end(known), flag) == std::end(known))
      return fail({"invalid_value", "unknown option", flag});

  std::vector<double> angles;
  if (opt.count("--angles")) {
    auto a = angle_list(opt.at("--angles"));
    if (!a) return fail(a.error());
    angles = *a;
  } else if (opt.count("--angles-step")) {
    auto step = number("--angles-step", opt.at("--angles-step"));
    if (!step) return fail(step.error());
    auto a = angle_steps(*step);
    if (!a) return fail(a.error());
    angles = *a;
  }
  bool renormalized = false;
  if (opt.count("--normalization")) {
    const std::string n = opt.at("--normalization");
    if (n != "normalized" && n != "renormalized")
      return fail(
          {"invalid_value", "normalization is normalized or renormalized", "--normalization"});
    renormalized = n == "renormalized";
  }

  if (opt.count("--x")) return sphere(opt, angles, as_json, renormalized);

  if (opt.count("--table")) {
    std::ifstream in(opt.at("--table"), std::ios::binary);
    if (!in) return fail({"not_found", "cannot open " + opt.at("--table"), "--table"});
    std::ostringstream text;
    text << in.rdbuf();
    auto table = protocol::parse_phase_table(text.str());
    if (!table) return fail(table.error());
    int size = 1024;
    if (opt.count("--table-size")) {
      auto s = number("--table-size", opt.at("--table-size"));
      if (!s) return fail(s.error());
      size = static_cast<int>(*s);
    }
    auto resampled = mie::resample_table(*table, size);
    if (!resampled) return fail(resampled.error());
    json out = {{"source", opt.at("--table")},
                {"input_rows", table->rows()},
                {"resample_error",
                 {{"max_relative", resampled->error.max_relative},
                  {"max_relative_at_deg", resampled->error.max_relative_at_deg},
                  {"energy", resampled->error.energy}}}};
    return print_table(resampled->table, angles, as_json, renormalized, out);
  }

  if (!opt.count("--preset") && !opt.count("--radius-um")) {
    std::cerr << "usage:\n" << mie_usage();
    return 2;
  }
  auto params = cloud_params(opt);
  if (!params) return fail(params.error());
  mie::PhaseTableCache cache(opt.count("--cache-dir") ? opt.at("--cache-dir") : "");
  auto table = cache.get(*params);
  if (!table) return fail(table.error());
  const auto& t = **table;
  json out = {{"key", mie::cache_key(*params)},
              {"compute_ms", t.compute_ms},
              {"from_disk_cache", cache.stats().disk_hits > 0},
              {"wavelengths", t.wavelengths},
              {"size_nodes", t.size_nodes},
              {"max_terms", t.max_terms},
              {"mean_qsca", t.mean_qsca},
              {"mean_qext", t.mean_qext}};
  if (opt.count("--preset")) out["preset"] = opt.at("--preset");
  return print_table(t, angles, as_json, renormalized, out);
}

}  // namespace penumbra::cli
