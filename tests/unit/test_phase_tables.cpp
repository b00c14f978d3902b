// The phase-table store (uploads by content id, kept across restarts, nothing stored on
// error) and the resolution of phase.mie into the renderers' table (phase_tables.h).
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

#include "../support/temp_dir.h"
#include "penumbra/scene/phase_tables.h"

namespace penumbra::store {

using namespace penumbra::formats;
using namespace penumbra::scene;
namespace {

namespace fs = std::filesystem;

// r, g, b phase functions at 0, 90, 180 degrees.
constexpr std::string_view kCsv = "angle, r, g, b\n0, 4, 2, 1\n90, 1, 1, 1\n180, 0.5, 0.5, 2\n";
// The same table as JSON, spelt differently.
constexpr std::string_view kJson =
    R"({"header": ["angle", "red", "green", "blue"],
        "rows": [[0, 4.0, 2, 1], [90, 1, 1, 1e0], [180.0, 0.5, 0.5, 2]]})";

class PhaseTableStoreTest : public ::testing::Test {
 protected:
  void TearDown() override { store_.reset(); }  // before its directory goes
  PhaseTableStore& open(const protocol::PhaseTableLimits& limits = {}) {
    store_.reset();
    auto opened = PhaseTableStore::open(dir_, limits);
    EXPECT_TRUE(opened.ok()) << opened.error().message;
    store_ = std::move(opened).value();
    return *store_;
  }
  std::vector<std::string> files() const {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir_ / "phase-tables"))
      names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

  testing::TempDir temp_{"tables"};
  const fs::path dir_ = temp_.path();
  std::unique_ptr<PhaseTableStore> store_;
};

TEST_F(PhaseTableStoreTest, PutGivesAContentIdAndAResampledTable) {
  PhaseTableStore& store = open();
  bool created = false;
  auto info = store.put(kCsv, &created);
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_TRUE(created);
  EXPECT_EQ(info->id.size(), 64u);
  EXPECT_EQ(info->kind, protocol::PhaseTable::Kind::rgb);
  EXPECT_EQ(to_string(info->kind), "rgb");
  EXPECT_EQ(info->columns, 3);
  EXPECT_EQ(info->angles, 3);
  EXPECT_EQ(info->bytes, kCsv.size());
  // Linear in theta between 3 rows, resampled linear in u: not exact, but close.
  for (int c = 0; c < 3; ++c) EXPECT_LT(info->error.energy[c], 1e-3) << c;
  EXPECT_GT(info->g[0], 0.0);  // red scatters forward,
  EXPECT_LT(info->g[2], 0.0);  // blue backward

  auto table = store.get(info->id);
  ASSERT_TRUE(table.ok());
  EXPECT_EQ((*table)->size, PhaseTableStore::kTableSize);
  EXPECT_EQ((*table)->key, "table:" + info->id);
  EXPECT_EQ((*table)->rgb[0], 1.0f);  // red peaks forward: renormalized to 1 there
  EXPECT_EQ((*table)->rgb[3 * (PhaseTableStore::kTableSize - 1) + 2], 1.0f);  // blue at 180
  EXPECT_EQ(files(), std::vector<std::string>{info->id + ".table"});
}

TEST_F(PhaseTableStoreTest, TheSameTableSpeltDifferentlyIsStoredOnce) {
  PhaseTableStore& store = open();
  auto first = store.put(kCsv);
  bool created = true;
  auto second = store.put(kJson, &created);
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ(first->id, second->id);
  EXPECT_FALSE(created);
  EXPECT_EQ(store.list().size(), 1u);
  // A different value is a different table.
  auto other = store.put("0, 1\n90, 1\n180, 1.5\n");
  ASSERT_TRUE(other.ok()) << other.error().message;
  EXPECT_NE(other->id, first->id);
  EXPECT_EQ(other->kind, protocol::PhaseTable::Kind::grey);
  EXPECT_EQ(store.list().size(), 2u);
}

TEST_F(PhaseTableStoreTest, IdsAreStableAcrossVersionsAndMachines) {
  // Replicas and restarts must agree on ids: this pins the content hash.
  auto info = open().put("0, 1\n180, 1\n");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->id, "d2e22b3358d2ec714653d8d90ccc495b7b4cc5bf02fd15bdd7f8f277d8235edb");
}

TEST_F(PhaseTableStoreTest, BadTablesStoreNothing) {
  PhaseTableStore& store = open({.max_bytes = 64});
  const std::pair<std::string, std::string> bad[] = {
      {"0, 1\n120, 1\n90, 1\n180, 1\n", "invalid_table"},  // unsorted angles
      {"0, 1\n90, nan\n180, 1\n", "invalid_table"},
      {"0, 1\n90, -1\n180, 1\n", "invalid_table"},
      {"10, 1\n180, 1\n", "invalid_table"},  // does not start at 0
      {std::string(100, '1'), "too_large"},
      {"{\"rows\": [[0, 1], [180, 1]], \"extra\": 1}", "unknown_field"},
  };
  for (const auto& [text, code] : bad) {
    auto info = store.put(text);
    ASSERT_FALSE(info.ok()) << text;
    EXPECT_EQ(info.error().code, code) << text << ": " << info.error().message;
    EXPECT_FALSE(info.error().message.empty());
  }
  EXPECT_TRUE(store.list().empty());
  EXPECT_TRUE(files().empty());
}

TEST_F(PhaseTableStoreTest, TablesSurviveARestart) {
  std::string id;
  std::vector<float> rgb;
  {
    auto info = open().put(kCsv);
    ASSERT_TRUE(info.ok());
    id = info->id;
    rgb = (*store_->get(id))->rgb;
  }
  PhaseTableStore& reopened = open();
  ASSERT_EQ(reopened.list().size(), 1u);
  EXPECT_EQ(reopened.list()[0].id, id);
  auto table = reopened.get(id);
  ASSERT_TRUE(table.ok());
  EXPECT_EQ((*table)->rgb, rgb);
  EXPECT_TRUE(reopened.skipped().empty());
}

TEST_F(PhaseTableStoreTest, CrashLeftoversAreRemovedAndDamageIsSetAside) {
  std::string id;
  {
    auto info = open().put(kCsv);
    ASSERT_TRUE(info.ok());
    id = info->id;
  }
  const fs::path tables = dir_ / "phase-tables";
  std::ofstream(tables / (id + ".0123456789abcdef.part")) << "0, 1\n";  // a write cut short
  const std::string damaged(64, 'b');
  std::ofstream(tables / (damaged + ".table")) << "0, 1\n90, oops\n";
  const std::string renamed(64, 'c');
  std::ofstream(tables / (renamed + ".table")) << "0, 1\n180, 1\n";  // valid, wrong name
  PhaseTableStore& store = open();
  EXPECT_EQ(store.list().size(), 1u);
  EXPECT_EQ(store.skipped().size(), 2u);
  EXPECT_EQ(files(), (std::vector<std::string>{id + ".table", damaged + ".table.corrupt",
                                               renamed + ".table.corrupt"}));
}

TEST_F(PhaseTableStoreTest, RemoveDeletesTheFile) {
  PhaseTableStore& store = open();
  auto info = store.put(kCsv);
  ASSERT_TRUE(info.ok());
  auto held = store.get(info->id);  // a frame in flight keeps its table
  ASSERT_TRUE(store.remove(info->id).ok());
  EXPECT_TRUE(files().empty());
  EXPECT_EQ(store.get(info->id).error().code, "not_found");
  EXPECT_EQ(store.remove(info->id).error().code, "not_found");
  EXPECT_EQ((*held)->size, PhaseTableStore::kTableSize);
  EXPECT_TRUE(open().list().empty());
}

TEST_F(PhaseTableStoreTest, SharedStoresSeeEachOthersTables) {
  auto a = PhaseTableStore::open(dir_, {}, Sharing::shared).value();
  auto b = PhaseTableStore::open(dir_, {}, Sharing::shared).value();
  const std::string id = a->put(kCsv).value().id;
  auto table = b->get(id);  // stored by a after b opened: read from disk
  ASSERT_TRUE(table.ok()) << table.error().message;
  EXPECT_EQ((*table)->key, "table:" + id);
  ASSERT_TRUE(b->info(id).has_value());
  EXPECT_EQ(b->list().size(), 1u);
  bool created = true;
  ASSERT_TRUE(b->put(kJson, &created).ok());
  EXPECT_FALSE(created);
  ASSERT_TRUE(a->remove(id).ok());
  EXPECT_FALSE(b->get(id).ok());
  EXPECT_TRUE(b->list().empty());
  // A recent .part may be another daemon's write in progress: a shared open keeps it.
  std::ofstream(dir_ / "phase-tables" / "x.0.part") << "half";
  ASSERT_TRUE(PhaseTableStore::open(dir_, {}, Sharing::shared).ok());
  EXPECT_TRUE(fs::exists(dir_ / "phase-tables" / "x.0.part"));
  ASSERT_TRUE(PhaseTableStore::open(dir_).ok());
  EXPECT_FALSE(fs::exists(dir_ / "phase-tables" / "x.0.part"));
}

// A table past the disk's room: storage_full naming it, nothing half-written left beside the
// tables, and the table stored before still there (volume_file::write_small_file, which a
// volume's metadata sidecar shares).
TEST_F(PhaseTableStoreTest, AFullDiskGivesStorageFullAndKeepsEarlierTables) {
  if (::geteuid() != 0) GTEST_SKIP() << "mounting a tiny tmpfs needs root";
  if (::mount("tmpfs", dir_.c_str(), "tmpfs", 0, "size=64k") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  struct Unmount {
    const fs::path& dir;
    ~Unmount() { ::umount2(dir.c_str(), MNT_DETACH); }
  } unmount{dir_};
  PhaseTableStore& store = open();
  auto kept = store.put(kCsv);
  ASSERT_TRUE(kept.ok()) << kept.error().message;
  std::string big;  // 20000 rows, about 300 KB, into a 64 KiB filesystem
  for (int i = 0; i < 20000; ++i)
    big += std::to_string(180.0 * i / 19999.0) + ", " + std::to_string(1.0 + 1e-4 * i) + "\n";
  auto too_big = store.put(big);
  ASSERT_FALSE(too_big.ok());
  EXPECT_EQ(too_big.error().code, "storage_full") << too_big.error().message;
  EXPECT_NE(too_big.error().message.find("phase table"), std::string::npos)
      << too_big.error().message;
  EXPECT_EQ(files(), std::vector<std::string>{kept->id + ".table"});
  store_.reset();
  EXPECT_EQ(open().list().size(), 1u);
  store_.reset();
}

TEST_F(PhaseTableStoreTest, MemoryOnlyStoreWritesNothing) {
  auto store = PhaseTableStore::open({});
  ASSERT_TRUE(store.ok());
  auto info = (*store)->put(kCsv);
  ASSERT_TRUE(info.ok());
  EXPECT_TRUE((*store)->get(info->id).ok());
  EXPECT_FALSE(fs::exists(dir_ / "phase-tables"));
}

protocol::Phase mie_phase() {
  protocol::Phase phase;
  phase.model = protocol::PhaseModel::mie;
  return phase;
}

TEST_F(PhaseTableStoreTest, SceneTableIdsResolveThroughTheStore) {
  PhaseTableStore& store = open();
  auto info = store.put(kCsv);
  ASSERT_TRUE(info.ok());
  protocol::Phase phase = mie_phase();
  phase.mie.source = protocol::MieSource::table;
  phase.mie.table = info->id;
  auto table = resolve_phase_table(phase, &store);
  ASSERT_TRUE(table.ok()) << table.error().message;
  EXPECT_EQ((*table)->key, "table:" + info->id);

  phase.mie.table = std::string(64, 'f');
  auto missing = resolve_phase_table(phase, &store);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, "not_found");
  EXPECT_EQ(missing.error().field, "phase.mie.table");
  EXPECT_NE(missing.error().message.find("POST /v1/phase-tables"), std::string::npos);
}

TEST_F(PhaseTableStoreTest, ComputedTablesAreCachedInTheStoreAndOnDisk) {
  protocol::Phase phase = mie_phase();
  phase.mie.source = protocol::MieSource::parameters;
  phase.mie.radius_um = 0.5;
  phase.mie.wavelengths = 10;
  phase.mie.table_size = 32;
  PhaseTableStore& store = open();
  auto first = resolve_phase_table(phase, &store);
  auto second = resolve_phase_table(phase, &store);
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ((*first)->rgb, (*second)->rgb);
  EXPECT_EQ(store.computed().stats().computed, 1u);
  EXPECT_EQ(store.computed().stats().memory_hits, 1u);
  // A restarted daemon reads it from data_dir/mie-cache instead of computing it.
  PhaseTableStore& reopened = open();
  auto third = resolve_phase_table(phase, &reopened);
  ASSERT_TRUE(third.ok());
  EXPECT_EQ(reopened.computed().stats().disk_hits, 1u);
  EXPECT_EQ((*third)->rgb, (*first)->rgb);
}

TEST(PhaseResolve, OtherModelsNeedNoTable) {
  protocol::Phase phase;
  auto table = resolve_phase_table(phase, nullptr);
  ASSERT_TRUE(table.ok());
  EXPECT_EQ(*table, nullptr);
}

TEST(PhaseResolve, EveryProtocolPresetIsAMiePreset) {
  const auto names = mie::preset_names();
  EXPECT_EQ(
      std::set<std::string>(names.begin(), names.end()),
      std::set<std::string>(std::begin(protocol::kMiePresets), std::end(protocol::kMiePresets)));
  for (std::string_view name : protocol::kMiePresets) {
    protocol::MieSpec spec;
    spec.preset = std::string(name);
    auto params = mie_params(spec);
    ASSERT_TRUE(params.ok()) << name;
    EXPECT_TRUE(mie::validate(*params).ok()) << name;
  }
}

TEST(PhaseResolve, ParametersMapOntoTheSolver) {
  protocol::MieSpec spec;
  spec.source = protocol::MieSource::parameters;
  spec.radius_um = 7.5;
  spec.distribution = protocol::DropletDistribution::lognormal;
  spec.sigma_ln = 0.3;
  spec.v_eff = 0.4;  // unused by lognormal: must not reach the solver (or its cache key)
  spec.nodes = 12;
  spec.wavelengths = 30;
  spec.wavelength_nm = {400.0, 700.0};
  spec.temperature_c = 20.0;
  spec.table_size = 256;
  auto p = mie_params(spec);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->distribution.kind, mie::DistributionKind::lognormal);
  EXPECT_EQ(p->distribution.radius_um, 7.5);
  EXPECT_EQ(p->distribution.sigma_ln, 0.3);
  EXPECT_EQ(p->distribution.v_eff, mie::SizeDistribution{}.v_eff);
  EXPECT_EQ(p->distribution.nodes, 12);
  EXPECT_EQ(p->wavelengths, 30);
  EXPECT_EQ(p->wavelength_min_nm, 400.0);
  EXPECT_EQ(p->wavelength_max_nm, 700.0);
  EXPECT_FALSE(p->fixed_index.has_value());
  EXPECT_EQ(p->water.temperature_c, 20.0);
  EXPECT_EQ(p->table_size, 256);

  spec.index = std::array<double, 2>{1.5, 0.01};
  auto fixed = mie_params(spec);
  ASSERT_TRUE(fixed.ok() && fixed->fixed_index.has_value());
  EXPECT_EQ(*fixed->fixed_index, std::complex<double>(1.5, 0.01));

  spec.source = protocol::MieSource::table;
  EXPECT_FALSE(mie_params(spec).ok());
}

}  // namespace
}  // namespace penumbra::store
