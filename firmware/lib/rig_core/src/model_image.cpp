#include "rig/model_image.hpp"

#include <cmath>
#include <cstring>

#include "rig/crc32.hpp"

namespace rig {
namespace {

uint16_t u16_at(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t u32_at(const uint8_t* p) {
  return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}
size_t aligned4(size_t bytes) { return (bytes + 3) & ~size_t{3}; }

bool finite(float value) { return value - value == 0.0f; }  // false for inf and NaN

bool all_finite(F32Array values, size_t count) {
  for (size_t i = 0; i < count; ++i) {
    if (!finite(values[i])) return false;
  }
  return true;
}

// Byte offsets of the sections for the given counts (see the header comment).
struct Layout {
  size_t nodes, leaves, gain, offset, lower, upper, scaling, centroids, exponents, weights,
      anchor_starts, anchor_steps, anchors, end;
};

Layout layout_for(uint8_t channels, uint8_t order, uint16_t clusters, uint16_t internal,
                  uint8_t candidates, uint16_t anchors) {
  const size_t n = channels;
  const size_t k = clusters;
  const bool refined = order > 0;
  Layout l{};
  l.nodes = kModelImageHeaderSize;
  l.leaves = l.nodes + sizeof(TreeNode) * internal;
  l.gain = l.leaves + aligned4(size_t(internal + 1) * candidates);
  l.offset = l.gain + 4 * k * n * 3;
  l.lower = l.offset + 4 * k * 3;
  l.upper = l.lower + 4 * k * n;
  l.scaling = l.upper + 4 * k * n;
  l.centroids = l.scaling + (refined ? 4 * 4 * n : 0);
  l.exponents = l.centroids + (refined ? aligned4(2 * k * n) : 0);
  l.weights = l.exponents + (refined ? aligned4(k) : 0);
  l.anchor_starts = l.weights + (refined ? 4 * k * term_count(channels, order) * 3 : 0);
  l.anchor_steps = l.anchor_starts + (refined ? aligned4(2 * (k + 1)) : 0);
  l.anchors = l.anchor_steps + (refined ? 4 * k * n : 0);
  l.end = l.anchors + aligned4(size_t{anchors} * ModelTables::anchor_record_size_for(channels));
  return l;
}

bool zero_bytes(const uint8_t* data, size_t from, size_t to) {
  for (size_t i = from; i < to; ++i) {
    if (data[i] != 0) return false;
  }
  return true;
}

int32_t i32_at(const uint8_t* p) { return static_cast<int32_t>(u32_at(p)); }

// The refinement's tables: fixed-point weights in range, every cluster's box inside the scaled
// range the integer polynomial holds, anchors inside their cluster's range, in order.
ModelCheck check_refinement(const ModelTables& t) {
  const size_t n = t.channel_count;
  const size_t k = t.cluster_count;
  const F32Array gain = t.scaling;
  const F32Array offset = t.scaling + n;
  for (size_t c = 0; c < k; ++c) {
    if (t.weight_exponents[c] > kMaxWeightExponent) return ModelCheck::kCoefficients;
    for (size_t i = 0; i < n; ++i) {
      // as the inverse scales its box (x = u * gain + offset, increasing in u)
      const float x_lo = t.lower[c * n + i] * gain[i] + offset[i];
      const float x_hi = t.upper[c * n + i] * gain[i] + offset[i];
      if (!(x_lo >= -kMaxScaledInput) || !(x_hi <= kMaxScaledInput)) return ModelCheck::kCoefficients;
      const float step = t.anchor_steps[c * n + i];
      if (!finite(step) || !(step >= 0.0f)) return ModelCheck::kCoefficients;
    }
  }
  for (size_t i = 0; i < k * t.term_count * 3; ++i) {
    const int32_t w = i32_at(t.weights + 4 * i);
    if (w <= -kWeightLimit || w >= kWeightLimit) return ModelCheck::kCoefficients;
  }
  if (t.tip_exponent > kMaxAnchorExponent || t.gain_exponent > kMaxAnchorExponent ||
      t.anchor_start(0) != 0 || t.anchor_start(k) != t.anchor_count) {
    return ModelCheck::kOptions;
  }
  for (size_t c = 0; c < k; ++c) {
    const uint16_t first = t.anchor_start(c);
    const uint16_t end = t.anchor_start(c + 1);
    if (end < first || end - first > kMaxClusterAnchors) return ModelCheck::kOptions;
    // the whole digits of the cluster's range (0 <= lower <= upper <= 255, checked above)
    uint8_t lowest[kMaxChannels], highest[kMaxChannels];
    for (size_t i = 0; i < n; ++i) {
      lowest[i] = static_cast<uint8_t>(std::ceil(t.lower[c * n + i]));
      highest[i] = static_cast<uint8_t>(std::floor(t.upper[c * n + i]));
    }
    for (uint16_t a = first; a < end; ++a) {
      const uint8_t* record = t.anchors + size_t{a} * t.anchor_record_size();
      for (size_t i = 0; i < n; ++i) {
        if (record[i] < lowest[i] || record[i] > highest[i]) return ModelCheck::kBounds;
      }
      if (n % 2 && record[n] != 0) return ModelCheck::kHeader;  // padding is zero
    }
  }
  return ModelCheck::kOk;
}

ModelCheck check_tree(const ModelTables& t) {
  for (uint32_t i = 0; i < t.internal_count; ++i) {
    const TreeNode node = t.node(i);
    if ((node.left_feature >> 14) > 2) return ModelCheck::kTree;
    const uint16_t left = node.left_feature & TreeNode::kLeftMask;
    if (left == TreeNode::kLeftIsNext) {
      if (i + 1 >= t.internal_count) return ModelCheck::kTree;
    } else if (left >= t.leaf_count) {
      return ModelCheck::kTree;
    }
    if (node.right & TreeNode::kRightLeaf) {
      if ((node.right & ~TreeNode::kRightLeaf) >= t.leaf_count) return ModelCheck::kTree;
    } else if (node.right <= i || node.right >= t.internal_count) {
      return ModelCheck::kTree;  // children only point forward: every walk ends
    }
  }
  // Each leaf: its first candidate is the tree's class; the others are distinct clusters, then
  // only padding.
  for (uint32_t leaf = 0; leaf < t.leaf_count; ++leaf) {
    const uint8_t* row = t.leaves + size_t(leaf) * t.candidates;
    bool padding = false;
    for (uint8_t c = 0; c < t.candidates; ++c) {
      if (row[c] == kNoCandidate) {
        if (c == 0) return ModelCheck::kTree;
        padding = true;
        continue;
      }
      if (padding || row[c] >= t.cluster_count) return ModelCheck::kTree;
      for (uint8_t earlier = 0; earlier < c; ++earlier) {
        if (row[earlier] == row[c]) return ModelCheck::kTree;
      }
    }
  }
  return ModelCheck::kOk;
}

}  // namespace

uint16_t term_count(uint8_t inputs, uint8_t order) {
  // C(n + i - 1, i) for i = 1..order, built up as a running product of small integers.
  uint32_t total = 1;
  uint32_t combinations = 1;
  for (uint32_t i = 1; i <= order; ++i) {
    combinations = combinations * (inputs + i - 1) / i;
    total += combinations;
  }
  return static_cast<uint16_t>(total);
}

ModelCheck parse_model_image(const uint8_t* data, size_t length, ModelTables* tables) {
  if (data == nullptr || length < kModelImageHeaderSize) return ModelCheck::kHeader;
  if (length > kModelCapacity) return ModelCheck::kTooLarge;
  if (u32_at(data) != kModelImageMagic || u32_at(data + 8) != length ||
      u16_at(data + 12) != kModelImageVersion || u16_at(data + 14) != kModelImageHeaderSize ||
      !zero_bytes(data, 47, kModelImageHeaderSize)) {
    return ModelCheck::kHeader;
  }
  if (crc32(data + 8, length - 8) != u32_at(data + 4)) return ModelCheck::kCrc;

  ModelTables t;
  t.id = data + 16;
  t.channel_count = data[32];
  t.refine_order = data[33];
  t.cluster_count = u16_at(data + 34);
  t.internal_count = u16_at(data + 36);
  t.leaf_count = static_cast<uint16_t>(t.internal_count + 1);
  t.candidates = data[38];
  t.refine_iterations = data[39];
  t.flags = data[40];
  t.term_count = u16_at(data + 42);
  t.tip_exponent = data[41];
  t.anchor_count = u16_at(data + 44);
  t.gain_exponent = data[46];
  if (t.channel_count == 0 || t.channel_count > kMaxChannels) return ModelCheck::kChannels;
  if (t.cluster_count == 0 || t.cluster_count > kMaxModelClusters) return ModelCheck::kClusters;
  if (t.internal_count >= kMaxTreeLeaves) return ModelCheck::kTree;
  if (t.refine_order > kMaxRefineOrder || t.candidates == 0 || t.candidates > kMaxCandidates ||
      t.refine_iterations > kMaxRefineIterations || (t.flags & ~(kFlagQuantize | kFlagSelectMin)) ||
      t.term_count != (t.refine_order > 0 ? term_count(t.channel_count, t.refine_order) : 0) ||
      (t.refine_order == 0 && (t.tip_exponent != 0 || t.anchor_count != 0 || t.gain_exponent != 0))) {
    return ModelCheck::kOptions;
  }
  const Layout l = layout_for(t.channel_count, t.refine_order, t.cluster_count, t.internal_count,
                              t.candidates, t.anchor_count);
  if (l.end != length) return ModelCheck::kHeader;
  t.nodes = data + l.nodes;
  t.leaves = data + l.leaves;
  for (size_t i = size_t(t.leaf_count) * t.candidates; i < l.gain - l.leaves; ++i) {
    if (t.leaves[i] != 0) return ModelCheck::kHeader;  // alignment padding is zero
  }
  t.gain = F32Array(data + l.gain);
  t.offset = F32Array(data + l.offset);
  t.lower = F32Array(data + l.lower);
  t.upper = F32Array(data + l.upper);
  if (t.refine_order > 0) {
    const size_t k = t.cluster_count;
    t.scaling = F32Array(data + l.scaling);
    t.centroids = data + l.centroids;
    t.weight_exponents = data + l.exponents;
    t.weights = data + l.weights;
    t.anchor_starts = data + l.anchor_starts;
    t.anchor_steps = F32Array(data + l.anchor_steps);
    t.anchors = data + l.anchors;
    // alignment padding is zero
    if (!zero_bytes(data, l.centroids + 2 * k * t.channel_count, l.exponents) ||
        !zero_bytes(data, l.exponents + k, l.weights) ||
        !zero_bytes(data, l.anchor_starts + 2 * (k + 1), l.anchor_steps) ||
        !zero_bytes(data, l.anchors + size_t{t.anchor_count} * t.anchor_record_size(), l.end)) {
      return ModelCheck::kHeader;
    }
  }

  const ModelCheck tree = check_tree(t);
  if (tree != ModelCheck::kOk) return tree;
  const size_t n = t.channel_count;
  const size_t k = t.cluster_count;
  for (size_t i = 0; i < k * n; ++i) {
    const float lo = t.lower[i];
    const float hi = t.upper[i];
    if (!finite(lo) || !finite(hi) || !(lo >= 0.0f) || !(hi <= 255.0f) || !(lo <= hi)) {
      return ModelCheck::kBounds;
    }
  }
  if (!all_finite(t.gain, k * n * 3) || !all_finite(t.offset, k * 3) ||
      (t.refine_order > 0 && !all_finite(t.scaling, 4 * n))) {
    return ModelCheck::kCoefficients;
  }
  if (t.refine_order > 0) {
    for (size_t i = 0; i < n; ++i) {
      if (!(t.scaling[i] >= 0.0f)) return ModelCheck::kCoefficients;  // increasing maps
    }
    const ModelCheck refinement = check_refinement(t);
    if (refinement != ModelCheck::kOk) return refinement;
  }
  *tables = t;
  return ModelCheck::kOk;
}

}  // namespace rig
