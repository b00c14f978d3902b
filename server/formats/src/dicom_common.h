// What the DICOM loaders (dicom.cpp, dicom_seg.cpp) share: their errors, GDCM reading from
// bytes in memory, and decimal strings. Internal to penumbra::formats.
#pragma once

#include <gdcmDataSet.h>
#include <gdcmStringFilter.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <istream>
#include <span>
#include <streambuf>
#include <string>
#include <string_view>
#include <vector>

#include "penumbra/protocol/result.h"

namespace penumbra::formats {

inline Error dicom_error(std::string code, std::string message, std::string field = "body") {
  return Error{std::move(code), "DICOM " + std::move(message), std::move(field)};
}

// A read-only, seekable istream over bytes already in memory (GDCM reads from streams).
class SpanBuffer : public std::streambuf {
 public:
  explicit SpanBuffer(std::span<const std::uint8_t> bytes) {
    char* begin = const_cast<char*>(reinterpret_cast<const char*>(bytes.data()));
    setg(begin, begin, begin + bytes.size());
  }

 protected:
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override {
    const off_type base = dir == std::ios_base::beg   ? 0
                          : dir == std::ios_base::cur ? gptr() - eback()
                                                      : egptr() - eback();
    return seekpos(pos_type(base + off), std::ios_base::in);
  }
  pos_type seekpos(pos_type pos, std::ios_base::openmode) override {
    if (pos < 0 || pos > egptr() - eback()) return pos_type(off_type(-1));
    setg(eback(), eback() + off_type(pos), egptr());
    return pos;
  }
};

// The numbers of a decimal-string element ("a\\b\\c"); unparsable entries are dropped.
inline std::vector<double> numbers_of(const gdcm::StringFilter& filter, const gdcm::DataSet& ds,
                                      gdcm::Tag tag) {
  std::vector<double> values;
  if (!ds.FindDataElement(tag)) return values;
  const std::string text = filter.ToString(ds.GetDataElement(tag));  // nested data sets too
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const auto end = std::min(text.find('\\', pos), text.size());
    std::string_view part(text.data() + pos, end - pos);
    while (!part.empty() && part.front() == ' ') part.remove_prefix(1);
    while (!part.empty() && (part.back() == ' ' || part.back() == '\0')) part.remove_suffix(1);
    if (part.size() > 1 && part.front() == '+') part.remove_prefix(1);
    double value = 0.0;
    const auto [ptr, ec] = std::from_chars(part.data(), part.data() + part.size(), value);
    if (ec == std::errc{} && ptr == part.data() + part.size() && std::isfinite(value)) {
      values.push_back(value);
    }
    pos = end + 1;
  }
  return values;
}

inline double number_of(const gdcm::StringFilter& filter, const gdcm::DataSet& ds, gdcm::Tag tag) {
  const auto values = numbers_of(filter, ds, tag);
  return values.empty() ? 0.0 : values.front();
}

}  // namespace penumbra::formats
