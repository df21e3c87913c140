#include "rig/model.hpp"

#include <Eigen/Core>

namespace rig {

namespace {

// The channel count is a runtime value from the tables (the shipped module has 3, the rig
// supports up to kMaxChannels), so the matrices have a dynamic row count with a fixed maximum:
// storage stays on the stack with a compile-time bound, nothing allocates. lazyProduct keeps
// the product coefficient-wise instead of pulling in Eigen's general matrix-vector kernel.
using Gain = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor, kMaxChannels, 3>;
using Inputs = Eigen::Matrix<float, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxChannels, 1>;
using Vec3 = Eigen::Matrix<float, 3, 1>;

bool finite(float value) { return value - value == 0.0f; }  // false for inf and NaN

bool all_finite(const float* values, size_t count) {
  for (size_t i = 0; i < count; ++i) {
    if (!finite(values[i])) return false;
  }
  return true;
}

uint32_t float_bits(float value) {
  uint32_t bits;
  __builtin_memcpy(&bits, &value, sizeof bits);
  return bits;
}

// Clamps value to [lower, upper] (0 <= lower <= upper <= 255, checked at load) and rounds half
// away from zero, on the float bit patterns: the M3 has no FPU, and integer compares and shifts
// cost a fraction of soft-float compares and conversions. A NaN (not expected: targets are
// finite, but a huge one can overflow) lands on the lower bound.
uint8_t clamp_round(float value, float lower, float upper, bool& clamped) {
  int32_t key = float_order_key(value);
  const int32_t lower_key = float_order_key(lower);
  const int32_t upper_key = float_order_key(upper);
  if ((float_bits(value) & 0x7FFFFFFFu) > 0x7F800000u || key < lower_key) {
    key = lower_key;
    clamped = true;
  } else if (key > upper_key) {
    key = upper_key;
    clamped = true;
  }
  // key is now the bit pattern of a float in [0, 255]: value = mantissa * 2^-shift.
  const uint32_t bits = static_cast<uint32_t>(key);
  const uint32_t shift = 150u - (bits >> 23);  // 16 (value >= 128) .. 150 (value 0)
  if (shift > 24) return 0;                     // value < 0.5
  const uint32_t mantissa = (bits & 0x7FFFFFu) | 0x800000u;
  return static_cast<uint8_t>((mantissa + (1u << (shift - 1))) >> shift);
}

}  // namespace

ModelCheck check_tables(const ModelTables& t) {
  if (t.id == nullptr || t.gain == nullptr || t.offset == nullptr || t.lower == nullptr ||
      t.upper == nullptr || (t.internal_count > 0 && t.nodes == nullptr)) {
    return ModelCheck::kMissingArray;
  }
  if (t.channel_count == 0 || t.channel_count > kMaxChannels) return ModelCheck::kBadChannelCount;
  if (t.cluster_count == 0 || t.cluster_count > kMaxModelClusters) {
    return ModelCheck::kBadClusterCount;
  }
  if (t.tree_node_count != 2u * t.internal_count + 1u) return ModelCheck::kBadNodeCount;
  if (t.internal_count == 0 && t.root_class >= t.cluster_count) return ModelCheck::kBadClass;
  for (uint32_t i = 0; i < t.internal_count; ++i) {
    const TreeNode& node = t.nodes[i];
    if (node.feature > 2) return ModelCheck::kBadFeature;
    if (node.left == TreeNode::kLeftIsNext) {
      if (i + 1 >= t.internal_count) return ModelCheck::kBadChild;
    } else if (node.left >= t.cluster_count) {
      return ModelCheck::kBadClass;
    }
    if (node.right & TreeNode::kRightLeaf) {
      if ((node.right & ~TreeNode::kRightLeaf) >= t.cluster_count) return ModelCheck::kBadClass;
    } else if (node.right <= i || node.right >= t.internal_count) {
      return ModelCheck::kBadChild;
    }
  }
  const size_t channels = t.channel_count;
  const size_t clusters = t.cluster_count;
  if (!all_finite(t.gain, clusters * channels * 3) || !all_finite(t.offset, clusters * 3)) {
    return ModelCheck::kBadCoefficient;
  }
  for (size_t i = 0; i < clusters * channels; ++i) {
    const float lo = t.lower[i];
    const float hi = t.upper[i];
    if (!finite(lo) || !finite(hi) || !(lo >= 0.0f) || !(hi <= 255.0f) || !(lo <= hi)) {
      return ModelCheck::kBadBounds;
    }
  }
  return ModelCheck::kOk;
}

Model::Model(const ModelTables* tables)
    : tables_(tables != nullptr && check_tables(*tables) == ModelCheck::kOk ? tables : nullptr) {}

uint8_t Model::channel_count() const { return loaded() ? tables_->channel_count : 0; }
const uint8_t* Model::id() const { return loaded() ? tables_->id : nullptr; }
uint16_t Model::cluster_count() const { return loaded() ? tables_->cluster_count : 0; }
uint16_t Model::tree_node_count() const { return loaded() ? tables_->tree_node_count : 0; }

uint8_t Model::predict_cluster(const float target_mm[3]) const {
  const ModelTables& t = *tables_;
  if (t.internal_count == 0) return t.root_class;
  const int32_t key[3] = {float_order_key(target_mm[0]), float_order_key(target_mm[1]),
                          float_order_key(target_mm[2])};
  // check_tables guarantees every step moves forward inside the table, so this ends.
  const TreeNode* node = t.nodes;
  for (;;) {
    if (key[node->feature] <= node->threshold_key) {
      if (node->left != TreeNode::kLeftIsNext) return node->left;
      ++node;
    } else {
      if (node->right & TreeNode::kRightLeaf) {
        return static_cast<uint8_t>(node->right & ~TreeNode::kRightLeaf);
      }
      node = t.nodes + node->right;
    }
  }
}

InverseResult Model::inverse(const float target_mm[3]) const {
  InverseResult result{};
  if (!loaded()) return result;
  const ModelTables& t = *tables_;
  const uint8_t cluster = predict_cluster(target_mm);
  const Eigen::Index channels = t.channel_count;
  const Eigen::Map<const Gain> gain(t.gain + size_t{cluster} * channels * 3, channels, 3);
  const Eigen::Map<const Vec3> offset(t.offset + size_t{cluster} * 3);
  const Eigen::Map<const Vec3> target(target_mm);
  const Inputs alpha = gain.lazyProduct(target - offset);  // eq. 2.37

  const float* lower = t.lower + size_t{cluster} * channels;
  const float* upper = t.upper + size_t{cluster} * channels;
  result.cluster = cluster;
  for (Eigen::Index i = 0; i < channels; ++i) {
    result.digits[i] = clamp_round(alpha[i], lower[i], upper[i], result.clamped);
  }
  return result;
}

}  // namespace rig
