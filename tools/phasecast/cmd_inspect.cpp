// phasecast inspect: everything a model file holds, and how phasecast reads a motion file
// (BVH, AMC, ASF), for people (text) and programs (JSON).
#include <fmt/format.h>

#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>

#include "commands.h"
#include "inputs.h"
#include "phasecast/error.h"
#include "phasecast/model.h"

namespace phasecast::cli {

namespace {

std::vector<double> to_std(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

std::vector<std::vector<double>> rows_of(const Eigen::MatrixXd& m) {
  std::vector<std::vector<double>> out;
  for (Eigen::Index r = 0; r < m.rows(); ++r) out.push_back(to_std(m.row(r).transpose()));
  return out;
}

/// The root model: its body root and axes, the channels' noise, the bases' shape (and,
/// with `weights`, the bases).
nlohmann::ordered_json root_motion_json(const RootModel& r, const std::vector<SkeletonJoint>& joints, bool weights) {
  const std::vector<std::string>& names = root_motion_channels();
  nlohmann::ordered_json j;
  j["body_root"] = joints[static_cast<size_t>(r.frame.joint)].name;
  j["up_axis"] = std::string(1, "xyz"[static_cast<int>(r.frame.up)]);
  j["forward_local"] = {r.frame.forward_local.x(), r.frame.forward_local.y(), r.frame.forward_local.z()};
  j["lateral_local"] = {r.frame.lateral_local.x(), r.frame.lateral_local.y(), r.frame.lateral_local.z()};
  j["channels"] = names;
  j["noise_rms"] = to_std(r.noise_var.cwiseSqrt());
  j["bases_shape"] = {r.bases.size(), r.phases(), kRootMotionChannels};
  if (weights)
    for (const auto& b : r.bases) j["bases"].push_back(rows_of(b));
  return j;
}

nlohmann::ordered_json skeleton_json(const Skeleton& s) {
  nlohmann::ordered_json j{{"name", s.name}, {"length_unit_m", s.length_unit_m}};
  j["joints"] = nlohmann::ordered_json::array();
  for (const auto& joint : s.joints) {
    const std::string parent = joint.parent < 0 ? "" : s.joints[static_cast<size_t>(joint.parent)].name;
    j["joints"].push_back({{"name", joint.name}, {"parent", parent}, {"end_site", joint.end_site},
                           {"offset_m", {joint.offset_m.x(), joint.offset_m.y(), joint.offset_m.z()}}});
  }
  j["channels"] = nlohmann::ordered_json::array();
  for (const auto& c : s.channels) j["channels"].push_back(c.name);
  return j;
}

nlohmann::ordered_json to_json(const Model& m, bool weights) {
  nlohmann::ordered_json j;
  j["format_version"] = Model::kFormatVersion;
  j["crc32"] = fmt::format("{:08x}", m.crc32);
  j["producer"] = m.producer;
  j["rate_hz"] = m.rate_hz;
  j["phases"] = m.phases;
  j["styles"] = m.style_count();
  j["channel_count"] = m.channel_count();
  j["channels"] = m.channels;
  j["singular_values"] = to_std(m.singular_values);
  j["mean_style"] = to_std(m.mean_style);
  j["training"] = nlohmann::ordered_json::array();
  for (const auto& t : m.training) {
    j["training"].push_back({{"trial", t.trial},
                             {"period_s", t.period_s},
                             {"phase_shift_rad", t.phase_shift},
                             {"rmse_deg", t.rmse_deg},
                             {"style", to_std(t.style)}});
    if (t.posture_deg.size() > 0) j["training"].back()["posture_deg"] = to_std(t.posture_deg);
  }
  j["bases"] = nlohmann::ordered_json::array();
  for (const auto& b : m.bases) {
    nlohmann::ordered_json jb{{"hyper",
                               {{"b1_signal_variance", b.hyper().signal_variance},
                                {"b2_inv_length_sq", b.hyper().inv_length_sq},
                                {"b3_linear_variance", b.hyper().linear_variance},
                                {"b4_noise_precision", b.hyper().noise_precision}}},
                              {"weights_shape", {b.weights().rows(), b.weights().cols()}}};
    if (weights) jb["weights"] = rows_of(b.weights());
    j["bases"].push_back(std::move(jb));
  }
  j["q_omega_rad2_per_s3"] = m.q_omega;
  j["q_phase_rad2_per_s"] = m.q_phase;
  j["r_deg2"] = to_std(m.r_deg2);
  j["omega_range_rad_per_s"] = {m.omega_min, m.omega_max};
  if (m.skeleton) j["skeleton"] = skeleton_json(*m.skeleton);
  if (m.root_motion) j["root_motion"] = root_motion_json(*m.root_motion, m.skeleton->joints, weights);
  return j;
}

void print_text(const Model& m) {
  fmt::print("phasecast model (format {}, crc32 {:08x}, by {})\n", Model::kFormatVersion, m.crc32, m.producer);
  fmt::print("  rate {} Hz, C = {} phases, J = {} styles, D = {} channels\n", m.rate_hz, m.phases, m.style_count(),
             m.channel_count());
  fmt::print("  omega {:.3f}..{:.3f} rad/s (periods {:.3f}..{:.3f} s)\n", m.omega_min, m.omega_max,
             2 * std::numbers::pi / m.omega_max, 2 * std::numbers::pi / m.omega_min);
  fmt::print("  Q: q_omega {:.4g} rad^2/s^3, q_phase {:.4g} rad^2/s\n", m.q_omega, m.q_phase);
  if (m.skeleton)
    fmt::print("  skeleton: {} ({} joints, {} channels)\n", m.skeleton->name, m.skeleton->joint_count(),
               m.skeleton->channel_count());
  else
    fmt::print("  skeleton: none recorded (joint positions unknown)\n");
  if (m.root_motion) {
    const RootModel& r = *m.root_motion;
    fmt::print("  root motion: body root {}, forward axis ({:.3f} {:.3f} {:.3f}) in its frame; noise rms",
               m.skeleton->joints[static_cast<size_t>(r.frame.joint)].name, r.frame.forward_local.x(),
               r.frame.forward_local.y(), r.frame.forward_local.z());
    for (int c = 0; c < kRootMotionChannels; ++c)
      fmt::print(" {} {:.3g}", root_motion_channels()[static_cast<size_t>(c)], std::sqrt(r.noise_var(c)));
    fmt::print("\n");
  } else {
    fmt::print("  root motion: none (where the body goes is not forecast)\n");
  }
  fmt::print("singular values:");
  for (Eigen::Index k = 0; k < m.singular_values.size(); ++k) fmt::print(" {:.4g}", m.singular_values(k));
  fmt::print("\nmean style:");
  for (Eigen::Index k = 0; k < m.mean_style.size(); ++k) fmt::print(" {:.4g}", m.mean_style(k));
  fmt::print("\ntraining styles:\n  {:<12} {:>8} {:>9} {:>8}  style\n", "trial", "period_s", "shift_rad", "rmse_deg");
  for (const auto& t : m.training) {
    fmt::print("  {:<12} {:>8.3f} {:>9.3f} {:>8.3f} ", t.trial, t.period_s, t.phase_shift, t.rmse_deg);
    for (Eigen::Index k = 0; k < t.style.size(); ++k) fmt::print(" {:.4g}", t.style(k));
    fmt::print("\n");
  }
  fmt::print("GP bases (b1 signal var, b2 inv length^2, b3 linear var, 1/b4 noise var):\n");
  for (int j = 0; j < m.style_count(); ++j) {
    const auto& h = m.bases[static_cast<size_t>(j)].hyper();
    fmt::print("  {}: {:.4g} {:.4g} {:.4g} {:.4g}\n", j, h.signal_variance, h.inv_length_sq, h.linear_variance,
               1.0 / h.noise_precision);
  }
  fmt::print("channels and observation noise R (deg rms):\n");
  for (int d = 0; d < m.channel_count(); ++d)
    fmt::print("  {:>2} {:<16} {:7.3f}{}", d, m.channels[static_cast<size_t>(d)], std::sqrt(m.r_deg2(d)),
               d % 3 == 2 || d + 1 == m.channel_count() ? "\n" : "   ");
}

void print_tree(const Skeleton& s, const std::vector<std::string>& root_channels) {
  for (int j = 0; j < s.joint_count(); ++j) {
    const SkeletonJoint& joint = s.joints[static_cast<size_t>(j)];
    int depth = 0;
    for (int p = joint.parent; p >= 0; p = s.joints[static_cast<size_t>(p)].parent) ++depth;
    const size_t channels = joint.rotation_channels.size() + static_cast<size_t>(std::count_if(
                                joint.translation_channel.begin(), joint.translation_channel.end(), [](int c) { return c >= 0; }));
    const bool root = !joint.rotation_channels.empty() &&
                      std::find(root_channels.begin(), root_channels.end(),
                                s.channels[static_cast<size_t>(joint.rotation_channels[0])].name) != root_channels.end();
    fmt::print("  {:<{}}{:<{}} {}\n", "", 2 * depth, joint.name, 28 - 2 * std::min(depth, 10),
               joint.end_site ? "end site" : fmt::format("{} channels{}", channels, root ? " (root)" : ""));
  }
}

/// Where the body is in the first frame and how far its root travels (Y up): a check of
/// the length unit as much as of the take.
void print_extent(const MotionClip& clip) {
  const Skeleton& s = *clip.skeleton;
  const Eigen::MatrixXd values = skeleton_frames(clip);
  SkeletonPose pose(s);
  forward_kinematics(s, values.row(0).transpose(), pose);
  // The body: the last joint of the root (the hips) and everything below it; a scene root
  // above may be metres away.
  const int root =
      clip.root_channels.empty() ? 0 : s.channels[static_cast<size_t>(s.find_channel(clip.root_channels.back()))].joint;
  const auto body = pose.positions_m.middleCols(root, s.joints[static_cast<size_t>(root)].subtree_end - root);
  const Eigen::Vector3d extent = body.rowwise().maxCoeff() - body.rowwise().minCoeff();
  const auto step = std::max<Eigen::Index>(1, static_cast<Eigen::Index>(clip.rate_hz / 10));
  double path_m = 0;
  Eigen::Vector3d last = pose.positions_m.col(root);
  for (Eigen::Index t = step; t < values.rows(); t += step) {
    forward_kinematics(s, values.row(t).transpose(), pose);
    path_m += Eigen::Vector2d(pose.positions_m(0, root) - last.x(), pose.positions_m(2, root) - last.z()).norm();
    last = pose.positions_m.col(root);
  }
  const double span_s = static_cast<double>((values.rows() - 1) / step * step) / clip.rate_hz;
  fmt::print("first frame: the joints span {:.2f} x {:.2f} x {:.2f} m (x y z); {} travels {:.2f} m{}\n", extent.x(),
             extent.y(), extent.z(), s.joints[static_cast<size_t>(root)].name, path_m,
             span_s > 0 ? fmt::format(", {:.2f} m/s over the ground (Y up)", path_m / span_s) : "");
  if (extent.maxCoeff() < 0.5 || extent.maxCoeff() > 2.5)
    fmt::print("warning: a person is 0.5-2.5 m tall, this one {:.2f} m: is the length unit right (--bvh-unit)?\n",
               extent.maxCoeff());
}

void print_motion(const std::filesystem::path& path, const MotionClip& clip) {
  const Skeleton& s = *clip.skeleton;
  fmt::print("{}: {}, {} frames at {:g} Hz ({:.2f} s), length unit {:g} m\n", path.string(),
             is_bvh_file(path) ? "BVH" : "AMC on " + s.name, clip.frames(), clip.rate_hz, clip.duration_s(),
             s.length_unit_m);
  fmt::print("skeleton: {} joints, {} channels\n", s.joint_count(), s.channel_count());
  print_tree(s, clip.root_channels);
  auto list = [](const std::vector<std::string>& names) {
    std::string out;
    for (const auto& n : names) out += " " + n;
    return out;
  };
  fmt::print("root channels ({}), which place and turn the body:{}\n", clip.root_channels.size(), list(clip.root_channels));
  fmt::print("joint channels ({}), which a model learns:{}\n", clip.joint_channels.size(), list(clip.joint_channels));
  print_extent(clip);
}

nlohmann::ordered_json motion_json(const std::filesystem::path& path, const MotionClip& clip) {
  return {{"file", path.string()},        {"format", is_bvh_file(path) ? "bvh" : "amc"},
          {"frames", clip.frames()},      {"rate_hz", clip.rate_hz},
          {"root_channels", clip.root_channels}, {"joint_channels", clip.joint_channels},
          {"skeleton", skeleton_json(*clip.skeleton)}};
}

enum class FileKind { model, motion, asf };

FileKind kind_of(const std::filesystem::path& path) {
  if (is_bvh_file(path)) return FileKind::motion;
  const std::string text = read_text_file(path);
  if (text.find(":bonedata") != std::string::npos) return FileKind::asf;
  if (text.find(":FULLY-SPECIFIED") != std::string::npos) return FileKind::motion;
  return FileKind::model;
}

}  // namespace

void add_inspect(CLI::App& app) {
  struct Args {
    std::filesystem::path file;
    bool json = false;
    bool weights = false;
    MotionInputs inputs;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "inspect", "Show what a model file holds, or how phasecast reads a motion file (BVH, AMC, ASF).");
  cmd->footer(
      "For a motion file: its skeleton, which channels place the body (root) and which a model\n"
      "learns, and the body's size and speed by forward kinematics (to check --bvh-unit).\n"
      "Examples:\n  phasecast inspect config/default.pcm\n  phasecast inspect --json take.bvh");
  cmd->add_option("file", args->file, "model file, BVH, AMC or ASF file")->required()->check(CLI::ExistingFile);
  cmd->add_flag("--json", args->json, "print JSON (stable keys, for other tools)");
  cmd->add_flag("--weights", args->weights, "with --json: include the GP weights K^-1 Y (C x D per basis)");
  add_motion_options(cmd, args->inputs);
  cmd->callback([args] {
    const FileKind kind = kind_of(args->file);
    if (kind == FileKind::asf) {
      const Skeleton s = skeleton_from_asf(parse_asf(args->file));
      if (args->json) return fmt::print("{}\n", skeleton_json(s).dump(2));
      fmt::print("{}: ASF skeleton, {} joints, {} channels, length unit {:g} m\n", s.name, s.joint_count(),
                 s.channel_count(), s.length_unit_m);
      return print_tree(s, {});
    }
    if (kind == FileKind::motion) {
      const MotionClip clip = load_trials({args->file}, args->inputs).front();
      if (args->json) return fmt::print("{}\n", motion_json(args->file, clip).dump(2));
      return print_motion(args->file, clip);
    }
    const Model m = load_model(args->file);
    if (args->json) fmt::print("{}\n", to_json(m, args->weights).dump(2));
    else print_text(m);
  });
}

}  // namespace phasecast::cli
