// The core's one include of Eigen 3.4.0: ArduinoEigen's copy on an Arduino build (the Due:
// PlatformIO's hideakitai/ArduinoEigen 0.3.2), the system's elsewhere (Debian's libeigen3-dev:
// the native build, the Cortex-M3 size and QEMU builds). ArduinoEigenDense.h includes Arduino.h
// and undefines the Arduino macros that clash with Eigen (abs, round, A0, ...); no other core
// header or source includes anything of Arduino's. The core uses fixed-size matrices and fixed
// maximum sizes only (rows and columns chosen at run time inside storage of the largest size),
// so Eigen never allocates.
//
// EIGEN_DONT_VECTORIZE: scalar code on every target, so every sum adds in the same order on x86
// and on the Cortex-M3 (host.board_model.reference follows that order, and -ffp-contract=off
// keeps every multiply and add rounded on its own).
//
// Native builds define EIGEN_RUNTIME_NO_MALLOC (firmware/CMakeLists.txt): rig::Model::inverse
// forbids Eigen's heap for the whole evaluation (EigenHeapForbidden) and Eigen's assertions stay
// on whatever NDEBUG says, so an allocation there aborts every native test that evaluates a
// model. The Due and the Cortex-M3 builds compile the assertions out.
#pragma once

// At -Os (the Due's and the size build's level) GCC leaves Eigen's small evaluator functions out
// of line, a call per coefficient; forced inline, a product costs what its loop costs (on the
// Cortex-M3 the whole inverse takes 7 % fewer instructions, benchmarks/bench_board_model.py).
#ifndef EIGEN_STRONG_INLINE
#define EIGEN_STRONG_INLINE inline __attribute__((always_inline))
#endif
#ifndef EIGEN_DONT_VECTORIZE
#define EIGEN_DONT_VECTORIZE
#endif
#ifndef EIGEN_MPL2_ONLY
#define EIGEN_MPL2_ONLY
#endif

#if defined(ARDUINO)
#define EIGEN_NO_DEBUG
// ArduinoEigenDense.h includes Arduino.h, which reaches the SAM core's CMSIS headers and their
// `register` variables, a warning in C++17 that is not about this project's code.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wregister"
#include <ArduinoEigenDense.h>
#pragma GCC diagnostic pop
#else
#if defined(EIGEN_RUNTIME_NO_MALLOC)
#include <cstdio>
#include <cstdlib>
namespace rig {
[[noreturn]] inline void eigen_assertion_failed(const char* condition, const char* file, int line) {
  std::fprintf(stderr, "%s:%d: Eigen assertion failed: %s\n", file, line, condition);
  std::abort();
}
}  // namespace rig
#define eigen_assert(condition) \
  ((condition) ? static_cast<void>(0) : ::rig::eigen_assertion_failed(#condition, __FILE__, __LINE__))
#endif
#include <Eigen/Dense>
#endif

namespace rig {

// While one lives, an Eigen heap allocation is an assertion failure (native builds only; a no-op
// elsewhere, where nothing checks).
class EigenHeapForbidden {
 public:
#if defined(EIGEN_RUNTIME_NO_MALLOC)
  EigenHeapForbidden() : allowed_before_(Eigen::internal::is_malloc_allowed()) {
    Eigen::internal::set_is_malloc_allowed(false);
  }
  ~EigenHeapForbidden() { Eigen::internal::set_is_malloc_allowed(allowed_before_); }

 private:
  bool allowed_before_;
#else
  EigenHeapForbidden() {}  // user-provided, so an unused guard is not a warning
#endif
  EigenHeapForbidden(const EigenHeapForbidden&) = delete;
  EigenHeapForbidden& operator=(const EigenHeapForbidden&) = delete;
};

}  // namespace rig
