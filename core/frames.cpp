#include "core/frames.h"

#include "core/error.h"
#include "core/json_reader.h"

#include <cctype>
#include <cstdlib>
#include <set>

namespace prism {

namespace {

// A frame pattern starting at `i`: its length, and its padding through `digits`; 0 where none
// starts there.
size_t patternAt(const std::string& s, size_t i, int& digits) {
  if (s[i] == '#' || s[i] == '@') {
    size_t j = i;
    while (j < s.size() && s[j] == s[i]) ++j;
    digits = int(j - i);
    return j - i;
  }
  if (s[i] == '%') {
    size_t j = i + 1;
    std::string width;
    while (j < s.size() && std::isdigit(static_cast<unsigned char>(s[j])) && width.size() < 2) width += s[j++];
    if (j < s.size() && s[j] == 'd' && (width.empty() || width[0] == '0')) {  // %d, %04d
      digits = width.empty() ? 1 : std::atoi(width.c_str());
      return j + 1 - i;
    }
  }
  return 0;
}

std::string padded(int frame, int digits) {
  std::string n = std::to_string(frame < 0 ? -static_cast<long long>(frame) : frame);
  if (int(n.size()) < digits) n.insert(0, size_t(digits) - n.size(), '0');
  return frame < 0 ? "-" + n : n;
}

// A whole, optionally signed, decimal integer within kMaxFrame.
bool parseFrame(const std::string& text, int& out) {
  size_t i = text.size() > 0 && text[0] == '-' ? 1 : 0;
  if (i == text.size() || text.size() - i > 7) return false;
  for (size_t k = i; k < text.size(); ++k)
    if (!std::isdigit(static_cast<unsigned char>(text[k]))) return false;
  out = std::atoi(text.c_str());
  return out >= -kMaxFrame && out <= kMaxFrame;
}

}  // namespace

bool hasFramePattern(const std::string& path) {
  int digits = 0;
  for (size_t i = 0; i < path.size(); ++i)
    if (patternAt(path, i, digits)) return true;
  return false;
}

std::string framePath(const std::string& path, int frame) {
  std::string out;
  for (size_t i = 0; i < path.size();) {
    int digits = 0;
    if (const size_t n = patternAt(path, i, digits)) {
      out += padded(frame, digits);
      i += n;
    } else {
      out += path[i++];
    }
  }
  return out;
}

std::vector<int> parseFrameRange(const std::string& text, const std::string& where) {
  const auto bad = [&](const std::string& part, const std::string& why) {
    throw Error(where + ": expected frames as A-B, A-BxS or N, comma-separated (frames within +-" +
                std::to_string(kMaxFrame) + "), got \"" + clipInput(text) + "\"" +
                (part.empty() ? "" : " (\"" + clipInput(part) + "\": " + why + ")"));
  };
  if (text.empty()) bad("", "");
  std::vector<int> frames;
  std::set<int> seen;
  size_t start = 0;
  for (;;) {
    const size_t comma = text.find(',', start);
    const std::string part = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    // The range's dash is the first '-' after the first character (which may be a sign).
    const size_t dash = part.find('-', 1);
    const size_t x = part.find_first_of("xX");
    int first = 0, last = 0, step = 1;
    if (dash == std::string::npos) {
      if (x != std::string::npos || !parseFrame(part, first)) bad(part, "not a frame number");
      last = first;
    } else {
      const std::string to = part.substr(dash + 1, x == std::string::npos ? std::string::npos : x - dash - 1);
      if (!parseFrame(part.substr(0, dash), first) || !parseFrame(to, last)) bad(part, "not a range of frame numbers");
      if (x != std::string::npos && (!parseFrame(part.substr(x + 1), step) || step < 1)) bad(part, "the step must be 1 or more");
      if (last < first) bad(part, "the last frame comes before the first");
    }
    for (long long f = first; f <= last; f += step)
      if (seen.insert(int(f)).second) frames.push_back(int(f));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return frames;
}

std::string formatFrameRange(const std::vector<int>& frames) {
  std::string out;
  for (size_t i = 0; i < frames.size();) {
    size_t j = i;
    while (j + 1 < frames.size() && frames[j + 1] == frames[j] + 1) ++j;
    if (!out.empty()) out += ",";
    out += std::to_string(frames[i]);
    if (j > i) out += "-" + std::to_string(frames[j]);
    i = j + 1;
  }
  return out;
}

}  // namespace prism
