// On-board model evaluation: a decision tree picks the cluster of a target tip position,
// the cluster's affine inverse (thesis eq. 2.37, alpha = W^+ (s_d - omega)) gives the valve
// inputs, clamped to the cluster's input bounds and rounded to digits.
//
// The model is a view over plain POD tables (ModelTables): the generated default model lives
// in flash (firmware/model/), a later chunked upload can fill the same layout in a RAM arena.
// Nothing here allocates.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig/config.hpp"

namespace rig {

// One internal node of the tree, preorder: the left child is the next node (index + 1) unless
// `left` holds a leaf; `right` is the index of the right child unless its high bit marks a leaf.
// The split `x[feature] <= threshold` is compiled to `float_order_key(x[feature]) <=
// threshold_key`, where threshold_key is the key of the largest float32 not above scikit-learn's
// float64 threshold: for every float32 x, x <= t64 exactly when key(x) <= key(t32), so the walk
// is integer compares only and agrees with DecisionTreeClassifier.predict at the boundaries.
struct TreeNode {
  static constexpr uint16_t kRightLeaf = 0x8000;  // right: leaf flag | class
  static constexpr uint8_t kLeftIsNext = 0xFF;    // left: next node is the left child

  int32_t threshold_key;
  uint16_t right;
  uint8_t feature;  // 0, 1, 2: x, y, z in mm
  uint8_t left;     // kLeftIsNext, or the class of the left leaf
};
static_assert(sizeof(TreeNode) == 8, "TreeNode is packed by hand into 8 bytes");

// Clusters are numbered by a byte in the left-leaf encoding (0xFF is the marker).
constexpr uint16_t kMaxModelClusters = 255;

// Everything a model is, as arrays. Cluster k's tables start at k * channel_count * 3 (gain,
// row-major N x 3), k * 3 (offset) and k * channel_count (lower, upper).
struct ModelTables {
  const uint8_t* id;          // 16 bytes: content hash of the model the tables came from
  uint8_t channel_count;      // N, 1..kMaxChannels
  uint16_t cluster_count;     // 1..kMaxModelClusters
  uint16_t tree_node_count;   // scikit-learn's node count (internal nodes + leaves)
  uint16_t internal_count;    // entries in `nodes`; 0 means the tree is one leaf
  uint8_t root_class;         // the class when internal_count == 0
  const TreeNode* nodes;
  const float* gain;          // A = W^+ per cluster, digits per mm
  const float* offset;        // omega per cluster, mm
  const float* lower;         // input bounds per cluster and channel, digits (0..255)
  const float* upper;
};

constexpr size_t kModelIdSize = 16;

enum class ModelCheck : uint8_t {
  kOk = 0,
  kMissingArray,       // a pointer is null
  kBadChannelCount,    // 0 or above kMaxChannels
  kBadClusterCount,    // 0 or above kMaxModelClusters
  kBadNodeCount,       // tree_node_count != 2 * internal_count + 1
  kBadFeature,         // a split on a feature other than 0..2
  kBadChild,           // a child index that does not point forward inside the table
  kBadClass,           // a leaf class >= cluster_count
  kBadBounds,          // lower > upper, outside 0..255, or not finite
  kBadCoefficient,     // a gain or offset that is not finite
};

// Checks that walking and evaluating the tables cannot go out of bounds or loop: every child
// index points forward, every class and feature is in range. The walk relies on this.
ModelCheck check_tables(const ModelTables& tables);

// The order-preserving integer key of a float32: a <= b exactly when key(a) <= key(b) for
// non-NaN a, b; -0.0 and +0.0 share the key 0. A NaN with the sign bit clear sorts above
// +inf, one with it set below -inf: NaN targets are rejected by the caller (the dispatcher
// refuses a SetTarget with a non-finite coordinate), so the tree never decides on NaN.
inline int32_t float_order_key(float value) {
  uint32_t bits;
  __builtin_memcpy(&bits, &value, sizeof bits);
  const int32_t magnitude = static_cast<int32_t>(bits & 0x7FFFFFFFu);
  const int32_t negative = -static_cast<int32_t>(bits >> 31);  // 0 or all ones
  return (magnitude ^ negative) - negative;  // sign-magnitude to two's complement
}

struct InverseResult {
  uint8_t cluster;
  uint8_t digits[kMaxChannels];  // channels >= channel_count are 0
  bool clamped;                  // at least one channel was clamped to the cluster's bounds
};

class Model {
 public:
  Model() = default;  // not loaded
  // Views `tables` if check_tables accepts them; otherwise the model stays not loaded. The
  // tables must outlive the model.
  explicit Model(const ModelTables* tables);

  bool loaded() const { return tables_ != nullptr; }
  uint8_t channel_count() const;
  const uint8_t* id() const;  // 16 bytes, or nullptr when not loaded
  uint16_t cluster_count() const;
  uint16_t tree_node_count() const;

  // Tree walk only: the cluster of a finite target (mm). Requires loaded().
  uint8_t predict_cluster(const float target_mm[3]) const;
  // The whole inverse: tree -> cluster -> affine -> clamp to the cluster's bounds -> round
  // half away from zero. Requires loaded() and a finite target. Safety limits (per-channel
  // max digits) are applied afterwards by the supervisor, not here.
  InverseResult inverse(const float target_mm[3]) const;

 private:
  const ModelTables* tables_ = nullptr;
};

// The model generated into firmware/model/ and linked into every build.
const Model& default_model();

}  // namespace rig
