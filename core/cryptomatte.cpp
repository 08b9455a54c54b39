#include "core/cryptomatte.h"

#include "core/error.h"
#include "core/header_keys.h"
#include "core/json_reader.h"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstring>
#include <set>

namespace prism::cryptomatte {

namespace {

constexpr const char* kPrefix = header::kCryptomattePrefix;

// "cryptomatte/<key>/<field>" -> {key, field}; empty key where `name` is not one.
std::pair<std::string, std::string> splitKey(const std::string& name) {
  if (name.compare(0, std::strlen(kPrefix), kPrefix) != 0) return {};
  const size_t start = std::strlen(kPrefix);
  const size_t slash = name.find('/', start);
  if (slash == std::string::npos || slash == start) return {};
  return {name.substr(start, slash - start), name.substr(slash + 1)};
}

bool hex8(const std::string& s, uint32_t& out) {
  if (s.size() != 8) return false;
  uint32_t v = 0;
  for (char c : s) {
    int d;
    if (c >= '0' && c <= '9') d = c - '0';
    else if (c >= 'a' && c <= 'f') d = c - 'a' + 10;
    else if (c >= 'A' && c <= 'F') d = c - 'A' + 10;
    else return false;
    v = v << 4 | uint32_t(d);
  }
  out = v;
  return true;
}

}  // namespace

Manifest findManifest(const std::map<std::string, std::string>& attributes, const std::string& where,
                      const std::string& what) {
  std::set<std::string> keys;
  for (const auto& [name, value] : attributes)
    if (auto [key, field] = splitKey(name); !key.empty()) keys.insert(key);
  const std::string fail = where + ": " + what + ": ";
  if (keys.empty())
    throw Error(fail + "the header has no Cryptomatte metadata (cryptomatte/<key>/name and /manifest); "
                       "expected a Cryptomatte layer group such as passes.ViewLayer.CryptoMaterial");
  if (keys.size() > 1)
    throw Error(fail + "the header describes " + std::to_string(keys.size()) +
                " Cryptomatte groups; reference one group's layers (node.ViewLayer.CryptoObject), not the whole image");
  const std::string key = *keys.begin();
  auto field = [&](const char* f) -> const std::string* {
    auto it = attributes.find(kPrefix + key + "/" + f);
    return it == attributes.end() ? nullptr : &it->second;
  };
  Manifest m;
  if (const std::string* name = field("name")) m.layer = *name;
  const std::string group = "Cryptomatte group '" + m.layer + "' (cryptomatte/" + key + ")";
  const std::string* text = field("manifest");
  if (!text) {
    if (field("manif_file"))
      throw Error(fail + group + " keeps its manifest in a sidecar file (manif_file), which prism does not read; "
                             "expected the manifest in the header (cryptomatte/" + key + "/manifest)");
    throw Error(fail + group + " has no manifest in the header: expected cryptomatte/" + key +
                "/manifest, a JSON object of names and 8-digit hex ids");
  }
  // nlohmann keeps the last of two equal keys; a manifest naming an object twice would then key
  // the pixels of whichever id came second, another object's, so the names are counted as parsed.
  std::set<std::string> seen;
  std::string twice;
  const nlohmann::json j = nlohmann::json::parse(
      *text,
      [&](int depth, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
        if (event == nlohmann::json::parse_event_t::key && depth == 1 && twice.empty() &&
            !seen.insert(parsed.get<std::string>()).second)
          twice = parsed.get<std::string>();
        return true;
      },
      false);
  if (!twice.empty())
    throw Error(fail + group + ": the manifest names '" + clipInput(twice) +
                "' twice; expected each name once (which id is meant would be a guess)");
  if (!j.is_object())
    throw Error(fail + group + ": the manifest is not a JSON object of names and 8-digit hex ids");
  for (auto it = j.begin(); it != j.end(); ++it) {
    uint32_t id = 0;
    if (!it.value().is_string() || !hex8(it.value().get<std::string>(), id))
      throw Error(fail + group + ": the manifest's entry '" + clipInput(it.key()) + "' is not an 8-digit hex id");
    m.idOf[it.key()] = id;
    m.nameOf[id] = it.key();
  }
  return m;
}

uint32_t idOfName(const Manifest& manifest, const std::string& name, const std::string& where, const std::string& what) {
  auto it = manifest.idOf.find(name);
  if (it != manifest.idOf.end()) return it->second;
  std::string have;
  for (const auto& [known, id] : manifest.idOf) have += (have.empty() ? "" : ", ") + known;
  throw Error(where + ": " + what + ": no '" + name + "' in Cryptomatte group '" + manifest.layer + "' (it has: " +
              have + ")");
}

std::vector<Rank> ranks(const std::vector<std::string>& channels) {
  std::set<std::string> have(channels.begin(), channels.end());
  std::vector<Rank> out;
  for (int layer = 0; layer < 100; ++layer) {
    char prefix[4];
    std::snprintf(prefix, sizeof prefix, "%02d", layer);
    const std::string p = std::string(prefix) + ".";
    if (!have.count(p + "r")) break;
    out.push_back({p + "r", p + "g"});
    if (have.count(p + "b") && have.count(p + "a")) out.push_back({p + "b", p + "a"});
  }
  for (const auto& r : out)
    if (!have.count(r.coverage)) return {};
  return out;
}

uint32_t idBits(float id) {
  uint32_t bits;
  std::memcpy(&bits, &id, sizeof bits);
  return bits;
}

std::vector<std::string> groupNames(const std::map<std::string, std::string>& attributes) {
  std::set<std::string> names;
  for (const auto& [name, value] : attributes)
    if (auto [key, field] = splitKey(name); !key.empty() && field == "name") names.insert(value);
  return {names.begin(), names.end()};
}

std::map<std::string, std::string> keysOfGroup(const std::map<std::string, std::string>& attributes,
                                               const std::string& layer) {
  std::set<std::string> own;
  for (const auto& [name, value] : attributes)
    if (auto [key, field] = splitKey(name); !key.empty() && field == "name" && value == layer) own.insert(key);
  std::map<std::string, std::string> out;
  for (const auto& [name, value] : attributes) {
    const std::string key = splitKey(name).first;
    if (key.empty() || own.count(key)) out.emplace(name, value);
  }
  return out;
}

}  // namespace prism::cryptomatte
