// phase.mie -> the RGB table the renderers read (phase_tables.h).
#include <complex>

#include "penumbra/scene/phase_tables.h"

namespace penumbra::scene {
namespace {

// mie::validate names its own fields ("distribution.radius_um", "wavelength_min_nm"); the
// user wrote the scene's, so errors name those.
std::string scene_field(const protocol::MieSpec& spec, const std::string& mie_field) {
  if (spec.source == protocol::MieSource::preset) return "phase.mie.preset";
  std::string name = mie_field;
  if (name.rfind("distribution.", 0) == 0) name = name.substr(13);
  if (name == "wavelength_min_nm" || name == "wavelength_max_nm") name = "wavelength_nm";
  if (name == "threads" || name.empty()) return "phase.mie";
  return "phase.mie." + name;
}

}  // namespace

mie::PhaseTableCache& default_phase_table_cache() {
  static mie::PhaseTableCache cache({}, 32);
  return cache;
}

Result<mie::MieParams> mie_params(const protocol::MieSpec& spec) {
  using protocol::DropletDistribution;
  switch (spec.source) {
    case protocol::MieSource::table:
      return Error{"invalid_value", "a phase.mie.table has no droplet parameters",
                   "phase.mie.table"};
    case protocol::MieSource::preset: {
      auto preset = mie::preset_params(spec.preset);
      if (!preset) return Error{preset.error().code, preset.error().message, "phase.mie.preset"};
      return preset;
    }
    case protocol::MieSource::parameters:
      break;
  }
  mie::MieParams p;
  mie::SizeDistribution& d = p.distribution;
  d.kind = spec.distribution == DropletDistribution::lognormal ? mie::DistributionKind::lognormal
           : spec.distribution == DropletDistribution::gamma   ? mie::DistributionKind::gamma
                                                             : mie::DistributionKind::monodisperse;
  d.radius_um = spec.radius_um;
  // Unused members keep the solver's defaults, so equal scenes give equal cache keys.
  if (d.kind == mie::DistributionKind::lognormal) d.sigma_ln = spec.sigma_ln;
  if (d.kind == mie::DistributionKind::gamma) d.v_eff = spec.v_eff;
  if (d.kind != mie::DistributionKind::monodisperse) d.nodes = spec.nodes;
  p.wavelength_min_nm = spec.wavelength_nm[0];
  p.wavelength_max_nm = spec.wavelength_nm[1];
  p.wavelengths = spec.wavelengths;
  if (spec.index)
    p.fixed_index = std::complex<double>((*spec.index)[0], (*spec.index)[1]);
  else
    p.water.temperature_c = spec.temperature_c;
  p.table_size = spec.table_size;
  return p;
}

Result<std::shared_ptr<const mie::GpuPhaseTable>> resolve_phase_table(
    const protocol::Phase& phase, store::PhaseTableStore* store) {
  if (phase.model != protocol::PhaseModel::mie) return std::shared_ptr<const mie::GpuPhaseTable>();
  const protocol::MieSpec& spec = phase.mie;
  if (spec.source == protocol::MieSource::table) {
    if (!store)
      return Error{"unsupported",
                   "phase.mie.table names an uploaded table, but this renderer has no phase-table "
                   "store (only the daemon keeps uploads); use a preset or droplet parameters",
                   "phase.mie.table"};
    auto table = store->get(spec.table);
    if (!table) return Error{table.error().code, table.error().message, "phase.mie.table"};
    return *table;
  }
  auto params = mie_params(spec);
  if (!params) return params.error();
  mie::PhaseTableCache& cache = store ? store->computed() : default_phase_table_cache();
  auto built = mie::build_table(*params, &cache);
  if (!built)
    return Error{built.error().code, built.error().message, scene_field(spec, built.error().field)};
  return std::shared_ptr<const mie::GpuPhaseTable>(
      std::make_shared<mie::GpuPhaseTable>(std::move(*built)));
}

}  // namespace penumbra::scene
