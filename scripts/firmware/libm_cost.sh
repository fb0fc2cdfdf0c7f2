#!/usr/bin/env bash
# Flash each single-precision libm function costs a Cortex-M4F firmware (newlib, -Os, --gc-sections):
# a main calling only FN, minus the same main without the call.   scripts/firmware/libm_cost.sh [FN...]
set -euo pipefail
CC=arm-none-eabi-gcc
FLAGS=(-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os -ffunction-sections -fdata-sections
       --specs=nosys.specs -Wl,--gc-sections)
command -v "$CC" >/dev/null || { echo "libm_cost: $CC not found (scripts/firmware_check.sh --install)" >&2; exit 2; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
flash() {  # flash bytes of an ELF: code, read-only data, .data image
    arm-none-eabi-size -A "$1" | awk '$1 ~ /^\.(text|rodata|data|init|fini|ARM\.exidx|eh_frame|init_array|fini_array)/ {s += $2} END {print s}'
}
probe() {  # $1: function or "none"
    printf '#include <math.h>\nvolatile float in_, out_;\nint main(void) { float x = in_; %s out_ = x; return 0; }\n' \
        "$([ "$1" = none ] || echo "x = $1(x);")" > "$work/p.c"
    "$CC" "${FLAGS[@]}" "$work/p.c" -lm -o "$work/p.elf"
    flash "$work/p.elf"
}
base=$(probe none)
echo "function  flash_bytes"
for fn in "${@:-expf tanhf sinf cosf logf sqrtf}"; do
    for f in $fn; do echo "$f $(( $(probe "$f") - base ))"; done
done
