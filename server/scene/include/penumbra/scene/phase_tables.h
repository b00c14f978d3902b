// Tabulated phase functions for phase.model "mie" (DESIGN.md section 1): a scene's phase.mie
// (preset, droplet parameters or a table id in store::PhaseTableStore) resolved into the RGB
// table both renderers read (scene::FrameSetup::phase_table).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/mie/gpu_table.h"
#include "penumbra/mie/spectral_phase.h"
#include "penumbra/protocol/phase_table.h"
#include "penumbra/protocol/result.h"
#include "penumbra/protocol/scene.h"
#include "penumbra/store/phase_table_store.h"

namespace penumbra::scene {

// An in-memory cache of computed tables for callers without a store (the CLI, tests): 32
// tables, least recently used dropped.
mie::PhaseTableCache& default_phase_table_cache();

// phase.mie (source preset or parameters) as the solver's parameters. Error "invalid_value"
// for a table source or an unknown preset.
Result<mie::MieParams> mie_params(const protocol::MieSpec& spec);

// The table a phase needs: nullptr for models other than mie. Presets and parameters are
// computed through `store`'s cache (default_phase_table_cache() when store is null; a new
// table costs ~0.1-3 s of CPU, see mie::validate's budget); table ids are looked up in
// `store`. Errors name the scene field ("phase.mie.table", "phase.mie.wavelengths", ...):
// "not_found" (unknown table id), "unsupported" (a table id without a store),
// "too_expensive" (parameters over the solver's budget), "invalid_value".
Result<std::shared_ptr<const mie::GpuPhaseTable>> resolve_phase_table(
    const protocol::Phase& phase, store::PhaseTableStore* store);

}  // namespace penumbra::scene
