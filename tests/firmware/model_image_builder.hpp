// Builds model images (rig/model_image.hpp) by hand for the tests: every section from explicit
// values, the length and the CRC computed, so a test can also break exactly one thing.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "rig/crc32.hpp"
#include "rig/model_image.hpp"

namespace rig_test {

struct ImageSpec {
  uint8_t id[16] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16};
  uint8_t channels = 3;
  uint8_t refine_order = 0;
  uint16_t clusters = 1;
  uint8_t candidates = 1;
  uint8_t iterations = 0;
  uint8_t flags = 0;
  std::vector<rig::TreeNode> nodes;       // internal nodes
  std::vector<uint8_t> leaves = {0};      // (nodes + 1) x candidates
  std::vector<float> gain, offset, lower, upper;  // K x N x 3, K x 3, K x N, K x N
  std::vector<float> scaling, weights;    // 4 x N, K x T x 3 mm (refine order >= 1)
  std::vector<int16_t> centroids;         // K x N, x kCentroidScale (refine order >= 1)
  // The image's fixed-point weights are round(weight x 2^exponent); 16 for every cluster unless
  // given (the tests' weights are far below 2^8 mm).
  std::vector<uint8_t> weight_exponents;
  // Anchors (refine order >= 1): none unless given. Each: N digits, tip (mm), N x 3 local gain.
  struct Anchor {
    std::vector<uint8_t> digits;
    float tip[3];
    std::vector<float> gain;
  };
  std::vector<std::vector<Anchor>> anchors;  // per cluster
  std::vector<float> anchor_steps;           // K x N (zeros unless given)
  uint8_t tip_exponent = 6;
  uint8_t gain_exponent = 8;
};

inline void put16(std::vector<uint8_t>& out, size_t at, uint16_t v) {
  out[at] = uint8_t(v);
  out[at + 1] = uint8_t(v >> 8);
}
inline void put32(std::vector<uint8_t>& out, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) out[at + i] = uint8_t(v >> (8 * i));
}

// The image bytes; `fix_crc` false leaves the CRC field as whatever the caller breaks later.
inline std::vector<uint8_t> build_image(const ImageSpec& s) {
  std::vector<uint8_t> out(rig::kModelImageHeaderSize, 0);
  put32(out, 0, rig::kModelImageMagic);
  put16(out, 12, rig::kModelImageVersion);
  put16(out, 14, rig::kModelImageHeaderSize);
  std::memcpy(out.data() + 16, s.id, 16);
  out[32] = s.channels;
  out[33] = s.refine_order;
  put16(out, 34, s.clusters);
  put16(out, 36, static_cast<uint16_t>(s.nodes.size()));
  out[38] = s.candidates;
  out[39] = s.iterations;
  out[40] = s.flags;
  put16(out, 42, s.refine_order ? rig::term_count(s.channels, s.refine_order) : 0);
  const auto append = [&out](const void* data, size_t bytes) {
    const uint8_t* p = static_cast<const uint8_t*>(data);
    out.insert(out.end(), p, p + bytes);
  };
  append(s.nodes.data(), s.nodes.size() * sizeof(rig::TreeNode));
  append(s.leaves.data(), s.leaves.size());
  while (out.size() % 4) out.push_back(0);
  for (const std::vector<float>* part : {&s.gain, &s.offset, &s.lower, &s.upper, &s.scaling}) {
    append(part->data(), part->size() * sizeof(float));
  }
  if (s.refine_order > 0) {
    append(s.centroids.data(), s.centroids.size() * sizeof(int16_t));
    while (out.size() % 4) out.push_back(0);
    std::vector<uint8_t> exponents = s.weight_exponents;
    if (exponents.empty()) exponents.assign(s.clusters, 16);
    append(exponents.data(), exponents.size());
    while (out.size() % 4) out.push_back(0);
    const size_t per_cluster = s.weights.size() / (s.clusters ? s.clusters : 1);
    for (size_t i = 0; i < s.weights.size(); ++i) {
      const int32_t fixed =
          static_cast<int32_t>(std::lround(std::ldexp(double(s.weights[i]), exponents[i / per_cluster])));
      append(&fixed, sizeof fixed);
    }
    uint16_t start = 0;
    std::vector<uint16_t> starts{0};
    for (size_t k = 0; k < s.clusters; ++k) {
      start = static_cast<uint16_t>(start + (k < s.anchors.size() ? s.anchors[k].size() : 0));
      starts.push_back(start);
    }
    append(starts.data(), starts.size() * sizeof(uint16_t));
    while (out.size() % 4) out.push_back(0);
    std::vector<float> steps = s.anchor_steps;
    if (steps.empty()) steps.assign(size_t{s.clusters} * s.channels, 0.0f);
    append(steps.data(), steps.size() * sizeof(float));
    for (const auto& cluster : s.anchors) {
      for (const auto& a : cluster) {
        append(a.digits.data(), a.digits.size());
        if (s.channels % 2) out.push_back(0);
        for (float v : a.tip) {
          const int16_t fixed = static_cast<int16_t>(std::lround(std::ldexp(double(v), s.tip_exponent)));
          append(&fixed, sizeof fixed);
        }
        for (float v : a.gain) {
          const int16_t fixed = static_cast<int16_t>(std::lround(std::ldexp(double(v), s.gain_exponent)));
          append(&fixed, sizeof fixed);
        }
      }
    }
    while (out.size() % 4) out.push_back(0);
    out[41] = s.tip_exponent;
    put16(out, 44, start);
    out[46] = s.gain_exponent;
  }
  put32(out, 8, static_cast<uint32_t>(out.size()));
  put32(out, 4, rig::crc32(out.data() + 8, out.size() - 8));
  return out;
}

// Recomputes the CRC after a test changed bytes on purpose (to reach the check behind it).
inline void reseal(std::vector<uint8_t>& image) {
  put32(image, 4, rig::crc32(image.data() + 8, image.size() - 8));
}

// One cluster, one leaf: digits = clamp(I (s - 0), 0, 255) for a 3-channel board, so a target
// (a, b, c) mm asks for digits (a, b, c).
inline ImageSpec identity_spec() {
  ImageSpec s;
  s.gain = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  s.offset = {0, 0, 0};
  s.lower = {0, 0, 0};
  s.upper = {255, 255, 255};
  return s;
}

// A linear plant in scaled units: tip_j = 10 x_j mm, inputs 0..upper digits scaled by
// x = u / 50 - 1, so the exact inverse of a tip s is u = 50 (s / 10 + 1). One cluster whose
// order-1 inverse is deliberately off (4 digits/mm instead of 5): refinement has work to do.
inline ImageSpec linear_plant(uint8_t iterations, uint8_t flags, float upper = 100) {
  ImageSpec s;
  s.refine_order = 1;
  s.iterations = iterations;
  s.flags = flags;
  s.gain = {4, 0, 0, 0, 4, 0, 0, 0, 4};
  s.offset = {-10, -10, -10};  // tip at u = 0
  s.lower = {0, 0, 0};
  s.upper = {upper, upper, upper};
  s.scaling = {0.02f, 0.02f, 0.02f, -1, -1, -1, 50, 50, 50, 50, 50, 50};
  s.centroids = {0, 0, 0};
  s.weights = {0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10};  // terms 1, x0, x1, x2 x 3 outputs
  return s;
}

}  // namespace rig_test
