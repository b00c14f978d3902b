// Stand-ins for the loaders whose libraries the fuzz build leaves out (GDCM for DICOM, libzip
// for zipped series, OpenImageIO for OpenVDB), so that detect.cpp's load_volume_bytes links
// and dispatches NRRD, NIfTI and raw for real. Each answers "unsupported" like a bad file.
#include "penumbra/formats/loaders.h"

namespace penumbra::formats {
namespace {
Error left_out(const char* what) {
  return Error{"unsupported", std::string(what) + " is not built into the fuzzers", "body"};
}
}  // namespace

Result<Volume> load_dicom(std::span<const std::uint8_t>, const LoadLimits&) {
  return left_out("DICOM");
}
Result<Volume> load_dicom_series(const std::vector<std::vector<std::uint8_t>>&,
                                 const LoadLimits&) {
  return left_out("DICOM");
}
bool is_dicom_segmentation(std::span<const std::uint8_t>) { return false; }
Result<Volume> load_dicom_seg(std::span<const std::uint8_t>, const LoadLimits&,
                              const SegmentationGrid*) {
  return left_out("DICOM SEG");
}
Result<Volume> load_dicom_zip(std::span<const std::uint8_t>, const LoadLimits&) {
  return left_out("zip");
}
Result<Volume> load_dicom_folder(const std::filesystem::path&, const LoadLimits&) {
  return left_out("DICOM");
}
Result<Volume> load_vdb(std::span<const std::uint8_t>, const LoadLimits&) {
  return left_out("OpenVDB");
}
Result<Volume> load_vdb_file(const std::filesystem::path&, const LoadLimits&) {
  return left_out("OpenVDB");
}

}  // namespace penumbra::formats
