#include "core/oiio.h"

#include "core/error.h"

#include <dlfcn.h>

#include <cstdlib>
#include <mutex>

namespace prism::oiio {

const Api& api() {
  static const Api* table = nullptr;
  static std::string failure;
  static std::once_flag once;
  std::call_once(once, [] {
    const char* env = std::getenv("PRISM_OIIO_MODULE");
    const std::string path = env && *env ? env : PRISM_OIIO_MODULE_PATH;
    void* module = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!module) {
      failure = "cannot load the OpenImageIO module " + path + " (set $PRISM_OIIO_MODULE): " + dlerror();
      return;
    }
    using Entry = const Api* (*)();
    auto entry = reinterpret_cast<Entry>(dlsym(module, "prism_oiio_api"));
    if (!entry) {
      failure = path + " is not prism's OpenImageIO module: no prism_oiio_api";
      return;
    }
    const Api* candidate = entry();
    if (candidate->version != kApiVersion) {
      failure = path + " is an OpenImageIO module of another prism build (API " + std::to_string(candidate->version) +
                ", expected " + std::to_string(kApiVersion) + ")";
      return;
    }
    table = candidate;
  });
  if (!table) throw Error(failure);
  return *table;
}

}  // namespace prism::oiio
