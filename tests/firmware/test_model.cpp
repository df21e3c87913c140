// The model image parser (every check refuses what it should), the tree walk, and the refined
// inverse on small hand-made models whose answers are plain arithmetic. The agreement with the
// host's float32 reference on trained models is tested from Python (tests/rig/).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "model_image_builder.hpp"
#include "rig/eigen.hpp"
#include "rig/model.hpp"

namespace {

using rig::Model;
using rig::ModelCheck;
using rig::TreeNode;
using rig_test::build_image;
using rig_test::ImageSpec;

const uint8_t kLimits82[8] = {82, 82, 82, 82, 82, 82, 82, 82};
const uint8_t kLimits255[8] = {255, 255, 255, 255, 255, 255, 255, 255};

ModelCheck check(const std::vector<uint8_t>& image) {
  rig::ModelTables tables;
  return rig::parse_model_image(image.data(), image.size(), &tables);
}

using rig_test::linear_plant;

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

TEST(Basis, TermCountsAndTheHostTermOrder) {
  EXPECT_EQ(rig::term_count(3, 1), 4);
  EXPECT_EQ(rig::term_count(3, 2), 10);
  EXPECT_EQ(rig::term_count(3, 3), 20);
  EXPECT_EQ(rig::term_count(8, 3), rig::kMaxTerms);
  rig::Basis b;
  ASSERT_TRUE(b.build(3, 2));
  ASSERT_EQ(b.terms, 10);
  // host.learn.basis.exponents(3, 2): 1, x0, x1, x2, x0^2, x0x1, x0x2, x1^2, x1x2, x2^2
  const uint8_t parent[10] = {0, 0, 0, 0, 1, 2, 3, 2, 3, 3};
  const uint8_t var[10] = {0, 0, 1, 2, 0, 0, 0, 1, 1, 2};
  for (int t = 1; t < 10; ++t) {
    EXPECT_EQ(b.parent[t], parent[t]) << t;
    EXPECT_EQ(b.var[t], var[t]) << t;
  }
  // d(x0 x1)/dx1 = x0: term 5, var 1, lowered term 1, power 1; d(x0^2)/dx0 = 2 x0.
  bool found_mixed = false, found_square = false;
  for (uint16_t e = 0; e < b.derivative_count; ++e) {
    const auto& d = b.derivatives[e];
    found_mixed |= d.term == 5 && d.var == 1 && d.lowered == 1 && d.power == 1;
    found_square |= d.term == 4 && d.var == 0 && d.lowered == 1 && d.power == 2;
  }
  EXPECT_TRUE(found_mixed && found_square);
  EXPECT_FALSE(b.build(9, 1));
  EXPECT_FALSE(b.build(3, 4));
}

TEST(ModelImage, TheIdentityImageParses) {
  const auto image = build_image(rig_test::identity_spec());
  const Model model(rig::ModelImage{image.data(), image.size()});
  ASSERT_TRUE(model.loaded());
  EXPECT_EQ(model.channel_count(), 3);
  EXPECT_EQ(model.cluster_count(), 1);
  EXPECT_EQ(model.tree_node_count(), 1);
  EXPECT_EQ(std::memcmp(model.id(), image.data() + 16, 16), 0);
}

TEST(ModelImage, EveryBrokenFieldIsRefusedWithItsCheck) {
  const ImageSpec good = rig_test::identity_spec();
  auto image = build_image(good);
  EXPECT_EQ(check(image), ModelCheck::kOk);

  auto broken = image;
  broken[0] ^= 1;
  EXPECT_EQ(check(broken), ModelCheck::kHeader);
  broken = image;
  broken[12] = 1;  // format version 1 (before centroids)
  rig_test::reseal(broken);
  EXPECT_EQ(check(broken), ModelCheck::kHeader);
  broken = image;
  broken[60] = 1;  // a reserved byte
  rig_test::reseal(broken);
  EXPECT_EQ(check(broken), ModelCheck::kHeader);
  broken = image;
  broken.back() ^= 0x40;  // one flipped bit in a table
  EXPECT_EQ(check(broken), ModelCheck::kCrc);
  broken = image;
  broken.push_back(0);  // length field no longer matches
  EXPECT_EQ(check(broken), ModelCheck::kHeader);
  EXPECT_EQ(rig::parse_model_image(image.data(), 10, nullptr), ModelCheck::kHeader);
  std::vector<uint8_t> huge(rig::kModelCapacity + 4, 0);
  EXPECT_EQ(check(huge), ModelCheck::kTooLarge);

  ImageSpec s = good;
  s.channels = 0;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kChannels);
  s = good;
  s.channels = 9;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kChannels);
  s = good;
  s.clusters = 0;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kClusters);
  s = good;
  s.candidates = 0;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kOptions);
  s = good;
  s.candidates = 9;
  s.leaves.assign(9, 0xFF);
  s.leaves[0] = 0;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kOptions);
  s = good;
  s.iterations = 33;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kOptions);
  s = good;
  s.flags = 4;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kOptions);
  s = good;
  s.refine_order = 4;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kOptions);
  s = good;
  s.lower = {0, 10, 0};
  s.upper = {255, 5, 255};  // lower above upper
  EXPECT_EQ(check(build_image(s)), ModelCheck::kBounds);
  s = good;
  s.upper = {255, 256, 255};
  EXPECT_EQ(check(build_image(s)), ModelCheck::kBounds);
  s = good;
  s.lower = {NAN, 0, 0};
  EXPECT_EQ(check(build_image(s)), ModelCheck::kBounds);
  s = good;
  s.gain[4] = INFINITY;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kCoefficients);
  s = linear_plant(4, 0);
  s.weights[5] = 256.0f;  // 256 x 2^16 is 2^24: beyond what the integer polynomial sums
  EXPECT_EQ(check(build_image(s)), ModelCheck::kCoefficients);
  s.weights[5] = 255.9f;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kOk);
  s = linear_plant(4, 0);
  s.weight_exponents = {61};
  s.weights.assign(s.weights.size(), 0.0f);
  EXPECT_EQ(check(build_image(s)), ModelCheck::kCoefficients);
  s = linear_plant(4, 0);
  s.scaling[0] = 0.03f;  // digit 100 would scale to 2.0, outside the fixed-point range
  EXPECT_EQ(check(build_image(s)), ModelCheck::kCoefficients);
  s = linear_plant(4, 0);
  s.anchors = {{ImageSpec::Anchor{{10, 20, 101}, {0, 0, 0}, std::vector<float>(9, 0.0f)}}};
  EXPECT_EQ(check(build_image(s)), ModelCheck::kBounds);  // a digit beyond the cluster's range
  s.anchors[0][0].digits = {10, 20, 100};
  EXPECT_EQ(check(build_image(s)), ModelCheck::kOk);
  s.tip_exponent = 15;
  EXPECT_EQ(check(build_image(s)), ModelCheck::kOptions);
  s.tip_exponent = 6;
  s.anchor_steps = {1, -1, 1};
  EXPECT_EQ(check(build_image(s)), ModelCheck::kCoefficients);
  s.anchor_steps = {1, 1, 1};
  auto anchored = build_image(s);
  EXPECT_EQ(check(anchored), ModelCheck::kOk);
  anchored[44] = 2;  // the header counts two anchors, the starts one
  rig_test::reseal(anchored);
  EXPECT_NE(check(anchored), ModelCheck::kOk);
  s = linear_plant(4, 0);
  s.scaling[1] = -0.02f;  // a decreasing input scaling would turn the box inside out
  const auto bad_scaling = build_image(s);
  ModelCheck verdict = ModelCheck::kOk;
  EXPECT_FALSE(Model(rig::ModelImage{bad_scaling.data(), bad_scaling.size()}, &verdict).loaded());
  EXPECT_EQ(verdict, ModelCheck::kCoefficients);
}

// Two clusters, one split x <= 0: left leaf candidates {0, 1}, right leaf {1}.
ImageSpec two_leaves() {
  ImageSpec s;
  s.clusters = 2;
  s.candidates = 2;
  s.nodes = {TreeNode{rig::float_order_key(0.0f), 0, TreeNode::kRightLeaf | 1}};
  s.leaves = {0, 1, 1, 0xFF};
  s.gain = {1, 0, 0, 0, 1, 0, 0, 0, 1, 2, 0, 0, 0, 2, 0, 0, 0, 2};
  s.offset = {0, 0, 0, 0, 0, 0};
  s.lower = {0, 0, 0, 0, 0, 0};
  s.upper = {255, 255, 255, 255, 255, 255};
  return s;
}

TEST(ModelImage, TreeIndicesAndLeafCandidatesAreChecked) {
  EXPECT_EQ(check(build_image(two_leaves())), ModelCheck::kOk);
  ImageSpec s = two_leaves();
  s.nodes[0].left_feature = 3 << 14;  // feature 3
  EXPECT_EQ(check(build_image(s)), ModelCheck::kTree);
  s = two_leaves();
  s.nodes[0].left_feature = TreeNode::kLeftIsNext;  // no next node
  EXPECT_EQ(check(build_image(s)), ModelCheck::kTree);
  s = two_leaves();
  s.nodes[0].right = 0;  // points back at itself: a walk would never end
  EXPECT_EQ(check(build_image(s)), ModelCheck::kTree);
  s = two_leaves();
  s.nodes[0].right = TreeNode::kRightLeaf | 2;  // leaf 2 of 2
  EXPECT_EQ(check(build_image(s)), ModelCheck::kTree);
  s = two_leaves();
  s.leaves = {0, 0, 1, 0xFF};  // a candidate twice
  EXPECT_EQ(check(build_image(s)), ModelCheck::kTree);
  s = two_leaves();
  s.leaves = {0, 1, 0xFF, 1};  // no class, then a candidate after padding
  EXPECT_EQ(check(build_image(s)), ModelCheck::kTree);
  s = two_leaves();
  s.leaves = {0, 2, 1, 0xFF};  // cluster 2 of 2
  EXPECT_EQ(check(build_image(s)), ModelCheck::kTree);
}

TEST(Model, TheTreePicksTheLeafAndTheOrder1PathUsesItsClass) {
  const auto image = build_image(two_leaves());
  const Model model(rig::ModelImage{image.data(), image.size()});
  ASSERT_TRUE(model.loaded());
  const float left[3] = {-5, 10, 20};
  const float right[3] = {5, 10, 20};
  const float boundary[3] = {0, 10, 20};       // x <= 0 goes left
  const float negative_zero[3] = {-0.0f, 1, 1};  // -0 <= 0 as well
  EXPECT_EQ(model.predict_cluster(left), 0);
  EXPECT_EQ(model.predict_cluster(boundary), 0);
  EXPECT_EQ(model.predict_cluster(negative_zero), 0);
  EXPECT_EQ(model.predict_cluster(right), 1);
  const rig::InverseResult r = model.inverse(right, kLimits255);
  EXPECT_EQ(r.cluster, 1);
  EXPECT_EQ(r.digits[0], 10);  // gain 2: 2 * 5
  EXPECT_EQ(r.digits[2], 40);
  EXPECT_TRUE(std::isnan(r.predicted_error_mm));
  const float far[3] = {-200, -1, 1e30f};
  const rig::InverseResult clamped = model.inverse(far, kLimits255);
  EXPECT_TRUE(clamped.clamped);
  EXPECT_EQ(clamped.digits[0], 0);
  EXPECT_EQ(clamped.digits[2], 255);
}

TEST(Model, RefinementReachesTheExactInverseOfThePolynomial) {
  const auto image = build_image(linear_plant(4, 0));
  const Model model(rig::ModelImage{image.data(), image.size()});
  ASSERT_TRUE(model.loaded());
  const float target[3] = {2.0f, -3.0f, 4.6f};  // exact: u = 60, 35, 73
  const rig::InverseResult r = model.inverse(target, kLimits255);
  EXPECT_EQ(r.digits[0], 60);
  EXPECT_EQ(r.digits[1], 35);
  EXPECT_EQ(r.digits[2], 73);
  EXPECT_FALSE(r.clamped);
  EXPECT_LT(r.predicted_error_mm, 0.01f);
  // Without iterations the order-1 inverse (4 digits/mm) stays where it starts: u = 48, 28, 58.4
  const auto start_only = build_image(linear_plant(0, 0));
  const rig::InverseResult s = Model(rig::ModelImage{start_only.data(), start_only.size()})
                                   .inverse(target, kLimits255);
  EXPECT_EQ(s.digits[0], 48);
  EXPECT_EQ(s.digits[2], 58);
  EXPECT_GT(s.predicted_error_mm, 2.0f);
}

// The same plant with an order-1 inverse ten times too steep (40 digits/mm: it leaves the box
// for any target off the tip at u = 0) and one anchor at u = (50, 50, 50), tip 0, whose local
// inverse is the plant's exact 5 digits/mm. No iterations, so the digits are the start itself.
ImageSpec anchored_plant(float half_step) {
  ImageSpec s = linear_plant(0, 0);
  s.gain = {40, 0, 0, 0, 40, 0, 0, 0, 40};
  s.anchors = {{ImageSpec::Anchor{{50, 50, 50}, {0, 0, 0}, {5, 0, 0, 0, 5, 0, 0, 0, 5}}}};
  s.anchor_steps = {half_step, half_step, half_step};
  return s;
}

TEST(Model, WhereTheOrder1InverseLeavesTheBoxTheNearestAnchorsNewtonEstimateStarts) {
  const float target[3] = {2.0f, -3.0f, 4.6f};  // exact: u = 60, 35, 73
  const auto anchored = build_image(anchored_plant(25));
  const rig::InverseResult r = Model(rig::ModelImage{anchored.data(), anchored.size()})
                                   .inverse(target, kLimits255);
  EXPECT_EQ(r.digits[0], 60);
  EXPECT_EQ(r.digits[1], 35);
  EXPECT_EQ(r.digits[2], 73);
  EXPECT_LT(r.predicted_error_mm, 0.01f);
  // each channel's Newton step is held within half the anchor spacing
  const auto near = build_image(anchored_plant(4));
  const rig::InverseResult held = Model(rig::ModelImage{near.data(), near.size()})
                                      .inverse(target, kLimits255);
  EXPECT_EQ(held.digits[0], 54);
  EXPECT_EQ(held.digits[1], 46);
  EXPECT_EQ(held.digits[2], 54);
  // without the anchor the start is the order-1 inverse clamped to the box: 100 on each channel
  ImageSpec none = anchored_plant(25);
  none.anchors.clear();
  const auto plain = build_image(none);
  const rig::InverseResult clamped = Model(rig::ModelImage{plain.data(), plain.size()})
                                         .inverse(target, kLimits255);
  EXPECT_EQ(clamped.digits[0], 100);
  EXPECT_EQ(clamped.digits[1], 100);
  EXPECT_TRUE(clamped.clamped);
  // an order-1 inverse inside the box starts as it is: the anchor is not consulted
  ImageSpec inside = anchored_plant(25);
  inside.gain = {4, 0, 0, 0, 4, 0, 0, 0, 4};
  const auto kept = build_image(inside);
  const rig::InverseResult order1 = Model(rig::ModelImage{kept.data(), kept.size()})
                                        .inverse(target, kLimits255);
  EXPECT_EQ(order1.digits[0], 48);
  EXPECT_EQ(order1.digits[2], 58);
}

// Two clusters split along x0 (centroids x0 = -0.5 and +0.5) on one leaf listing both. Cluster
// 0's polynomial is the plant tip = 10 x; cluster 1's region is 2 mm further along x0 (tip_0 =
// 10 x0 + 2). For s = (6, 0, 0) both refine to a perfect fit of their own polynomial: cluster
// 0 at x0 = 0.6 (u0 = 80), which lies in cluster 1's region, cluster 1 at x0 = 0.4 (u0 = 70).
TEST(Model, ACandidateIsJudgedByThePolynomialOfTheRegionItLandsIn) {
  ImageSpec s;
  s.refine_order = 1;
  s.clusters = 2;
  s.candidates = 2;
  s.iterations = 2;
  s.leaves = {0, 1};
  s.gain = {5, 0, 0, 0, 5, 0, 0, 0, 5, 5, 0, 0, 0, 5, 0, 0, 0, 5};  // exact order-1 inverses
  s.offset = {-10, -10, -10, -8, -10, -10};
  s.lower = {0, 0, 0, 0, 0, 0};
  s.upper = {100, 100, 100, 100, 100, 100};
  s.scaling = {0.02f, 0.02f, 0.02f, -1, -1, -1, 50, 50, 50, 50, 50, 50};
  s.centroids = {-2048, 0, 0, 2048, 0, 0};  // x0 = -0.5, +0.5
  s.weights = {0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10,   // cluster 0
               2, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10};  // cluster 1
  const auto image = build_image(s);
  const Model model(rig::ModelImage{image.data(), image.size()});
  ASSERT_TRUE(model.loaded());
  const float target[3] = {6, 0, 0};
  const rig::InverseResult r = model.inverse(target, kLimits255);
  EXPECT_EQ(r.cluster, 1);  // judged by its own region, cluster 0's answer misses by 2 mm
  EXPECT_EQ(r.digits[0], 70);
  EXPECT_EQ(r.digits[1], 50);
  EXPECT_LT(r.predicted_error_mm, 0.01f);
  // Where cluster 0's solution stays in its own region, the first candidate keeps it.
  const float near[3] = {-4, 0, 0};  // cluster 0: x0 = -0.4 (u0 = 30); cluster 1: x0 = -0.6
  const rig::InverseResult kept = model.inverse(near, kLimits255);
  EXPECT_EQ(kept.cluster, 0);
  EXPECT_EQ(kept.digits[0], 30);
}

TEST(Model, QuantisationPicksTheBestNeighbourUnderTheModel) {
  // u* = 50 (s / 10 + 1): s = 0.93 mm gives 54.65, s = -0.97 gives 45.15; plain rounding and
  // the best neighbour agree here, so the digits are those, and the predicted error is the
  // distance of the chosen digits' tip.
  const auto image = build_image(linear_plant(8, rig::kFlagQuantize));
  const Model model(rig::ModelImage{image.data(), image.size()});
  ASSERT_TRUE(model.quantizes());
  const float target[3] = {0.93f, -0.97f, 0.0f};
  const rig::InverseResult r = model.inverse(target, kLimits255);
  EXPECT_EQ(r.digits[0], 55);
  EXPECT_EQ(r.digits[1], 45);
  EXPECT_EQ(r.digits[2], 50);
  // tip of (55, 45, 50): (1.0, -1.0, 0.0) mm: 0.07 and 0.03 mm off
  EXPECT_NEAR(r.predicted_error_mm, std::sqrt(0.07f * 0.07f + 0.03f * 0.03f), 1e-3f);
}

TEST(Model, TheBoardLimitsBoundTheRefinedInverse) {
  const auto image = build_image(linear_plant(8, rig::kFlagQuantize));
  const Model model(rig::ModelImage{image.data(), image.size()});
  const float target[3] = {8.0f, 8.0f, 8.0f};  // exact inverse: u = 90
  const rig::InverseResult r = model.inverse(target, kLimits82);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(r.digits[c], 82);
  EXPECT_TRUE(r.clamped);
  EXPECT_NEAR(r.predicted_error_mm, std::sqrt(3.0f) * 1.6f, 1e-3f);  // tip 6.4 mm per axis
  const uint8_t zero[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  const rig::InverseResult vented = model.inverse(target, zero);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(vented.digits[c], 0);
}

TEST(Model, FarAndHugeTargetsGiveBoundedDigits) {
  const auto image = build_image(linear_plant(32, rig::kFlagQuantize));
  const Model model(rig::ModelImage{image.data(), image.size()});
  const float targets[][3] = {{1e30f, -1e30f, 3e38f}, {-3e38f, 0, 0}, {1e-40f, 0, 5e37f}};
  for (const auto& t : targets) {
    const rig::InverseResult r = model.inverse(t, kLimits82);
    for (int c = 0; c < 3; ++c) EXPECT_LE(r.digits[c], 82);
    EXPECT_TRUE(r.clamped);
  }
}

// Every native evaluation runs under rig::EigenHeapForbidden (Model::inverse): this shows the
// guard is live in this build, NDEBUG or not, so the model tests and the 10,000-target agreement
// runs (tools/model_eval, the virtual Due) would abort on any Eigen allocation.
TEST(ModelHeap, AnEigenAllocationWhileTheGuardLivesAborts) {
  EXPECT_DEATH(
      {
        const rig::EigenHeapForbidden no_heap;
        Eigen::MatrixXf heap_backed(40, 40);
        heap_backed.setZero();
      },
      "heap allocation is forbidden");
  Eigen::MatrixXf outside_the_guard(4, 4);  // allowed again once it is gone
  outside_the_guard.setZero();
  EXPECT_EQ(outside_the_guard.sum(), 0.0f);
}

// A linear plant of `channels` inputs: input i moves tip coordinate i % 3 by 10 mm per scaled
// unit (x = u / 50 - 1); the order-1 inverse is off, so the refinement solves a system.
ImageSpec linear_plant_of(uint8_t channels) {
  ImageSpec s;
  s.channels = channels;
  s.refine_order = 1;
  s.iterations = 4;
  s.flags = rig::kFlagQuantize;
  s.gain.assign(size_t{channels} * 3, 0.0f);
  s.weights.assign(size_t{rig::term_count(channels, 1)} * 3, 0.0f);
  s.scaling.assign(size_t{channels} * 4, 0.0f);
  const float scaling[4] = {0.02f, -1.0f, 50.0f, 50.0f};  // gain, offset, ugain, uoffset
  for (uint8_t i = 0; i < channels; ++i) {
    s.gain[3 * i + i % 3] = 4.0f;
    s.weights[3 * (1 + i) + i % 3] = 10.0f;
    for (int part = 0; part < 4; ++part) s.scaling[part * channels + i] = scaling[part];
  }
  s.offset = {-10, -10, -10};
  s.lower.assign(channels, 0.0f);
  s.upper.assign(channels, 100.0f);
  s.centroids.assign(channels, 0);
  return s;
}

TEST(ModelHeap, TheRefinedInverseOfEveryChannelCountRunsUnderTheGuard) {
  for (uint8_t channels : {1, 3, 5, 8}) {
    const auto image = build_image(linear_plant_of(channels));
    const Model model(rig::ModelImage{image.data(), image.size()});
    ASSERT_TRUE(model.loaded()) << int(channels);
    const float target[3] = {3.0f, -2.0f, 1.0f};
    const rig::InverseResult r = model.inverse(target, kLimits82);  // aborts on an allocation
    EXPECT_FALSE(std::isnan(r.predicted_error_mm)) << int(channels);
  }
}

}  // namespace
