// The model file on disk: read only from a regular file of bounded size, written beside
// its target and renamed into place (model.h, load_model and save_model).
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>

#include "phasecast/error.h"
#include "phasecast/model.h"

namespace phasecast {

namespace {

/// "a FIFO", "a directory", ... for a file that is not a regular one.
const char* kind_of(mode_t mode) {
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

/// The bytes of a regular file of at most Model::kMaxFileBytes. O_NONBLOCK: opening a
/// FIFO without a writer returns at once (and is then refused by its type).
std::vector<std::uint8_t> read_model_bytes(const std::filesystem::path& path, bool follow_symlink) {
  const std::string name = path.string();
  const int fd = ::open(name.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | (follow_symlink ? 0 : O_NOFOLLOW));
  if (fd < 0) {
    const int err = errno;
    if (err == ELOOP && !follow_symlink) throw Error(name + ": cannot open model file: it is a symbolic link");
    throw Error(name + ": cannot open model file: " + std::strerror(err));
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw Error(name + ": cannot stat model file: " + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) throw Error(name + ": not a model file: it is " + kind_of(st.st_mode));
  if (static_cast<std::uint64_t>(st.st_size) > Model::kMaxFileBytes)
    throw Error(name + ": not a model file: larger than the " + std::to_string(Model::kMaxFileBytes >> 20) +
                " MiB a model may be");
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(st.st_size));
  std::size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t n = ::read(fd, bytes.data() + got, bytes.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw Error(name + ": cannot read model file: " + std::strerror(errno));
    if (n == 0) throw Error(name + ": model file shrank while it was read");
    got += static_cast<std::size_t>(n);
  }
  return bytes;
}

}  // namespace

void save_model(const Model& model, const std::filesystem::path& path) {
  const auto bytes = encode_model(model);
  // Write beside the target, then rename: a reader never sees a half-written model.
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(tmp.string() + ": cannot open for writing");
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw Error(tmp.string() + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw Error(path.string() + ": cannot rename " + tmp.string() + " into place: " + ec.message());
}

Model load_model(const std::filesystem::path& path, bool follow_symlink) {
  return decode_model(read_model_bytes(path, follow_symlink), path.string());
}

}  // namespace phasecast
