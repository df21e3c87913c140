#!/usr/bin/env bash
# On-board model cost on the Due's Cortex-M3: executed instructions per call of the tree walk
# and of the whole inverse (tree + affine + clamp + rounding) on the default model, counted by
# m3count under QEMU, and the flash the model's tables and code take in the linked image.
#
#   benchmarks/bench_board_model.sh            # needs m3count (its ./setup run once)
#   M3COUNT=/path/to/m3count benchmarks/bench_board_model.sh
set -euo pipefail

repo="$(cd "$(dirname "$0")/.." && pwd)"
m3count="${M3COUNT:-$repo/../shared/tools/m3count/m3count}"
if [[ ! -x "$m3count" ]]; then
  echo "error: m3count not found at $m3count (set M3COUNT=/path/to/m3count)" >&2
  exit 2
fi
for tool in arm-none-eabi-nm python3; do
  command -v "$tool" >/dev/null || { echo "error: $tool not installed" >&2; exit 2; }
done
eigen="${EIGEN_INCLUDE:-/usr/include/eigen3}"
[[ -f "$eigen/Eigen/Core" ]] || { echo "error: Eigen not found in $eigen (libeigen3-dev)" >&2; exit 2; }

keep="$(mktemp -d)"
trap 'rm -rf "$keep"' EXIT

echo "== default model: $(grep -o 'model id [0-9a-f]*: .*' "$repo/firmware/model/default_model_tables.h")"
echo "== m3count: EXECUTED INSTRUCTIONS per call (not cycles: on the SAM3X at 84 MHz loads,"
echo "   taken branches and flash wait states make cycles >= instructions)"
"$m3count" -I "$eigen" -I "$repo/firmware/lib/rig_core/include" -I "$repo/firmware/model" \
  --cflags "-DEIGEN_NO_DEBUG -DEIGEN_NO_MALLOC" --keep "$keep" \
  "$repo/benchmarks/m3/bench_model.cpp" "$repo/firmware/lib/rig_core/src/model.cpp" \
  "$repo/firmware/model/default_model_tables.cpp"
echo "   (each call row includes the 'baseline' row's target fetch and call set-up)"

echo
echo "== flash of the model in the linked Cortex-M3 image (arm-none-eabi-nm -S, bytes)"
arm-none-eabi-nm -C -S "$keep/bench.elf" | python3 -c '
import sys
tables, code, seen = {}, {}, set()
for line in sys.stdin:
    parts = line.split(maxsplit=3)
    if len(parts) < 4 or parts[0] in seen:  # constructor aliases share an address
        continue
    seen.add(parts[0])
    size, name = int(parts[1], 16), parts[3].strip()
    if "default_model_tables" in name:
        tables[name.split("::")[-1]] = size
    elif name.startswith(("rig::Model::", "rig::check_tables", "Eigen::")):
        key = "Eigen (product, assignment)" if name.startswith("Eigen::") else name.split("(")[0]
        code[key] = code.get(key, 0) + size
for name, size in sorted(tables.items(), key=lambda kv: -kv[1]):
    print(f"   table  {name:44s} {size:6d}")
tree = tables.get("default_model_tables_nodes", 0)
print(f"   tree tables (nodes)                                 {tree:6d}")
print(f"   all model tables                                    {sum(tables.values()):6d}")
for name, size in sorted(code.items(), key=lambda kv: -kv[1]):
    print(f"   code   {name:44s} {size:6d}")
print(f"   model code (without the soft-float library)          {sum(code.values()):6d}")
'
