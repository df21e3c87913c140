// Cortex-M3 instruction counts of the on-board model (run by benchmarks/bench_board_model.sh
// under m3count): tree predict and the whole inverse on the default model (14 clusters, ~900
// nodes), over targets spread across the simulated module's workspace.
#include <cstdint>

#include "default_model_tables.h"
#include "m3count.h"
#include "rig/model.hpp"

namespace {

constexpr int kTargets = 256;

struct Workload {
  float targets[kTargets][3];
  int next = 0;
  uint32_t sink = 0;
  const rig::Model* model = nullptr;
};
Workload work;

const float* next_target(Workload& w) { return w.targets[w.next++ % kTargets]; }

}  // namespace

int main() {
  // Deterministic pseudo-random targets in the workspace box (mm): 25 x 25 x 13 cm below the base.
  const float low[3] = {-125.0f, -120.0f, -230.0f};
  const float span[3] = {250.0f, 240.0f, 130.0f};
  uint32_t x = 12345;
  for (auto& t : work.targets) {
    for (int j = 0; j < 3; ++j) {
      x = x * 1664525u + 1013904223u;
      t[j] = low[j] + static_cast<float>(x >> 8) * (span[j] / 16777216.0f);
    }
  }

  M3_BEGIN("check_tables (once, at load)");
  static const rig::Model model(&rig::default_model_tables);
  M3_END();
  if (!model.loaded()) return 1;
  work.model = &model;

  // What every region below pays besides the model call: fetching the next target.
  m3count_region("baseline (target fetch only)", [](void* arg) {
    auto& w = *static_cast<Workload*>(arg);
    const float* t = next_target(w);
    w.sink += reinterpret_cast<const uint8_t*>(t)[0];
  }, &work, kTargets);

  work.next = 0;
  m3count_region("tree predict_cluster", [](void* arg) {
    auto& w = *static_cast<Workload*>(arg);
    w.sink += w.model->predict_cluster(next_target(w));
  }, &work, kTargets);

  work.next = 0;
  m3count_region("whole inverse", [](void* arg) {
    auto& w = *static_cast<Workload*>(arg);
    const rig::InverseResult r = w.model->inverse(next_target(w));
    w.sink += r.cluster + r.digits[0] + r.digits[1] + r.digits[2] + r.clamped;
  }, &work, kTargets);

  M3_KEEP(&work.sink);
  return 0;
}
