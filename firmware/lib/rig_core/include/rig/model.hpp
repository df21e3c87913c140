// On-board model evaluation: the inverse of a tip target (mm) to valve digits, from a checked
// model image (rig/model_image.hpp). The polynomial is exact integer arithmetic on fixed-point
// weights; every other step runs in float32 on Eigen in a fixed order of operations, so the
// host's reference (host.board_model.reference) computes the same digits bit for bit.
//
//   1. candidates: the tree's leaf for the target lists up to `candidates` clusters (its class
//      first); with the select-min flag every cluster is a candidate.
//   2. each candidate's start: its order-1 inverse (thesis eq. 2.37, u = A (s - omega)); where
//      that leaves its box (the cluster's trained input range and the board's max digits), the
//      Newton estimate of its anchor whose tip is nearest the target (the anchor's digits plus
//      its local inverse times the tip difference, held within half the anchor spacing), which
//      lies near the solution where the clamped order-1 inverse can lie far from it. Clamped
//      to the box, then at most `refine_iterations` projected Levenberg-Marquardt steps on the
//      candidate's polynomial (eq. 2.30) inside the box.
//   3. judging: each candidate's solution is scored by the polynomial of the cluster whose
//      k-means centroid is nearest it (how the host's forward model assigns inputs), not by
//      its own, which extrapolates beyond its region; the best wins (the first on a tie).
//   4. digits: with the quantize flag (N <= kMaxQuantizeChannels) the best of the 2^N floor /
//      ceil neighbours of the continuous solution, scored by the polynomial linearised there
//      (within one digit its curvature moves the tip by hundredths of a millimetre); else
//      rounding half away from zero.
// A model with refine order 0 is the order-1 inverse of the tree's class only, clamped to the
// cluster's range and rounded. Nothing here allocates; every loop has a fixed bound.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rig/config.hpp"
#include "rig/model_image.hpp"

namespace rig {

// The order-preserving integer key of a float32: a <= b exactly when key(a) <= key(b) for
// non-NaN a, b; -0.0 and +0.0 share the key 0. NaN targets are rejected by the caller (the
// dispatcher refuses a SetTarget with a non-finite coordinate), so the tree never decides on
// NaN.
inline int32_t float_order_key(float value) {
  uint32_t bits;
  __builtin_memcpy(&bits, &value, sizeof bits);
  const int32_t magnitude = static_cast<int32_t>(bits & 0x7FFFFFFFu);
  const int32_t negative = -static_cast<int32_t>(bits >> 31);  // 0 or all ones
  return (magnitude ^ negative) - negative;  // sign-magnitude to two's complement
}

// The refinement's numerics, which the host's float32 reference (host.board_model.reference)
// follows bit for bit: Levenberg-Marquardt damping, its updates and bounds.
constexpr float kInitialDamping = 1e-3f;
constexpr float kDampingDown = 0.1f;
constexpr float kDampingUp = 10.0f;
constexpr float kMaxDamping = 1e8f;
constexpr float kDiagonalFloor = 1e-6f;  // keeps the damped system positive definite
// Refinement ends after an accepted step that gained less than this part of the squared
// error, or once the error is below 0.01 mm: a digit moves the tip by over a millimetre, so
// polishing further changes no digit.
constexpr float kRelativeTolerance = 1e-3f;
constexpr float kSmallCost = 1e-4f;  // mm^2
// A cost above this (NaN: a polynomial overflowing on a far target) counts as infinite, so
// every comparison of costs is total.
constexpr float kMaxOrderableCost = 3.4e38f;

// Most polynomial terms the board evaluates (8 inputs, order 3) and derivative entries.
constexpr uint16_t kMaxTerms = 165;
constexpr uint16_t kMaxDerivativeEntries = kMaxTerms * kMaxRefineOrder;

// The monomial structure of the basis of `inputs` variables up to `order`, in the host's term
// order (constant first, by total degree, exponent tuples with the first entry descending).
// monomial[t] = monomial[parent[t]] * x[var[t]], var[t] being the lowest variable of term t;
// d monomial[term] / d x[var] = power * monomial[lowered] for each derivative entry.
struct Basis {
  struct Derivative {
    uint8_t term, var, lowered, power;
  };
  uint8_t inputs = 0;
  uint8_t order = 0;
  uint16_t terms = 0;
  uint16_t derivative_count = 0;
  uint8_t parent[kMaxTerms] = {};
  uint8_t var[kMaxTerms] = {};
  Derivative derivatives[kMaxDerivativeEntries] = {};

  // False when (inputs, order) exceeds the bounds above.
  bool build(uint8_t inputs, uint8_t order);
};

struct InverseResult {
  uint8_t cluster = 0;
  uint8_t digits[kMaxChannels] = {};  // channels >= channel_count are 0
  bool clamped = false;       // a bound of the box stopped the inverse short of the target
  float predicted_error_mm = 0.0f;  // the model's tip at these digits to the target (NaN: order 0)
};

class Model {
 public:
  Model() = default;  // not loaded
  // Views the image's tables if parse_model_image accepts them; `check` (optional) receives
  // its verdict. The image must outlive the model.
  explicit Model(const ModelImage& image, ModelCheck* check = nullptr);

  bool loaded() const { return loaded_; }
  const ModelTables& tables() const { return tables_; }
  uint8_t channel_count() const { return loaded_ ? tables_.channel_count : 0; }
  const uint8_t* id() const { return loaded_ ? tables_.id : nullptr; }
  uint16_t cluster_count() const { return loaded_ ? tables_.cluster_count : 0; }
  uint16_t tree_node_count() const;  // scikit-learn's count: internal nodes + leaves
  bool quantizes() const;            // quantisation-aware digits will be used

  // Tree walk only: the leaf of a finite target (mm) and its class. Require loaded().
  uint16_t leaf_of(const float target_mm[3]) const;
  uint8_t predict_cluster(const float target_mm[3]) const;
  // The whole inverse (see the file comment). `max_digit` holds the board's per-channel limits;
  // the result never exceeds them for a refined model (an order-0 model leaves that to the
  // safety supervisor, as the plain clamp always did). Requires loaded() and a finite target.
  InverseResult inverse(const float target_mm[3], const uint8_t* max_digit) const;

 private:
  InverseResult inverse_order1(const float target_mm[3]) const;

  ModelTables tables_{};
  Basis basis_{};
  bool loaded_ = false;
};

}  // namespace rig
