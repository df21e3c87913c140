// Model evaluation against references computed by scikit-learn and numpy
// (firmware/model/make_test_fixture.py), table validation, and the default model.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <iterator>
#include <limits>
#include <vector>

#include "default_model_tables.h"
#include "rig/model.hpp"
#include "test_model_fixture_reference.h"
#include "test_model_fixture_tables.h"

namespace {

using rig::Model;
using rig::ModelCheck;
using rig::ModelTables;
using rig::TreeNode;

TEST(FloatOrderKey, OrdersLikeFloatComparison) {
  const float inf = std::numeric_limits<float>::infinity();
  const float denorm = std::numeric_limits<float>::denorm_min();
  std::vector<float> values = {-inf, -3.0e38f, -1.0f, -denorm, -0.0f, 0.0f, denorm,
                               std::nextafter(1.0f, 0.0f), 1.0f, std::nextafter(1.0f, 2.0f),
                               123.456f, 3.0e38f, inf};
  for (float a : values) {
    for (float b : values) {
      EXPECT_EQ(a <= b, rig::float_order_key(a) <= rig::float_order_key(b)) << a << " <= " << b;
    }
  }
  EXPECT_EQ(rig::float_order_key(-0.0f), rig::float_order_key(0.0f));
}

TEST(ModelFixture, LoadsWithItsCountsAndId) {
  const Model model(&rig::test_model_fixture_tables);
  ASSERT_TRUE(model.loaded());
  EXPECT_EQ(model.channel_count(), kFixtureChannels);
  EXPECT_EQ(model.cluster_count(), kFixtureClusters);
  EXPECT_EQ(model.tree_node_count(), kFixtureTreeNodes);
  EXPECT_EQ(0, std::memcmp(model.id(), kFixtureModelId, 16));
}

TEST(ModelFixture, TreeAgreesWithScikitLearnIncludingSplitBoundaries) {
  const Model model(&rig::test_model_fixture_tables);
  ASSERT_TRUE(model.loaded());
  for (const auto& c : kModelReferenceCases) {
    EXPECT_EQ(model.predict_cluster(c.target), c.cluster)
        << c.target[0] << ", " << c.target[1] << ", " << c.target[2];
  }
}

TEST(ModelFixture, InverseMatchesReferenceDigitsAndClampFlag) {
  const Model model(&rig::test_model_fixture_tables);
  ASSERT_TRUE(model.loaded());
  int clamped_cases = 0;
  for (const auto& c : kModelReferenceCases) {
    const rig::InverseResult r = model.inverse(c.target);
    ASSERT_EQ(r.cluster, c.cluster);
    for (int i = 0; i < kFixtureChannels; ++i) {
      EXPECT_EQ(r.digits[i], c.digits[i]) << "channel " << i << " alpha " << c.alpha[i];
    }
    for (int i = kFixtureChannels; i < rig::kMaxChannels; ++i) EXPECT_EQ(r.digits[i], 0);
    EXPECT_EQ(r.clamped, c.clamped);
    clamped_cases += c.clamped;
  }
  // The fixture must exercise both paths for the flag check to mean anything.
  EXPECT_GT(clamped_cases, 0);
  EXPECT_LT(clamped_cases, static_cast<int>(std::size(kModelReferenceCases)));
}

// A copy of the fixture whose node array can be corrupted.
struct MutableFixture {
  MutableFixture() : tables(rig::test_model_fixture_tables) {
    const auto& src = rig::test_model_fixture_tables;
    nodes.assign(src.nodes, src.nodes + src.internal_count);
    lower.assign(src.lower, src.lower + src.cluster_count * src.channel_count);
    tables.nodes = nodes.data();
    tables.lower = lower.data();
  }
  ModelTables tables;
  std::vector<TreeNode> nodes;
  std::vector<float> lower;
};

TEST(CheckTables, AcceptsTheGeneratedTables) {
  EXPECT_EQ(rig::check_tables(rig::test_model_fixture_tables), ModelCheck::kOk);
  EXPECT_EQ(rig::check_tables(rig::default_model_tables), ModelCheck::kOk);
}

TEST(CheckTables, RejectsTablesThatCouldWalkOutOfBoundsOrLoop) {
  {
    MutableFixture f;
    f.nodes[2].right = 1;  // backwards: would loop
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadChild);
    EXPECT_FALSE(Model(&f.tables).loaded());
  }
  {
    MutableFixture f;
    f.nodes[0].right = static_cast<uint16_t>(f.tables.internal_count);  // past the end
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadChild);
  }
  {
    MutableFixture f;
    f.nodes.back().left = TreeNode::kLeftIsNext;  // the last node has no next node
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadChild);
  }
  {
    MutableFixture f;
    f.nodes[1].feature = 3;
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadFeature);
  }
  {
    MutableFixture f;
    f.nodes[0].right = TreeNode::kRightLeaf | kFixtureClusters;  // no such cluster
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadClass);
  }
  {
    MutableFixture f;
    f.tables.tree_node_count += 2;
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadNodeCount);
  }
}

TEST(CheckTables, RejectsBadCountsBoundsAndMissingArrays) {
  {
    MutableFixture f;
    f.tables.channel_count = 0;
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadChannelCount);
    f.tables.channel_count = rig::kMaxChannels + 1;
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadChannelCount);
  }
  {
    MutableFixture f;
    f.tables.cluster_count = 0;
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadClusterCount);
  }
  {
    MutableFixture f;
    f.lower[3] = f.tables.upper[3] + 1.0f;
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadBounds);
    f.lower[3] = std::nanf("");
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadBounds);
    f.lower[3] = -1.0f;
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kBadBounds);
  }
  {
    MutableFixture f;
    f.tables.gain = nullptr;
    EXPECT_EQ(rig::check_tables(f.tables), ModelCheck::kMissingArray);
  }
}

TEST(Model, NotLoadedReportsNothingAndInvertsToZero) {
  const Model model;
  EXPECT_FALSE(model.loaded());
  EXPECT_EQ(model.channel_count(), 0);
  EXPECT_EQ(model.id(), nullptr);
  const float target[3] = {0.0f, 0.0f, -200.0f};
  const rig::InverseResult r = model.inverse(target);
  for (uint8_t d : r.digits) EXPECT_EQ(d, 0);
  EXPECT_FALSE(Model(nullptr).loaded());
}

TEST(Model, SingleLeafTreeAlwaysPicksTheRootClass) {
  const uint8_t id[16] = {};
  const float gain[2 * 3] = {1.0f, 0.0f, 0.0f, 0.0f, 0.0f, -1.0f};
  const float offset[3] = {10.0f, 0.0f, 0.0f};
  const float lower[2] = {0.0f, 0.0f};
  const float upper[2] = {100.0f, 255.0f};
  const ModelTables one_leaf = {id, 2, 1, 1, 0, 0, nullptr, gain, offset, lower, upper};
  const Model model(&one_leaf);
  ASSERT_TRUE(model.loaded());
  const float target[3] = {52.5f, 3.0f, -7.49f};
  const rig::InverseResult r = model.inverse(target);
  EXPECT_EQ(r.cluster, 0);
  EXPECT_EQ(r.digits[0], 43);  // 42.5 rounds half away from zero
  EXPECT_EQ(r.digits[1], 7);   // 7.49 rounds down
  EXPECT_FALSE(r.clamped);
  const float far[3] = {500.0f, 0.0f, 10.0f};  // 490 above 100, -10 below 0
  const rig::InverseResult c = model.inverse(far);
  EXPECT_EQ(c.digits[0], 100);
  EXPECT_EQ(c.digits[1], 0);
  EXPECT_TRUE(c.clamped);
}

// One channel, one cluster, alpha = x: exercises clamp and rounding on chosen values.
struct IdentityModel {
  const uint8_t id[16] = {};
  const float gain[3] = {1.0f, 0.0f, 0.0f};
  const float offset[3] = {0.0f, 0.0f, 0.0f};
  const float lower[1] = {0.0f};
  const float upper[1] = {255.0f};
  const ModelTables tables = {id, 1, 1, 1, 0, 0, nullptr, gain, offset, lower, upper};
  rig::InverseResult at(float x) const {
    const float target[3] = {x, 0.0f, 0.0f};
    return Model(&tables).inverse(target);
  }
};

TEST(Model, RoundsHalfAwayFromZeroAtEveryHalfDigit) {
  const IdentityModel m;
  for (int n = 0; n < 255; ++n) {
    const float half = static_cast<float>(n) + 0.5f;
    EXPECT_EQ(m.at(half).digits[0], n + 1) << half;
    EXPECT_EQ(m.at(std::nextafter(half, 0.0f)).digits[0], n) << half;
    EXPECT_EQ(m.at(static_cast<float>(n)).digits[0], n);
    EXPECT_FALSE(m.at(half).clamped);
  }
  EXPECT_EQ(m.at(255.0f).digits[0], 255);
  EXPECT_EQ(m.at(0.49999997f).digits[0], 0);  // naive floor(x + 0.5f) gives 1 here
  EXPECT_EQ(m.at(1e-40f).digits[0], 0);       // denormal
}

TEST(Model, ClampsToTheClusterBoundsIncludingSignedZeroAndNaN) {
  const IdentityModel m;
  EXPECT_FALSE(m.at(-0.0f).clamped);  // -0.0 equals the lower bound 0.0
  EXPECT_EQ(m.at(-0.0f).digits[0], 0);
  EXPECT_TRUE(m.at(-1e-30f).clamped);
  EXPECT_TRUE(m.at(std::nextafter(255.0f, 300.0f)).clamped);
  EXPECT_EQ(m.at(1e30f).digits[0], 255);
  EXPECT_EQ(m.at(std::numeric_limits<float>::infinity()).digits[0], 255);
  const rig::InverseResult nan = m.at(std::nanf(""));
  EXPECT_EQ(nan.digits[0], 0);  // NaN lands on the lower bound
  EXPECT_TRUE(nan.clamped);
  EXPECT_EQ(m.at(-std::nanf("")).digits[0], 0);
}

TEST(DefaultModel, IsTheGeneratedThreeChannelFourteenClusterModel) {
  const Model& model = rig::default_model();
  ASSERT_TRUE(model.loaded());
  EXPECT_EQ(model.channel_count(), 3);
  EXPECT_EQ(model.cluster_count(), 14);
  EXPECT_EQ(model.tree_node_count(), rig::default_model_tables.tree_node_count);
  EXPECT_EQ(0, std::memcmp(model.id(), rig::default_model_tables.id, 16));
  // Inverting inside the workspace gives inputs within the cluster's bounds (<= 82 digits).
  const float target[3] = {20.0f, -30.0f, -170.0f};
  const rig::InverseResult r = model.inverse(target);
  EXPECT_LT(r.cluster, 14);
  for (int i = 0; i < 3; ++i) EXPECT_LE(r.digits[i], 82);
}

}  // namespace
