#include "rig/model.hpp"

#include <cmath>

#include "rig/eigen.hpp"

namespace rig {
namespace {

// Every matrix has a fixed size or a fixed maximum size (storage for the largest, the size set
// at run time), so nothing is allocated. Sums follow Eigen's order, which the host reference
// mirrors: a coefficient-based product (lazyProduct) over a fixed inner size of 3 adds pairwise,
// a + (b + c) (Eigen unrolls the sum by halves), over a run-time inner size in index order from
// the first product; LDLT's own products and solves as documented in host.board_model.reference.
// The polynomial itself is integer arithmetic (rig/model_image.hpp), exact in any order.
using Eigen::Dynamic;
using Vec3 = Eigen::Vector3f;
using VecN = Eigen::Matrix<float, Dynamic, 1, Eigen::ColMajor, kMaxChannels, 1>;
using MatN = Eigen::Matrix<float, Dynamic, Dynamic, Eigen::ColMajor, kMaxChannels, kMaxChannels>;
using Jacobian = Eigen::Matrix<float, 3, Dynamic, Eigen::ColMajor, 3, kMaxChannels>;
using Monomials = Eigen::Matrix<int32_t, Dynamic, 1, Eigen::ColMajor, kMaxTerms, 1>;  // Q28
using Weights = Eigen::Matrix<int32_t, Dynamic, 3, Eigen::RowMajor, kMaxTerms, 3>;  // terms x 3
using Sums = Eigen::Matrix<int64_t, 3, 1>;
using JacobianSums = Eigen::Matrix<int64_t, 3, Dynamic, Eigen::ColMajor, 3, kMaxChannels>;
using Gain = Eigen::Matrix<float, Dynamic, 3, Eigen::RowMajor, kMaxChannels, 3>;  // N x 3
using AnchorGain = Eigen::Matrix<int16_t, Dynamic, 3, Eigen::RowMajor, kMaxChannels, 3>;
using MaskN = Eigen::Matrix<bool, Dynamic, 1, Eigen::ColMajor, kMaxChannels, 1>;

constexpr float kMonomialOne = float(int32_t{1} << kMonomialShift);  // 1.0 in Q28, exactly

// NaN (a polynomial overflowing on a far target) sorts last, so every comparison is total.
float orderable(float cost) { return cost <= kMaxOrderableCost ? cost : INFINITY; }

// Clamps to [lo, hi]; a NaN lands on lo, so the result is always inside the box.
float clamp_box(float value, float lo, float hi) {
  if (!(value >= lo)) return lo;
  if (value > hi) return hi;
  return value;
}

uint32_t float_bits(float value) {
  uint32_t bits;
  __builtin_memcpy(&bits, &value, sizeof bits);
  return bits;
}

// 2^-e for 0 <= e <= 126, built from its bits: exact, and no library call.
float power_of_two_below_one(uint32_t e) {
  const uint32_t bits = (127u - e) << 23;
  float value;
  __builtin_memcpy(&value, &bits, sizeof value);
  return value;
}

// The order-1 path (refine order 0): clamps to [lower, upper] (0 <= lower <= upper <= 255,
// checked at load) and rounds half away from zero, on the float bit patterns: the M3 has no FPU,
// and integer compares and shifts cost a fraction of soft-float compares and conversions.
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

// Exact rounding half away from zero of a value in [0, 255] (v - floor(v) is exact there).
float round_half_away(float value) {
  const float down = std::floor(value);
  return value - down >= 0.5f ? down + 1.0f : down;
}

// |r|^2 of a tip residual, r0^2 + (r1^2 + r2^2); NaN (a polynomial overflowing on a far target)
// sorts last, so every comparison is total.
float squared_error(const Vec3& r) { return orderable(r.squaredNorm()); }

// A cluster's order-1 inverse A (s - omega) (eq. 2.37), unclamped, in digits.
void order1_inverse(const ModelTables& t, uint8_t cluster, const Vec3& target, VecN& u) {
  const uint8_t n = t.channel_count;
  Gain gain(n, 3);
  t.gain.copy_to(gain.data(), size_t{cluster} * n * 3, size_t{n} * 3);
  Vec3 offset;
  t.offset.copy_to(offset.data(), size_t{cluster} * 3, 3);
  const Vec3 d = target - offset;
  u.noalias() = gain.lazyProduct(d);
}

// The polynomial of one cluster at scaled inputs x, in integers: Q28 monomials, the tip and the
// Jacobian summed exactly in int64 and rounded to float32 once.
struct Polynomial {
  const Basis* basis = nullptr;
  uint8_t inputs = 0;
  Weights weights;  // this cluster's terms x 3, copied out of the image
  float scale = 0;  // 2^-(exponent + 28): a sum of weight x monomial products in mm

  void load(const ModelTables& t, const Basis& b, uint8_t cluster) {
    basis = &b;
    inputs = t.channel_count;
    weights.resize(t.term_count, 3);
    __builtin_memcpy(weights.data(), t.weights + 4 * size_t{cluster} * t.term_count * 3,
                     4 * size_t{t.term_count} * 3);
    scale = power_of_two_below_one(t.weight_exponents[cluster] + kMonomialShift);
  }
  // x lies in its box, inside [-1.5, 1.5] (checked at load): x * 2^28 converts exactly in range.
  void monomials(const VecN& x, Monomials& m) const {
    int32_t fixed[kMaxChannels];
    for (uint8_t i = 0; i < inputs; ++i) fixed[i] = static_cast<int32_t>(x(i) * kMonomialOne);
    m.resize(basis->terms);
    m(0) = int32_t{1} << kMonomialShift;
    for (uint16_t t = 1; t < basis->terms; ++t) {
      m(t) = static_cast<int32_t>((int64_t{m(basis->parent[t])} * fixed[basis->var[t]]) >> kMonomialShift);
    }
  }
  // r = f(x) - s; |r|^2.
  float residual(const Monomials& m, const Vec3& target, Vec3& r) const {
    const Sums tip = weights.transpose().cast<int64_t>().lazyProduct(m.cast<int64_t>());
    r = tip.cast<float>() * scale - target;
    return squared_error(r);
  }
  // d f / d x: each derivative entry adds its term's weights, times power x the lowered
  // monomial, to its variable's column.
  void jacobian(const Monomials& m, Jacobian& jac) const {
    JacobianSums sums = JacobianSums::Zero(3, inputs);
    for (uint16_t e = 0; e < basis->derivative_count; ++e) {
      const Basis::Derivative& d = basis->derivatives[e];
      const int64_t dm = int64_t{m(d.lowered)} * d.power;
      sums.col(d.var) += weights.row(d.term).transpose().cast<int64_t>() * dm;
    }
    jac = sums.cast<float>() * scale;
  }
};

bool pushed_out(float x, float lo, float hi, float g) {
  return (x <= lo && g > 0.0f) || (x >= hi && g < 0.0f);
}

// One point of the search: scaled inputs, Q28 monomials, residual and cost.
struct Point {
  VecN x;
  Monomials m;
  Vec3 r;
  float cost;
};

// A projected Levenberg-Marquardt search on one cluster's polynomial inside its box (scaled
// units), from the candidate's start (Model::inverse). The gradient, J^T J and the free
// variables depend on the point only: computed again after an accepted step, kept when a step
// is refused and only the damping changes.
struct Refinement {
  uint8_t cluster = 0;
  Polynomial poly;
  uint8_t n = 0;
  Point points[2];
  Point* best = &points[0];
  Point* trial = &points[1];
  VecN lo, hi;      // the box, digits
  VecN x_lo, x_hi;  // the box, scaled
  int8_t beyond[kMaxChannels];  // the start was cut by the box: -1 below, +1 above
  Jacobian jac;
  VecN g;
  MatN hessian;  // J^T J, lower triangle
  MaskN free;
  bool point_changed = true;
  bool jacobian_stale = true;  // computed when an iteration or the digits need it, not before
  float damping = kInitialDamping;
  bool done = false;

  Refinement() = default;
  Refinement(const Refinement&) = delete;  // best and trial point into this object
  Refinement& operator=(const Refinement&) = delete;

  void start(uint8_t cluster_number, uint8_t channels) {
    cluster = cluster_number;
    n = channels;
    best = &points[0];
    trial = &points[1];
    point_changed = true;
    jacobian_stale = true;
    damping = kInitialDamping;
    done = false;
  }

  void ensure_jacobian() {
    if (!jacobian_stale) return;
    poly.jacobian(best->m, jac);
    jacobian_stale = false;
  }

  void iterate(const Vec3& target, uint8_t iterations) {
    for (uint8_t iteration = 0; iteration < iterations && !done; ++iteration) {
      if (best->cost <= kSmallCost) {
        done = true;
        break;
      }
      if (point_changed) {
        ensure_jacobian();
        g.noalias() = jac.transpose().lazyProduct(best->r);
        free.resize(n);
        for (uint8_t a = 0; a < n; ++a) free(a) = !pushed_out(best->x(a), x_lo(a), x_hi(a), g(a));
        hessian.resize(n, n);
        hessian.triangularView<Eigen::Lower>() = jac.transpose().lazyProduct(jac);
        point_changed = false;
      }
      // The damped normal equations of the free variables; a variable held on its bound keeps
      // a unit row, so its step is 0.
      MatN system = MatN::Zero(n, n);
      VecN rhs(n);
      for (uint8_t b = 0; b < n; ++b) {
        for (uint8_t a = b; a < n; ++a) system(a, b) = free(a) && free(b) ? hessian(a, b) : 0.0f;
      }
      for (uint8_t a = 0; a < n; ++a) {
        if (free(a)) {
          const float h = system(a, a);
          system(a, a) = h + damping * h;
          system(a, a) = system(a, a) + kDiagonalFloor;
          rhs(a) = -g(a);
        } else {
          system(a, a) = 1.0f;
          rhs(a) = 0.0f;
        }
      }
      // Eigen's LDLT (no square roots, and unlike LLT no blocked path that links a heap);
      // a system that is not positive definite in float32 gives no step.
      const Eigen::LDLT<MatN, Eigen::Lower> factor(system);
      bool improved = false;
      if (factor.info() == Eigen::Success && factor.isPositive()) {
        const VecN step = factor.solve(rhs);
        trial->x.resize(n);
        for (uint8_t a = 0; a < n; ++a) trial->x(a) = clamp_box(best->x(a) + step(a), x_lo(a), x_hi(a));
        poly.monomials(trial->x, trial->m);
        trial->cost = poly.residual(trial->m, target, trial->r);
        improved = trial->cost < best->cost;
      }
      if (!improved) {
        damping = damping * kDampingUp;
        if (damping > kMaxDamping) done = true;
        continue;
      }
      const float previous = best->cost;
      Point* swap = best;
      best = trial;
      trial = swap;
      jacobian_stale = true;
      point_changed = true;
      damping = damping * kDampingDown;
      if (previous - best->cost <= kRelativeTolerance * previous) done = true;
    }
  }
};

// The cluster an input belongs to, as the host's k-means assignment: the nearest centroid in
// scaled inputs (fixed point, kCentroidScale), the first on a tie. x lies in its box, inside
// [-1, 1] for an exported model; the clamp keeps any image's conversion in range, and int64
// sums hold any image's centroids.
uint8_t nearest_cluster(const ModelTables& t, const VecN& x) {
  const uint8_t n = t.channel_count;
  int32_t fixed[kMaxChannels];
  for (uint8_t i = 0; i < n; ++i) {
    fixed[i] = static_cast<int32_t>(clamp_box(x(i), -8.0f, 8.0f) * float(kCentroidScale));
  }
  uint8_t nearest = 0;
  int64_t nearest_distance = 0;
  for (uint16_t k = 0; k < t.cluster_count; ++k) {
    const uint8_t* centroid = t.centroids + 2 * size_t{k} * n;
    int64_t distance = 0;
    for (uint8_t i = 0; i < n; ++i) {
      int16_t c;
      __builtin_memcpy(&c, centroid + 2 * i, sizeof c);
      const int64_t d = fixed[i] - c;
      distance += d * d;
    }
    if (k == 0 || distance < nearest_distance) {
      nearest = static_cast<uint8_t>(k);
      nearest_distance = distance;
    }
  }
  return nearest;
}

// A candidate's solution judged by the polynomial of the cluster it lies in; `cluster`'s own
// cost when that is its own.
float judged_cost(const ModelTables& t, const Basis& basis, const Point& point, uint8_t cluster,
                  const Vec3& target, Polynomial& scratch) {
  const uint8_t owner = nearest_cluster(t, point.x);
  if (owner == cluster) return point.cost;
  // The same basis, so the same monomials: only the owner's weights differ.
  scratch.load(t, basis, owner);
  Vec3 r;
  return scratch.residual(point.m, target, r);
}

// The anchor of `cluster` whose tip is nearest the target, in integers (tips are int16 times
// 2^-tip_exponent mm; the target is clamped far outside every tip first); the first on a tie;
// -1 when the cluster has none.
int32_t nearest_anchor(const ModelTables& t, uint8_t cluster, const Vec3& target) {
  const uint16_t first = t.anchor_start(cluster);
  const uint16_t end = t.anchor_start(size_t{cluster} + 1);
  if (first == end) return -1;
  const float tip_scale = float(int32_t{1} << t.tip_exponent);
  int32_t fixed[3];
  for (int j = 0; j < 3; ++j) {
    fixed[j] = static_cast<int32_t>(clamp_box(target(j) * tip_scale, -1048576.0f, 1048576.0f));
  }
  const size_t size = t.anchor_record_size();
  const uint8_t* tip = t.anchors + size_t{first} * size + ((size_t{t.channel_count} + 1) & ~size_t{1});
  int32_t nearest = first;
  int64_t nearest_distance = 0;
  for (uint16_t a = first; a < end; ++a, tip += size) {
    int64_t distance = 0;
    for (int j = 0; j < 3; ++j) {
      int16_t value;
      __builtin_memcpy(&value, tip + 2 * j, sizeof value);
      const int64_t d = fixed[j] - value;
      distance += d * d;
    }
    if (a == first || distance < nearest_distance) {
      nearest = a;
      nearest_distance = distance;
    }
  }
  return nearest;
}

// A start from an anchor: its digits plus its local inverse times the tip difference (a Newton
// step from the anchor, eq. 2.37 linearised there), each channel's step held within half the
// spacing of the cluster's anchor grid, where the linearisation holds.
void anchor_start(const ModelTables& t, uint8_t cluster, int32_t anchor, const Vec3& target,
                  VecN& u) {
  const uint8_t n = t.channel_count;
  const uint8_t* record = t.anchors + size_t(anchor) * t.anchor_record_size();
  const uint8_t* tip_bytes = record + ((size_t{n} + 1) & ~size_t{1});
  Eigen::Matrix<int16_t, 3, 1> tip;
  __builtin_memcpy(tip.data(), tip_bytes, sizeof(int16_t) * 3);
  AnchorGain local(n, 3);
  __builtin_memcpy(local.data(), tip_bytes + sizeof(int16_t) * 3, sizeof(int16_t) * 3 * n);
  const Vec3 difference = target - tip.cast<float>() * power_of_two_below_one(t.tip_exponent);
  const Gain gain = local.cast<float>() * power_of_two_below_one(t.gain_exponent);
  u.noalias() = gain.lazyProduct(difference);
  for (uint8_t i = 0; i < n; ++i) {
    const float half = t.anchor_steps[size_t{cluster} * n + i];
    u(i) = float(record[i]) + clamp_box(u(i), -half, half);
  }
}

// Composition order of the host's basis: for one total degree, exponent tuples with the
// first entry descending, recursively.
void compose(uint8_t* exponents, uint16_t* count, uint8_t* current, uint8_t position,
             uint8_t inputs, uint8_t remaining) {
  if (position + 1 == inputs) {
    current[position] = remaining;
    for (uint8_t i = 0; i < inputs; ++i) exponents[*count * inputs + i] = current[i];
    ++*count;
    return;
  }
  for (int first = remaining; first >= 0; --first) {
    current[position] = static_cast<uint8_t>(first);
    compose(exponents, count, current, static_cast<uint8_t>(position + 1), inputs,
            static_cast<uint8_t>(remaining - first));
  }
}

}  // namespace

bool Basis::build(uint8_t n, uint8_t d) {
  if (n == 0 || n > kMaxChannels || d > kMaxRefineOrder) return false;
  uint8_t exponents[kMaxTerms * kMaxChannels] = {};
  uint16_t count = 1;  // term 0: the constant
  uint8_t current[kMaxChannels] = {};
  for (uint8_t degree = 1; degree <= d; ++degree) compose(exponents, &count, current, 0, n, degree);
  const auto index_of = [&](const uint8_t* e) -> int {
    for (uint16_t t = 0; t < count; ++t) {
      bool same = true;
      for (uint8_t i = 0; i < n && same; ++i) same = exponents[t * n + i] == e[i];
      if (same) return t;
    }
    return -1;
  };
  inputs = n;
  order = d;
  terms = count;
  derivative_count = 0;
  uint8_t lowered[kMaxChannels];
  for (uint16_t t = 1; t < count; ++t) {
    const uint8_t* e = exponents + t * n;
    bool first = true;
    for (uint8_t i = 0; i < n; ++i) {
      if (e[i] == 0) continue;
      for (uint8_t k = 0; k < n; ++k) lowered[k] = e[k];
      --lowered[i];
      const int lower_term = index_of(lowered);
      if (first) {  // monomial t = monomial(e - delta_i) * x_i, i the lowest variable
        parent[t] = static_cast<uint8_t>(lower_term);
        var[t] = i;
        first = false;
      }
      derivatives[derivative_count++] = Derivative{static_cast<uint8_t>(t), i,
                                                   static_cast<uint8_t>(lower_term), e[i]};
    }
  }
  return true;
}

Model::Model(const ModelImage& image, ModelCheck* check) {
  ModelCheck verdict = parse_model_image(image.data, image.length, &tables_);
  if (verdict == ModelCheck::kOk && tables_.refine_order > 0 &&
      !basis_.build(tables_.channel_count, tables_.refine_order)) {
    verdict = ModelCheck::kOptions;
  }
  loaded_ = verdict == ModelCheck::kOk;
  if (!loaded_) tables_ = ModelTables{};
  if (check != nullptr) *check = verdict;
}

uint16_t Model::tree_node_count() const {
  return loaded_ ? static_cast<uint16_t>(2 * tables_.internal_count + 1) : 0;
}

bool Model::quantizes() const {
  return loaded_ && tables_.refine_order > 0 && (tables_.flags & kFlagQuantize) &&
         tables_.channel_count <= kMaxQuantizeChannels;
}

uint16_t Model::leaf_of(const float target_mm[3]) const {
  const ModelTables& t = tables_;
  if (t.internal_count == 0) return 0;
  const int32_t key[3] = {float_order_key(target_mm[0]), float_order_key(target_mm[1]),
                          float_order_key(target_mm[2])};
  // parse_model_image guarantees every step moves forward inside the table, so this ends.
  uint32_t index = 0;
  for (;;) {
    const TreeNode node = t.node(index);
    if (key[node.left_feature >> 14] <= node.threshold_key) {
      const uint16_t left = node.left_feature & TreeNode::kLeftMask;
      if (left != TreeNode::kLeftIsNext) return left;
      ++index;
    } else {
      if (node.right & TreeNode::kRightLeaf) return node.right & ~TreeNode::kRightLeaf;
      index = node.right;
    }
  }
}

uint8_t Model::predict_cluster(const float target_mm[3]) const {
  return tables_.leaves[size_t(leaf_of(target_mm)) * tables_.candidates];
}

InverseResult Model::inverse_order1(const float target_mm[3]) const {
  const ModelTables& t = tables_;
  InverseResult result;
  const uint8_t cluster = predict_cluster(target_mm);
  const uint8_t n = t.channel_count;
  VecN u(n);
  order1_inverse(t, cluster, Vec3(target_mm[0], target_mm[1], target_mm[2]), u);
  result.cluster = cluster;
  result.predicted_error_mm = NAN;  // no forward model on board
  for (uint8_t i = 0; i < n; ++i) {
    result.digits[i] = clamp_round(u(i), t.lower[size_t{cluster} * n + i],
                                   t.upper[size_t{cluster} * n + i], result.clamped);
  }
  return result;
}

InverseResult Model::inverse(const float target_mm[3], const uint8_t* max_digit) const {
  if (!loaded_) return InverseResult{};
  const EigenHeapForbidden no_heap;
  const ModelTables& t = tables_;
  if (t.refine_order == 0) return inverse_order1(target_mm);

  const uint8_t n = t.channel_count;
  const F32Array scale_gain = t.scaling;
  const F32Array scale_offset = t.scaling + n;
  const F32Array unscale_gain = t.scaling + 2 * n;
  const F32Array unscale_offset = t.scaling + 3 * n;
  const Vec3 target(target_mm[0], target_mm[1], target_mm[2]);

  // 1-3: each candidate is started at its order-1 inverse (or, where that leaves the box, at
  // its nearest anchor's estimate), refined on its own polynomial inside its box, and then
  // judged as the host's forward model judges inputs: by the polynomial of the cluster whose
  // centroid is nearest the solution. A cluster's own
  // polynomial extrapolates outside its region and would flatter a solution that left it.
  // The best judged solution wins (the earlier candidate on a tie).
  const uint8_t* leaf = nullptr;
  uint16_t candidate_count = t.cluster_count;
  if (!(t.flags & kFlagSelectMin)) {
    leaf = t.leaves + size_t(leaf_of(target_mm)) * t.candidates;
    candidate_count = t.candidates;
  }
  Refinement searches[2];
  Polynomial owner;  // judging: the polynomial of the cluster a solution lands in
  Refinement* chosen = nullptr;
  float chosen_cost = INFINITY;
  for (uint16_t c = 0; c < candidate_count; ++c) {
    const uint8_t cluster = leaf != nullptr ? leaf[c] : static_cast<uint8_t>(c);
    if (cluster == kNoCandidate) break;
    Refinement& s = chosen == &searches[0] ? searches[1] : searches[0];
    s.start(cluster, n);
    s.poly.load(t, basis_, cluster);
    VecN u(n);
    order1_inverse(t, cluster, target, u);
    s.lo.resize(n);
    s.hi.resize(n);
    s.x_lo.resize(n);
    s.x_hi.resize(n);
    s.best->x.resize(n);
    bool inside = true;  // the order-1 inverse lies in the box
    for (uint8_t i = 0; i < n; ++i) {
      s.lo(i) = t.lower[size_t{cluster} * n + i];
      s.hi(i) = t.upper[size_t{cluster} * n + i];
      const float limit = static_cast<float>(max_digit[i]);
      if (s.hi(i) > limit) s.hi(i) = limit;
      if (s.lo(i) > s.hi(i)) s.lo(i) = s.hi(i);  // the safety limit wins
      s.beyond[i] = !(u(i) >= s.lo(i)) ? -1 : (u(i) > s.hi(i) ? 1 : 0);
      if (s.beyond[i] != 0) inside = false;
    }
    // Clamped to the box, the order-1 inverse can sit far from the solution, where two
    // iterations do not reach it: then the nearest anchor's Newton estimate starts instead.
    if (!inside) {
      const int32_t anchor = nearest_anchor(t, cluster, target);
      if (anchor >= 0) anchor_start(t, cluster, anchor, target, u);
    }
    for (uint8_t i = 0; i < n; ++i) {
      s.best->x(i) = clamp_box(u(i), s.lo(i), s.hi(i)) * scale_gain[i] + scale_offset[i];
      s.x_lo(i) = s.lo(i) * scale_gain[i] + scale_offset[i];
      s.x_hi(i) = s.hi(i) * scale_gain[i] + scale_offset[i];
    }
    s.poly.monomials(s.best->x, s.best->m);
    s.best->cost = s.poly.residual(s.best->m, target, s.best->r);
    s.iterate(target, t.refine_iterations);
    const float judged = judged_cost(t, basis_, *s.best, cluster, target, owner);
    if (chosen == nullptr || judged < chosen_cost) {
      chosen = &s;
      chosen_cost = judged;
    }
  }

  // 4: digits from the chosen continuous solution.
  Refinement& r = *chosen;
  r.ensure_jacobian();
  const Point& solution = *r.best;

  InverseResult result;
  result.cluster = r.cluster;
  const VecN g = r.jac.transpose().lazyProduct(solution.r);
  VecN choice_delta[2] = {VecN(n), VecN(n)};  // x(digit) - x, for the floor and the ceiling digit
  VecN digit[2] = {VecN(n), VecN(n)};
  for (uint8_t a = 0; a < n; ++a) {
    // A bound limited the inverse when the solution sits on it and the cost or the start
    // pointed beyond it.
    if ((solution.x(a) <= r.x_lo(a) && (g(a) > 0.0f || r.beyond[a] < 0)) ||
        (solution.x(a) >= r.x_hi(a) && (g(a) < 0.0f || r.beyond[a] > 0))) {
      result.clamped = true;
    }
    const float u = solution.x(a) * unscale_gain[a] + unscale_offset[a];
    float digit_lo = std::ceil(r.lo(a));
    const float digit_hi = std::floor(r.hi(a));
    if (digit_lo > digit_hi) digit_lo = digit_hi;
    if (quantizes()) {
      digit[0](a) = clamp_box(std::floor(u), digit_lo, digit_hi);
      digit[1](a) = clamp_box(std::ceil(u), digit_lo, digit_hi);
    } else {
      digit[0](a) = digit[1](a) = round_half_away(clamp_box(u, digit_lo, digit_hi));
    }
    for (int side = 0; side < 2; ++side) {
      choice_delta[side](a) = (digit[side](a) * scale_gain[a] + scale_offset[a]) - solution.x(a);
    }
  }
  // Each neighbour scored on the polynomial linearised at the solution: r + J (x(digits) - x).
  const uint32_t combinations = quantizes() ? (1u << n) : 1u;
  uint32_t best_combination = 0;
  float best_cost = INFINITY;
  VecN delta(n);
  for (uint32_t combination = 0; combination < combinations; ++combination) {
    bool duplicate = false;
    for (uint8_t a = 0; a < n; ++a) {
      const uint32_t side = (combination >> a) & 1u;
      if (side && digit[1](a) == digit[0](a)) duplicate = true;
      delta(a) = choice_delta[side](a);
    }
    if (duplicate) continue;  // the same digits as a combination already scored
    const Vec3 linearised = solution.r + r.jac.lazyProduct(delta);
    const float cost = squared_error(linearised);
    if (combination == 0 || cost < best_cost) {
      best_cost = cost;
      best_combination = combination;
    }
  }
  for (uint8_t a = 0; a < n; ++a) {
    result.digits[a] = static_cast<uint8_t>(digit[(best_combination >> a) & 1u](a));
  }
  result.predicted_error_mm = std::sqrt(best_cost);
  return result;
}

}  // namespace rig
