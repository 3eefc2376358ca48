// Implements module.hpp.
#include <vpr/image/module.hpp>

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <vector>

#include <vpr/core/error.hpp>

namespace vpr::image {

void* module_symbol(const std::string& file, const char* symbol, const char* env) {
  std::vector<std::string> tried;
  std::string last_error;
  const auto open = [&](const std::string& path) -> void* {
    tried.push_back(path);
    void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      const char* why = ::dlerror();
      last_error = why ? why : "?";
      return nullptr;
    }
    void* found = ::dlsym(handle, symbol);
    if (!found) throw IoError(path + ": has no symbol " + symbol + " (not a module of this build of vpr)");
    return found;
  };
  if (const char* given = std::getenv(env); given && *given) {
    if (void* s = open(given)) return s;
    throw IoError(std::string(env) + "=" + given + ": cannot load the module: " + last_error);
  }
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  std::vector<std::string> places;
  if (!ec) {
    const std::string dir = exe.parent_path().string();
    places.push_back(dir + "/../lib/vpr/" + file);
    places.push_back(dir + "/" + VPR_MODULES_FROM_BINDIR + "/" + file);
  }
  places.push_back(std::string(VPR_MODULES_INSTALL_DIR) + "/" + file);
  places.push_back(std::string(VPR_MODULES_BUILD_DIR) + "/" + file);
  for (const auto& p : places)
    if (void* s = open(p)) return s;
  std::string list;
  for (const auto& t : tried) list += (list.empty() ? "" : ", ") + t;
  throw IoError("cannot load the module " + file + " (tried " + list + "; last: " + last_error + "); set " + env +
                " to its path");
}

}  // namespace vpr::image
