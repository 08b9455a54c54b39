#pragma once
// Surface colour textures through OpenImageIO's TextureSystem (cached, MIP-mapped on demand).
// 8-bit textures are taken to be sRGB-encoded and decoded to linear, as painted textures are.
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include <string>
#include <vector>


namespace prism {

class Textures {
 public:
  explicit Textures(const std::vector<std::string>& files);  // indexed as given; "" = none
  ~Textures();
  Textures(const Textures&) = delete;
  Textures& operator=(const Textures&) = delete;
  // Colour of texture `index` at uv (repeating). White where the index has no texture.
  glm::vec3 lookup(int index, glm::vec2 uv) const;

 private:
  struct Impl;
  Impl* impl_;
};

}  // namespace prism
