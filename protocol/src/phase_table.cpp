// Reading and validating tabulated phase functions (phase_table.h). Both formats become the
// same list of rows first, so every check below and every message reads the same for CSV and
// JSON.
#include "penumbra/protocol/phase_table.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>

#include "json_text.h"
#include "penumbra/protocol/json_parse.h"

namespace penumbra::protocol {
namespace {

struct Row {
  std::size_t line = 0;  // 1-based source line (CSV); 0 for JSON
  std::vector<double> fields;
};

struct RawTable {
  std::vector<std::string> header;  // empty: none
  std::vector<Row> rows;
};

Error table_error(std::string message, std::string field = "", std::string code = "invalid_table") {
  return Error{std::move(code), std::move(message), std::move(field)};
}

std::string field_path(std::size_t row, std::size_t column) {
  return "rows[" + std::to_string(row) + "][" + std::to_string(column) + "]";
}

// "line 7 (data row 5), column 3" for CSV, "row 5, column 3" for JSON; 1-based.
std::string where(const Row& row, std::size_t index, std::optional<std::size_t> column = {}) {
  std::string text = row.line ? "line " + std::to_string(row.line) + " (data row " +
                                    std::to_string(index + 1) + ")"
                              : "row " + std::to_string(index + 1);
  if (column) text += ", column " + std::to_string(*column + 1);
  return text;
}

std::string trim(std::string_view s) {
  std::size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return std::string(s.substr(b, e - b));
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A whole token as a double ("nan" and "inf" parse, to be named by the checks), or nullopt.
std::optional<double> parse_number(std::string_view token) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  double value = 0.0;
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (ec == std::errc::result_out_of_range) return HUGE_VAL;  // named as infinite below
  if (ec != std::errc() || end != token.data() + token.size() || token.empty()) return {};
  return value;
}

std::vector<std::string> split(std::string_view line, char delimiter) {
  std::vector<std::string> tokens;
  if (delimiter == ' ') {
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
      std::size_t j = i;
      while (j < line.size() && !std::isspace(static_cast<unsigned char>(line[j]))) ++j;
      if (j > i) tokens.emplace_back(line.substr(i, j - i));
      i = j;
    }
    return tokens;
  }
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i)
    if (i == line.size() || line[i] == delimiter) {
      tokens.push_back(trim(line.substr(start, i - start)));
      start = i + 1;
    }
  return tokens;
}

// The header's value columns: r, g, b names, wavelengths in nm, or one name (grey).
Result<PhaseTable> table_from_header(const std::vector<std::string>& header) {
  PhaseTable table;
  auto header_error = [&](std::size_t i, const std::string& why) {
    return table_error("header column " + std::to_string(i + 1) + ": '" + header[i] + "' " + why,
                       "header[" + std::to_string(i) + "]");
  };
  std::vector<std::optional<double>> nm(header.size());
  bool any_number = false;
  for (std::size_t i = 1; i < header.size(); ++i) {
    std::string h = lower(header[i]);
    if (h.size() > 2 && h.ends_with("nm")) h = trim(h.substr(0, h.size() - 2));
    nm[i] = parse_number(h);
    any_number = any_number || nm[i].has_value();
  }
  if (!any_number) {
    if (header.size() == 2) {
      table.kind = PhaseTable::Kind::grey;
      return table;
    }
    const char* names[3][2] = {{"r", "red"}, {"g", "green"}, {"b", "blue"}};
    for (std::size_t i = 1; i < header.size(); ++i) {
      const std::string h = lower(header[i]);
      if (i > 3 || (h != names[i - 1][0] && h != names[i - 1][1]))
        return header_error(i, i > 3 ? "is one column too many for r, g, b"
                                     : std::string("should be ") + names[i - 1][0] +
                                           "; name the columns r, g, b or give wavelengths in nm");
    }
    if (header.size() != 4) return header_error(header.size() - 1, "leaves r, g, b incomplete");
    table.kind = PhaseTable::Kind::rgb;
    return table;
  }
  for (std::size_t i = 1; i < header.size(); ++i) {
    if (!nm[i]) return header_error(i, "is not a wavelength in nm (the other columns are)");
    if (!(std::isfinite(*nm[i]) && *nm[i] > 0.0))
      return header_error(i, "must be a positive number of nm");
    if (!table.wavelengths_nm.empty() && *nm[i] <= table.wavelengths_nm.back())
      return header_error(i, "does not increase from the wavelength before");
    table.wavelengths_nm.push_back(*nm[i]);
  }
  table.kind = PhaseTable::Kind::spectral;
  return table;
}

Result<PhaseTable> build(RawTable raw, const PhaseTableLimits& limits) {
  PhaseTable table;
  if (!raw.header.empty()) {
    if (raw.header.size() < 2)
      return table_error("the header names only the angle column; add r, g, b or wavelengths",
                         "header");
    if (raw.header.size() - 1 > limits.max_columns)
      return table_error("the header has " + std::to_string(raw.header.size() - 1) +
                             " value columns; at most " + std::to_string(limits.max_columns),
                         "header", "too_large");
    auto kind = table_from_header(raw.header);
    if (!kind) return kind.error();
    table = std::move(*kind);
  }
  if (raw.rows.size() < 2)
    return table_error("a phase table needs at least 2 data rows (it has " +
                           std::to_string(raw.rows.size()) + "), from 0 to 180 degrees",
                       "rows");
  std::size_t expected = raw.header.size();
  if (expected == 0) {
    expected = raw.rows[0].fields.size();
    if (expected != 2 && expected != 4)
      return table_error(where(raw.rows[0], 0) + ": " + std::to_string(expected) +
                             " columns; without a header a row is 'angle, value' or "
                             "'angle, r, g, b' (name wavelength columns in a header row)",
                         "rows[0]");
    table.kind = expected == 2 ? PhaseTable::Kind::grey : PhaseTable::Kind::rgb;
  }
  table.values.assign(expected - 1, {});
  for (std::size_t r = 0; r < raw.rows.size(); ++r) {
    const Row& row = raw.rows[r];
    if (row.fields.size() != expected)
      return table_error(where(row, r) + ": " + std::to_string(row.fields.size()) +
                             " columns, expected " + std::to_string(expected) + " (angle and " +
                             std::to_string(expected - 1) + " values)",
                         "rows[" + std::to_string(r) + "]");
    for (std::size_t c = 0; c < expected; ++c) {
      const double v = row.fields[c];
      const std::string what = c == 0 ? "angle" : "value";
      if (std::isnan(v))
        return table_error(where(row, r, c) + ": " + what + " is NaN", field_path(r, c));
      if (std::isinf(v))
        return table_error(where(row, r, c) + ": " + what + " is infinite", field_path(r, c));
    }
    const double angle = row.fields[0];
    if (angle < 0.0 || angle > 180.0)
      return table_error(
          where(row, r, 0) + ": angle " + detail::format_number(angle) + " deg is outside [0, 180]",
          field_path(r, 0));
    if (r > 0 && angle <= table.angles_deg.back())
      return table_error(where(row, r, 0) + ": angle " + detail::format_number(angle) +
                             (angle == table.angles_deg.back() ? " deg repeats the row before"
                                                               : " deg is below the row before") +
                             "; angles must strictly increase",
                         field_path(r, 0));
    table.angles_deg.push_back(angle);
    for (std::size_t c = 1; c < expected; ++c) {
      if (row.fields[c] < 0.0)
        return table_error(where(row, r, c) + ": value " + detail::format_number(row.fields[c]) +
                               " is negative; phase functions are >= 0",
                           field_path(r, c));
      table.values[c - 1].push_back(row.fields[c]);
    }
  }
  const std::size_t last = table.rows() - 1;
  if (table.angles_deg.front() != 0.0)
    return table_error(where(raw.rows[0], 0, 0) + ": the first angle must be 0 deg (it is " +
                           detail::format_number(table.angles_deg.front()) +
                           "); a table must span 0 to 180 degrees",
                       field_path(0, 0));
  if (table.angles_deg.back() != 180.0)
    return table_error(where(raw.rows[last], last, 0) + ": the last angle must be 180 deg (it is " +
                           detail::format_number(table.angles_deg.back()) +
                           "); a table must span 0 to 180 degrees",
                       field_path(last, 0));
  for (std::size_t c = 0; c < table.columns(); ++c)
    if (std::all_of(table.values[c].begin(), table.values[c].end(),
                    [](double v) { return v == 0.0; }))
      return table_error("column " + std::to_string(c + 2) + " is zero at every angle",
                         "rows[*][" + std::to_string(c + 1) + "]");
  return table;
}

}  // namespace

Result<PhaseTable> parse_phase_table_csv(std::string_view text, const PhaseTableLimits& limits) {
  if (text.size() > limits.max_bytes)
    return table_error("the table is " + std::to_string(text.size()) + " bytes; at most " +
                           std::to_string(limits.max_bytes),
                       "", "too_large");
  RawTable raw;
  char delimiter = 0;
  std::size_t line_number = 0, start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    start = end + 1;
    ++line_number;
    const std::string content = trim(line);
    if (content.empty() || content[0] == '#') {
      if (end == text.size()) break;
      continue;
    }
    if (!delimiter) {
      delimiter = content.find(',') != std::string::npos    ? ','
                  : content.find(';') != std::string::npos  ? ';'
                  : content.find('\t') != std::string::npos ? '\t'
                                                            : ' ';
    }
    const auto tokens = split(content, delimiter);
    const bool first = raw.header.empty() && raw.rows.empty();
    if (first && !tokens.empty() && !parse_number(tokens[0])) {
      raw.header = tokens;
      continue;
    }
    if (raw.rows.size() == limits.max_rows)
      return table_error("line " + std::to_string(line_number) + ": more than " +
                             std::to_string(limits.max_rows) + " data rows",
                         "rows", "too_large");
    Row row{line_number, {}};
    for (std::size_t c = 0; c < tokens.size(); ++c) {
      const auto value = parse_number(tokens[c]);
      if (!value)
        return table_error(where(row, raw.rows.size(), c) + ": '" + tokens[c] + "' is not a number",
                           field_path(raw.rows.size(), c));
      row.fields.push_back(*value);
    }
    raw.rows.push_back(std::move(row));
    if (end == text.size()) break;
  }
  return build(std::move(raw), limits);
}

Result<PhaseTable> parse_phase_table_json(std::string_view text, const PhaseTableLimits& limits) {
  if (text.size() > limits.max_bytes)
    return table_error("the table is " + std::to_string(text.size()) + " bytes; at most " +
                           std::to_string(limits.max_bytes),
                       "", "too_large");
  auto parsed = parse_json_text(text, "the table");
  if (!parsed) return parsed.error();
  const nlohmann::json doc = std::move(*parsed);
  if (!doc.is_object()) return table_error("a JSON table is an object {\"header\", \"rows\"}");
  RawTable raw;
  for (const auto& [key, value] : doc.items()) {
    if (key == "header") {
      if (!value.is_array()) return table_error("\"header\" must be an array", "header");
      for (std::size_t i = 0; i < value.size(); ++i) {
        if (value[i].is_string())
          raw.header.push_back(value[i].get<std::string>());
        else if (value[i].is_number())
          raw.header.push_back(detail::format_number(value[i].get<double>()));
        else
          return table_error("header entries are names or wavelengths",
                             "header[" + std::to_string(i) + "]");
      }
    } else if (key == "rows") {
      if (!value.is_array()) return table_error("\"rows\" must be an array of arrays", "rows");
      if (value.size() > limits.max_rows)
        return table_error("more than " + std::to_string(limits.max_rows) + " rows", "rows",
                           "too_large");
      for (std::size_t r = 0; r < value.size(); ++r) {
        Row row;
        if (!value[r].is_array())
          return table_error("row " + std::to_string(r + 1) + " is not an array",
                             "rows[" + std::to_string(r) + "]");
        for (std::size_t c = 0; c < value[r].size(); ++c) {
          if (!value[r][c].is_number())
            return table_error(
                where(row, r, c) + ": " + detail::describe(value[r][c]) + " is not a number",
                field_path(r, c));
          row.fields.push_back(value[r][c].get<double>());
        }
        raw.rows.push_back(std::move(row));
      }
    } else {
      return Error{"unknown_field", "unknown field '" + key + "'; a table has header, rows", key};
    }
  }
  return build(std::move(raw), limits);
}

Result<PhaseTable> parse_phase_table(std::string_view text, const PhaseTableLimits& limits) {
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first != std::string_view::npos && text[first] == '{')
    return parse_phase_table_json(text, limits);
  return parse_phase_table_csv(text, limits);
}

}  // namespace penumbra::protocol
