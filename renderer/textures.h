#pragma once
// Surface colour textures through OpenImageIO's TextureSystem (cached, MIP-mapped on demand).
// 8-bit textures are taken to be sRGB-encoded and decoded to linear, as painted textures are.
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include <string>
#include <vector>


namespace prism {

// Decodes each file ("" skipped) in full once and throws prism::Error naming the first that cannot
// be read to the end. OpenImageIO's texture system reads lazily and, where a file is truncated,
// returns whatever its buffers held: a scene loader calls this so such a file is an error before
// anything renders. Files already decoded unchanged (same size and time) are not decoded again.
void checkTextureFiles(const std::vector<std::string>& files);

class Textures {
 public:
  // Indexed as given; "" = none. Checks the files with checkTextureFiles.
  explicit Textures(const std::vector<std::string>& files);
  ~Textures();
  Textures(const Textures&) = delete;
  Textures& operator=(const Textures&) = delete;
  // Colour of texture `index` at uv (repeating). White where the index has no texture. Throws
  // prism::Error naming the file where the texture system cannot read it.
  glm::vec3 lookup(int index, glm::vec2 uv) const;

 private:
  struct Impl;
  Impl* impl_;
};

}  // namespace prism
