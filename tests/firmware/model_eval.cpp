// model_eval: the board's model evaluation (rig::Model, the same code as the Due and the virtual
// Due) as a filter for the Python tests. Usage: model_eval [--in FILE --out FILE] IMAGE MAX_DIGIT...
// Input (stdin or --in): float32 (x, y, z) triples; output (stdout or --out) per target: cluster
// (u8), N digits (u8), clamped (u8), predicted_error_mm (f32 little-endian). Exit 3 when the
// image does not load (the ModelCheck number is printed on stderr). The same source is built for
// the Cortex-M3 and run under QEMU with files over semihosting (firmware/cmake/qemu_m3).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "rig/model.hpp"

int main(int argc, char** argv) {
  std::FILE* in = stdin;
  std::FILE* out = stdout;
  while (argc >= 3 && (std::strcmp(argv[1], "--in") == 0 || std::strcmp(argv[1], "--out") == 0)) {
    const bool is_in = std::strcmp(argv[1], "--in") == 0;
    std::FILE* opened = std::fopen(argv[2], is_in ? "rb" : "wb");
    if (opened == nullptr) {
      std::perror(argv[2]);
      return 2;
    }
    (is_in ? in : out) = opened;
    argc -= 2;
    argv += 2;
  }
  if (argc < 3) {
    std::fprintf(stderr, "usage: model_eval [--in FILE --out FILE] IMAGE MAX_DIGIT...\n");
    return 2;
  }
  std::FILE* file = std::fopen(argv[1], "rb");
  if (file == nullptr) {
    std::perror(argv[1]);
    return 2;
  }
  std::vector<uint8_t> image;
  for (int c; (c = std::fgetc(file)) != EOF;) image.push_back(static_cast<uint8_t>(c));
  std::fclose(file);
  rig::ModelCheck check = rig::ModelCheck::kOk;
  static rig::Model model;  // static: the basis tables are kilobytes
  model = rig::Model(rig::ModelImage{image.data(), image.size()}, &check);
  if (!model.loaded()) {
    std::fprintf(stderr, "model check %d\n", static_cast<int>(check));
    return 3;
  }
  uint8_t limits[rig::kMaxChannels] = {};
  for (int i = 2; i < argc && i - 2 < rig::kMaxChannels; ++i) {
    limits[i - 2] = static_cast<uint8_t>(std::atoi(argv[i]));
  }
  float target[3];
  while (std::fread(target, sizeof(float), 3, in) == 3) {
    const rig::InverseResult r = model.inverse(target, limits);
    std::fputc(r.cluster, out);
    std::fwrite(r.digits, 1, model.channel_count(), out);
    std::fputc(r.clamped ? 1 : 0, out);
    std::fwrite(&r.predicted_error_mm, sizeof(float), 1, out);
  }
  return std::fclose(out) == 0 ? 0 : 2;
}
