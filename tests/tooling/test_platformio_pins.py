"""The PlatformIO build's pins (platformio.ini) against the rest of the project.

The nanopb decision: the Due builds with nanopb DUE_NANOPB (the PlatformIO library, registry
version DUE_NANOPB_REGISTRY), because 0.4.7's and 0.4.8's PlatformIO scripts import "protobuf"
(not "google.protobuf"), fail, and pip-install protobuf on every build; 0.4.9 fixed that. Every
build generates its code with that same generator (pyproject's `codegen` extra,
firmware/cmake/NanopbGenerator.cmake), so rig.options' enum_intsize (which 0.4.7's generator
lacks) makes every enum one byte on the Due and natively alike. The native build's C runtime
stays NATIVE_NANOPB_RUNTIME: Debian 12 ships only that one (libnanopb-dev; its sources for the
Cortex-M3 size build, scripts/nanopb-runtime); the generated code's header version is the same.
These tests check that every pin says what this module says, and that the generated code, with
Debian's runtime, encodes the shared vectors (tests/rig/vectors/frames.hex) as they were sent.

The Eigen decision: the core's linear algebra is Eigen 3.4.0 everywhere, ArduinoEigen ARDUINO_EIGEN
on the Due (its copy of Eigen 3.4.0) and Debian's libeigen3-dev for the CMake builds, included
through one header (rig/eigen.hpp), so the host reference's order of operations holds on every
board.

PlatformIO cannot run here (no registry for it), so nothing here needs it.
"""

import configparser
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from build_required import missing

REPO = Path(__file__).resolve().parents[2]
PLATFORMIO_INI = REPO / "platformio.ini"
PROTO_DIR = REPO / "proto"
FRAMES = REPO / "tests" / "rig" / "vectors" / "frames.hex"
# Generator wheels fetched once per checkout (build/ is not committed).
WHEEL_CACHE = REPO / "build" / "nanopb-wheels"

NATIVE_NANOPB_RUNTIME = "0.4.7"
DUE_NANOPB = "0.4.9.1"
DUE_NANOPB_REGISTRY = "0.4.91"  # the registry drops the third dot of four-part versions
ARDUINO_EIGEN = "0.3.2"  # hideakitai/ArduinoEigen, which ships Eigen EIGEN
EIGEN = "3.4.0"
FIRST_FIXED_PLATFORMIO_SCRIPT = (0, 4, 9)
EXACT = re.compile(r"^\d+(\.\d+)*$")


def ini():
    parser = configparser.ConfigParser(interpolation=None, comment_prefixes=(";", "#"),
                                       inline_comment_prefixes=None)
    parser.read(PLATFORMIO_INI)
    return parser


def lines(value):
    return [line.strip() for line in value.splitlines() if line.strip()]


def pin(spec):
    """'owner/name @ 1.2.3' or 'Alias=owner/name @ 1.2.3' -> (alias, 'owner/name', '1.2.3')."""
    match = re.fullmatch(r"(?:(\w+)=)?([\w./-]+)\s*@\s*(\S+)", spec)
    assert match, f"platformio.ini: '{spec}' is not pinned as <owner>/<name> @ <version>"
    return match.groups()


def lib_deps():
    return {name: (alias, version) for alias, name, version in map(pin, lines(ini()["env"]["lib_deps"]))}


def version_tuple(text):
    return tuple(int(part) for part in text.split("."))


# ---------------------------------------------------------------- the pins say one thing


def test_nanopb_pins_agree_with_the_decision():
    deps = lib_deps()
    assert "nanopb/Nanopb" in deps, "platformio.ini: nanopb/Nanopb missing from lib_deps"
    assert deps["nanopb/Nanopb"][1] == DUE_NANOPB_REGISTRY, (
        f"platformio.ini pins nanopb/Nanopb @ {deps['nanopb/Nanopb'][1]}; this test checked "
        f"{DUE_NANOPB} (registry {DUE_NANOPB_REGISTRY}): update DUE_NANOPB* after checking it")
    assert version_tuple(DUE_NANOPB)[:3] >= FIRST_FIXED_PLATFORMIO_SCRIPT

    pyproject = (REPO / "pyproject.toml").read_text()
    assert re.search(r"^codegen = \[(.*)\]$", pyproject, re.M).group(1) == f'"nanopb=={DUE_NANOPB}"'
    constraints = (REPO / "constraints.txt").read_text()
    assert re.search(r"^nanopb==(\S+)$", constraints, re.M).group(1) == DUE_NANOPB

    cmake = (REPO / "firmware" / "cmake" / "NanopbGenerator.cmake").read_text()
    assert re.search(r"^set\(RIG_NANOPB_VERSION (\S+)\)", cmake, re.M).group(1) == DUE_NANOPB
    lists = (REPO / "firmware" / "CMakeLists.txt").read_text()
    assert re.search(r"find_package\(nanopb (\S+) ", lists).group(1) == NATIVE_NANOPB_RUNTIME
    runtime = (REPO / "scripts" / "nanopb-runtime").read_text()
    assert re.search(r"^version=(\S+)$", runtime, re.M).group(1) == NATIVE_NANOPB_RUNTIME
    # the generated code is C++ on every side (enums with an underlying type)
    assert "--source-extension=.cpp" in lines(ini()["env"]["custom_nanopb_options"])
    assert re.search(r"-S \.cpp", cmake)


def test_every_library_and_package_is_pinned_exactly():
    env = ini()["env"]
    deps = lib_deps()
    for name, (_, version) in deps.items():
        assert EXACT.match(version), f"platformio.ini: {name} @ {version} is a range, pin it exactly"
    platform = pin(env["platform"])
    assert platform[1] == "atmelsam" and EXACT.match(platform[2])
    packages = {name: version for _, name, version in map(pin, lines(env["platform_packages"]))}
    assert all(EXACT.match(version) for version in packages.values()), packages
    assert "platformio/toolchain-gccarmnoneeabi" in packages


def test_the_due_builds_on_the_eigen_release_every_other_build_uses_and_never_fuses():
    # the board's digits agree bit for bit with host.board_model.reference only so: the Due's
    # ArduinoEigen ships the Eigen that firmware/CMakeLists.txt requires of libeigen3-dev, and
    # scripts/setup installs that package
    deps = lib_deps()
    assert deps.get("hideakitai/ArduinoEigen", (None, None))[1] == ARDUINO_EIGEN, (
        f"platformio.ini must pin hideakitai/ArduinoEigen @ {ARDUINO_EIGEN} (Eigen {EIGEN})")
    assert not any("ArxTypeTraits" in name for name in deps), (
        "ArxTypeTraits comes with ArduinoEigen; listing it again (unpinned) is redundant")
    lists = (REPO / "firmware" / "CMakeLists.txt").read_text()
    assert f'STREQUAL "{EIGEN}"' in lists
    packages = re.search(r"^debian_packages=\((.*?)^\)", (REPO / "scripts" / "setup").read_text(),
                         re.M | re.S).group(1).split()
    assert "libeigen3-dev" in packages
    header = (REPO / "firmware" / "lib" / "rig_core" / "include" / "rig" / "eigen.hpp").read_text()
    assert "#include <ArduinoEigenDense.h>" in header and "#include <Eigen/Dense>" in header
    assert "#define EIGEN_DONT_VECTORIZE" in header
    # only that header includes Eigen or anything of Arduino's in the core
    core = REPO / "firmware" / "lib" / "rig_core"
    for path in sorted(core.rglob("*.[ch]pp")):
        includes = re.findall(r'^#include [<"]([^>"]+)[>"]', path.read_text(), re.M)
        if path.name != "eigen.hpp":
            assert not [i for i in includes if i.startswith(("Eigen", "Arduino"))], (path, includes)
    assert "-ffp-contract=off" in lines(ini()["env"]["build_flags"])


def test_the_toolchain_is_the_gcc_major_release_ci_uses():
    packages = {name: version for _, name, version in
                map(pin, lines(ini()["env"]["platform_packages"]))}
    # PlatformIO encodes GCC x.y.z as 1.XXYYZZ.n: 1.120301.0 is 12.3.1.
    encoded = packages["platformio/toolchain-gccarmnoneeabi"].split(".")[1]
    pinned_major = int(encoded[:-4])
    gcc = shutil.which("arm-none-eabi-gcc")
    if gcc is None:
        missing("arm-none-eabi-gcc not installed (scripts/setup installs it)")
    ci_major = int(subprocess.run([gcc, "-dumpversion"], capture_output=True, text=True,
                                  check=True).stdout.split(".")[0])
    assert pinned_major == ci_major, (
        f"platformio.ini pins GCC {pinned_major}, the CI size build uses GCC {ci_major}")


def test_the_flash_store_check_is_linked_by_both_builds():
    fragment = REPO / "firmware" / "lib" / "due_hal" / "flash_store.ld"
    assert fragment.is_file()
    assert "-Wl,$PROJECT_DIR/firmware/lib/due_hal/flash_store.ld" in lines(ini()["env"]["build_flags"])
    size_script = (REPO / "firmware" / "cmake" / "size_image" / "sam3x8e.ld").read_text()
    assert re.search(r"^INCLUDE flash_store\.ld$", size_script, re.M)


# ---------------------------------------------------------------- the generator and its code


def generator_wheel(version):
    """The nanopb generator `version` as an unpacked wheel (fetched once into build/)."""
    target = WHEEL_CACHE / version
    if not (target / "nanopb" / "generator" / "nanopb_generator.py").is_file():
        WHEEL_CACHE.mkdir(parents=True, exist_ok=True)
        download = subprocess.run(
            [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--only-binary=:all:",
             "--disable-pip-version-check", "--dest", str(WHEEL_CACHE), f"nanopb=={version}"],
            capture_output=True, text=True, timeout=120)
        wheels = list(WHEEL_CACHE.glob(f"nanopb-{version}-*.whl"))
        if download.returncode != 0 or not wheels:
            pytest.skip(f"cannot fetch the nanopb {version} generator: {download.stderr.strip()[-300:]}")
        with zipfile.ZipFile(wheels[0]) as wheel:
            wheel.extractall(target)
    return target


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """rig.pb.cpp/.h from the project's generator, as the native build makes them."""
    out_dir = tmp_path_factory.mktemp("nanopb")
    env = {"PATH": "/usr/bin:/bin", "HOME": str(out_dir.parent)}
    generator = [sys.executable, "-m", "nanopb.generator.nanopb_generator"]
    reported = subprocess.run(generator + ["--version"], capture_output=True, text=True, env=env,
                              timeout=60)
    if reported.returncode != 0:
        missing("the project's nanopb generator is not installed (pip install -e '.[codegen]')")
    assert reported.stdout.strip() == f"nanopb-{DUE_NANOPB}", reported.stdout + reported.stderr
    subprocess.run(generator + ["-q", "-S", ".cpp", "--error-on-unmatched", "-I", str(PROTO_DIR),
                                "-D", str(out_dir), "-f", str(PROTO_DIR / "rig.options"),
                                str(PROTO_DIR / "rig.proto")],
                   check=True, capture_output=True, text=True, timeout=120, env=env)
    return out_dir


def test_the_due_generators_platformio_script_is_fixed():
    script = generator_wheel(DUE_NANOPB) / "nanopb" / "generator" / "platformio_generator.py"
    text = script.read_text()
    assert re.search(r"^\s+import google\.protobuf$", text, re.M)
    assert not re.search(r"^\s+import protobuf$", text, re.M)


def test_every_generated_enum_is_one_byte(generated):
    header = (generated / "rig.pb.h").read_text()
    enums = re.findall(r"^typedef enum (\w+)(.*)\{", header, re.M)
    proto_enums = re.findall(r"^enum (\w+)", (PROTO_DIR / "rig.proto").read_text(), re.M)
    assert sorted(name for name, _ in enums) == sorted(f"_rig_{e}" for e in proto_enums)
    assert all(rest.strip() == ": uint8_t" for _, rest in enums), enums


HARNESS = r"""
#include <stdio.h>
#include <string.h>
#include <pb_decode.h>
#include <pb_encode.h>
#include "rig.pb.h"

/* Each vector of frames.hex: decode its payload as a Request and as a BoardMessage, re-encode
   what decoded; prints "R=<hex>;B=<hex>;P=<payload hex>" ("!" where it did not decode). */
static void hex(const uint8_t* bytes, size_t n) { for (size_t i = 0; i < n; ++i) printf("%02x", bytes[i]); }

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  FILE* vectors = fopen(argv[1], "r");
  if (vectors == NULL) return 2;
  char line[4096];
  while (fgets(line, sizeof line, vectors)) {
    if (line[0] == '#' || line[0] == '\n') continue;
    char payload_hex[2048];
    if (sscanf(line, "%2047s", payload_hex) != 1) continue;
    uint8_t payload[1024];
    size_t n = 0;
    if (strcmp(payload_hex, "-") != 0)
      for (; payload_hex[2 * n] && sscanf(payload_hex + 2 * n, "%2hhx", &payload[n]) == 1; ++n) {}
    uint8_t out[1024];
    rig_Request request = rig_Request_init_zero;
    pb_istream_t in = pb_istream_from_buffer(payload, n);
    if (pb_decode(&in, rig_Request_fields, &request)) {
      pb_ostream_t os = pb_ostream_from_buffer(out, sizeof out);
      if (!pb_encode(&os, rig_Request_fields, &request)) return 2;
      printf("R="); hex(out, os.bytes_written);
    } else {
      printf("R=!");
    }
    rig_BoardMessage message = rig_BoardMessage_init_zero;
    in = pb_istream_from_buffer(payload, n);
    if (pb_decode(&in, rig_BoardMessage_fields, &message)) {
      pb_ostream_t os = pb_ostream_from_buffer(out, sizeof out);
      if (!pb_encode(&os, rig_BoardMessage_fields, &message)) return 2;
      printf(";B="); hex(out, os.bytes_written);
    } else {
      printf(";B=!");
    }
    printf(";P=%s\n", strcmp(payload_hex, "-") == 0 ? "" : payload_hex);
  }
  return 0;
}
"""


def encode_vectors(gen_dir, work):
    cxx = shutil.which("c++")
    if cxx is None or not Path("/usr/include/pb_encode.h").is_file():
        missing("needs c++ and Debian's libnanopb-dev (scripts/setup installs both)")
    source = work / "harness.cpp"
    source.write_text(HARNESS)
    program = work / "harness"
    subprocess.run([cxx, "-std=c++17", "-O1", "-I", str(gen_dir), str(source),
                    str(gen_dir / "rig.pb.cpp"), "-lprotobuf-nanopb", "-o", str(program)],
                   check=True, capture_output=True, text=True, timeout=120)
    done = subprocess.run([str(program), str(FRAMES)], capture_output=True, text=True, timeout=60,
                          check=True)
    return done.stdout.splitlines()


def test_the_generated_code_with_debians_runtime_round_trips_the_shared_vectors(generated, tmp_path):
    native_lines = encode_vectors(generated, tmp_path)
    # The vectors that are Requests come back as sent.
    fields = [dict(field.split("=", 1) for field in line.split(";")) for line in native_lines]
    round_trips = [f for f in fields if f["R"] != "!" and f["P"] and f["R"] == f["P"]]
    assert len(round_trips) >= 4, native_lines
