// Uploaded phase tables (phase_table.h): parse_phase_table (JSON when the text starts with
// '{', else CSV) and, on the same bytes, the CSV parser directly. Errors are fine; a table
// that parses must keep the header's promise (code that receives a PhaseTable trusts it):
// angles strictly increasing from 0 to 180, every column as long as the angles, values finite
// and >= 0, and for spectral tables one increasing wavelength per column.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "penumbra/protocol/phase_table.h"

namespace {
using penumbra::protocol::PhaseTable;

[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "fuzz_phase_table: invariant broken: %s\n", what);
  std::abort();
}

void check(const PhaseTable& t) {
  const auto& a = t.angles_deg;
  if (a.size() < 2) fail("fewer than two angles");
  if (a.front() != 0.0 || a.back() != 180.0) fail("angles do not span 0..180");
  for (std::size_t i = 1; i < a.size(); ++i)
    if (!(a[i - 1] < a[i])) fail("angles not strictly increasing");
  if (t.values.empty()) fail("no value columns");
  for (const auto& column : t.values) {
    if (column.size() != a.size()) fail("a column's length differs from the angles'");
    for (double v : column)
      if (!std::isfinite(v) || v < 0) fail("a value is negative or not finite");
  }
  switch (t.kind) {
    case PhaseTable::Kind::grey:
      if (t.values.size() != 1) fail("grey table without exactly one column");
      break;
    case PhaseTable::Kind::rgb:
      if (t.values.size() != 3) fail("rgb table without exactly three columns");
      break;
    case PhaseTable::Kind::spectral:
      if (t.wavelengths_nm.size() != t.values.size()) fail("wavelengths != columns");
      for (std::size_t i = 1; i < t.wavelengths_nm.size(); ++i)
        if (!(t.wavelengths_nm[i - 1] < t.wavelengths_nm[i])) fail("wavelengths not increasing");
      break;
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace penumbra::protocol;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  if (const auto table = parse_phase_table(text)) check(*table);
  if (const auto table = parse_phase_table_csv(text)) check(*table);
  return 0;
}
