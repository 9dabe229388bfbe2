#include "phasecast/mocap.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <set>
#include <sstream>
#include <unordered_map>

#include "phasecast/error.h"
#include "text.h"

namespace phasecast {

using detail::Line;
using detail::lower;
using detail::to_double;
using detail::to_int;

std::string read_text_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open file for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error(path.string() + ": read error");
  return ss.str();
}

std::filesystem::path default_asf_for(const std::filesystem::path& amc_path) {
  const std::string stem = amc_path.stem().string();
  const auto underscore = stem.find('_');
  const std::string subject = underscore == std::string::npos ? stem : stem.substr(0, underscore);
  return amc_path.parent_path() / (subject + ".asf");
}

Eigen::MatrixXd joints_in_layout(const MotionClip& clip, const std::vector<std::string>& layout) {
  if (clip.joint_channels.size() != layout.size())
    throw Error("trial " + clip.name + " has " + std::to_string(clip.joint_channels.size()) + " joint channels, expected " +
                std::to_string(layout.size()));
  std::unordered_map<std::string, Eigen::Index> column;
  for (size_t i = 0; i < clip.joint_channels.size(); ++i) column[clip.joint_channels[i]] = static_cast<Eigen::Index>(i);
  Eigen::MatrixXd out(clip.joints.rows(), static_cast<Eigen::Index>(layout.size()));
  for (size_t i = 0; i < layout.size(); ++i) {
    auto it = column.find(layout[i]);
    if (it == column.end()) throw Error("trial " + clip.name + " has no channel '" + layout[i] + "'");
    out.col(static_cast<Eigen::Index>(i)) = clip.joints.col(it->second);
  }
  return out;
}

Eigen::MatrixXd skeleton_frames(const MotionClip& clip) {
  if (!clip.skeleton) throw Error("trial " + clip.name + " has no skeleton, so its joints have no positions");
  const Skeleton& skeleton = *clip.skeleton;
  Eigen::MatrixXd out = skeleton.rest_values.transpose().replicate(clip.frames(), 1);
  auto place = [&](const std::vector<std::string>& names, const Eigen::MatrixXd& values) {
    for (size_t i = 0; i < names.size(); ++i) {
      const int c = skeleton.find_channel(names[i]);
      if (c < 0) throw Error("trial " + clip.name + ": channel '" + names[i] + "' is not in its skeleton " + skeleton.name);
      out.col(c) = values.col(static_cast<Eigen::Index>(i));
    }
  };
  place(clip.root_channels, clip.root);
  place(clip.joint_channels, clip.joints);
  return out;
}

namespace {

Axis axis_of(char letter) { return letter == 'x' || letter == 'X' ? Axis::x : letter == 'y' || letter == 'Y' ? Axis::y : Axis::z; }

/// C from ASF `axis` angles: order "XYZ" means Rz(az) Ry(ay) Rx(ax).
Eigen::Matrix3d asf_axis_rotation(const Eigen::Vector3d& angles_deg, const std::string& order) {
  Eigen::Matrix3d c = Eigen::Matrix3d::Identity();
  for (char letter : order) c = axis_rotation(axis_of(letter), angles_deg(static_cast<int>(axis_of(letter)))) * c;
  return c;
}

/// Joint `joint` of `skeleton` takes the dofs in the listed order as channels named
/// `<joint>.<dof>`; its rotations multiply in the reverse order (d1 d2 d3: R_d3 R_d2 R_d1).
void add_asf_channels(Skeleton& skeleton, int joint, const std::vector<std::string>& dofs) {
  SkeletonJoint& j = skeleton.joints[static_cast<size_t>(joint)];
  for (const std::string& dof : dofs) {
    const int c = skeleton.channel_count();
    const Axis axis = axis_of(dof[1]);
    skeleton.channels.push_back({j.name + "." + dof, joint, dof[0] == 'r', axis});
    if (dof[0] == 'r') j.rotation_channels.insert(j.rotation_channels.begin(), c);
    else j.translation_channel[static_cast<size_t>(axis)] = c;
  }
}

/// How deep :hierarchy may nest (a human skeleton is about 10 bones deep); deeper is an error.
constexpr int kMaxAsfDepth = 256;

struct AsfWalk {
  const AsfSkeleton& asf;
  double unit_m;
  std::vector<char> reached;  ///< per ASF bone
};

void add_asf_bone(AsfWalk& walk, const std::string& bone_name, int parent, const Eigen::Vector3d& offset_m, int depth,
                  Skeleton& skeleton) {
  const AsfSkeleton& asf = walk.asf;
  const AsfBone& bone = *asf.find_bone(bone_name);
  char& reached = walk.reached[static_cast<size_t>(&bone - asf.bones.data())];
  if (reached) throw Error(asf.source + ": :hierarchy reaches bone '" + bone.name + "' twice (two parents or a cycle)");
  if (depth > kMaxAsfDepth) throw Error(asf.source + ": :hierarchy nests deeper than " + std::to_string(kMaxAsfDepth) + " bones");
  reached = 1;
  for (const std::string& dof : bone.dofs)
    if (dof[0] != 'r')
      throw Error(asf.source + ": bone '" + bone.name + "' has dof '" + dof +
                  "'; forward kinematics supports rotation dofs only below the root");
  const int joint = skeleton.joint_count();
  SkeletonJoint j;
  j.name = bone.name;
  j.parent = parent;
  j.offset_m = offset_m;
  j.pre_rotation = asf_axis_rotation(bone.axis_deg, bone.axis_order);
  skeleton.joints.push_back(std::move(j));
  add_asf_channels(skeleton, joint, bone.dofs);
  const Eigen::Vector3d bone_m = bone.direction * bone.length * walk.unit_m;
  bool has_children = false;
  for (const auto& [name, children] : asf.hierarchy) {
    if (name != bone.name) continue;
    for (const std::string& child : children) add_asf_bone(walk, child, joint, bone_m, depth + 1, skeleton);
    has_children = has_children || !children.empty();
  }
  if (!has_children) {
    SkeletonJoint end;
    end.name = bone.name + "_end";
    end.parent = joint;
    end.end_site = true;
    end.offset_m = bone_m;
    skeleton.joints.push_back(std::move(end));
  }
}

}  // namespace

Skeleton skeleton_from_asf(const AsfSkeleton& asf) {
  Skeleton skeleton;
  skeleton.name = asf.source;
  skeleton.length_unit_m = 0.0254 / asf.length_unit;
  SkeletonJoint root;
  root.name = "root";
  root.offset_m = asf.root_position * skeleton.length_unit_m;
  root.pre_rotation = asf_axis_rotation(asf.root_orientation_deg, asf.root_axis);
  skeleton.joints.push_back(std::move(root));
  add_asf_channels(skeleton, 0, asf.root_order);
  AsfWalk walk{asf, skeleton.length_unit_m, std::vector<char>(asf.bones.size(), 0)};
  for (const auto& [name, children] : asf.hierarchy)
    if (name == "root")
      for (const std::string& child : children) add_asf_bone(walk, child, 0, Eigen::Vector3d::Zero(), 1, skeleton);
  for (size_t b = 0; b < asf.bones.size(); ++b)
    if (!walk.reached[b]) throw Error(asf.source + ": bone '" + asf.bones[b].name + "' is not reached from the root in :hierarchy");
  finish_skeleton(skeleton);
  skeleton.validate();
  return skeleton;
}

const AsfBone* AsfSkeleton::find_bone(std::string_view bone_name) const {
  for (const auto& b : bones)
    if (b.name == bone_name) return &b;
  return nullptr;
}

// ---------------------------------------------------------------------------- ASF

namespace {

bool is_dof(const std::string& d) {
  static const std::set<std::string> kDofs{"rx", "ry", "rz", "tx", "ty", "tz", "l"};
  return kDofs.count(d) > 0;
}

bool is_axis_order(std::string_view s) {
  std::string u(s);
  std::sort(u.begin(), u.end());
  return u == "XYZ";
}

class AsfParser {
 public:
  AsfParser(std::string_view text, const std::string& source)
      : lines_(detail::lex_lines(text)), source_(source) {
    skel_.source = source;
  }

  AsfSkeleton run() {
    bool saw_root = false, saw_bones = false, saw_hierarchy = false;
    while (i_ < lines_.size()) {
      const Line& l = lines_[i_];
      const std::string_view key = l.tokens[0];
      if (key.empty() || key[0] != ':') fail(l, "expected a section keyword (':units', ':bonedata', ...), got '" + std::string(key) + "'");
      ++i_;
      if (key == ":version") {
        skel_.version = rest(l);
      } else if (key == ":name") {
        skel_.name = rest(l);
      } else if (key == ":units") {
        units();
      } else if (key == ":root") {
        root();
        saw_root = true;
      } else if (key == ":bonedata") {
        bonedata();
        saw_bones = true;
      } else if (key == ":hierarchy") {
        hierarchy();
        saw_hierarchy = true;
      } else {
        skip_section();  // :documentation and sections this reader has no use for
      }
    }
    if (!saw_root) throw ParseError(source_, 0, "missing ':root' section");
    if (!saw_bones) throw ParseError(source_, 0, "missing ':bonedata' section");
    if (!saw_hierarchy) throw ParseError(source_, 0, "missing ':hierarchy' section");
    return std::move(skel_);
  }

 private:
  [[noreturn]] void fail(const Line& l, const std::string& msg) const {
    throw ParseError(source_, l.number, msg);
  }
  [[noreturn]] void fail_eof(const std::string& msg) const {
    throw ParseError(source_, lines_.empty() ? 0 : lines_.back().number, msg);
  }

  static std::string rest(const Line& l) {
    std::string s;
    for (size_t k = 1; k < l.tokens.size(); ++k) {
      if (k > 1) s += ' ';
      s += l.tokens[k];
    }
    return s;
  }

  bool at_section() const { return i_ < lines_.size() && lines_[i_].tokens[0][0] == ':'; }

  void skip_section() {
    while (i_ < lines_.size() && !at_section()) ++i_;
  }

  double number(const Line& l, size_t k, const std::string& what) const {
    if (k >= l.tokens.size()) fail(l, "expected a number for " + what + ", found end of line");
    double v = 0;
    if (!to_double(l.tokens[k], v))
      fail(l, "expected a number for " + what + ", got '" + std::string(l.tokens[k]) + "'");
    return v;
  }

  Eigen::Vector3d vec3(const Line& l, size_t first, const std::string& what) const {
    if (l.tokens.size() < first + 3) fail(l, "expected 3 numbers for " + what);
    return {number(l, first, what), number(l, first + 1, what), number(l, first + 2, what)};
  }

  void units() {
    while (i_ < lines_.size() && !at_section()) {
      const Line& l = lines_[i_++];
      const std::string key(l.tokens[0]);
      if (l.tokens.size() != 2) fail(l, ":units entry '" + key + "' expects one value");
      if (key == "mass") {
        skel_.mass_unit = number(l, 1, "units mass");
      } else if (key == "length") {
        skel_.length_unit = number(l, 1, "units length");
      } else if (key == "angle") {
        const std::string u = lower(l.tokens[1]);
        if (u == "deg" || u == "degrees") skel_.angles_in_degrees = true;
        else if (u == "rad" || u == "radians") skel_.angles_in_degrees = false;
        else fail(l, "units angle must be 'deg' or 'rad', got '" + std::string(l.tokens[1]) + "'");
      } else {
        fail(l, "unknown :units entry '" + key + "' (expected mass, length or angle)");
      }
    }
  }

  void root() {
    bool saw_order = false;
    while (i_ < lines_.size() && !at_section()) {
      const Line& l = lines_[i_++];
      const std::string key(l.tokens[0]);
      if (key == "order") {
        saw_order = true;
        skel_.root_order.clear();
        for (size_t k = 1; k < l.tokens.size(); ++k) {
          std::string d = lower(l.tokens[k]);
          if (!is_dof(d) || d == "l") fail(l, "root order: unknown channel '" + std::string(l.tokens[k]) + "' (expected TX TY TZ RX RY RZ)");
          if (std::count(skel_.root_order.begin(), skel_.root_order.end(), d))
            fail(l, "root order: channel '" + std::string(l.tokens[k]) + "' given twice");
          skel_.root_order.push_back(d);
        }
        if (skel_.root_order.empty()) fail(l, "root order lists no channels");
      } else if (key == "axis") {
        if (l.tokens.size() != 2 || !is_axis_order(l.tokens[1])) fail(l, "root axis must be a permutation of XYZ");
        skel_.root_axis = std::string(l.tokens[1]);
      } else if (key == "position") {
        skel_.root_position = vec3(l, 1, "root position");
      } else if (key == "orientation") {
        skel_.root_orientation_deg = vec3(l, 1, "root orientation");
      } else {
        fail(l, "unknown :root entry '" + key + "' (expected order, axis, position or orientation)");
      }
    }
    if (!saw_order) fail_eof("the ':root' section has no 'order' line");
  }

  void bonedata() {
    while (i_ < lines_.size() && !at_section()) {
      const Line& l = lines_[i_++];
      if (l.tokens[0] != "begin") fail(l, "expected 'begin' of a bone, got '" + std::string(l.tokens[0]) + "'");
      bone(l);
    }
  }

  void bone(const Line& begin) {
    AsfBone b;
    bool saw_id = false;
    int limits_line = 0;
    std::vector<double> limit_values;
    bool in_limits = false;
    while (true) {
      if (i_ >= lines_.size() || at_section()) fail(begin, "bone block has no 'end'");
      const Line& l = lines_[i_++];
      const std::string key(l.tokens[0]);
      const bool continuation = in_limits && key[0] == '(';
      if (!continuation) in_limits = false;
      if (key == "end") break;
      if (continuation || key == "limits") {
        in_limits = true;
        if (!limits_line) limits_line = l.number;
        limit_numbers(l, continuation ? 0 : 1, b.name, limit_values);
      } else if (key == "id") {
        long v = 0;
        if (l.tokens.size() != 2 || !to_int(l.tokens[1], v)) fail(l, "bone id must be one integer");
        b.id = static_cast<int>(v);
        saw_id = true;
      } else if (key == "name") {
        if (l.tokens.size() != 2) fail(l, "bone name must be one word");
        b.name = std::string(l.tokens[1]);
      } else if (key == "direction") {
        b.direction = vec3(l, 1, "bone direction");
      } else if (key == "length") {
        b.length = number(l, 1, "bone length");
      } else if (key == "axis") {
        b.axis_deg = vec3(l, 1, "bone axis");
        if (l.tokens.size() != 5 || !is_axis_order(l.tokens[4])) fail(l, "bone axis expects 3 angles and an order such as XYZ");
        b.axis_order = std::string(l.tokens[4]);
      } else if (key == "dof") {
        for (size_t k = 1; k < l.tokens.size(); ++k) {
          std::string d = lower(l.tokens[k]);
          if (!is_dof(d)) fail(l, "unknown dof '" + std::string(l.tokens[k]) + "' (expected rx ry rz tx ty tz l)");
          b.dofs.push_back(d);
        }
      } else if (key == "bodymass" || key == "cofmass") {
        // Optional physical properties; not used by phasecast.
      } else {
        fail(l, "unknown bone entry '" + key + "'");
      }
    }
    if (b.name.empty()) fail(begin, "bone block has no 'name'");
    if (!saw_id) fail(begin, "bone '" + b.name + "' has no 'id'");
    if (skel_.find_bone(b.name) || b.name == "root") fail(begin, "bone '" + b.name + "' is defined twice");
    set_limits(b, limit_values, limits_line);
    skel_.bones.push_back(std::move(b));
  }

  /// The numbers of a limits line from token `first` on, "(min max)" pairs, into values.
  void limit_numbers(const Line& l, size_t first, const std::string& bone, std::vector<double>& values) {
    for (size_t k = first; k < l.tokens.size(); ++k) {
      std::string tok(l.tokens[k]);
      std::replace(tok.begin(), tok.end(), '(', ' ');
      std::replace(tok.begin(), tok.end(), ')', ' ');
      std::istringstream parts(tok);
      std::string part;
      while (parts >> part) {
        double v = 0;
        if (!to_double(part, v)) fail(l, "bone '" + bone + "': expected a number in limits, got '" + part + "'");
        values.push_back(v);
      }
    }
  }

  /// The bone's limits from its limits lines' numbers (none: no limits), one pair per dof.
  void set_limits(AsfBone& b, const std::vector<double>& values, int line) {
    if (values.empty()) return;
    if (values.size() != 2 * b.dofs.size())
      throw ParseError(source_, line,
                       "bone '" + b.name + "': expected " + std::to_string(b.dofs.size()) +
                           " limits (one '(min max)' per dof), got " + std::to_string(values.size()) + " numbers");
    for (size_t k = 0; k < b.dofs.size(); ++k) b.limits.emplace_back(values[2 * k], values[2 * k + 1]);
  }

  void hierarchy() {
    if (i_ >= lines_.size() || lines_[i_].tokens[0] != "begin") fail_eof("':hierarchy' must start with 'begin'");
    ++i_;
    while (true) {
      if (i_ >= lines_.size() || at_section()) fail_eof("':hierarchy' has no 'end'");
      const Line& l = lines_[i_++];
      if (l.tokens[0] == "end") break;
      if (l.tokens.size() < 2) fail(l, "hierarchy line needs a parent and at least one child");
      auto known = [&](std::string_view n) { return n == "root" || skel_.find_bone(n) != nullptr; };
      std::pair<std::string, std::vector<std::string>> entry{std::string(l.tokens[0]), {}};
      if (!known(entry.first)) fail(l, "hierarchy names unknown bone '" + entry.first + "'");
      for (size_t k = 1; k < l.tokens.size(); ++k) {
        if (!known(l.tokens[k])) fail(l, "hierarchy names unknown bone '" + std::string(l.tokens[k]) + "'");
        entry.second.emplace_back(l.tokens[k]);
      }
      skel_.hierarchy.push_back(std::move(entry));
    }
  }

  std::vector<Line> lines_;
  std::string source_;
  size_t i_ = 0;
  AsfSkeleton skel_;
};

}  // namespace

AsfSkeleton parse_asf_text(std::string_view text, const std::string& source) {
  return AsfParser(text, source).run();
}

AsfSkeleton parse_asf(const std::filesystem::path& path) {
  const std::string text = read_text_file(path);
  return parse_asf_text(text, path.string());
}

// ---------------------------------------------------------------------------- AMC

namespace {

/// The AMC header (":FULLY-SPECIFIED", ":DEGREES" / ":RADIANS") from line i on; leaves i at
/// the first frame. Returns whether angles are in degrees.
bool read_amc_header(const std::vector<Line>& lines, const std::string& source, const AsfSkeleton& skeleton,
                     size_t& i) {
  bool fully_specified = false;
  bool degrees = skeleton.angles_in_degrees;
  for (; i < lines.size() && lines[i].tokens[0][0] == ':'; ++i) {
    const std::string key = lower(lines[i].tokens[0]);
    if (key == ":fully-specified") fully_specified = true;
    else if (key == ":degrees") degrees = true;
    else if (key == ":radians") degrees = false;
    else throw ParseError(source, lines[i].number, "unknown AMC header '" + std::string(lines[i].tokens[0]) + "'");
  }
  if (!fully_specified)
    throw ParseError(source, i < lines.size() ? lines[i].number : 0,
                     "missing ':FULLY-SPECIFIED' header before the first frame");
  return degrees;
}

/// An AMC frame's segments: root first (its dofs are the ASF root order), then the bones
/// with dofs, each at its offset in a frame's values.
struct AmcSlots {
  struct Slot {
    std::string name;
    const std::vector<std::string>* dofs;
  };
  std::vector<Slot> slots;
  std::unordered_map<std::string, int> slot_of;
  std::vector<int> offset;  // slots + 1: where each slot's values start; the last is their count

  explicit AmcSlots(const AsfSkeleton& skeleton) {
    slots.push_back({"root", &skeleton.root_order});
    slot_of["root"] = 0;
    for (const auto& b : skeleton.bones)
      if (!b.dofs.empty()) {
        slot_of[b.name] = static_cast<int>(slots.size());
        slots.push_back({b.name, &b.dofs});
      }
    offset.assign(slots.size() + 1, 0);
    for (size_t s = 0; s < slots.size(); ++s) offset[s + 1] = offset[s] + static_cast<int>(slots[s].dofs->size());
  }
};

/// One frame's bone lines from line i on (after `head`, its number's line), into values by slot;
/// `order` gets the slots in the order they came. Leaves i at the next frame's number.
std::vector<double> read_amc_frame(const std::vector<Line>& lines, size_t& i, const std::string& source,
                                   const AsfSkeleton& skeleton, const AmcSlots& layout, const Line& head,
                                   long frame_number, std::vector<int>* order) {
  std::vector<double> values(layout.offset.back(), 0.0);
  std::vector<char> seen(layout.slots.size(), 0);
  const std::string frame = std::to_string(frame_number);
  for (; i < lines.size(); ++i) {
    const Line& l = lines[i];
    long next = 0;
    if (l.tokens.size() == 1 && to_int(l.tokens[0], next)) break;  // the next frame
    const std::string bone(l.tokens[0]);
    auto it = layout.slot_of.find(bone);
    if (it == layout.slot_of.end()) {
      const char* why = skeleton.find_bone(bone) ? "has no dof in" : "is not in";
      throw ParseError(source, l.number, "bone '" + bone + "' " + why + " the skeleton " + skeleton.source);
    }
    const int s = it->second;
    if (seen[s]) throw ParseError(source, l.number, "bone '" + bone + "' appears twice in frame " + frame);
    seen[s] = 1;
    const size_t expected = layout.slots[s].dofs->size();
    if (l.tokens.size() - 1 != expected)
      throw ParseError(source, l.number, "bone '" + bone + "': expected " + std::to_string(expected) +
                                             " values, got " + std::to_string(l.tokens.size() - 1));
    for (size_t k = 0; k < expected; ++k) {
      double v = 0;
      if (!to_double(l.tokens[k + 1], v) || !std::isfinite(v))
        throw ParseError(source, l.number, "bone '" + bone + "': value " + std::to_string(k + 1) +
                                               " is not a finite number: '" + std::string(l.tokens[k + 1]) + "'");
      values[layout.offset[s] + k] = v;
    }
    if (order) order->push_back(s);
  }
  for (size_t s = 0; s < layout.slots.size(); ++s)
    if (!seen[s])
      throw ParseError(source, head.number,
                       "frame " + frame + " is incomplete: bone '" + layout.slots[s].name + "' is missing");
  return values;
}

/// The clip of the frames' values: root channels in the ASF root order, joint channels in
/// the first frame's bone order, angles in degrees.
MotionClip amc_clip(const std::vector<std::vector<double>>& frames, const AmcSlots& layout,
                    const std::vector<int>& order, const AsfSkeleton& skeleton, bool degrees) {
  MotionClip clip;
  for (const auto& d : skeleton.root_order) clip.root_channels.push_back("root." + d);
  std::vector<int> joint_columns;  // column in a frame's values for each joint channel
  std::vector<char> joint_is_angle;
  for (int s : order) {
    if (s == 0) continue;
    const auto& dofs = *layout.slots[s].dofs;
    for (size_t k = 0; k < dofs.size(); ++k) {
      clip.joint_channels.push_back(layout.slots[s].name + "." + dofs[k]);
      joint_columns.push_back(layout.offset[s] + static_cast<int>(k));
      joint_is_angle.push_back(dofs[k][0] == 'r');
    }
  }
  const Eigen::Index T = static_cast<Eigen::Index>(frames.size());
  const double to_deg = degrees ? 1.0 : 180.0 / std::numbers::pi;
  clip.root.resize(T, static_cast<Eigen::Index>(skeleton.root_order.size()));
  clip.joints.resize(T, static_cast<Eigen::Index>(joint_columns.size()));
  for (Eigen::Index t = 0; t < T; ++t) {
    for (Eigen::Index c = 0; c < clip.root.cols(); ++c) {
      const bool angle = skeleton.root_order[c][0] == 'r';
      clip.root(t, c) = frames[t][c] * (angle ? to_deg : 1.0);
    }
    for (Eigen::Index c = 0; c < clip.joints.cols(); ++c)
      clip.joints(t, c) = frames[t][joint_columns[c]] * (joint_is_angle[c] ? to_deg : 1.0);
  }
  return clip;
}

}  // namespace

MotionClip parse_amc_text(std::string_view text, const std::string& source,
                          const AsfSkeleton& skeleton, double rate_hz) {
  if (!(rate_hz > 0)) throw Error(source + ": frame rate must be positive, got " + std::to_string(rate_hz));
  const std::vector<Line> lines = detail::lex_lines(text);
  size_t i = 0;
  const bool degrees = read_amc_header(lines, source, skeleton, i);
  const AmcSlots layout(skeleton);
  std::vector<std::vector<double>> frames;  // per frame, the slots' values at their offsets
  std::vector<int> order;                   // slot indices in the order of the first frame
  long expected_number = -1;
  while (i < lines.size()) {
    const Line& head = lines[i++];
    long frame_number = 0;
    if (head.tokens.size() != 1 || !to_int(head.tokens[0], frame_number))
      throw ParseError(source, head.number, "expected a frame number, got '" + std::string(head.tokens[0]) + "'");
    if (expected_number >= 0 && frame_number != expected_number)
      throw ParseError(source, head.number, "expected frame " + std::to_string(expected_number) + ", got frame " +
                                                std::to_string(frame_number));
    expected_number = frame_number + 1;
    frames.push_back(read_amc_frame(lines, i, source, skeleton, layout, head, frame_number, frames.empty() ? &order : nullptr));
  }
  if (frames.empty()) throw ParseError(source, lines.empty() ? 0 : lines.back().number, "no frames after the header");
  MotionClip clip = amc_clip(frames, layout, order, skeleton, degrees);
  clip.name = std::filesystem::path(source).stem().string();
  clip.rate_hz = rate_hz;
  clip.skeleton = std::make_shared<const Skeleton>(skeleton_from_asf(skeleton));
  return clip;
}

MotionClip parse_amc(const std::filesystem::path& path, const AsfSkeleton& skeleton, double rate_hz) {
  const std::string text = read_text_file(path);
  return parse_amc_text(text, path.string(), skeleton, rate_hz);
}

}  // namespace phasecast
