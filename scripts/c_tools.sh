#!/usr/bin/env bash
# Tools the C MCU library's tests use (firmware_bridge/c), each checked by building with it what
# the tests build, not by its name on PATH: gcc linking -fsanitize=address,undefined (the stand-in
# and the vectors), clang linking -fsanitize=fuzzer,address,undefined (libFuzzer: Debian's clang
# only recommends its runtime, libclang-rt-N-dev, so a clang on PATH is not enough),
# arm-none-eabi-gcc linking newlib-nano (the Cortex-M4 footprint) and its binutils, and make.
#
#   scripts/c_tools.sh          under CI=true as root with apt-get: install what is missing, check
#                               again, and exit 1 naming what still cannot be built; under CI=true
#                               without root or apt-get: exit 1 naming it; anywhere else: say what
#                               is missing (the C tests that need it skip) and exit 0
#   scripts/c_tools.sh --check  check only (install nothing): exit 1 naming what is missing
#
# CC, CLANG and ARM_CC name the compilers checked, as in firmware_bridge/c/Makefile.
set -euo pipefail
CC=${CC:-gcc}
CLANG=${CLANG:-clang}
ARM_CC=${ARM_CC:-arm-none-eabi-gcc}
ARM_PREFIX=${ARM_CC%gcc}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo 'int main(void) { return 0; }' >"$work/main.c"
printf '%s\n' '#include <stddef.h>' '#include <stdint.h>' \
    'int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) { (void)data; (void)size; return 0; }' \
    >"$work/fuzz.c"

major() { "$1" -dumpversion | cut -d. -f1; }

# Fills `need` (Debian packages) and `why` (what could not be built, one phrase each).
check() {
    need=()
    why=()
    command -v make >/dev/null || { need+=(make); why+=("make not found"); }
    if ! command -v "$CC" >/dev/null; then
        need+=(gcc); why+=("$CC not found")
    elif ! { "$CC" -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer \
                 -g -O1 -o "$work/san" "$work/main.c" && "$work/san"; } >"$work/cc.log" 2>&1; then
        need+=("libgcc-$(major "$CC")-dev"); why+=("$CC cannot build -fsanitize=address,undefined")
    fi
    if ! command -v "$CLANG" >/dev/null; then
        need+=(clang); why+=("$CLANG not found")
    elif ! { "$CLANG" -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
                 -o "$work/fuzz" "$work/fuzz.c" && "$work/fuzz" -runs=1; } >"$work/clang.log" 2>&1; then
        need+=("libclang-rt-$(major "$CLANG")-dev")
        why+=("$CLANG cannot build -fsanitize=fuzzer,address,undefined")
    fi
    if ! command -v "$ARM_CC" >/dev/null; then
        need+=(gcc-arm-none-eabi libnewlib-arm-none-eabi); why+=("$ARM_CC not found")
    else
        if ! "$ARM_CC" -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os \
                --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections \
                -o "$work/main.elf" "$work/main.c" >"$work/arm.log" 2>&1; then
            need+=(libnewlib-arm-none-eabi); why+=("$ARM_CC cannot link --specs=nano.specs")
        fi
        for tool in size objdump nm; do
            if ! command -v "${ARM_PREFIX}$tool" >/dev/null; then
                need+=(binutils-arm-none-eabi); why+=("${ARM_PREFIX}$tool not found"); break
            fi
        done
    fi
    return 0
}

# one line naming what is missing and why, on stderr, then exit 1
fail() {
    local reasons
    reasons=$(printf '%s; ' "${why[@]}")
    echo "c_tools: $1: ${need[*]} (${reasons%; })" >&2
    exit 1
}

install() {
    echo "c_tools: installing $*" >&2
    for attempt in 1 2 3; do
        if apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
            apt-get install -y -qq --no-install-recommends "$@" >/dev/null; then
            return 0
        fi
        echo "c_tools: apt-get failed (attempt $attempt), retrying" >&2
        sleep 10
    done
    echo "c_tools: could not install $*" >&2
    exit 1
}

check
[ ${#need[@]} -eq 0 ] && exit 0
[ "${1:-}" = --check ] && fail "missing"
if [ "${CI:-}" = true ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    # two rounds: the clang runtime's package is named by clang's version, known once it is in
    for round in 1 2; do
        install "${need[@]}"
        check
        [ ${#need[@]} -eq 0 ] && exit 0
    done
    fail "still cannot build after installing"
fi
[ "${CI:-}" = true ] && fail "missing under CI=true (installing needs root and apt-get)"
echo "c_tools: not installed: ${need[*]} (the C tests that need them skip; CI installs them)" >&2
