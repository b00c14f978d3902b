// The store's low-resolution copies (issue 17, multi-resolution; store::PreviewPolicy): a
// volume over the policy's voxels gets a copy box-averaged by the smallest integer factor per
// axis that leaves at most max_dim voxels along each, whether it was put whole or streamed in
// (commit), with the same physical extent; smaller volumes get none. The copy is no volume of
// its own (not listed), survives a reopen, goes with its volume, and one left without its
// volume (a crash during a remove) is cleared when the store opens. A damaged copy is an error
// of the copy alone.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "../support/temp_dir.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/store/volume_store.h"

namespace penumbra::store {
namespace {

namespace fs = std::filesystem;
using formats::Dtype;
using formats::Volume;

class VolumeCopies : public ::testing::Test {
 protected:
  void TearDown() override { store_.reset(); }  // before its directory goes
  // Copies for volumes of more than 800 voxels, at most 8 per axis.
  VolumeStore& open() {
    store_.reset();
    auto opened = VolumeStore::open(dir_, 64ull << 20, Sharing::exclusive,
                                    PreviewPolicy{.min_voxels = 800, .max_dim = 8});
    EXPECT_TRUE(opened) << opened.error().message;
    store_ = std::move(*opened);
    return *store_;
  }
  int copies() const {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir_ / "volumes"))
      n += e.path().extension() == ".preview" ? 1 : 0;
    return n;
  }
  testing::TempDir temp_{"copies"};
  const fs::path dir_ = temp_.path();
  std::unique_ptr<VolumeStore> store_;
};

// 20 x 9 x 5 uint16 values i + 3j + 7k (exact box averages are easy to write down).
Volume ramp() {
  Volume v;
  v.dims = {20, 9, 5};
  v.spacing = {0.5, 1.0, 2.0};
  v.dtype = Dtype::uint16;
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 9; ++j)
      for (int i = 0; i < 20; ++i) v.values.push_back(float(i + 3 * j + 7 * k));
  formats::update_range(v);
  return v;
}

// The mean of ramp() over the source voxels a copy voxel (x, y, z) of factors f averages.
double box_mean(int x, int y, int z, std::array<int, 3> f) {
  const std::array<int, 3> n{20, 9, 5};
  double sum = 0;
  int count = 0;
  for (int k = z * f[2]; k < std::min(n[2], (z + 1) * f[2]); ++k)
    for (int j = y * f[1]; j < std::min(n[1], (y + 1) * f[1]); ++j)
      for (int i = x * f[0]; i < std::min(n[0], (x + 1) * f[0]); ++i, ++count)
        sum += i + 3 * j + 7 * k;
  return sum / count;
}

void expect_copy_of_ramp(VolumeStore& store, const std::string& id) {
  const auto info = store.info(id);
  ASSERT_TRUE(info);
  const std::array<int, 3> f = store.preview_factors(*info);
  EXPECT_EQ(f, (std::array<int, 3>{3, 2, 1}));  // 20 -> 7, 9 -> 5, 5 stays
  auto copy = store.preview(id);
  ASSERT_TRUE(copy) << copy.error().message;
  const Volume& c = **copy;
  EXPECT_EQ(c.dims, (std::array<int, 3>{7, 5, 5}));
  EXPECT_EQ(c.dtype, Dtype::uint16);
  EXPECT_NE(c.id, id);
  // The same physical extent: dims * spacing as the volume's.
  EXPECT_DOUBLE_EQ(c.dims[0] * c.spacing[0], 20 * 0.5);
  EXPECT_DOUBLE_EQ(c.dims[1] * c.spacing[1], 9 * 1.0);
  EXPECT_DOUBLE_EQ(c.dims[2] * c.spacing[2], 5 * 2.0);
  double worst = 0;
  for (int z = 0; z < 5; ++z)
    for (int y = 0; y < 5; ++y)
      for (int x = 0; x < 7; ++x)
        worst = std::max(worst, std::abs(c.at(x, y, z) - box_mean(x, y, z, f)));
  EXPECT_LE(worst, 0.5) << "integers keep the box mean to half a quantum";
}

TEST_F(VolumeCopies, ALargeVolumeGetsABoxAveragedCopyPutOrStreamed) {
  VolumeStore& store = open();
  auto put = store.put(ramp());
  ASSERT_TRUE(put) << put.error().message;
  EXPECT_EQ(copies(), 1);
  expect_copy_of_ramp(store, put->id);
  EXPECT_EQ(store.list().size(), 1u) << "a copy is not a volume of its own";

  // Streamed in (an upload): the same copy, from the stored file's rows.
  ASSERT_TRUE(store.remove(put->id));
  EXPECT_EQ(copies(), 0);
  const Volume source = ramp();
  auto pending = store.begin_put();
  ASSERT_TRUE(pending);
  ASSERT_TRUE((*pending)->begin(source.dims, source.spacing, source.dtype));
  const std::size_t slice = std::size_t(source.dims[0]) * std::size_t(source.dims[1]);
  for (int z = 0; z < source.dims[2]; ++z)
    ASSERT_TRUE((*pending)->write(std::span(source.values).subspan(z * slice, slice)));
  auto committed = store.commit(std::move(*pending));
  ASSERT_TRUE(committed) << committed.error().message;
  EXPECT_EQ(committed->id, put->id);
  EXPECT_EQ(copies(), 1);
  expect_copy_of_ramp(store, committed->id);
  EXPECT_TRUE(fs::is_empty(dir_ / "tmp"));

  // A reopened store has it.
  expect_copy_of_ramp(open(), committed->id);
}

TEST_F(VolumeCopies, SmallVolumesHaveNone) {
  VolumeStore& store = open();
  Volume small = ramp();
  small.dims = {20, 8, 5};  // exactly 800 voxels: not more than min_voxels
  small.values.resize(800);
  formats::update_range(small);
  auto put = store.put(small);
  ASSERT_TRUE(put);
  EXPECT_EQ(copies(), 0);
  EXPECT_EQ(store.preview_factors(*put), (std::array<int, 3>{1, 1, 1}));
  auto copy = store.preview(put->id);
  ASSERT_FALSE(copy);
  EXPECT_EQ(copy.error().code, "not_found");
  EXPECT_EQ(store.preview(std::string(64, '0')).error().code, "not_found");
}

TEST_F(VolumeCopies, LeftoverAndDamagedCopiesTouchNoVolume) {
  VolumeStore& store = open();
  auto put = store.put(ramp());
  ASSERT_TRUE(put);
  const fs::path volume_file = dir_ / "volumes" / (put->id + ".pvol");
  const fs::path copy_file = dir_ / "volumes" / (put->id + ".preview");
  ASSERT_TRUE(fs::exists(copy_file));

  // A damaged copy: an error of its own, the copy removed, the volume intact.
  {
    std::fstream f(copy_file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-3, std::ios::end);
    f.put('\x7f');
  }
  auto damaged = open().preview(put->id);
  ASSERT_FALSE(damaged);
  EXPECT_EQ(damaged.error().code, "corrupt_volume");
  EXPECT_FALSE(fs::exists(copy_file));
  auto full = store_->get(put->id);
  ASSERT_TRUE(full) << full.error().message;

  // A copy whose volume is gone: cleared when the store opens.
  std::ofstream(dir_ / "volumes" / (std::string(64, 'a') + ".preview")) << "leftover";
  open();
  EXPECT_EQ(copies(), 0);
  EXPECT_TRUE(fs::exists(volume_file));
  EXPECT_EQ(store_->list().size(), 1u);
}

}  // namespace
}  // namespace penumbra::store

namespace penumbra::store {
namespace {

// A volume stored under a policy that named no copy gets one from ensure_preview, from the
// host cache or from its file, equal to the copy put() writes; a second call finds it.
TEST_F(VolumeCopies, EnsurePreviewWritesTheCopyOfAVolumeStoredWithout) {
  {
    auto without = VolumeStore::open(dir_, 64ull << 20, Sharing::exclusive,
                                     PreviewPolicy{.min_voxels = 1u << 20, .max_dim = 8});
    ASSERT_TRUE(without) << without.error().message;
    ASSERT_TRUE((*without)->put(ramp()));
  }
  const std::string id = formats::content_hash(ramp());
  for (const bool cached : {false, true}) {
    SCOPED_TRACE(cached ? "from the host cache" : "from the file");
    VolumeStore& store = open();
    EXPECT_EQ(copies(), 0);
    EXPECT_EQ(store.preview(id).error().code, "not_found");
    if (cached) {
      ASSERT_TRUE(store.get(id));
      EXPECT_TRUE(store.in_memory(id));
    } else {
      EXPECT_FALSE(store.in_memory(id));
    }
    const Status ensured = store.ensure_preview(id);
    ASSERT_TRUE(ensured) << ensured.error().message;
    EXPECT_EQ(copies(), 1);
    expect_copy_of_ramp(store, id);
    EXPECT_TRUE(store.ensure_preview(id));
    EXPECT_EQ(copies(), 1);
    fs::remove(dir_ / "volumes" / (id + ".preview"));
  }
  EXPECT_EQ(open().ensure_preview(std::string(64, 'c')).error().code, "not_found");
}

}  // namespace
}  // namespace penumbra::store
