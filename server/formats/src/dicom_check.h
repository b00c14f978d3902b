// A structural check of DICOM Part 10 bytes before GDCM parses them (dicom_check.cpp says
// why). Internal to penumbra::scene.
#pragma once

#include <cstdint>
#include <span>
#include <string>

namespace penumbra::formats {

// Empty when every element's header and length fit the file (meta group, then the data set
// in its transfer syntax, sequences and items included); else what is wrong, for a message.
std::string check_dicom_structure(std::span<const std::uint8_t> bytes);

}  // namespace penumbra::formats
