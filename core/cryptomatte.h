#pragma once
// Cryptomatte (Psyop's open standard, written by Cycles, Arnold, RenderMan, ...): per pixel up to
// N (id, coverage) pairs, two ranks to a layer named <name>00, <name>01, ... (r g: rank 0 and its
// coverage, b a: rank 1), the id a float whose bits are the MurmurHash3 of an object's or a
// material's name, and a manifest in the header mapping names to those hashes:
//   cryptomatte/<key>/name      the layer group's name ("ViewLayer.CryptoMaterial")
//   cryptomatte/<key>/manifest  {"concrete": "3c000c71", ...}
// A graph reference to the group (`passes.ViewLayer.CryptoMaterial`) sees the ranks' layers as
// "00.r", "00.g", ... and only its own group's header keys (core/graph/engine.cpp).
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace prism::cryptomatte {

struct Manifest {
  std::string layer;                       // the group's name, from cryptomatte/<key>/name
  std::map<std::string, uint32_t> idOf;    // name -> id bits
  std::map<uint32_t, std::string> nameOf;  // id bits -> name
};

// The manifest of the one Cryptomatte group described in `attributes` (a graph view of a group
// carries only its own keys). Throws naming `where` and `what` ("input 'cryptomatte'") when there
// is none, more than one, a sidecar manifest (manif_file, not read), or one that is not a JSON
// object of 8-digit hex strings.
Manifest findManifest(const std::map<std::string, std::string>& attributes, const std::string& where,
                      const std::string& what);

// The id of `name`; throws "<where>: <what>: no '<name>' in Cryptomatte group '<layer>' (it has:
// ...)" where the manifest lacks it.
uint32_t idOfName(const Manifest& manifest, const std::string& name, const std::string& where, const std::string& what);

// One rank: the channel of its id and of its coverage.
struct Rank {
  std::string id, coverage;
};
// The ranks among a group view's channels ("00.r", "00.g", "00.b", "00.a", "01.r", ...), in rank
// order. Empty where the channels are not a Cryptomatte group's.
std::vector<Rank> ranks(const std::vector<std::string>& channels);

// The id's bits, as the manifest writes them.
uint32_t idBits(float id);

// Per pixel of one rank's `ids` (n of them), the index `indexOf` gives its bits, else `missing`:
// what a node keyed by manifest name (a material, a reflection) uses at that rank. Neighbours
// mostly share an id, so one lookup serves a run of equal ids.
template <class Index>
std::vector<Index> indexPlane(const float* ids, size_t n, const std::map<uint32_t, Index>& indexOf, Index missing) {
  std::vector<Index> out(n);
  uint32_t lastBits = 0;
  Index last = missing;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t bits = idBits(ids[i]);
    if (i == 0 || bits != lastBits) {
      auto it = indexOf.find(bits);
      last = it == indexOf.end() ? missing : it->second;
      lastBits = bits;
    }
    out[i] = last;
  }
  return out;
}

// The names of the groups the header describes (each cryptomatte/<key>/name), in name order.
std::vector<std::string> groupNames(const std::map<std::string, std::string>& attributes);

// The header keys of one group: `attributes` without the cryptomatte/<key>/... entries of other
// groups than `layer` (other attributes kept).
std::map<std::string, std::string> keysOfGroup(const std::map<std::string, std::string>& attributes,
                                               const std::string& layer);

}  // namespace prism::cryptomatte
