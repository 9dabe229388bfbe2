// `phasecast keygen` and the key options every command that talks to phasecastd takes.
#include <fmt/format.h>

#include <memory>

#include "commands.h"
#include "phasecast/proto/curve.h"

namespace phasecast::cli {

namespace {

struct KeygenArgs {
  std::string base;
  bool force = false;
};

void run_keygen(const KeygenArgs& a) {
  const proto::CurveCertificate cert = proto::generate_certificate();
  const auto written = proto::write_certificates(a.base, cert, a.force);
  fmt::print("public key {}\nwrote {} (public: give it to the other side) and {} (secret, mode 600: keep it)\n",
             cert.public_key, written[0].string(), written[1].string());
}

}  // namespace

void add_key_options(CLI::App* cmd, KeyFiles& files) {
  cmd->add_option("--server-key", files.server,
                  "CURVE: the daemon's public certificate (its .key file); with --key, every socket to it is "
                  "authenticated and encrypted")
      ->envname("PHASECAST_SERVER_KEY")
      ->group("Security");
  cmd->add_option("--key", files.own, "CURVE: this client's secret certificate (a .key_secret from 'phasecast keygen')")
      ->envname("PHASECAST_KEY")
      ->group("Security");
}

void add_keygen(CLI::App& app) {
  auto a = std::make_shared<KeygenArgs>();
  CLI::App* cmd = app.add_subcommand(
      "keygen", "Make a CurveZMQ key pair: NAME.key (public) and NAME.key_secret (secret, mode 600).");
  cmd->footer(
      "The files are ZeroMQ certificates (the format of CZMQ's zcert and pyzmq's zmq.auth), so keys\n"
      "made by those tools work too. The daemon's secret certificate goes in its [security] server_key;\n"
      "each client's public one in its [security] clients (forecasts and pose frames) or control_clients\n"
      "(also status, reset, reload). Clients pass --server-key DAEMON.key --key CLIENT.key_secret.\n"
      "Example: phasecast keygen /etc/phasecast/phasecastd && phasecast keygen ~/.curve/planner");
  cmd->add_option("name", a->base, "path and name of the pair, without extension")->required();
  cmd->add_flag("--force", a->force, "replace existing files of that name");
  cmd->callback([a] { run_keygen(*a); });
}

}  // namespace phasecast::cli
