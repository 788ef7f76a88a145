"""The C library cross-compiles for a Cortex-M4 (arm-none-eabi-gcc -Os, the strict warning set
as errors), links into a minimal board, and its stack use has a static bound: no recursion and no
dynamic frames (alloca, VLAs), from GCC's call graph. Prints the sizes the README quotes."""

import re

from csim_support import make, require


def test_cortex_m4_build_links_and_its_stack_is_statically_bounded():
    require("arm-none-eabi-gcc")
    require("gcc")
    out = make("arm", build="build/tests-default")
    print(out)
    lib = re.search(r"(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+\w+\s+\(TOTALS\)", out)
    assert lib and int(lib.group(2)) == 0 and int(lib.group(3)) == 0, out   # no static state
    depth = {m[0]: int(m[1]) for m in re.findall(r"^(\w+): (\d+) bytes worst case", out, re.M)}
    assert set(depth) >= {"mm_poll", "mm_rx_isr", "mm_init"}, out
    assert depth["mm_rx_isr"] < depth["mm_poll"], out        # the interrupt takes a few bytes only


def test_the_library_needs_no_floating_point_and_nothing_of_libc_but_mem_functions():
    import subprocess
    from csim_support import C_DIR
    require("arm-none-eabi-gcc")
    make("arm", build="build/tests-default")
    objects = [str(C_DIR / "build/tests-default/arm" / name) for name in ("mm_frame.o", "mm_mcu.o")]
    listing = subprocess.run(["arm-none-eabi-objdump", "-d", *objects], capture_output=True, text=True, check=True).stdout
    assert "<mm_poll>:" in listing
    assert not re.search(r"\tv(add|sub|mul|div|mov|ldr|str|cvt|cmp|push|pop)", listing)   # no FPU instruction
    undefined = subprocess.run(["arm-none-eabi-nm", "-u", *objects], capture_output=True, text=True, check=True).stdout
    names = {line.split()[-1] for line in undefined.splitlines() if line.strip().startswith("U ")}
    assert names and all(n.startswith("mm_") or n in ("memcpy", "memmove", "memset") for n in names), names
