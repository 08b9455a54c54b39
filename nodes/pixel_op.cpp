#include "nodes/pixel_op.h"

namespace prism::nodes {

std::string describeChannels(const std::vector<std::string>& channels) {
  if (channels.empty()) return "no channels";
  std::string s;
  for (const auto& c : channels) s += (s.empty() ? "" : " ") + c;
  return s;
}

static std::string sizeText(const graph::Layout& l) {
  return std::to_string(l.width) + "x" + std::to_string(l.height);
}

graph::Layout sameLayout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in, size_t first, size_t count) {
  const size_t end = count == size_t(-1) ? in.size() : first + count;
  const graph::Layout& ref = in.at(first);
  if (ref.channels.empty()) ctx.failInput(first, "has no channels");
  for (size_t k = first + 1; k < end; ++k) {
    if (in[k].width != ref.width || in[k].height != ref.height)
      ctx.failInput(k, "is " + sizeText(in[k]) + " but " + ctx.inputLabel(first) + " is " + sizeText(ref) +
                           "; inputs must have the same size (prism never crops silently)");
    if (in[k].channels != ref.channels)
      ctx.failInput(k, "has channels " + describeChannels(in[k].channels) + " but " + ctx.inputLabel(first) +
                           " has " + describeChannels(ref.channels) + "; inputs must have the same channels");
  }
  return ref;
}

void sameSize(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) {
  for (size_t k = 1; k < in.size(); ++k)
    if (in[k].width != in[0].width || in[k].height != in[0].height)
      ctx.failInput(k, "is " + sizeText(in[k]) + " but " + ctx.inputLabel(0) + " is " + sizeText(in[0]) +
                           "; inputs must have the same size (prism never crops silently)");
}

}  // namespace prism::nodes
