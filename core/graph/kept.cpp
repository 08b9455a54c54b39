#include "core/graph/kept.h"

namespace prism::graph {

uint64_t hashText(const std::string& text, uint64_t h) {
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::shared_ptr<const void> KeptState::lookup(const std::string& what, uint64_t key) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = entries_.find({what, key});
  if (it == entries_.end()) {
    ++misses_;
    return nullptr;
  }
  ++hits_;
  it->second.lastUse = ++clock_;
  return it->second.value;
}

void KeptState::insert(const std::string& what, uint64_t key, std::shared_ptr<const void> value, size_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto& entry = entries_[{what, key}];
  bytes_ -= entry.bytes;
  entry = {std::move(value), bytes, ++clock_};
  bytes_ += bytes;
  // The least recently used go first; the value just made stays even alone over the budget, since
  // the op holds it anyway and would only make it again.
  while (bytes_ > budget_ && entries_.size() > 1) {
    auto oldest = entries_.end();
    for (auto it = entries_.begin(); it != entries_.end(); ++it)
      if (it->second.lastUse != clock_ && (oldest == entries_.end() || it->second.lastUse < oldest->second.lastUse))
        oldest = it;
    if (oldest == entries_.end()) break;
    bytes_ -= oldest->second.bytes;
    entries_.erase(oldest);
  }
}

size_t KeptState::bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return bytes_;
}
size_t KeptState::entries() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return entries_.size();
}
size_t KeptState::hits() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return hits_;
}
size_t KeptState::misses() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return misses_;
}

}  // namespace prism::graph
