// The daemon's model loader and the rule for what a reload request may name, without sockets.
#include <gtest/gtest.h>
#include <poll.h>
#include <unistd.h>

#include <fstream>

#include "model_loader.h"
#include "phasecast/error.h"

namespace phasecast::daemon::model_loader_test {  // its own, so that a unity build of the tests sees no clash
namespace {

const std::filesystem::path kModel = std::filesystem::path(PHASECAST_SOURCE_DIR) / "config" / "default.pcm";

struct Dirs {
  std::filesystem::path root =
      std::filesystem::temp_directory_path() / ("phasecast-loader-" + std::to_string(::getpid()));
  std::filesystem::path models = root / "models";
  Dirs() {
    std::filesystem::create_directories(models / "sub");
    std::ofstream(models / "a.pcm") << "x";
    std::filesystem::create_directory_symlink(root, models / "up");
  }
  ~Dirs() { std::filesystem::remove_all(root); }
};

std::string refusal(const std::string& requested, const std::filesystem::path& dir) {
  try {
    return model_in_dir(requested, dir).string();
  } catch (const Error& e) {
    return std::string("refused: ") + e.what();
  }
}

TEST(ModelInDir, OnlyAFileDirectlyInTheDirectoryIsNamedAndByItsResolvedPath) {
  Dirs d;
  const std::string in = (std::filesystem::canonical(d.models) / "a.pcm").string();
  EXPECT_EQ(refusal("a.pcm", d.models), in);
  EXPECT_EQ(refusal(in, d.models), in);
  EXPECT_EQ(refusal((d.models / "sub" / ".." / "a.pcm").string(), d.models), in);
  EXPECT_EQ(refusal("up/models/a.pcm", d.models), in);  // a way round that ends in the directory itself
  EXPECT_EQ(refusal("missing.pcm", d.models), (std::filesystem::canonical(d.models) / "missing.pcm").string());
  for (const std::string bad : {"sub/a.pcm", "../a.pcm", "up/a.pcm", "/etc/passwd", "..", ".", "a.pcm/.."}) {
    const std::string got = refusal(bad, d.models);
    EXPECT_EQ(got.rfind("refused: model '" + bad + "' is refused", 0), 0u) << bad << " -> " << got;
  }
  EXPECT_NE(refusal("a.pcm", "").find("the daemon has no models directory"), std::string::npos);
}

/// Wait until the loader's fd is readable (at most 10 s), then take its result.
std::optional<ModelLoader::Result> wait_and_take(ModelLoader& loader) {
  pollfd p{loader.ready_fd(), POLLIN, 0};
  if (::poll(&p, 1, 10000) != 1) return std::nullopt;
  return loader.take();
}

TEST(ModelLoader, LoadsOneFileAtATimeOffTheCallersThreadAndReportsFailures) {
  ModelLoader loader{DaemonConfig{}};
  EXPECT_FALSE(loader.take());  // nothing started, nothing to take
  ASSERT_TRUE(loader.start({kModel, true, false, "test"}));
  EXPECT_TRUE(loader.busy());
  EXPECT_FALSE(loader.start({kModel, true, false, "test"}));  // one at a time
  auto done = wait_and_take(loader);
  ASSERT_TRUE(done);
  ASSERT_TRUE(done->model) << done->error;
  EXPECT_EQ(done->model->model->channel_count(), 56);
  EXPECT_FALSE(loader.busy());
  ASSERT_TRUE(loader.start({"/no/such/model.pcm", true, false, "test"}));
  done = wait_and_take(loader);
  ASSERT_TRUE(done);
  EXPECT_FALSE(done->model);
  EXPECT_NE(done->error.find("/no/such/model.pcm: cannot open model file"), std::string::npos) << done->error;
}

}  // namespace
}  // namespace phasecast::daemon::model_loader_test
