// The volume formats on real files no one here wrote (nibabel's MRI volumes, pydicom's DICOM
// files) and on files the fixture script writes (a DICOM series built from a real slice, NRRD,
// OpenVDB), each against what the file's own tool reports: tests/data/make_format_fixtures.py
// runs Debian's /usr/bin/python3 with nibabel, pydicom and pyopenvdb and writes expected.json.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "penumbra/formats/loaders.h"

namespace penumbra::formats {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Bytes = std::vector<std::uint8_t>;

Bytes read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes((std::istreambuf_iterator<char>(in)), {});
}

class Formats : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::path(::testing::TempDir()) /
                        ("penumbra_formats_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    const std::string command = "/usr/bin/python3 " PENUMBRA_SOURCE_DIR
                                "/tests/data/make_format_fixtures.py " +
                                dir_->string();
    ASSERT_EQ(std::system(command.c_str()), 0) << command;
    std::ifstream in(*dir_ / "expected.json");
    expected_ = new json(json::parse(in));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete expected_;
  }

  // dims exactly; spacing and values to float32 precision of the value's magnitude.
  static void expect_matches(const Volume& volume, const json& want) {
    EXPECT_EQ(volume.dims, (want["dims"].get<std::array<int, 3>>()));
    const auto spacing = want["spacing"].get<std::array<double, 3>>();
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(volume.spacing[a], spacing[a], 1e-6 * spacing[a]);
    const auto range = want["range"].get<std::array<double, 2>>();
    const double scale = std::max({std::abs(range[0]), std::abs(range[1]), 1.0});
    EXPECT_NEAR(volume.range[0], range[0], 1e-6 * scale);
    EXPECT_NEAR(volume.range[1], range[1], 1e-6 * scale);
    for (const auto& s : want["samples"]) {
      const int x = s[0], y = s[1], z = s[2];
      EXPECT_NEAR(volume.at(x, y, z), s[3].get<double>(), 1e-6 * scale)
          << "voxel (" << x << "," << y << "," << z << ")";
    }
    EXPECT_EQ(volume.format, want["format"].get<std::string>());
    EXPECT_EQ(volume.downsample, (std::array<int, 3>{1, 1, 1}));
    EXPECT_EQ(volume.id, content_hash(volume));
  }

  static const json& want(const std::string& key) {
    EXPECT_TRUE(expected_->contains(key)) << key;
    return (*expected_)[key];
  }

  static fs::path* dir_;
  static json* expected_;
};

fs::path* Formats::dir_ = nullptr;
json* Formats::expected_ = nullptr;

void expect_error(const Result<Volume>& result, const std::string& code) {
  ASSERT_FALSE(result.ok()) << "expected " << code;
  EXPECT_EQ(result.error().code, code) << result.error().message;
  EXPECT_FALSE(result.error().message.empty());
}

TEST_F(Formats, NiftiMatchesNibabel) {
  for (const auto& [key, entry] : expected_->items()) {
    if (entry["format"].get<std::string>().rfind("nifti", 0) != 0) continue;
    SCOPED_TRACE(key);
    LoadOptions options;
    options.volume_index = entry["volume"];
    auto volume = load_volume_file(entry["path"].get<std::string>(), options);
    ASSERT_TRUE(volume.ok()) << volume.error().message;
    expect_matches(*volume, entry);
    EXPECT_EQ(volume->source_dtype, "int16");  // all four files store int16
  }
}

TEST_F(Formats, DicomFilesMatchPydicom) {
  for (const char* name : {"CT_small.dcm", "MR_small.dcm", "MR_small_bigendian.dcm",
                           "MR_small_RLE.dcm", "MR_small_implicit.dcm", "JPEG2000.dcm"}) {
    SCOPED_TRACE(name);
    const json& entry = want(name);
    auto volume = load_volume_file(entry["path"].get<std::string>());
    ASSERT_TRUE(volume.ok()) << volume.error().message;
    expect_matches(*volume, entry);
  }
}

TEST_F(Formats, DicomSeriesFolderAndZipMatchPydicom) {
  for (const char* name : {"ct_series", "ct_series.zip"}) {
    SCOPED_TRACE(name);
    const json& entry = want(name);
    auto volume = load_volume_file(entry["path"].get<std::string>());
    ASSERT_TRUE(volume.ok()) << volume.error().message;
    expect_matches(*volume, entry);
    EXPECT_EQ(volume->dtype, Dtype::float32);  // rescale intercepts differ per slice
  }
  // The zip uploaded as bytes: detected from content.
  auto uploaded = load_volume_bytes(read_bytes(*dir_ / "ct_series.zip"), LoadOptions{});
  ASSERT_TRUE(uploaded.ok()) << uploaded.error().message;
  expect_matches(*uploaded, want("ct_series.zip"));
}

// A label map against the one pydicom's pixel_array gives (every voxel), with its grid and
// segments.
void expect_labels(const Volume& volume, const json& want) {
  EXPECT_EQ(volume.format, "dicom-seg");
  ASSERT_EQ(volume.dims, (want["dims"].get<std::array<int, 3>>()));
  const auto spacing = want["spacing"].get<std::array<double, 3>>();
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(volume.spacing[a], spacing[a], 1e-6 * spacing[a]);
  const Bytes labels = read_bytes(want["labels"].get<std::string>());
  ASSERT_EQ(labels.size(), volume.values.size());
  std::size_t wrong = 0, labelled = 0;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    wrong += volume.values[i] != float(labels[i]);
    labelled += labels[i] != 0;
  }
  EXPECT_EQ(wrong, 0u) << "of " << labels.size() << " voxels";
  EXPECT_GT(labelled, 0u);
  EXPECT_EQ(volume.dtype, Dtype::uint8);
  EXPECT_EQ(volume.id, content_hash(volume));
  ASSERT_TRUE(volume.meta.patient);
  const auto origin = want["origin"].get<std::array<double, 3>>();
  const auto axes = want["axes"].get<std::array<std::array<double, 3>, 3>>();
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(volume.meta.patient->origin[c], origin[c], 1e-5);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(volume.meta.patient->axes[a][c], axes[a][c], 1e-6);
  }
  const auto& segments = want["segments"];
  ASSERT_EQ(volume.meta.segments.size(), segments.size());
  for (std::size_t i = 0; i < segments.size(); ++i) {
    EXPECT_EQ(volume.meta.segments[i].label, segments[i]["label"].get<int>());
    EXPECT_EQ(volume.meta.segments[i].name, segments[i]["name"].get<std::string>());
    EXPECT_EQ(volume.meta.segments[i].hidden_voxels, segments[i].value("hidden_voxels", 0u));
    EXPECT_TRUE(volume.meta.segments[i].color);
  }
}

double srgb_to_linear(double c) {
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

TEST_F(Formats, DicomSegMatchesPydicom) {
  // dcmqi's liver, little and big endian: a real SEG from 3D Slicer.
  for (const char* name : {"liver_1frame.dcm", "liver_expb_1frame.dcm"}) {
    SCOPED_TRACE(name);
    const json& entry = want(name);
    const Bytes bytes = read_bytes(entry["path"].get<std::string>());
    EXPECT_TRUE(is_dicom_segmentation(bytes));
    auto volume = load_volume_bytes(bytes, LoadOptions{});
    ASSERT_TRUE(volume.ok()) << volume.error().message;
    expect_labels(*volume, entry);
    EXPECT_EQ(volume->meta.patient->frame_of_reference,
              entry["frame_of_reference"].get<std::string>());
    // Slicer's liver is sRGB (221, 130, 101) (its GenericAnatomyColors), which dcmqi wrote as
    // CIELab; back in linear sRGB it is within a unit of 8 bits of that.
    const auto color = *volume->meta.segments[0].color;
    const std::array<double, 3> slicer{221, 130, 101};
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(color[c], srgb_to_linear(slicer[c] / 255.0),
                  srgb_to_linear((slicer[c] + 1.5) / 255.0) - srgb_to_linear(slicer[c] / 255.0))
          << "channel " << c;
  }
  EXPECT_FALSE(is_dicom_segmentation(read_bytes(want("CT_small.dcm")["path"].get<std::string>())));

  // Drawn on the CT series: placed into its grid, empty slices and all.
  auto ct = load_volume_file(*dir_ / "ct_series");
  ASSERT_TRUE(ct.ok()) << ct.error().message;
  ASSERT_TRUE(ct->meta.patient);
  const json& seg = want("ct_series_seg.dcm");
  LoadOptions options;
  options.grid = SegmentationGrid{ct->dims, ct->spacing, *ct->meta.patient};
  const Bytes seg_bytes = read_bytes(seg["path"].get<std::string>());
  auto labels = load_volume_bytes(seg_bytes, options);
  ASSERT_TRUE(labels.ok()) << labels.error().message;
  expect_labels(*labels, seg);
  EXPECT_EQ(labels->dims, ct->dims);
  // In a folder with its CT: refused, saying how to upload the two.
  fs::create_directories(*dir_ / "ct_with_seg");
  for (const auto& e : fs::directory_iterator(*dir_ / "ct_series"))
    fs::copy_file(e.path(), *dir_ / "ct_with_seg" / e.path().filename());
  fs::copy_file(seg["path"].get<std::string>(), *dir_ / "ct_with_seg" / "seg.dcm");
  auto mixed = load_volume_file(*dir_ / "ct_with_seg");
  ASSERT_FALSE(mixed.ok());
  EXPECT_NE(mixed.error().message.find("?grid="), std::string::npos) << mixed.error().message;
  // Without the grid its frames span slices 1 to 4 only.
  auto own = load_volume_bytes(seg_bytes, LoadOptions{});
  ASSERT_TRUE(own.ok()) << own.error().message;
  EXPECT_EQ(own->dims, (std::array<int, 3>{128, 128, 4}));
  EXPECT_NEAR(own->meta.patient->origin[2], seg["origin"][2].get<double>() + 2.5, 1e-5);
  // The limits bound the label map, not the frames (5 x 128 x 128 pixels here, 128 x 128 x 4
  // voxels): a SEG of many segments has far more frame pixels than voxels.
  LoadOptions tight;
  tight.limits.max_voxels = 70000;
  EXPECT_TRUE(load_volume_bytes(seg_bytes, tight).ok());
  tight.limits.max_voxels = 60000;
  auto beyond = load_volume_bytes(seg_bytes, tight);
  ASSERT_FALSE(beyond.ok());
  EXPECT_EQ(beyond.error().field, "dims");

  // Its own grid, tilted, a plane left out, frames not byte-aligned; and FRACTIONAL.
  for (const char* name : {"small_seg.dcm", "small_seg_fractional.dcm"}) {
    SCOPED_TRACE(name);
    auto volume = load_volume_bytes(read_bytes(*dir_ / name), LoadOptions{});
    ASSERT_TRUE(volume.ok()) << volume.error().message;
    expect_labels(*volume, want(name));
  }
}

TEST_F(Formats, DicomSegOffItsGridIsRefused) {
  auto ct = load_volume_file(*dir_ / "ct_series");
  ASSERT_TRUE(ct.ok()) << ct.error().message;
  const Bytes seg = read_bytes(*dir_ / "ct_series_seg.dcm");
  const auto with = [&](auto change) {
    LoadOptions options;
    options.grid = SegmentationGrid{ct->dims, ct->spacing, *ct->meta.patient};
    change(*options.grid);
    return load_volume_bytes(seg, options);
  };
  const auto expect_grid_error = [](const Result<Volume>& r, const std::string& words) {
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().field, "grid");
    EXPECT_NE(r.error().message.find(words), std::string::npos) << r.error().message;
  };
  expect_grid_error(with([](SegmentationGrid& g) { g.patient.origin[0] += 0.3; }),
                    "not on one of its voxels");
  expect_grid_error(with([](SegmentationGrid& g) { g.dims[2] = 3; }), "outside");
  expect_grid_error(with([](SegmentationGrid& g) { g.spacing[1] *= 2; }), "pixel spacing");
  expect_grid_error(with([](SegmentationGrid& g) {
                      g.patient.axes[0] = {0, 1, 0};
                    }),
                    "oriented unlike");
  expect_grid_error(with([](SegmentationGrid& g) { g.patient.frame_of_reference = "1.2.3"; }),
                    "FrameOfReferenceUID");
  // A grid for a body that is no SEG.
  LoadOptions options;
  options.grid = SegmentationGrid{ct->dims, ct->spacing, *ct->meta.patient};
  auto plain =
      load_volume_bytes(read_bytes(want("CT_small.dcm")["path"].get<std::string>()), options);
  ASSERT_FALSE(plain.ok());
  EXPECT_EQ(plain.error().field, "grid");
  // Cut short anywhere: an error, never a crash.
  for (std::size_t keep : {seg.size() / 2, seg.size() - 7, std::size_t(400)}) {
    auto cut = load_dicom_seg(std::span(seg).first(keep));
    EXPECT_FALSE(cut.ok()) << keep;
  }
}

TEST_F(Formats, InconsistentSeriesAreRefused) {
  expect_error(load_volume_file(*dir_ / "bad_duplicate"), "invalid_value");
  expect_error(load_volume_file(*dir_ / "bad_uneven"), "unsupported");
  expect_error(load_volume_file(*dir_ / "bad_two_series"), "invalid_value");
  // A real folder of localizer slices, each with its own orientation (pydicom's test data).
  expect_error(load_volume_file("/usr/lib/python3/dist-packages/pydicom/data/test_files/"
                                "dicomdirtests/98892003/MR700"),
               "invalid_value");
  LoadLimits few;
  few.max_files = 3;
  expect_error(load_dicom_folder(*dir_ / "ct_series", few), "too_large");
  expect_error(load_dicom_zip(read_bytes(*dir_ / "ct_series.zip"), few), "too_large");
  expect_error(load_volume_file(*dir_ / "no_such_folder"), "not_found");
}

TEST_F(Formats, NrrdAttachedAndDetached) {
  for (const char* name : {"attached.nrrd", "detached.nhdr"}) {
    SCOPED_TRACE(name);
    const json& entry = want(name);
    auto volume = load_volume_file(entry["path"].get<std::string>());
    ASSERT_TRUE(volume.ok()) << volume.error().message;
    expect_matches(*volume, entry);
  }
  // A detached header may not reach outside its own folder, nor be uploaded.
  auto escape = load_volume_file(*dir_ / "escape.nhdr");
  expect_error(escape, "forbidden");
  expect_error(load_volume_bytes(read_bytes(*dir_ / "detached.nhdr"), LoadOptions{}),
               "unsupported");
}

TEST_F(Formats, VdbMatchesPyopenvdb) {
  const json& entry = want("density.vdb");
  auto volume = load_volume_file(entry["path"].get<std::string>());
  ASSERT_TRUE(volume.ok()) << volume.error().message;
  expect_matches(*volume, entry);
  auto uploaded = load_volume_bytes(read_bytes(entry["path"].get<std::string>()), LoadOptions{});
  ASSERT_TRUE(uploaded.ok()) << uploaded.error().message;
  EXPECT_EQ(uploaded->id, volume->id);
}

TEST_F(Formats, ContentNotNameDecides) {
  // Every file copied under a name that says nothing loads the same, from a path and as bytes.
  for (const auto& [key, entry] : expected_->items()) {
    const fs::path path = entry["path"].get<std::string>();
    if (fs::is_directory(path) || key == "detached.nhdr") continue;
    SCOPED_TRACE(key);
    const fs::path renamed = *dir_ / "renamed.bin";
    fs::copy_file(path, renamed, fs::copy_options::overwrite_existing);
    LoadOptions options;
    if (entry.contains("volume")) options.volume_index = entry["volume"];
    auto by_path = load_volume_file(renamed, options);
    ASSERT_TRUE(by_path.ok()) << by_path.error().message;
    if (!entry.contains("labels"))
      expect_matches(*by_path, entry);
    else if (key != "ct_series_seg.dcm")  // that one's expected grid is the CT's
      expect_labels(*by_path, entry);
    auto by_bytes = load_volume_bytes(read_bytes(renamed), options);
    ASSERT_TRUE(by_bytes.ok()) << by_bytes.error().message;
    EXPECT_EQ(by_bytes->id, by_path->id);
  }
}

TEST_F(Formats, TruncatedRealFilesGiveErrors) {
  // Every real file cut at many lengths: an error each time, never a crash or a volume.
  for (const auto& [key, entry] : expected_->items()) {
    const fs::path path = entry["path"].get<std::string>();
    if (fs::is_directory(path) || key == "detached.nhdr") continue;
    SCOPED_TRACE(key);
    const Bytes whole = read_bytes(path);
    LoadOptions options;
    if (entry.contains("volume")) options.volume_index = entry["volume"];
    for (double fraction : {0.0, 0.001, 0.01, 0.1, 0.3, 0.5, 0.9, 0.999}) {
      const std::size_t cut = std::size_t(double(whole.size()) * fraction);
      SCOPED_TRACE("cut at " + std::to_string(cut) + " of " + std::to_string(whole.size()));
      const Bytes part(whole.begin(), whole.begin() + std::ptrdiff_t(cut));
      auto volume = load_volume_bytes(part, options);
      // The one volume a 4-D file is asked for may lie wholly before the cut; then it must
      // be exactly right. Otherwise an error that says something.
      if (volume.ok()) {
        EXPECT_TRUE(entry.contains("volume")) << "a cut file loaded";
        expect_matches(*volume, entry);
      } else {
        EXPECT_FALSE(volume.error().message.empty());
      }
    }
  }
  // pydicom's own truncated file: GDCM pads it silently; the loader does not.
  auto truncated =
      load_volume_file("/usr/lib/python3/dist-packages/pydicom/data/test_files/MR_truncated.dcm");
  expect_error(truncated, "size_mismatch");
}

TEST_F(Formats, UnsupportedRealDicomFilesSayWhy) {
  const std::string data = "/usr/lib/python3/dist-packages/pydicom/data/test_files/";
  expect_error(load_volume_file(data + "SC_rgb_rle.dcm"), "unsupported");    // colour
  // 1-bit pixels are a segmentation's only (liver_1frame.dcm loads as one: DicomSegMatchesPydicom).
}

}  // namespace
}  // namespace penumbra::formats
