#include "nodes/pixel_op.h"

#include <algorithm>

namespace prism::nodes {

std::string describeChannels(const std::vector<std::string>& channels) {
  if (channels.empty()) return "no channels";
  std::string s;
  for (const auto& c : channels) s += (s.empty() ? "" : " ") + c;
  return s;
}

namespace {

std::string displayText(const graph::Layout& l) { return "display window " + describeBox(l.display); }

// Inputs are combined pixel by pixel in one frame; a different frame would be a different grid,
// and matching them would crop or move pixels without a word.
void checkDisplay(graph::NodeContext& ctx, const std::vector<graph::Layout>& in, size_t first, size_t k) {
  if (in[k].display != in[first].display)
    ctx.failInput(k, "has " + displayText(in[k]) + " but " + ctx.inputLabel(first) + " has " + displayText(in[first]) +
                         "; inputs must have the same display window (prism never crops or moves a frame silently)");
}

}  // namespace

graph::Layout sameLayout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in, size_t first, size_t count) {
  const size_t end = count == size_t(-1) ? in.size() : first + count;
  const graph::Layout& ref = in.at(first);
  if (ref.channels.empty()) ctx.failInput(first, "has no channels");
  graph::Layout out = ref;
  for (size_t k = first + 1; k < end; ++k) {
    checkDisplay(ctx, in, first, k);
    if (in[k].channels != ref.channels)
      ctx.failInput(k, "has channels " + describeChannels(in[k].channels) + " but " + ctx.inputLabel(first) +
                           " has " + describeChannels(ref.channels) + "; inputs must have the same channels");
    out.data = unionOf(out.data, in[k].data);
  }
  return out;
}

graph::Layout firstInputLayout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) {
  const graph::Layout& ref = in.at(0);
  if (ref.channels.empty()) ctx.failInput(0, "has no channels");
  graph::Layout out = ref;
  for (size_t k = 1; k < in.size(); ++k) {
    checkDisplay(ctx, in, 0, k);
    const bool shared = std::any_of(in[k].channels.begin(), in[k].channels.end(),
                                    [&](const std::string& c) { return ref.has(c); });
    if (!shared)
      ctx.failInput(k, "has channels " + describeChannels(in[k].channels) + " but " + ctx.inputLabel(0) + " has " +
                           describeChannels(ref.channels) + "; they have no channel in common");
    out.data = unionOf(out.data, in[k].data);
  }
  return out;
}

ChannelSources channelSources(const std::vector<graph::Layout>& in, const std::vector<std::string>& out) {
  ChannelSources s;
  s.reads.resize(in.size());
  s.at.assign(out.size(), std::vector<int>(in.size(), -1));
  int next = 0;
  for (size_t k = 0; k < in.size(); ++k)
    for (size_t c = 0; c < out.size(); ++c)
      if (k == 0 || in[k].has(out[c])) {
        s.reads[k].push_back(out[c]);
        s.at[c][k] = next++;
      }
  return s;
}

std::vector<cryptomatte::Rank> cryptomatteRanks(graph::NodeContext& ctx, size_t index,
                                                const std::vector<std::string>& channels) {
  std::vector<cryptomatte::Rank> out = cryptomatte::ranks(channels);
  if (out.empty())
    ctx.failInput(index, "has channels " + describeChannels(channels) +
                             ": expected a Cryptomatte layer group such as passes.ViewLayer.CryptoMaterial "
                             "(00.r 00.g 00.b 00.a ...)");
  return out;
}

void sameDisplay(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) {
  for (size_t k = 1; k < in.size(); ++k) checkDisplay(ctx, in, 0, k);
}

Box dataUnion(const std::vector<graph::Layout>& in) {
  Box b;
  for (const auto& l : in) b = unionOf(b, l.data);
  return b;
}

}  // namespace prism::nodes
