// CurveZMQ certificates: the files `phasecast keygen` writes, read back, and the malformed
// ones refused with the file and line.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <fstream>

#include "phasecast/error.h"
#include "phasecast/proto/curve.h"

namespace phasecast::proto {
namespace {

class Certificates : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!curve_available()) GTEST_SKIP() << "this ZeroMQ has no CURVE (libsodium)";
    dir_ = std::filesystem::temp_directory_path() / ("phasecast-curve-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST_F(Certificates, KeygenFilesReadBackAndTheSecretOneIsPrivate) {
  const CurveCertificate made = generate_certificate();
  EXPECT_EQ(made.public_key.size(), kCurveKeyChars);
  EXPECT_EQ(made.secret_key.size(), kCurveKeyChars);
  const auto files = write_certificates(dir_ / "planner", made, false);
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0], dir_ / "planner.key");
  EXPECT_EQ(files[1], dir_ / "planner.key_secret");
  struct stat st {};
  ASSERT_EQ(::stat(files[1].c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  const CurveCertificate pub = read_certificate(files[0], false), sec = read_certificate(files[1], true);
  EXPECT_EQ(pub.public_key, made.public_key);
  EXPECT_TRUE(pub.secret_key.empty()) << "the public file holds no secret";
  EXPECT_EQ(sec.public_key, made.public_key);
  EXPECT_EQ(sec.secret_key, made.secret_key);
  EXPECT_NE(error_of([&] { write_certificates(dir_ / "planner", made, false); }).find("--force replaces it"),
            std::string::npos);
  EXPECT_NO_THROW(write_certificates(dir_ / "planner", generate_certificate(), true));
  EXPECT_NE(read_certificate(files[0], false).public_key, made.public_key);
}

TEST_F(Certificates, TheFormatOfCzmqAndPyzmqIsRead) {
  const CurveCertificate k = generate_certificate();
  // As pyzmq's zmq.auth.create_certificates writes it (CZMQ's zcert is the same ZPL).
  const std::string text = "#   ****  Generated on 2026-01-01 00:00:00 by pyzmq  ****\n"
                           "#   ZeroMQ CURVE **Secret** Certificate\n"
                           "#   DO NOT PROVIDE THIS FILE TO OTHER USERS nor change its permissions.\n\n"
                           "metadata\n    name = \"planner\"\ncurve\r\n"
                           "    public-key = \"" + k.public_key + "\"\r\n"
                           "    secret-key = \"" + k.secret_key + "\"\r\n";
  const CurveCertificate read = parse_certificate(text, "planner.key_secret");
  EXPECT_EQ(read.public_key, k.public_key);
  EXPECT_EQ(read.secret_key, k.secret_key);
}

TEST_F(Certificates, MalformedCertificatesNameTheFileLineAndProblem) {
  const CurveCertificate k = generate_certificate(), other = generate_certificate();
  const auto expect = [](const std::string& text, const std::string& needle) {
    const std::string e = error_of([&] { parse_certificate(text, "c.key"); });
    EXPECT_NE(e.find(needle), std::string::npos) << e;
  };
  expect("curve\n    public-key = \"short\"\n", "c.key:2: public-key must be 40 Z85 characters, got 5 characters");
  expect("curve\n\tpublic-key = \"" + k.public_key + "\"\n", "c.key:2: tabs are not allowed");
  expect("curve\n    publickey = \"" + k.public_key + "\"\n", "c.key:2: unknown curve entry 'publickey'");
  expect("curve\n    public-key\n", "c.key:2: expected 'name = \"value\"'");
  expect("metadata\n", "c.key: no 'public-key' in a 'curve' section");
  expect("curve\n    public-key = \"" + k.public_key + "\"\n    secret-key = \"" + other.secret_key + "\"\n",
         "the secret-key does not belong to the public-key");
  // A secret certificate others can read is refused, like ssh's keys.
  write_certificates(dir_ / "open", k, false);
  std::filesystem::permissions(dir_ / "open.key_secret", std::filesystem::perms::others_read,
                               std::filesystem::perm_options::add);
  EXPECT_NE(error_of([&] { read_certificate(dir_ / "open.key_secret", true); }).find("chmod 600"), std::string::npos);
  EXPECT_NE(error_of([&] { read_certificate(dir_ / "open.key", true); }).find("a public certificate"),
            std::string::npos);
  EXPECT_NE(error_of([&] { read_certificate(dir_, false); }).find("must be a regular file"), std::string::npos);
  EXPECT_NE(error_of([&] { read_certificate(dir_ / "none.key", false); }).find("cannot open"), std::string::npos);
}

TEST_F(Certificates, PublicKeysComeFromFilesAndDirectoriesOfThem) {
  const CurveCertificate a = generate_certificate(), b = generate_certificate(), c = generate_certificate();
  std::filesystem::create_directories(dir_ / "clients");
  write_certificates(dir_ / "clients" / "a", a, false);  // its .key_secret beside it is not a client key
  write_certificates(dir_ / "clients" / "b", b, false);
  write_certificates(dir_ / "c", c, false);
  auto keys = read_public_keys({dir_ / "clients", dir_ / "c.key", dir_ / "c.key"});
  std::vector<std::string> want = {a.public_key, b.public_key, c.public_key};
  std::sort(want.begin(), want.end());
  EXPECT_EQ(keys, want);
  std::filesystem::create_directories(dir_ / "empty");
  EXPECT_NE(error_of([&] { read_public_keys({dir_ / "empty"}); }).find("holds no *.key certificate"),
            std::string::npos);
}

}  // namespace
}  // namespace phasecast::proto
