// The parsed Pinocchio models of the last few distinct model texts (pin.Model.saveToString).
//
// Every compiled run receives the true arm's and the controller's model as text; parsing it
// (pinocchio::serialization::loadFromString) is most of a run's setup (~0.7 ms for the Panda),
// while the text of consecutive runs is usually the same. This cache maps the exact text to
// the model parsed from it: the last kCapacity distinct texts, the least recently used one
// evicted first. A look-up compares the whole text (the hash only picks candidates), so two
// texts that collide never share a model. Each run receives its own copy of the cached model
// (load) and builds its own Data from it: nothing a run does can reach the cache.
//
// The module's functions run with the GIL held, but the cache is guarded by a mutex anyway,
// so it stays correct if a caller ever releases the GIL; the parsing of a missed text runs
// outside the lock.
#pragma once
#include <cstddef>
#include <functional>
#include <list>
#include <memory>
#include <mutex>
#include <string>

#include "pin_ops.hpp"

namespace model_cache {

constexpr std::size_t kCapacity = 8;  // distinct model texts kept

struct Entry {
  std::size_t hash;
  std::string text;
  std::shared_ptr<const ops::Model> model;
};

struct Stats {
  std::size_t hits = 0, misses = 0, size = 0;
};

class Cache {
 public:
  // The model parsed from text: the cached one, or parsed now and cached (most recent first).
  std::shared_ptr<const ops::Model> get(const std::string& text) {
    const std::size_t hash = std::hash<std::string>{}(text);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (auto found = find(hash, text)) {
        ++stats_.hits;
        return found;
      }
    }
    auto parsed = std::make_shared<ops::Model>();
    ops::load_model(*parsed, text);  // throws on bad text: nothing is cached then
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.misses;
    if (auto found = find(hash, text)) return found;  // parsed by another thread meanwhile
    entries_.push_front(Entry{hash, text, std::move(parsed)});
    if (entries_.size() > kCapacity) entries_.pop_back();
    return entries_.front().model;
  }

  Stats stats() {
    std::lock_guard<std::mutex> lock(mutex_);
    Stats s = stats_;
    s.size = entries_.size();
    return s;
  }

  void clear() {
    std::lock_guard<std::mutex> lock(mutex_);
    entries_.clear();
    stats_ = Stats{};
  }

 private:
  // The entry of exactly this text, moved to the front (the caller holds the lock).
  std::shared_ptr<const ops::Model> find(std::size_t hash, const std::string& text) {
    for (auto it = entries_.begin(); it != entries_.end(); ++it) {
      if (it->hash == hash && it->text == text) {
        entries_.splice(entries_.begin(), entries_, it);
        return entries_.front().model;
      }
    }
    return nullptr;
  }

  std::mutex mutex_;
  std::list<Entry> entries_;
  Stats stats_;
};

inline Cache& cache() {
  static Cache instance;
  return instance;
}

// model = the model parsed from text (a copy of the cached one: the run owns it).
inline void load(ops::Model& model, const std::string& text) { model = *cache().get(text); }

}  // namespace model_cache
