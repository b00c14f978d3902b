// Least-recently-used volumes in host memory, bounded by the bytes of their float values: the
// volume store's cache in front of its files, and the render service's for builtin and
// imported-file volumes. Not thread-safe: each owner holds its own mutex around it.
#pragma once

#include <cstdint>
#include <list>
#include <memory>
#include <string>
#include <unordered_map>

#include "penumbra/formats/volume.h"

namespace penumbra::store {

class HostCache {
 public:
  using SharedVolume = std::shared_ptr<const formats::Volume>;

  explicit HostCache(std::uint64_t budget) : budget_(budget) {}

  SharedVolume find(const std::string& key) {
    const auto it = by_key_.find(key);
    if (it == by_key_.end()) return nullptr;
    lru_.splice(lru_.begin(), lru_, it->second);  // now the most recently used
    return it->second->volume;
  }

  // Keeps `volume` under `key`, evicting the least recently used until within budget. A
  // volume larger than the whole budget is not kept (it would evict everything and still not
  // fit); its users hold it while they need it.
  void insert(const std::string& key, SharedVolume volume) {
    if (find(key)) return;
    const std::uint64_t bytes = volume->values.size() * sizeof(float);
    if (bytes > budget_) return;
    while (bytes_ + bytes > budget_) erase(lru_.back().key);
    lru_.push_front(Entry{key, std::move(volume), bytes});
    by_key_[key] = lru_.begin();
    bytes_ += bytes;
  }

  void erase(const std::string& key) {
    const auto it = by_key_.find(key);
    if (it == by_key_.end()) return;
    bytes_ -= it->second->bytes;
    lru_.erase(it->second);
    by_key_.erase(it);
  }

  bool contains(const std::string& key) const { return by_key_.contains(key); }
  std::uint64_t bytes() const { return bytes_; }
  std::size_t size() const { return lru_.size(); }

 private:
  struct Entry {
    std::string key;
    SharedVolume volume;
    std::uint64_t bytes;
  };
  std::uint64_t budget_;
  std::uint64_t bytes_ = 0;
  std::list<Entry> lru_;  // most recently used first
  std::unordered_map<std::string, std::list<Entry>::iterator> by_key_;
};

}  // namespace penumbra::store
