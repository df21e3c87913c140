#!/usr/bin/env bash
# The long fuzz run of the board's frame assembler and dispatcher (make test runs a short one):
#   benchmarks/bench_fuzz.sh [SECONDS]       # default 60; see scripts/fuzz-frames
exec "$(cd "$(dirname "$0")/.." && pwd)/scripts/fuzz-frames" "${1:-60}"
