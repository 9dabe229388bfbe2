#include <gtest/gtest.h>

#include <numbers>
#include <string>

#include "phasecast/error.h"
#include "synthetic.h"
#include "phasecast/mocap.h"

namespace phasecast {
namespace {

using test::with_crlf;

const char* kAsf = R"(# comment line
:version 1.10
:name VICON
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
   free text that is not parsed
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name lhipjoint
     direction 0.678 -0.646 0.348
     length 2.51
     axis 0 0 0  XYZ
  end
  begin
     id 2
     name lfemur
     direction 0.342 -0.939 0
     length 6.79
     axis 0 0 20  XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
     id 3
     name ltibia
     direction 0.342 -0.939 0
     length 7.16
     axis 0 0 20 XYZ
    dof rx
    limits (-10.0 170.0)
  end
:hierarchy
  begin
    root lhipjoint
    lhipjoint lfemur
    lfemur ltibia
  end
)";

const char* kAmc = R"(#!OML:ASF steve.ASF
:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 4 5 6
ltibia 10
lfemur -1.5 2.5 3e1
2
root 1 2 3 4 5 6
lfemur -2 3 31
ltibia 11
)";

/// Expect parse to throw a ParseError at `line` whose message contains `needle`.
template <typename F>
void expect_parse_error(F&& parse, int line, const std::string& needle) {
  try {
    parse();
    FAIL() << "expected a ParseError containing '" << needle << "'";
  } catch (const ParseError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("test.amc"), std::string::npos) << "message names the file: " << e.what();
  }
}

TEST(Asf, ParsesUnitsRootBonesLimitsAndHierarchy) {
  const AsfSkeleton s = parse_asf_text(kAsf, "test.asf");
  EXPECT_EQ(s.version, "1.10");
  EXPECT_EQ(s.name, "VICON");
  EXPECT_DOUBLE_EQ(s.length_unit, 0.45);
  EXPECT_TRUE(s.angles_in_degrees);
  EXPECT_EQ(s.root_order, (std::vector<std::string>{"tx", "ty", "tz", "rx", "ry", "rz"}));
  ASSERT_EQ(s.bones.size(), 3u);
  const AsfBone* femur = s.find_bone("lfemur");
  ASSERT_NE(femur, nullptr);
  EXPECT_EQ(femur->id, 2);
  EXPECT_EQ(femur->dofs, (std::vector<std::string>{"rx", "ry", "rz"}));
  ASSERT_EQ(femur->limits.size(), 3u);
  EXPECT_DOUBLE_EQ(femur->limits[1].first, -70.0);
  EXPECT_DOUBLE_EQ(femur->limits[2].second, 70.0);
  EXPECT_DOUBLE_EQ(femur->axis_deg.z(), 20.0);
  EXPECT_TRUE(s.find_bone("lhipjoint")->dofs.empty());
  ASSERT_EQ(s.hierarchy.size(), 3u);
  EXPECT_EQ(s.hierarchy[0].first, "root");
  EXPECT_EQ(s.hierarchy[2].second, std::vector<std::string>{"ltibia"});
}

TEST(Asf, CrlfParsesIdentically) {
  const AsfSkeleton a = parse_asf_text(kAsf, "a.asf");
  const AsfSkeleton b = parse_asf_text(with_crlf(kAsf), "b.asf");
  ASSERT_EQ(a.bones.size(), b.bones.size());
  for (size_t i = 0; i < a.bones.size(); ++i) {
    EXPECT_EQ(a.bones[i].name, b.bones[i].name);
    EXPECT_EQ(a.bones[i].dofs, b.bones[i].dofs);
  }
}

TEST(Asf, ErrorsNameTheLineAndTheProblem) {
  auto check = [](const std::string& text, int line, const std::string& needle) {
    try {
      parse_asf_text(text, "bad.asf");
      FAIL() << "expected an error containing " << needle;
    } catch (const ParseError& e) {
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  std::string s = kAsf;
  check(std::string(s).replace(s.find("dof rx ry rz"), 12, "dof rx ry qq"), 29, "unknown dof 'qq'");
  check(std::string(s).replace(s.find("(-60.0 70.0)"), 12, ""), 30, "expected 3 limits");
  check(std::string(s).replace(s.find("length 7.16"), 11, "length seven"), 38, "expected a number for bone length");
  check(std::string(s).replace(s.find("lfemur ltibia"), 13, "lfemur lknee"), 47, "unknown bone 'lknee'");
  check(std::string(s).substr(0, s.find(":hierarchy")), 0, "missing ':hierarchy'");
  check(std::string(s).replace(s.find("angle deg"), 9, "angle grad"), 7, "units angle");
}

TEST(Amc, ParsesFramesInFirstFrameBoneOrder) {
  const AsfSkeleton s = parse_asf_text(kAsf, "test.asf");
  const MotionClip c = parse_amc_text(kAmc, "dir/08_01.amc", s, 120.0);
  EXPECT_EQ(c.name, "08_01");
  EXPECT_EQ(c.joint_channels, (std::vector<std::string>{"ltibia.rx", "lfemur.rx", "lfemur.ry", "lfemur.rz"}));
  EXPECT_EQ(c.root_channels.front(), "root.tx");
  ASSERT_EQ(c.frames(), 2);
  EXPECT_DOUBLE_EQ(c.joints(0, 0), 10.0);
  EXPECT_DOUBLE_EQ(c.joints(0, 3), 30.0);
  EXPECT_DOUBLE_EQ(c.joints(1, 1), -2.0);  // second frame's order differs: mapped by name
  EXPECT_DOUBLE_EQ(c.joints(1, 0), 11.0);
  EXPECT_DOUBLE_EQ(c.root(1, 5), 6.0);
  EXPECT_NEAR(c.duration_s(), 1.0 / 120.0, 1e-12);
}

TEST(Amc, CrlfAndCommentsAreAccepted) {
  const AsfSkeleton s = parse_asf_text(kAsf, "test.asf");
  const std::string text = with_crlf(std::string(kAmc) + "# trailing comment\n");
  const MotionClip c = parse_amc_text(text, "x.amc", s);
  EXPECT_EQ(c.frames(), 2);
  EXPECT_DOUBLE_EQ(c.joints(1, 3), 31.0);
}

TEST(Amc, RadiansAreConvertedToDegrees) {
  const AsfSkeleton s = parse_asf_text(kAsf, "test.asf");
  std::string text = kAmc;
  text.replace(text.find(":DEGREES"), 8, ":RADIANS");
  const MotionClip c = parse_amc_text(text, "x.amc", s);
  EXPECT_NEAR(c.joints(0, 0), 10.0 * 180.0 / std::numbers::pi, 1e-9);
  EXPECT_DOUBLE_EQ(c.root(0, 0), 1.0) << "translations are not angles";
}

TEST(Amc, MalformedInputIsAnErrorNamingFileLineAndExpectation) {
  const AsfSkeleton s = parse_asf_text(kAsf, "test.asf");
  const std::string t = kAmc;
  auto parse = [&](const std::string& text) { return [&s, text] { parse_amc_text(text, "test.amc", s); }; };
  // Truncated last frame: ltibia missing from frame 2.
  expect_parse_error(parse(t.substr(0, t.rfind("ltibia"))), 8, "frame 2 is incomplete: bone 'ltibia' is missing");
  expect_parse_error(parse(std::string(t).replace(t.find("ltibia 10"), 9, "lknee 10")), 6, "bone 'lknee' is not in the skeleton");
  expect_parse_error(parse(std::string(t).replace(t.find("ltibia 10"), 9, "lhipjoint 10")), 6, "has no dof");
  expect_parse_error(parse(std::string(t).replace(t.find("ltibia 10"), 9, "ltibia 10 11")), 6, "expected 1 values, got 2");
  expect_parse_error(parse(std::string(t).replace(t.find("3e1"), 3, "3x1")), 7, "value 3 is not a finite number: '3x1'");
  expect_parse_error(parse(std::string(t).replace(t.find("3e1"), 3, "nan")), 7, "not a finite number");
  expect_parse_error(parse(std::string(t).replace(t.find(":FULLY-SPECIFIED"), 16, "")), 4, "missing ':FULLY-SPECIFIED'");
  expect_parse_error(parse(std::string(t).replace(t.find("\n2\n"), 3, "\n5\n")), 8, "expected frame 2, got frame 5");
  expect_parse_error(parse(std::string(t).replace(t.find("ltibia 11"), 9, "lfemur 1 2 3")), 11, "appears twice");
  expect_parse_error(parse(":FULLY-SPECIFIED\n:DEGREES\n"), 2, "no frames");
  expect_parse_error(parse(std::string(t).replace(t.find("\n1\n"), 3, "\nroot\n")), 4, "expected a frame number");
}

TEST(Amc, DefaultSkeletonPathIsSubjectAsfBeside) {
  EXPECT_EQ(default_asf_for("/data/cmu/08/08_01.amc"), std::filesystem::path("/data/cmu/08/08.asf"));
  EXPECT_EQ(default_asf_for("walk.amc"), std::filesystem::path("walk.asf"));
}

TEST(Files, MissingFileIsAClearError) {
  try {
    parse_asf("/nonexistent/x.asf");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.asf: cannot open"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace phasecast
