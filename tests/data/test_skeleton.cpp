// Skeleton tables: consistency of parents, chains, mirror maps and bone references.
#include <set>

#include "data/skeleton.h"
#include "data_test.h"

namespace coamd::test {
namespace {

class SkeletonTest : public ::testing::TestWithParam<const data::Skeleton*> {};

TEST_P(SkeletonTest, TablesAreConsistent) {
  const data::Skeleton& s = *GetParam();
  const int J = s.num_joints();
  ASSERT_EQ(s.parents.size(), static_cast<size_t>(J));
  ASSERT_EQ(s.mirror.size(), static_cast<size_t>(J));
  ASSERT_EQ(s.bone_ref.size(), static_cast<size_t>(J));
  EXPECT_EQ(s.parents[0], -1);
  for (int j = 1; j < J; ++j) {
    EXPECT_GE(s.parents[j], 0);
    EXPECT_LT(s.parents[j], j) << "parents come before children";
  }
  // Chains: consecutive joints are parent and child; together they cover every joint.
  std::set<int> covered;
  for (const auto& chain : s.chains) {
    for (size_t i = 1; i < chain.size(); ++i) EXPECT_EQ(s.parents[chain[i]], chain[i - 1]) << s.name;
    covered.insert(chain.begin(), chain.end());
  }
  EXPECT_EQ(covered.size(), static_cast<size_t>(J));
  // The mirror is an involution that preserves parents and bone references.
  for (int j = 0; j < J; ++j) {
    EXPECT_EQ(s.mirror[s.mirror[j]], j);
    if (s.parents[j] >= 0) {
      EXPECT_EQ(s.parents[s.mirror[j]], s.mirror[s.parents[j]]) << j;
    }
    EXPECT_EQ(s.bone_ref[s.mirror[j]], s.mirror[s.bone_ref[j]]) << j;
  }
  EXPECT_EQ(s.mirror[s.l_hip], s.r_hip);
  EXPECT_EQ(s.mirror[s.l_shoulder], s.r_shoulder);
  for (int j = 0; j < J; ++j) EXPECT_EQ(s.joint(s.joint_names[j]), j);
  EXPECT_EQ(s.joint("no such joint"), -1);
  EXPECT_EQ(&data::skeleton_by_name(s.name), &s);
}

INSTANTIATE_TEST_SUITE_P(Both, SkeletonTest, ::testing::Values(&data::smpl22(), &data::kit21()));

TEST(Skeleton, Smpl22MatchesTheSpec) {
  const auto& s = data::smpl22();
  EXPECT_EQ(s.num_joints(), 22);
  EXPECT_EQ(s.dims(), 66);
  // CoAMD's t2m bone pairs differ from the parents only on the spine, which points up to spine3.
  for (int j = 0; j < 22; ++j) {
    if (j == 0 || j == 3 || j == 6 || j == 9) continue;
    EXPECT_EQ(s.bone_ref[j], s.parents[j]) << j;
  }
  EXPECT_EQ(s.bone_ref[0], 3);
  EXPECT_EQ(s.bone_ref[3], 6);
  EXPECT_EQ(s.bone_ref[6], 9);
  EXPECT_EQ(s.bone_ref[9], 9);
  EXPECT_EQ(s.joint_names[16], "l_shoulder");
  EXPECT_EQ(s.l_hip, 1);
  EXPECT_EQ(s.r_hip, 2);
  EXPECT_EQ(s.min_frames, 40);
}

TEST(Skeleton, Kit21UsesTheAnatomicalParentForJoint17) {
  const auto& s = data::kit21();
  EXPECT_EQ(s.num_joints(), 21);
  EXPECT_EQ(s.bone_ref[17], 16);
  EXPECT_EQ(s.bone_ref[0], 1);
  EXPECT_EQ(s.bone_ref[4], 3);
  EXPECT_EQ(s.min_frames, 24);
  expect_error([] { data::skeleton_by_name("smpl24"); }, Status::invalid_argument, {"smpl24"});
}

}  // namespace
}  // namespace coamd::test
