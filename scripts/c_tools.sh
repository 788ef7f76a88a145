#!/usr/bin/env bash
# Tools the C MCU library's tests use (firmware_bridge/c): gcc and make (build, sanitizers),
# clang (libFuzzer), arm-none-eabi-gcc with newlib (the Cortex-M4 footprint). Under CI=true as
# root with apt-get it installs what is missing (the C tests fail under CI when a tool is
# absent); anywhere else it only says what is missing, and those tests skip.
set -euo pipefail
need=()
command -v gcc >/dev/null || need+=(gcc)
command -v make >/dev/null || need+=(make)
command -v clang >/dev/null || need+=(clang)
if ! command -v arm-none-eabi-gcc >/dev/null; then
    need+=(gcc-arm-none-eabi libnewlib-arm-none-eabi)
elif [ "$(arm-none-eabi-gcc -print-file-name=nano.specs)" = nano.specs ]; then
    need+=(libnewlib-arm-none-eabi)
fi
[ ${#need[@]} -eq 0 ] && exit 0
if [ "${CI:-}" = true ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    for attempt in 1 2 3; do
        if apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
            apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null; then
            exit 0
        fi
        echo "c_tools: apt-get failed (attempt $attempt), retrying" >&2
        sleep 10
    done
    echo "c_tools: could not install ${need[*]}" >&2
    exit 1
fi
echo "c_tools: not installed: ${need[*]} (the C tests that need them skip; CI installs them)" >&2
