/// @file
/// Acclaim ASF (skeleton) and AMC (motion) files, as recorded by the CMU
/// Graphics Lab motion-capture database.
///
/// Channel layout: a motion is split into the root channels (translation and
/// orientation of the pelvis, in the ASF `:root order`) and the joint-angle
/// channels. Joint channels are named `bone.dof` (`rfemur.rx`) and ordered by the
/// bone order of the AMC's first frame, then the dof order of the ASF bone. For the
/// CMU skeleton that is 56 channels over 28 bones. All angles are in degrees
/// (an AMC in `:RADIANS` is converted on load).
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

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

/// One AMC trial on the skeleton it was recorded with.
struct MotionClip {
  std::string name;  ///< e.g. "08_01" (file stem)
  double rate_hz = 120.0;
  std::vector<std::string> root_channels;   ///< "root.tx" ...
  std::vector<std::string> joint_channels;  ///< "lowerback.rx" ... (D names)
  Eigen::MatrixXd root;                     ///< T x 6, ASF length units and degrees
  Eigen::MatrixXd joints;                   ///< T x D joint angles, degrees

  Eigen::Index frames() const { return joints.rows(); }
  double duration_s() const { return frames() > 0 ? (frames() - 1) / rate_hz : 0.0; }
};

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
