#include "core/output_path.h"

#include "core/error.h"
#include "core/json_reader.h"

#include <unistd.h>
#include <signal.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>

namespace fs = std::filesystem;

namespace prism {

namespace {

constexpr const char* kTemporaryTag = ".prism-tmp-";

// This machine's name as it goes into a temporary's: letters, digits, '-' and '_' (a '.' of a
// domain would read as the extension's). A process id means something only on its own machine,
// and on a farm the output folder is shared by many.
std::string hostTag() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0 || name[0] == 0) return "host";
  std::string tag;
  for (const char* c = name; *c; ++c)
    tag += std::isalnum(static_cast<unsigned char>(*c)) || *c == '-' || *c == '_' ? *c : '_';
  return tag;
}

const char* kindOf(fs::file_type t) {
  switch (t) {
    case fs::file_type::directory: return "a directory";
    case fs::file_type::block: return "a block device";
    case fs::file_type::character: return "a character device";
    case fs::file_type::fifo: return "a FIFO";
    case fs::file_type::socket: return "a socket";
    default: return "not a regular file";
  }
}

// The folder a file goes into may not exist yet (writes create it), so what must hold is that
// its nearest existing ancestor is a folder this process can create entries in.
std::string folderProblem(const fs::path& folder) {
  fs::path p = folder.empty() ? fs::path(".") : folder;
  std::error_code ec;
  while (!fs::exists(fs::status(p, ec))) {
    fs::path up = p.parent_path();
    if (up.empty()) up = ".";
    if (up == p) break;
    p = up;
  }
  const fs::file_status st = fs::status(p, ec);
  if (!fs::exists(st)) return "folder " + folder.string() + " cannot be created: no existing folder above it";
  if (!fs::is_directory(st)) return p.string() + " is not a directory";
  if (::access(p.c_str(), W_OK | X_OK) != 0)
    return "cannot write in folder " + p.string() + ": " + std::strerror(errno);
  return {};
}

std::string canonical(const std::string& p) {
  std::error_code ec;
  const fs::path a = fs::absolute(p, ec);
  const fs::path c = fs::weakly_canonical(a, ec);
  return ec ? a.lexically_normal().string() : c.string();
}

}  // namespace

std::string outputPathProblem(const std::string& file) {
  if (file.empty()) return "empty output file name";
  const fs::path p(file);
  const std::string name = p.filename().string();
  if (name.empty() || name == "." || name == "..") return "names a folder, not a file";
  // Found here, not at the open after the work: and the message then names a path that long.
  if (name.size() > 255)
    return "its file name is " + std::to_string(name.size()) + " bytes, and a file name holds at most 255";
  std::error_code ec;
  const fs::file_status link = fs::symlink_status(p, ec);
  fs::path real = p;
  if (fs::is_symlink(link)) {
    const fs::file_status st = fs::status(p, ec);
    if (!fs::exists(st)) return "is a symbolic link to a missing file; refusing to create what it points to";
    real = fs::canonical(p, ec);
    if (!fs::is_regular_file(st))
      return "is a symbolic link to " + real.string() + ", which is " + kindOf(st.type()) + "; refusing to replace it";
  } else if (fs::exists(link) && !fs::is_regular_file(link)) {
    return std::string("is ") + kindOf(link.type()) + "; refusing to replace it";
  }
  return folderProblem(real.parent_path());
}

void checkOutputPath(const std::string& file) {
  if (const std::string problem = outputPathProblem(file); !problem.empty())
    throw Error(clipPath(file) + ": " + problem);
}

bool sameFile(const std::string& a, const std::string& b) {
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) {
    const bool same = fs::equivalent(a, b, ec);
    if (!ec) return same;
  }
  return canonical(a) == canonical(b);
}

std::string outputTarget(const std::string& file) {
  checkOutputPath(file);
  std::error_code ec;
  if (fs::is_symlink(fs::symlink_status(file, ec))) {
    const fs::path real = fs::canonical(file, ec);
    if (ec) throw Error(file + ": cannot resolve the symbolic link: " + ec.message());
    return real.string();
  }
  return file;
}

std::string temporaryPathFor(const std::string& target) {
  // A dot first so listings and globs such as *.exr skip it; the host and pid so a later run can
  // tell a dead process's leftover from a write in progress, here or on another machine.
  const fs::path t(target);
  return (t.parent_path() / ("." + t.filename().string() + kTemporaryTag + hostTag() + "-" +
                             std::to_string(::getpid()) + t.extension().string()))
      .string();
}

void removeStaleTemporaries(const std::string& target) {
  const fs::path t(target);
  const fs::path dir = t.parent_path().empty() ? fs::path(".") : t.parent_path();
  const std::string prefix = "." + t.filename().string() + kTemporaryTag;
  const std::string suffix = t.extension().string();
  const std::string host = hostTag();
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string n = it->path().filename().string();
    if (n.size() <= prefix.size() + suffix.size() || n.compare(0, prefix.size(), prefix) != 0 ||
        n.compare(n.size() - suffix.size(), suffix.size(), suffix) != 0)
      continue;
    // HOST-PID, or a bare PID as prism wrote them before hosts were named (this machine's).
    const std::string tag = n.substr(prefix.size(), n.size() - prefix.size() - suffix.size());
    const size_t dash = tag.rfind('-');
    const std::string digits = dash == std::string::npos ? tag : tag.substr(dash + 1);
    if (dash != std::string::npos && tag.substr(0, dash) != host) continue;  // another machine's
    auto digit = [](unsigned char c) { return std::isdigit(c) != 0; };
    if (digits.empty() || digits.size() > 9 || !std::all_of(digits.begin(), digits.end(), digit)) continue;
    const long pid = std::stol(digits);
    // kill(pid, 0) fails with ESRCH only where no such process exists; EPERM means it is alive.
    if (pid <= 0 || pid == long(::getpid()) || ::kill(pid_t(pid), 0) == 0 || errno != ESRCH) continue;
    std::error_code rm;
    if (fs::is_regular_file(it->symlink_status(rm))) fs::remove(it->path(), rm);
  }
}

}  // namespace prism
