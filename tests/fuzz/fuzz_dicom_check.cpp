// The structural DICOM Part 10 check (dicom_check.h) that runs before GDCM parses a byte:
// every element header and length, in the meta group and in the data set's transfer syntax,
// sequences and items included. Any answer is fine; a crash, an out-of-bounds read or a hang
// is a bug. GDCM itself is not fuzzed here (a system library, not ours to fix).
#include <cstdint>
#include <span>

#include "dicom_check.h"
#include "penumbra/formats/loaders.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);
  (void)penumbra::formats::check_dicom_structure(bytes);
  (void)penumbra::formats::detect_format(bytes);
  return 0;
}
