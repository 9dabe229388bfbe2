/// @file
/// CurveZMQ certificates: the key files phasecastd and its clients authenticate with
/// (docs/protocol.md, "Security").
///
/// A certificate is a text file in ZeroMQ's ZPL format, the one CZMQ's zcert and pyzmq's
/// zmq.auth read and write, so that keys made by any of them work with phasecast:
///
///     curve
///         public-key = "<40 Z85 characters>"
///         secret-key = "<40 Z85 characters>"     (secret certificates only)
///
/// `phasecast keygen NAME` writes NAME.key (the public half: give it to the other side)
/// and NAME.key_secret (both halves, mode 0600: keep it).
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace phasecast::proto {

/// Z85 text of a 32-byte CurveZMQ key.
inline constexpr std::size_t kCurveKeyChars = 40;

struct CurveCertificate {
  std::string public_key;  ///< Z85, kCurveKeyChars characters
  std::string secret_key;  ///< Z85, or empty in a public certificate
};

/// True if ZeroMQ was built with CURVE (libsodium).
bool curve_available();

/// A fresh key pair. Throws Error when ZeroMQ has no CURVE.
CurveCertificate generate_certificate();

/// The certificate in `text`; `where` names it in errors ("FILE:LINE: what was expected").
/// Throws ParseError on a malformed line, a key that is not 40 Z85 characters, a secret
/// key that does not belong to the public one, or a missing public key.
CurveCertificate parse_certificate(std::string_view text, const std::string& where);

/// The certificate in `path`. A secret certificate must not be readable by other users
/// (like ssh's keys): `need_secret` also requires the secret key to be present.
CurveCertificate read_certificate(const std::filesystem::path& path, bool need_secret);

/// Write `<base>.key` (public, mode 0644) and `<base>.key_secret` (mode 0600). Refuses to
/// replace an existing file unless `overwrite`. Returns the two paths written.
std::vector<std::filesystem::path> write_certificates(const std::filesystem::path& base,
                                                      const CurveCertificate& cert, bool overwrite);

/// The public keys (Z85) of every certificate named in `sources`: a file is one
/// certificate, a directory holds them as `*.key` files (secret ones are skipped). Throws
/// Error naming the file that fails, or a source that names nothing.
std::vector<std::string> read_public_keys(const std::vector<std::filesystem::path>& sources);

}  // namespace phasecast::proto
