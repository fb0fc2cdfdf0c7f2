#!/usr/bin/env bash
# Firmware checks for the generated C artifacts.
#
#   scripts/firmware_check.sh [--install] [--json OUT] [--strict-size] [--allow-missing] [--keep DIR]
#                             [--only strict,cxx,symbols,stack,selftest,sanitizers,m4,m0plus,aarch64,cortex-m]
#                             [--scan KITTI.bin] [--boards an386,an500,an385] [DIR_OR_C_FILES...]
#
# Default input: every generated/*.c with a matching .h. Per artifact: strict warnings (gcc, clang,
# -O0/-O2), header as C++, nm (no heap, NAME_ prefixes, no writable data), self-test natively and
# under ASan+UBSan, Cortex-M4F cross-compile with flash/RAM/stack figures, a fixed-point model's
# Cortex-M0+ build (m0plus: flash, no float code, stack), aarch64 self-test under qemu, and
# (cortex-m) bare-metal images for the QEMU MPS2 boards run under qemu-system-arm: the self-test, a
# model's batch call (float or fixed point) over a real scan's cells, the extractor's whole-scan path
# and hostile scans, counted in instructions (-icount shift=0) and compared bit for bit with the host.
# Exit 0 when every check passes, 1 on a failure (or a missing tool without --allow-missing),
# 2 on bad arguments. --install first apt-installs the tools that are missing.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"   # paths in the arguments stay relative to the caller's cwd

TOOLS=(gcc g++ clang nm arm-none-eabi-gcc arm-none-eabi-size arm-none-eabi-objdump aarch64-linux-gnu-gcc qemu-aarch64
       qemu-system-arm python3)
PACKAGES=(gcc g++ clang binutils gcc-arm-none-eabi binutils-arm-none-eabi libnewlib-arm-none-eabi
          gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user qemu-system-arm python3)

install_tools() {
    local absent=() t
    for t in "${TOOLS[@]}"; do command -v "$t" >/dev/null 2>&1 || absent+=("$t"); done
    # C libraries the cross builds link against (newlib for Cortex-M, glibc for the static aarch64 build)
    if [ ${#absent[@]} -eq 0 ]; then
        for t in arm-none-eabi-gcc aarch64-linux-gnu-gcc; do
            [ -f "$("$t" -print-file-name=libc.a)" ] || absent+=("libc.a for $t")
        done
    fi
    if [ ${#absent[@]} -eq 0 ]; then
        echo "firmware_check: all tools present, nothing to install"
        return 0
    fi
    echo "firmware_check: installing (missing: ${absent[*]})"
    local sudo=""
    if [ "$(id -u)" != 0 ]; then
        command -v sudo >/dev/null 2>&1 || { echo "firmware_check: error: --install needs root or sudo" >&2; exit 2; }
        sudo="sudo"
    fi
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -q
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${PACKAGES[@]}"
}

args=()
for a in "$@"; do
    case "$a" in
        --install) install_tools ;;
        -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) args+=("$a") ;;
    esac
done

PY=python3
command -v "$PY" >/dev/null 2>&1 || { echo "firmware_check: error: python3 not found (use --install)" >&2; exit 2; }
exec "$PY" "$ROOT/scripts/firmware/fwcheck.py" ${args[@]+"${args[@]}"}
