#!/usr/bin/env python3
"""Flash and static RAM of an image by input file, from its GNU ld map (-Wl,-Map).

usage: map_summary.py IMAGE.map
Flash is everything loaded from flash (.isr_vector, .text, .rodata, the unwind tables,
init arrays and the .data initialisers); static RAM is .data + .bss (the heap and the stack
come on top: the image measures them)."""
import collections
import re
import sys

FLASH = (".isr_vector", ".text", ".rodata", ".ARM.extab", ".ARM.exidx", ".preinit_array",
         ".init_array", ".fini_array")
RAM = (".bss",)
BOTH = (".data",)  # flash (the initialiser) and RAM
ENTRY = re.compile(r"^\s+(?:(\S+)\s+)?0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S.*)$")


def group(path: str) -> str:
    name = path.strip()
    m = re.search(r"lib(manreg_control_m4f)\.a\((\w+)\.cpp\.obj\)", name)
    if m:
        return "manreg " + m.group(2)
    if ".ltrans" in name:  # MANREG_M4F_LTO: only the control library is compiled with -flto
        return "manreg (LTO)"
    for lib in ("libstdc++", "libsupc++", "libm", "libc", "libgcc", "libnosys"):
        if f"/{lib}.a(" in name or f"/{lib}_nano.a(" in name:
            return lib
    if "cases.cpp" in name:
        return "test: cases + scripted states"
    if "main.cpp" in name or "startup.c" in name:
        return "test: main, startup"
    return "other (crt, linker)"


def main() -> int:
    flash = collections.Counter()
    ram = collections.Counter()
    out_section = None
    pending = None
    in_map = False
    with open(sys.argv[1]) as f:
        for line in f:
            if line.startswith("Linker script and memory map"):
                in_map = True
                continue
            if not in_map:
                continue
            if line and not line[0].isspace():
                out_section = line.split()[0] if line.strip() else out_section
                pending = None
                continue
            m = ENTRY.match(line)
            if m:
                section = m.group(1) or pending
                pending = None
                size = int(m.group(3), 16)
                if section is None or size == 0 or section.startswith("*"):
                    continue
                g = group(m.group(4))
                if out_section in FLASH or out_section in BOTH:
                    flash[g] += size
                if out_section in RAM or out_section in BOTH:
                    ram[g] += size
            else:
                w = line.split()
                pending = w[0] if len(w) == 1 and w[0].startswith(".") else None
    keys = sorted(set(flash) | set(ram), key=lambda k: (not k.startswith("manreg"), -flash[k]))
    print(f"{'input':34s} {'flash B':>9s} {'static RAM B':>13s}")
    for k in keys:
        print(f"{k:34s} {flash[k]:9d} {ram[k]:13d}")
    control = [k for k in keys if k.startswith("manreg")]
    print(f"{'manreg control (all objects)':34s} {sum(flash[k] for k in control):9d} "
          f"{sum(ram[k] for k in control):13d}")
    print(f"{'total':34s} {sum(flash.values()):9d} {sum(ram.values()):13d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
