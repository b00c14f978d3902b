// Tabulated phase functions as users bring them (MiePlot and similar tools): angle in degrees,
// then one column per sRGB channel (r, g, b) or per wavelength (a header row naming the
// wavelengths in nm). Parsing validates everything at the edge; code that receives a
// PhaseTable may trust it (sorted angles spanning 0..180, finite non-negative values).
//
// CSV: one row per line; fields separated by commas, semicolons, tabs or spaces; lines that
// are empty or start with '#' are skipped. An optional header row: "angle, r, g, b" (names
// case-insensitive: r|red, g|green, b|blue) or "angle, 450, 550, 650" (wavelengths, a trailing
// "nm" allowed). Without a header the data rows must hold 1 (grey) or 3 (r, g, b) values.
// JSON: {"header": [...], "rows": [[angle, v1, ...], ...]} with the same meaning ("header"
// optional).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/protocol/result.h"

namespace penumbra::protocol {

struct PhaseTableLimits {
  std::size_t max_bytes = 8u << 20;  // 8 MiB of text
  std::size_t max_rows = 100000;     // 0.0018 degree spacing over 0..180
  std::size_t max_columns = 1024;    // value columns (wavelengths)
};

struct PhaseTable {
  enum class Kind { grey, rgb, spectral };
  Kind kind = Kind::rgb;
  std::vector<double> angles_deg;           // strictly increasing, first 0, last 180
  std::vector<double> wavelengths_nm;       // kind == spectral: one per column, increasing
  std::vector<std::vector<double>> values;  // values[column][row], >= 0, finite

  std::size_t rows() const { return angles_deg.size(); }
  std::size_t columns() const { return values.size(); }
};

// Errors: code "invalid_table" (or "too_large"), a message naming the line, data row and
// column (1-based, as a user counts them), and field "rows[i][j]" (0-based, as in JSON).
Result<PhaseTable> parse_phase_table_csv(std::string_view text,
                                         const PhaseTableLimits& limits = {});
Result<PhaseTable> parse_phase_table_json(std::string_view text,
                                          const PhaseTableLimits& limits = {});
// JSON when the first non-blank character is '{', CSV otherwise.
Result<PhaseTable> parse_phase_table(std::string_view text, const PhaseTableLimits& limits = {});

}  // namespace penumbra::protocol
