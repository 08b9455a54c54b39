#pragma once
// What an op keeps from one evaluation to the next. prism view and the Python API evaluate a graph
// again on every edit; most of what a relight derives from its passes (the ground plane, the
// bounce's emitters and their tree, the Cryptomatte decode) does not depend on the lights a drag
// changes. An op asks the store for a value under a key made of the hashes of the inputs and the
// parameters the value derives from; a hit is served without work, and a changed input changes the
// key, so nothing stale is ever served. The engine hands every op one store through
// ComputeContext::kept: a run's own (one evaluation: nothing to reuse but nothing lost either), or
// the session's, which lives as long as the viewer or the Python Graph does.
//
// The store holds at most a byte budget; past it the least recently used values go. A value in use
// stays alive through its shared_ptr whatever the store drops.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>

namespace prism::graph {

// 64-bit FNV-1a of `text` continuing from `h`: the node hash's own function (graph.cpp), for keys.
uint64_t hashText(const std::string& text, uint64_t h = 1469598103934665603ull);

class KeptState {
 public:
  // 1 GiB: a 4K relight's kept geometry is a few hundred MiB (docs/relight.md).
  static constexpr size_t kDefaultBudget = size_t(1) << 30;
  explicit KeptState(size_t budgetBytes = kDefaultBudget) : budget_(budgetBytes) {}
  KeptState(const KeptState&) = delete;
  KeptState& operator=(const KeptState&) = delete;

  // The value kept under (what, key), or make()'s, kept from now on. `what` names the kind of
  // value ("relight.geometry") so two kinds of one op cannot collide on a key; `bytes` says what
  // a value holds, for the budget. `made`, where given, says whether make() ran. make() runs
  // without the store's lock, so ops on other threads are not held up; two that miss on one key
  // at once both make it and the second is kept.
  template <class T>
  std::shared_ptr<const T> get(const std::string& what, uint64_t key, const std::function<T()>& make,
                               const std::function<size_t(const T&)>& bytes, bool* made = nullptr) {
    if (auto found = lookup(what, key)) {
      if (made) *made = false;
      return std::static_pointer_cast<const T>(found);
    }
    auto value = std::make_shared<const T>(make());
    insert(what, key, value, bytes(*value));
    if (made) *made = true;
    return value;
  }

  // Puts `value` under (what, key), replacing what was there: for values an op updates on each
  // evaluation (the relight's last bounce, which its previews show).
  template <class T>
  void put(const std::string& what, uint64_t key, T value, size_t bytes) {
    insert(what, key, std::make_shared<const T>(std::move(value)), bytes);
  }
  // The value under (what, key), or null; counted as a hit or a miss.
  template <class T>
  std::shared_ptr<const T> find(const std::string& what, uint64_t key) {
    return std::static_pointer_cast<const T>(lookup(what, key));
  }

  size_t bytes() const;
  size_t entries() const;
  size_t hits() const;
  size_t misses() const;

 private:
  std::shared_ptr<const void> lookup(const std::string& what, uint64_t key);
  void insert(const std::string& what, uint64_t key, std::shared_ptr<const void> value, size_t bytes);

  struct Entry {
    std::shared_ptr<const void> value;
    size_t bytes = 0;
    uint64_t lastUse = 0;
  };
  mutable std::mutex mutex_;
  std::map<std::pair<std::string, uint64_t>, Entry> entries_;
  size_t budget_, bytes_ = 0, hits_ = 0, misses_ = 0;
  uint64_t clock_ = 0;
};

}  // namespace prism::graph
