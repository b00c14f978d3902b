// The volume store: round trips, restarts, crash leftovers, corruption, the host cache,
// hostile ids, concurrency and a full disk (DESIGN.md: nothing stored is ever lost).
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <thread>

#include "../support/temp_dir.h"
#include "penumbra/formats/loaders.h"
#include "penumbra/store/host_cache.h"
#include "penumbra/store/volume_store.h"

namespace penumbra::store {

using namespace penumbra::formats;
namespace {

namespace fs = std::filesystem;

constexpr std::uint64_t kBigCache = 64ull << 20;

// A fresh directory per test, removed afterwards.
class VolumeStoreTest : public ::testing::Test {
 protected:
  void TearDown() override {  // before the directory goes
    store_.reset();
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
  }

  VolumeStore& open(std::uint64_t cache_bytes = kBigCache) {
    store_.reset();  // the old store must let go of the directory lock first
    auto opened = VolumeStore::open(dir_, cache_bytes);
    EXPECT_TRUE(opened.ok()) << opened.error().message;
    store_ = std::move(opened).value();
    return *store_;
  }

  std::vector<fs::path> files_in(const fs::path& sub) const {
    std::vector<fs::path> files;
    for (const auto& entry : fs::recursive_directory_iterator(dir_ / sub)) {
      files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
    return files;
  }

  testing::TempDir temp_{"store"};
  const fs::path dir_ = temp_.path();
  bool mounted_ = false;
  std::unique_ptr<VolumeStore> store_;
};

// A cloud of `size`^3 voxels in the given dtype (integers scaled to the dtype's range), with
// `variant` added to one voxel so that variants have different ids.
Volume cloud(int size, Dtype dtype = Dtype::float32, int variant = 0) {
  Volume volume = make_builtin("cloud", size).value();
  volume.dtype = dtype;
  const float scale = dtype == Dtype::uint8 ? 255.0f : dtype == Dtype::uint16 ? 65535.0f : 1.0f;
  for (float& v : volume.values) v = dtype == Dtype::float32 ? v : std::round(v * scale);
  volume.values[0] += float(variant);
  if (dtype == Dtype::float32) volume.values[1] = -1.0e-40f;  // a denormal must survive too
  update_range(volume);
  return volume;
}

bool bit_equal(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

void flip_byte(const fs::path& path, std::uint64_t offset) {
  std::fstream file(path, std::ios::in | std::ios::out | std::ios::binary);
  file.seekg(std::streamoff(offset));
  char byte = 0;
  file.read(&byte, 1);
  byte ^= 0x10;
  file.seekp(std::streamoff(offset));
  file.write(&byte, 1);
}

TEST_F(VolumeStoreTest, RoundTripIsBitExactForEveryDtype) {
  for (Dtype dtype : {Dtype::uint8, Dtype::uint16, Dtype::float32}) {
    SCOPED_TRACE(std::string(to_string(dtype)));
    VolumeStore& store = open();
    Volume original = cloud(12, dtype);
    original.spacing = {0.5, 1.25, 3.0};
    bool created = false;
    auto info = store.put(original, &created);
    ASSERT_TRUE(info.ok()) << info.error().message;
    EXPECT_TRUE(created);
    EXPECT_EQ(info->id, content_hash(original));
    EXPECT_EQ(info->voxels, 12u * 12u * 12u);
    const std::size_t value_bytes = dtype == Dtype::uint8 ? 1 : dtype == Dtype::uint16 ? 2 : 4;
    const std::uint64_t on_disk = fs::file_size(dir_ / "volumes" / (info->id + ".pvol"));
    EXPECT_EQ(info->file_bytes, on_disk);
    EXPECT_GT(on_disk, info->voxels * value_bytes);         // the payload in its own dtype, plus
    EXPECT_LT(on_disk, info->voxels * value_bytes + 8192);  // a header of a few KiB

    open(0);  // reopen with no cache: the volume must come from disk
    auto loaded = store_->get(info->id);
    ASSERT_TRUE(loaded.ok()) << loaded.error().message;
    EXPECT_TRUE(bit_equal((*loaded)->values, original.values));
    EXPECT_EQ((*loaded)->dims, original.dims);
    EXPECT_EQ((*loaded)->spacing, original.spacing);
    EXPECT_EQ((*loaded)->dtype, dtype);
    EXPECT_EQ((*loaded)->range, original.range);
    EXPECT_EQ((*loaded)->id, info->id);
  }
}

TEST_F(VolumeStoreTest, PutIsIdempotentAndInfoListRemoveWork) {
  VolumeStore& store = open();
  std::vector<std::string> ids;
  for (int variant = 0; variant < 5; ++variant) {
    auto info = store.put(cloud(8, Dtype::float32, variant));
    ASSERT_TRUE(info.ok()) << info.error().message;
    ids.push_back(info->id);
  }
  bool created = true;
  auto again = store.put(cloud(8, Dtype::float32, 2), &created);
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(created);
  EXPECT_EQ(again->id, ids[2]);
  EXPECT_EQ(files_in("volumes").size(), 5u);

  const auto listed = store.list();
  ASSERT_EQ(listed.size(), 5u);
  EXPECT_EQ(store.size(), 5u);  // counted without the copies (/metrics)
  std::sort(ids.begin(), ids.end());
  for (std::size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(listed[i].id, ids[i]);

  const auto info = store.info(ids[0]);
  ASSERT_TRUE(info.has_value());
  EXPECT_EQ(info->dims, (std::array<int, 3>{8, 8, 8}));
  EXPECT_EQ(info->histogram.size(), 256u);
  std::uint64_t total = 0;
  for (auto count : info->histogram) total += count;
  EXPECT_EQ(total, 512u);
  EXPECT_GT(info->histogram[0], 0u);    // the minimum
  EXPECT_GT(info->histogram[255], 0u);  // the maximum

  ASSERT_TRUE(store.remove(ids[0]).ok());
  EXPECT_FALSE(store.info(ids[0]).has_value());
  EXPECT_EQ(store.get(ids[0]).error().code, "not_found");
  EXPECT_EQ(store.remove(ids[0]).error().code, "not_found");
  EXPECT_EQ(store.list().size(), 4u);
  EXPECT_EQ(store.size(), 4u);
  EXPECT_FALSE(fs::exists(dir_ / "volumes" / (ids[0] + ".pvol")));
}

TEST_F(VolumeStoreTest, DescribePutsAConstantVolumeInBinZero) {
  Volume box = make_builtin("box", 8).value();
  const VolumeInfo info = describe(box);
  EXPECT_EQ(info.histogram[0], 512u);
  EXPECT_EQ(info.file_bytes, 0u);
  EXPECT_EQ(info.voxels, 512u);
}

TEST_F(VolumeStoreTest, ReopenFindsEverythingAndClearsLeftoverTemporaryFiles) {
  std::vector<std::string> ids;
  {
    VolumeStore& store = open();
    for (Dtype dtype : {Dtype::uint8, Dtype::uint16, Dtype::float32}) {
      ids.push_back(store.put(cloud(10, dtype)).value().id);
    }
  }
  // What a crash in the middle of a put leaves behind.
  std::ofstream(dir_ / "tmp" / (ids[0] + ".0123456789abcdef.part")) << "half a volume";
  fs::create_directories(dir_ / "tmp" / "stray" / "deeper");
  std::ofstream(dir_ / "tmp" / "stray" / "deeper" / "file") << "x";

  VolumeStore& store = open();
  EXPECT_TRUE(files_in("tmp").empty());
  EXPECT_TRUE(store.skipped().empty());
  ASSERT_EQ(store.list().size(), 3u);
  for (const auto& id : ids) {
    auto loaded = store.get(id);
    ASSERT_TRUE(loaded.ok()) << loaded.error().message;
    EXPECT_EQ((*loaded)->id, id);
  }
}

TEST_F(VolumeStoreTest, ASecondStoreOnTheSameDirectoryIsRefused) {
  open();
  auto second = VolumeStore::open(dir_, kBigCache);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.error().code, "data_dir_in_use");
}

// Replicas on one data directory (Sharing::shared): they open together, see each other's
// volumes without a restart, notice removals, and an exclusive store stays out.
TEST_F(VolumeStoreTest, SharedStoresOpenTogetherButNeverBesideAnExclusiveOne) {
  auto a = VolumeStore::open(dir_, kBigCache, Sharing::shared);
  ASSERT_TRUE(a.ok()) << a.error().message;
  auto b = VolumeStore::open(dir_, kBigCache, Sharing::shared);
  ASSERT_TRUE(b.ok()) << b.error().message;
  auto exclusive = VolumeStore::open(dir_, kBigCache);
  ASSERT_FALSE(exclusive.ok());
  EXPECT_EQ(exclusive.error().code, "data_dir_in_use");
  EXPECT_NE(exclusive.error().message.find("--shared-data-dir"), std::string::npos);
  a->reset();
  b->reset();
  open();  // exclusive, now alone
  auto shared = VolumeStore::open(dir_, kBigCache, Sharing::shared);
  ASSERT_FALSE(shared.ok());
  EXPECT_EQ(shared.error().code, "data_dir_in_use");
}

TEST_F(VolumeStoreTest, ASharedStoreFindsWhatAnotherStoredAndNoticesWhatItRemoved) {
  auto a = VolumeStore::open(dir_, kBigCache, Sharing::shared).value();
  auto b = VolumeStore::open(dir_, kBigCache, Sharing::shared).value();
  const Volume original = cloud(10, Dtype::uint16, 3);
  bool created = false;
  auto stored = a->put(original, &created);
  ASSERT_TRUE(stored.ok()) << stored.error().message;
  EXPECT_TRUE(created);
  const std::string id = stored->id;

  // b opened before the put: the id is looked up on disk, by info, get and list.
  auto info = b->info(id);
  ASSERT_TRUE(info.has_value());
  EXPECT_EQ(info->dims, original.dims);
  EXPECT_EQ(info->file_bytes, stored->file_bytes);
  auto loaded = b->get(id);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  EXPECT_TRUE(bit_equal((*loaded)->values, original.values));
  const Volume second = cloud(10, Dtype::uint8, 4);
  const std::string second_id = a->put(second).value().id;
  EXPECT_EQ(b->size(), 2u);  // a shared store counts what the directory holds now
  auto listed = b->list();
  ASSERT_EQ(listed.size(), 2u);
  EXPECT_TRUE(listed[0].id == second_id || listed[1].id == second_id);
  // Storing the same data through b is a no-op: the file is there already.
  ASSERT_TRUE(b->put(original, &created).ok());
  EXPECT_FALSE(created);

  // Removed through a: gone from b too, though b had it cached; and back when stored again.
  ASSERT_TRUE(a->remove(id).ok());
  EXPECT_FALSE(b->info(id).has_value());
  auto gone = b->get(id);
  ASSERT_FALSE(gone.ok());
  EXPECT_EQ(gone.error().code, "not_found");
  EXPECT_EQ(b->list().size(), 1u);
  EXPECT_EQ(b->size(), 1u);
  ASSERT_TRUE(b->remove(second_id).ok());  // one a stored, never asked for by b before
  EXPECT_EQ(a->size(), 0u);
  EXPECT_TRUE(a->list().empty());
  ASSERT_TRUE(a->put(original).ok());
  EXPECT_TRUE(b->get(id).ok());

  // A malformed id is never looked up on disk.
  EXPECT_EQ(b->get("../volumes/" + id).error().code, "not_found");
}

TEST_F(VolumeStoreTest, ASharedStoreKeepsRecentTemporaryFilesOfOtherStores) {
  fs::create_directories(dir_ / "tmp");
  const fs::path recent = dir_ / "tmp" / "recent.part";
  const fs::path old = dir_ / "tmp" / "old.part";
  std::ofstream(recent) << "another replica's upload in progress";
  std::ofstream(old) << "a crash's leftover";
  fs::last_write_time(old, fs::file_time_type::clock::now() - std::chrono::hours(2));
  auto a = VolumeStore::open(dir_, kBigCache, Sharing::shared);
  ASSERT_TRUE(a.ok()) << a.error().message;
  EXPECT_TRUE(fs::exists(recent));
  EXPECT_FALSE(fs::exists(old));
  a->reset();
  open();  // an exclusive store alone clears everything
  EXPECT_FALSE(fs::exists(recent));
}

TEST_F(VolumeStoreTest, BadFilesAreSkippedAndRenamedWhileTheOthersLoad) {
  std::string good, truncated;
  {
    VolumeStore& store = open();
    good = store.put(cloud(10, Dtype::float32, 0)).value().id;
    truncated = store.put(cloud(10, Dtype::float32, 1)).value().id;
  }
  const fs::path truncated_path = dir_ / "volumes" / (truncated + ".pvol");
  fs::resize_file(truncated_path, fs::file_size(truncated_path) / 2);
  const std::string garbage_id(64, 'a');
  const fs::path garbage_path = dir_ / "volumes" / (garbage_id + ".pvol");
  std::ofstream(garbage_path, std::ios::binary) << "this is not a volume file at all";
  const fs::path wrong_magic = dir_ / "volumes" / (std::string(64, 'b') + ".pvol");
  std::ofstream(wrong_magic, std::ios::binary) << std::string(4096, '\0');

  VolumeStore& store = open();
  EXPECT_EQ(store.skipped().size(), 3u);
  for (const auto& file : store.skipped_files()) {
    EXPECT_FALSE(file.reason.empty());
    EXPECT_EQ(file.renamed_to, fs::path(file.path.string() + ".corrupt"));
  }
  for (const fs::path& path : {truncated_path, garbage_path, wrong_magic}) {
    EXPECT_FALSE(fs::exists(path)) << path;
    EXPECT_TRUE(fs::exists(path.string() + ".corrupt")) << path;  // kept, never deleted
  }
  ASSERT_EQ(store.list().size(), 1u);
  EXPECT_TRUE(store.get(good).ok());
  EXPECT_EQ(store.get(truncated).error().code, "not_found");
  // Putting the lost data again stores it afresh.
  bool created = false;
  ASSERT_TRUE(store.put(cloud(10, Dtype::float32, 1), &created).ok());
  EXPECT_TRUE(created);

  open();  // set-aside files are not scanned again
  EXPECT_TRUE(store_->skipped().empty());
  EXPECT_EQ(store_->list().size(), 2u);
}

TEST_F(VolumeStoreTest, PayloadBitFlipIsCaughtOnGetAndNothingElseIsAffected) {
  Volume original = cloud(16, Dtype::uint16, 0);
  std::string victim, bystander;
  {
    VolumeStore& store = open();
    victim = store.put(original).value().id;
    bystander = store.put(cloud(16, Dtype::uint16, 1)).value().id;
  }
  const fs::path victim_path = dir_ / "volumes" / (victim + ".pvol");
  flip_byte(victim_path, fs::file_size(victim_path) - 100);  // deep in the payload

  VolumeStore& store = open();
  EXPECT_TRUE(store.skipped().empty());  // the header is fine; the payload is checked lazily
  EXPECT_EQ(store.list().size(), 2u);
  auto loaded = store.get(victim);
  ASSERT_FALSE(loaded.ok());
  EXPECT_EQ(loaded.error().code, "corrupt_volume");
  EXPECT_NE(loaded.error().message.find("SHA-256"), std::string::npos) << loaded.error().message;
  EXPECT_FALSE(fs::exists(victim_path));
  EXPECT_TRUE(fs::exists(victim_path.string() + ".corrupt"));
  EXPECT_FALSE(store.info(victim).has_value());
  EXPECT_EQ(store.get(victim).error().code, "not_found");

  ASSERT_EQ(store.list().size(), 1u);
  auto other = store.get(bystander);
  ASSERT_TRUE(other.ok()) << other.error().message;
  EXPECT_TRUE(bit_equal((*other)->values, cloud(16, Dtype::uint16, 1).values));
  // Uploading the data again repairs the store.
  ASSERT_TRUE(store.put(original).ok());
  auto repaired = store.get(victim);
  ASSERT_TRUE(repaired.ok());
  EXPECT_TRUE(bit_equal((*repaired)->values, original.values));
}

TEST_F(VolumeStoreTest, HeaderEditThatStillParsesIsCaughtOnGet) {
  std::string id;
  {
    VolumeStore& store = open();
    Volume volume = cloud(8);
    volume.spacing = {1.0, 1.0, 2.0};
    id = store.put(volume).value().id;
  }
  // Same length, valid JSON, payload untouched: only the content hash can notice.
  const fs::path path = dir_ / "volumes" / (id + ".pvol");
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const auto at = bytes.find("\"spacing\":[1.0,1.0,2.0]");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, 23, "\"spacing\":[1.0,1.0,3.0]");
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;

  VolumeStore& store = open();
  EXPECT_EQ(store.list().size(), 1u);
  EXPECT_EQ(store.get(id).error().code, "corrupt_volume");
  EXPECT_TRUE(fs::exists(path.string() + ".corrupt"));
}

TEST_F(VolumeStoreTest, HostCacheStaysWithinItsBudget) {
  const std::uint64_t one = 16 * 16 * 16 * sizeof(float);
  const std::uint64_t budget = 3 * one + one / 2;  // room for three
  VolumeStore& store = open(budget);
  std::vector<std::string> ids;
  for (int variant = 0; variant < 10; ++variant) {
    ids.push_back(store.put(cloud(16, Dtype::float32, variant)).value().id);
    EXPECT_LE(store.cached_bytes(), budget);
  }
  EXPECT_EQ(store.cached_bytes(), 3 * one);
  for (int round = 0; round < 2; ++round) {
    for (int variant = 0; variant < 10; ++variant) {
      auto loaded = store.get(ids[variant]);
      ASSERT_TRUE(loaded.ok()) << loaded.error().message;
      EXPECT_TRUE(bit_equal((*loaded)->values, cloud(16, Dtype::float32, variant).values));
      EXPECT_LE(store.cached_bytes(), budget);
    }
  }
  // A volume larger than the whole budget is stored and returned, but not kept.
  auto big = store.put(cloud(32));
  ASSERT_TRUE(big.ok());
  EXPECT_LE(store.cached_bytes(), budget);
  auto loaded = store.get(big->id);
  ASSERT_TRUE(loaded.ok());
  EXPECT_EQ((*loaded)->values.size(), 32u * 32u * 32u);
  EXPECT_EQ(store.cached_bytes(), 3 * one);
  ASSERT_TRUE(store.remove(ids[9]).ok());  // the most recent: in the cache
  EXPECT_EQ(store.cached_bytes(), 2 * one);
}

// The cache itself (the store's, and the render service's for builtin and path volumes):
// least recently used first out, a find counts as a use, a volume past the budget not kept.
TEST(HostCache, EvictsTheLeastRecentlyUsedWithinItsBudget) {
  const auto volume = [](int edge) {
    auto v = std::make_shared<Volume>();
    v->values.assign(std::size_t(edge) * edge * edge, 0.5f);
    return std::shared_ptr<const Volume>(std::move(v));
  };
  const std::uint64_t one = 8 * 8 * 8 * sizeof(float);
  HostCache cache(3 * one);
  cache.insert("a", volume(8));
  cache.insert("b", volume(8));
  cache.insert("c", volume(8));
  EXPECT_EQ(cache.bytes(), 3 * one);
  ASSERT_NE(cache.find("a"), nullptr);  // a is now the most recent; b the least
  cache.insert("d", volume(8));
  EXPECT_EQ(cache.find("b"), nullptr);
  EXPECT_NE(cache.find("a"), nullptr);
  EXPECT_NE(cache.find("c"), nullptr);
  EXPECT_NE(cache.find("d"), nullptr);
  EXPECT_EQ(cache.size(), 3u);
  cache.insert("big", volume(12));  // 6912 bytes > the budget: not kept, nothing evicted
  EXPECT_EQ(cache.find("big"), nullptr);
  EXPECT_EQ(cache.size(), 3u);
  cache.insert("a", volume(8));  // already there: no second copy
  EXPECT_EQ(cache.bytes(), 3 * one);
  cache.erase("c");
  EXPECT_EQ(cache.bytes(), 2 * one);
  HostCache none(0);  // a budget of 0 keeps nothing
  none.insert("a", volume(8));
  EXPECT_EQ(none.size(), 0u);
}

TEST_F(VolumeStoreTest, MalformedIdsAreNotFoundWithoutTouchingTheFilesystem) {
  VolumeStore& store = open();
  ASSERT_TRUE(store.put(cloud(8)).ok());
  const auto before = files_in(".");
  const std::string upper(64, 'A');
  const std::vector<std::string> hostile = {"../etc/passwd",
                                            "ABC",
                                            "",
                                            upper,
                                            std::string(63, 'a') + "/",
                                            "../../" + std::string(58, 'a'),
                                            std::string(64, 'f') + ".pvol",
                                            std::string(65, 'a')};
  for (const std::string& id : hostile) {
    SCOPED_TRACE(id);
    auto got = store.get(id);
    ASSERT_FALSE(got.ok());
    EXPECT_EQ(got.error().code, "not_found");
    EXPECT_EQ(got.error().field, "id");
    EXPECT_EQ(store.remove(id).error().code, "not_found");
    EXPECT_FALSE(store.info(id).has_value());
  }
  EXPECT_FALSE(is_volume_id(upper));
  EXPECT_TRUE(is_volume_id(std::string(64, 'f')));
  EXPECT_EQ(files_in("."), before);
}

TEST_F(VolumeStoreTest, ConcurrentPutsOfOneVolumeStoreItOnce) {
  VolumeStore& store = open();
  const Volume volume = cloud(24, Dtype::uint8);
  std::vector<Result<VolumeInfo>> results(4, Error{});
  std::vector<int> created(4, 0);
  std::vector<std::thread> threads;
  for (int i = 0; i < 4; ++i) {
    threads.emplace_back([&, i] {
      bool was_created = false;
      results[i] = store.put(volume, &was_created);
      created[i] = was_created ? 1 : 0;
    });
  }
  for (auto& thread : threads) thread.join();
  int creators = 0;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(results[i].ok()) << results[i].error().message;
    EXPECT_EQ(results[i]->id, results[0]->id);
    EXPECT_EQ(results[i]->file_bytes, results[0]->file_bytes);
    EXPECT_EQ(results[i]->histogram, results[0]->histogram);
    creators += created[i];
  }
  EXPECT_EQ(creators, 1);
  EXPECT_EQ(store.list().size(), 1u);
  EXPECT_EQ(files_in("volumes").size(), 1u);
  EXPECT_TRUE(files_in("tmp").empty());
}

TEST_F(VolumeStoreTest, ConcurrentGetsAndPutsOfManyVolumes) {
  VolumeStore& store = open(2 * 16 * 16 * 16 * sizeof(float));
  std::vector<std::thread> threads;
  std::vector<int> failures(4, 0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int variant = 0; variant < 6; ++variant) {
        const Volume volume = cloud(16, Dtype::float32, (variant + t) % 6);
        auto info = store.put(volume);
        auto loaded =
            info.ok() ? store.get(info->id) : Result<std::shared_ptr<const Volume>>(info.error());
        if (!loaded.ok() || !bit_equal((*loaded)->values, volume.values)) ++failures[t];
      }
    });
  }
  for (auto& thread : threads) thread.join();
  EXPECT_EQ(failures, std::vector<int>(4, 0));
  EXPECT_EQ(store.list().size(), 6u);
}

TEST_F(VolumeStoreTest, FullDiskGivesStorageFullAndKeepsEarlierVolumes) {
  if (::geteuid() != 0) GTEST_SKIP() << "mounting a tiny tmpfs needs root";
  if (::mount("tmpfs", dir_.c_str(), "tmpfs", 0, "size=64k") != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  }
  mounted_ = true;
  VolumeStore& store = open();
  const Volume small = cloud(8);  // 2 KiB of payload
  auto kept = store.put(small);
  ASSERT_TRUE(kept.ok()) << kept.error().message;

  auto too_big = store.put(cloud(32));  // 128 KiB of payload into a 64 KiB filesystem
  ASSERT_FALSE(too_big.ok());
  EXPECT_EQ(too_big.error().code, "storage_full");
  EXPECT_NE(too_big.error().message.find("MiB"), std::string::npos) << too_big.error().message;
  EXPECT_TRUE(files_in("tmp").empty());  // the partial file is gone
  EXPECT_EQ(store.list().size(), 1u);

  open(0);  // from disk, not the cache
  auto loaded = store_->get(kept->id);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  EXPECT_TRUE(bit_equal((*loaded)->values, small.values));
  EXPECT_TRUE(store_->put(cloud(8, Dtype::uint8, 1)).ok());  // space left is still usable
}

TEST_F(VolumeStoreTest, UnstorableVolumesAreRejected) {
  VolumeStore& store = open();
  Volume fractional = cloud(8, Dtype::uint8);
  fractional.values[3] = 1.5f;
  EXPECT_EQ(store.put(fractional).error().code, "invalid_value");
  Volume short_values = cloud(8);
  short_values.values.pop_back();
  EXPECT_EQ(store.put(short_values).error().field, "values");
  EXPECT_TRUE(store.list().empty());
  EXPECT_TRUE(files_in("volumes").empty());
}

// Streams `volume` into a PendingVolume one z-slice per write, as the loaders do.
Result<std::unique_ptr<PendingVolume>> stream(VolumeStore& store, const Volume& volume) {
  auto pending = store.begin_put();
  if (!pending) return pending.error();
  if (auto st = (*pending)->begin(volume.dims, volume.spacing, volume.dtype); !st)
    return st.error();
  const std::size_t slice = std::size_t(volume.dims[0]) * std::size_t(volume.dims[1]);
  for (std::size_t at = 0; at < volume.values.size(); at += slice)
    if (auto st = (*pending)->write(std::span<const float>(volume.values).subspan(at, slice)); !st)
      return st.error();
  return pending;
}

// A volume written as it arrives (uploads) is the same file, id, range and histogram as
// put() makes of the same data, survives a reopen, and loads back bit-exact.
TEST_F(VolumeStoreTest, AStreamedVolumeIsStoredAsPutStoresIt) {
  for (Dtype dtype : {Dtype::uint8, Dtype::uint16, Dtype::float32}) {
    SCOPED_TRACE(std::string(to_string(dtype)));
    VolumeStore& store = open();
    Volume original = cloud(12, dtype);
    original.dims = {12, 8, 18};  // not a cube: slices of 96 values
    original.spacing = {0.5, 1.25, 3.0};
    auto pending = stream(store, original);
    ASSERT_TRUE(pending.ok()) << pending.error().message;
    bool created = false;
    auto info = store.commit(std::move(*pending), &created);
    ASSERT_TRUE(info.ok()) << info.error().message;
    EXPECT_TRUE(created);
    const VolumeInfo expected = describe(original);
    EXPECT_EQ(info->id, content_hash(original));
    EXPECT_EQ(info->range, expected.range);
    EXPECT_EQ(info->histogram, expected.histogram);
    EXPECT_EQ(info->file_bytes, fs::file_size(dir_ / "volumes" / (info->id + ".pvol")));
    EXPECT_TRUE(files_in("tmp").empty());

    // The same data again, streamed or put, is found stored (and leaves nothing behind).
    auto again = stream(store, original);
    ASSERT_TRUE(again.ok());
    auto second = store.commit(std::move(*again), &created);
    ASSERT_TRUE(second.ok()) << second.error().message;
    EXPECT_FALSE(created);
    EXPECT_EQ(second->id, info->id);
    EXPECT_TRUE(files_in("tmp").empty());
    auto put = store.put(original, &created);
    ASSERT_TRUE(put.ok());
    EXPECT_FALSE(created);

    open(0);  // the padded header parses when the store opens, and the payload loads
    ASSERT_EQ(store_->list().size(), 1u);
    EXPECT_EQ(store_->list()[0].histogram, expected.histogram);
    auto loaded = store_->get(info->id);
    ASSERT_TRUE(loaded.ok()) << loaded.error().message;
    EXPECT_TRUE(bit_equal((*loaded)->values, original.values));
    EXPECT_EQ((*loaded)->dims, original.dims);
    EXPECT_EQ((*loaded)->spacing, original.spacing);
    fs::remove_all(dir_ / "volumes");
  }
}

// Bad values, too few or too many, or a pending volume dropped uncommitted: nothing is
// stored and nothing is left in tmp/.
TEST_F(VolumeStoreTest, AStreamedVolumeThatFailsLeavesNothing) {
  VolumeStore& store = open();
  Volume fractional = cloud(8, Dtype::uint16);
  fractional.values[100] = 2.5f;
  auto bad = stream(store, fractional);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, "invalid_value");
  EXPECT_NE(bad.error().message.find("voxel 100"), std::string::npos) << bad.error().message;
  EXPECT_TRUE(files_in("tmp").empty());

  const Volume good = cloud(8);
  auto pending = store.begin_put();
  ASSERT_TRUE(pending.ok());
  ASSERT_TRUE((*pending)->begin(good.dims, good.spacing, good.dtype).ok());
  ASSERT_TRUE((*pending)->write(std::span<const float>(good.values).first(64)).ok());
  auto short_commit = store.commit(std::move(*pending));
  ASSERT_FALSE(short_commit.ok());
  EXPECT_EQ(short_commit.error().field, "values");
  EXPECT_NE(short_commit.error().message.find("64 values for 512"), std::string::npos)
      << short_commit.error().message;

  auto overfull = store.begin_put();
  ASSERT_TRUE(overfull.ok());
  ASSERT_TRUE((*overfull)->begin(good.dims, good.spacing, good.dtype).ok());
  ASSERT_TRUE((*overfull)->write(good.values).ok());
  EXPECT_EQ((*overfull)->write(std::span<const float>(good.values).first(1)).error().code,
            "invalid_value");
  overfull->reset();  // dropped without a commit

  auto dropped = stream(store, good);
  ASSERT_TRUE(dropped.ok());
  dropped->reset();
  EXPECT_TRUE(files_in("tmp").empty());
  EXPECT_TRUE(store.list().empty());
  EXPECT_TRUE(files_in("volumes").empty());
}

// A streamed volume past the disk's room fails as put() does, and keeps what was stored.
TEST_F(VolumeStoreTest, AStreamedVolumeOnAFullDiskGivesStorageFull) {
  if (::geteuid() != 0) GTEST_SKIP() << "mounting a tiny tmpfs needs root";
  if (::mount("tmpfs", dir_.c_str(), "tmpfs", 0, "size=64k") != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  }
  mounted_ = true;
  VolumeStore& store = open();
  auto kept = store.put(cloud(8));
  ASSERT_TRUE(kept.ok()) << kept.error().message;
  auto too_big = stream(store, cloud(32));  // 128 KiB of payload into a 64 KiB filesystem
  ASSERT_FALSE(too_big.ok());
  EXPECT_EQ(too_big.error().code, "storage_full") << too_big.error().message;
  EXPECT_TRUE(files_in("tmp").empty());
  EXPECT_EQ(store.list().size(), 1u);
}

}  // namespace
}  // namespace penumbra::store

namespace penumbra::store {
namespace {

protocol::VolumeMeta segmentation_meta(const std::string& name) {
  protocol::VolumeMeta meta;
  meta.patient =
      protocol::PatientFrame{{-10.5, 2.25, 40}, {{{1, 0, 0}, {0, 0, -1}, {0, 1, 0}}}, "1.2.840.1"};
  meta.segments.push_back({1, name, std::array<double, 3>{0.5, 0.25, 0.125}, 7});
  meta.segments.push_back({4, "Vessel", std::nullopt, 0});
  return meta;
}

// A volume's meta (VolumeInfo::meta) lives beside it: through put and commit, a restart, a
// re-upload with other meta, and removal; a damaged or orphaned sidecar harms nothing.
TEST_F(VolumeStoreTest, MetaIsKeptBesideItsVolume) {
  VolumeStore& store = open();
  Volume labels = cloud(8, Dtype::uint8);
  labels.meta = segmentation_meta("Tumour");
  auto info = store.put(labels);
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->meta, labels.meta);
  EXPECT_EQ(store.info(info->id)->meta, labels.meta);
  const fs::path sidecar = dir_ / "volumes" / (info->id + ".meta");
  EXPECT_TRUE(fs::exists(sidecar));
  EXPECT_EQ(info->id, content_hash(labels));  // not part of the id

  // The same values again: without meta the kept one stays; with other meta it is replaced.
  Volume bare = labels;
  bare.meta = {};
  EXPECT_EQ(store.put(bare)->meta, labels.meta);
  Volume renamed = labels;
  renamed.meta = segmentation_meta("Lesion");
  auto streamed = stream(store, renamed);
  ASSERT_TRUE(streamed.ok());
  (*streamed)->set_meta(renamed.meta);
  auto again = store.commit(std::move(*streamed));
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ(again->meta, renamed.meta);
  EXPECT_EQ(store.info(info->id)->meta.segments[0].name, "Lesion");

  // A streamed volume of its own carries its meta too; a restart reads both back.
  Volume other = cloud(8, Dtype::uint8, 1);
  other.meta.patient = segmentation_meta("x").patient;
  auto pending = stream(store, other);
  ASSERT_TRUE(pending.ok());
  (*pending)->set_meta(other.meta);
  auto other_info = store.commit(std::move(*pending));
  ASSERT_TRUE(other_info.ok()) << other_info.error().message;
  EXPECT_TRUE(files_in("tmp").empty());
  open();
  EXPECT_EQ(store_->info(info->id)->meta, renamed.meta);
  EXPECT_EQ(store_->info(other_info->id)->meta, other.meta);
  EXPECT_TRUE(store_->info(other_info->id)->meta.segments.empty());

  // A damaged sidecar is ignored (the volume loads, without meta); an orphan is removed.
  {
    std::ofstream(dir_ / "volumes" / (other_info->id + ".meta"), std::ios::trunc)
        << "{\"patient\":";
  }
  const fs::path orphan = dir_ / "volumes" / (std::string(64, 'a') + ".meta");
  { std::ofstream(orphan) << "{}"; }
  open();
  EXPECT_TRUE(store_->info(other_info->id)->meta.empty());
  EXPECT_TRUE(store_->get(other_info->id).ok());
  EXPECT_FALSE(fs::exists(orphan));

  ASSERT_TRUE(store_->remove(info->id).ok());
  EXPECT_FALSE(fs::exists(sidecar));
}

}  // namespace
}  // namespace penumbra::store
