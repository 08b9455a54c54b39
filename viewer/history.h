#pragma once
// prism view's undo and redo: the documents that edits replaced. The session keeps them, not the
// page, so that every page of one server (and a script) walks one history (docs/view.md).
//
// A step is one edit, or a run of edits that carry the same step id one after another: a drag
// sends one edit per pointer move, and undo must take the whole drag back, not its last move.
// Only edits that were applied are recorded; one the loader refused left the document as it was
// and is no step. A new edit after an undo drops what could have been redone, as in every editor.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <deque>
#include <string>

namespace prism::view {

// Which step an edit belongs to. `id` empty: a step of its own. `seq`: the edit's place in its
// run (the page numbers a drag's moves), or -1; two sockets may deliver a drag's moves out of
// order, and a move older than one already applied must not win.
struct EditStep {
  std::string id;
  int64_t seq = -1;
};

class History {
 public:
  // Documents kept for undo, at most; the oldest goes first. A step costs one copy of the JSON
  // (a few KB for the shipped graphs).
  static constexpr size_t kMaxSteps = 256;

  struct Entry {
    nlohmann::json doc;  // the document to go back (or forward) to
    std::string label;   // what the step edited, "node.param", for the page's buttons
  };

  // Whether an edit of `step` comes after one of the same run already applied with a later seq.
  bool stale(const EditStep& step) const;
  // Seen an edit of `step` (applied or changing nothing): a later one with a smaller seq is stale.
  void saw(const EditStep& step);
  // An edit was applied; `before` is the document it replaced. It opens a step, or joins the open
  // one where it carries the same id.
  void record(nlohmann::json before, const EditStep& step, std::string label);

  // The step undo (redo) would take back (do again), or null where there is none.
  const Entry* undoable() const { return undo_.empty() ? nullptr : &undo_.back(); }
  const Entry* redoable() const { return redo_.empty() ? nullptr : &redo_.back(); }
  // The session restored undoable()->doc (redoable()->doc); `replaced` is the document it had.
  void undone(nlohmann::json replaced);
  void redone(nlohmann::json replaced);

  // {"undo": steps, "redo": steps, "undo_label", "redo_label"} for the page.
  nlohmann::json describe() const;

 private:
  std::deque<Entry> undo_, redo_;
  // The run the last edit belonged to, which the next edit of the same id joins.
  std::string open_;
  int64_t openSeq_ = -1;
};

}  // namespace prism::view
