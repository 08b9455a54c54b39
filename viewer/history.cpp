#include "viewer/history.h"

#include <algorithm>
#include <utility>

namespace prism::view {

bool History::stale(const EditStep& step) const {
  return !step.id.empty() && step.id == open_ && step.seq >= 0 && step.seq <= openSeq_;
}

void History::saw(const EditStep& step) {
  if (!step.id.empty() && step.id == open_) openSeq_ = std::max(openSeq_, step.seq);
}

void History::record(nlohmann::json before, const EditStep& step, std::string label) {
  redo_.clear();
  if (!step.id.empty() && step.id == open_ && !undo_.empty()) {
    // The run's first edit recorded the document before the run; the rest only extend it.
    openSeq_ = std::max(openSeq_, step.seq);
    return;
  }
  undo_.push_back({std::move(before), std::move(label)});
  if (undo_.size() > kMaxSteps) undo_.pop_front();
  open_ = step.id;
  openSeq_ = step.seq;
}

void History::undone(nlohmann::json replaced) {
  Entry e = std::move(undo_.back());
  undo_.pop_back();
  redo_.push_back({std::move(replaced), std::move(e.label)});
  // A drag's move that arrives after the undo is a new step, not a part of the one undone.
  open_.clear();
  openSeq_ = -1;
}

void History::redone(nlohmann::json replaced) {
  Entry e = std::move(redo_.back());
  redo_.pop_back();
  undo_.push_back({std::move(replaced), std::move(e.label)});
  open_.clear();
  openSeq_ = -1;
}

nlohmann::json History::describe() const {
  return {{"undo", undo_.size()},
          {"redo", redo_.size()},
          {"undo_label", undo_.empty() ? "" : undo_.back().label},
          {"redo_label", redo_.empty() ? "" : redo_.back().label}};
}

}  // namespace prism::view
