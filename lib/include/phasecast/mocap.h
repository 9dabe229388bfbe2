/// @file
/// Acclaim ASF (skeleton) and AMC (motion) files, as recorded by the CMU
/// Graphics Lab motion-capture database.
///
/// Channel layout: a motion is split into the root channels (translation and
/// orientation of the pelvis, in the ASF `:root order`) and the joint-angle
/// channels. Joint channels are named `bone.dof` (`rfemur.rx`) and ordered by the
/// bone order of the AMC's first frame, then the dof order of the ASF bone. For the
/// CMU skeleton that is 56 channels over 28 bones. All angles are in degrees
/// (an AMC in `:RADIANS` is converted on load). Channel names follow skeleton.h's
/// convention, which BVH files share.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "phasecast/skeleton.h"

namespace phasecast {

struct AsfBone {
  int id = 0;
  std::string name;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  ///< unit vector, parent frame
  double length = 0.0;                                  ///< in ASF length units
  Eigen::Vector3d axis_deg = Eigen::Vector3d::Zero();   ///< local axis rotation, degrees
  std::string axis_order = "XYZ";
  std::vector<std::string> dofs;                        ///< lower case: rx ry rz tx ty tz l
  std::vector<std::pair<double, double>> limits;        ///< one (min, max) per dof, or empty
};

struct AsfSkeleton {
  std::string source;  ///< file name, for messages
  std::string version;
  std::string name;
  double mass_unit = 1.0;
  double length_unit = 1.0;
  bool angles_in_degrees = true;
  std::vector<std::string> root_order;  ///< lower case, e.g. {"tx","ty","tz","rx","ry","rz"}
  std::string root_axis = "XYZ";
  Eigen::Vector3d root_position = Eigen::Vector3d::Zero();
  Eigen::Vector3d root_orientation_deg = Eigen::Vector3d::Zero();
  std::vector<AsfBone> bones;
  /// (parent, children) in file order; parent "root" is the root segment.
  std::vector<std::pair<std::string, std::vector<std::string>>> hierarchy;

  /// The bone with this name, or nullptr.
  const AsfBone* find_bone(std::string_view bone_name) const;
};

/// One recorded trial (AMC or BVH) on the skeleton it was recorded with. The root
/// channels place and turn the body (CMU: the ASF root; BVH: the root joint and its
/// single-child descendants down to the first joint that branches, e.g. a scene root
/// above the hips); the joint channels are every other rotation channel, the ones the
/// model learns. Translation channels below the root hold bone lengths and stay in
/// the skeleton's rest values.
struct MotionClip {
  std::string name;  ///< e.g. "08_01" (file stem)
  double rate_hz = 120.0;
  std::vector<std::string> root_channels;   ///< "root.tx" ... (R names)
  std::vector<std::string> joint_channels;  ///< "lowerback.rx" ... (D names)
  Eigen::MatrixXd root;                     ///< T x R, the skeleton's length units and degrees
  Eigen::MatrixXd joints;                   ///< T x D joint angles, degrees
  /// What it was recorded on; every channel above is one of its channels. May be null
  /// (a synthetic clip), and then positions are unknown.
  std::shared_ptr<const Skeleton> skeleton;

  Eigen::Index frames() const { return joints.rows(); }
  double duration_s() const { return frames() > 0 ? (frames() - 1) / rate_hz : 0.0; }
};

/// The clip's frames as its skeleton's channel vectors (T x channels, for
/// forward_kinematics): the clip's root and joint channels where it has them, the
/// skeleton's rest values elsewhere. Throws Error when the clip has no skeleton or names
/// a channel the skeleton lacks.
Eigen::MatrixXd skeleton_frames(const MotionClip& clip);

/// The ASF skeleton as a kinematic one (skeleton.h): a joint per bone at the bone's start
/// (its parent's end), the root first, an end site at the end of every bone without
/// children. Bone b's local rotation is C M C^T: C from its `axis` angles (order XYZ means
/// Rz Ry Rx), M from its dofs (listed d1 d2 d3 means R_d3 R_d2 R_d1); a bone is
/// direction x length in the zero pose's frame; one length unit is 0.0254 / length m.
/// Throws Error for a bone with a translation or length dof (the CMU skeletons have none).
Skeleton skeleton_from_asf(const AsfSkeleton& asf);

/// Parse an ASF file. Throws ParseError naming file, line and what was expected.
AsfSkeleton parse_asf(const std::filesystem::path& path);
/// Parse ASF text; `source` names it in error messages.
AsfSkeleton parse_asf_text(std::string_view text, const std::string& source);

/// Parse an AMC file recorded at `rate_hz` (CMU: 120 Hz; AMC files do not say).
/// Every bone of every frame must exist in `skeleton`, carry exactly its dof
/// count of numeric values, and every bone with dofs must be present in each frame.
MotionClip parse_amc(const std::filesystem::path& path, const AsfSkeleton& skeleton,
                     double rate_hz = 120.0);
MotionClip parse_amc_text(std::string_view text, const std::string& source,
                          const AsfSkeleton& skeleton, double rate_hz = 120.0);

/// The clip's joint angles (T x D) with columns in `layout` order, matched by channel
/// name. Throws Error naming the clip and the first channel it lacks.
Eigen::MatrixXd joints_in_layout(const MotionClip& clip, const std::vector<std::string>& layout);

/// The skeleton beside an AMC file: `<dir>/<subject>.asf` for `<dir>/<subject>_<trial>.amc`.
std::filesystem::path default_asf_for(const std::filesystem::path& amc_path);

/// Read a whole file; throws Error naming the file when it cannot be read.
std::string read_text_file(const std::filesystem::path& path);

}  // namespace phasecast
