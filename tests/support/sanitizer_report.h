// The first line of a sanitizer report (ASan, LSan, UBSan) in a daemon's log, or "". Under
// tests/sanitizers/run.sh a report ends the daemon with a non-zero status, but not every test
// sees that status (kill -9, a daemon that was meant to fail): the log is the record.
#pragma once

#include <string>

namespace penumbra::testing {

inline std::string sanitizer_report(const std::string& log) {
  for (const char* marker : {"ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:"}) {
    const std::size_t at = log.find(marker);
    if (at == std::string::npos) continue;
    const std::size_t begin = log.rfind('\n', at);
    const std::size_t from = begin == std::string::npos ? 0 : begin + 1;
    return log.substr(from, log.find('\n', at) - from);
  }
  return "";
}

}  // namespace penumbra::testing
