"""Prints the STM32F405 image's flash, RAM and worst-case stack against budgets; exits 1 over one.

usage: image_size.py IMAGE.elf --obj OBJDIR --flash-budget B --ram-budget B --stack-budget B
                     [--json OUT]

Flash is the loaded sections (vector table, code, constants, .data's initial values); RAM is the
SRAM's sections (.stack, .noinit, .data, .bss), the stack counted at its reserved size; the CCM
holds nothing (stm32f405.ld says why). The
worst-case stack walks the call graph that gcc's -fcallgraph-info=su writes beside each object
(.ci: each function's own frame and its direct calls), from each entry: the thread (Reset_Handler),
the control tick (SysTick_Handler, whose one indirect call is the tick function ot_loop_tick), the
USART2 and bxCAN interrupts (one priority: they never nest) and the default handler (NMI and
unexpected interrupts). Preemption nests the levels in priority order, so the worst case is the sum
of each level's deepest plus one 8-word exception frame (+4 bytes of alignment) for each level.
Library functions (libgcc, newlib) have no .ci: their frames come from their prologues in the image
(push and sub sp). A recursion or a dynamic frame is an error. The fault handlers move the stack
pointer back to its top, so they count on their own, not on top.
"""

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

FRAME = 32 + 4  # basic exception frame (soft float: no FP context) and the alignment word
# The levels of preemption, lowest first; the handlers of one level share a priority.
LEVELS = (
    ("Reset_Handler",),
    ("SysTick_Handler",),
    ("USART2_IRQHandler", "CAN1_TX_IRQHandler", "CAN1_RX0_IRQHandler"),
    ("Default_Handler",),
)
INDIRECT = {"SysTick_Handler": ["ot_loop_tick"]}
FAULT = "ot_stm32_fault"

NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
FRAME_TEXT = re.compile(r"\\n(\d+) bytes \((static|dynamic[^)]*)\)")


def short(title: str) -> str:
    return title.rsplit(":", 1)[-1]


def read_graph(objdir: Path):
    frames, calls, dynamic = {}, {}, []
    for ci in sorted(objdir.rglob("*.ci")):
        text = ci.read_text()
        for title, label in NODE.findall(text):
            m = FRAME_TEXT.search(label)
            if m:
                frames[title] = int(m.group(1))
                if m.group(2) != "static":
                    dynamic.append(title)
        for src, dst in EDGE.findall(text):
            calls.setdefault(src, set()).add(dst)
    return frames, calls, dynamic


def disassembly(elf: str) -> dict:
    """Function name -> its instructions' text, from the image."""
    out = subprocess.run(
        ["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", elf],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    funcs, name = {}, None
    for line in out.splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if m:
            name = m.group(1)
            funcs[name] = []
        elif name and "\t" in line:
            funcs[name].append(line.split("\t", 1)[1].strip())
    return funcs


def prologue_frame(insns) -> int:
    """Every instruction that moves sp down, summed over the whole function: an upper bound where
    paths differ (push, stmdb sp!, sub sp, and a pre-indexed store with write-back)."""
    size = 0
    for ins in insns:
        m = re.match(r"(?:push(?:\.w)?|stmdb(?:\.w)?\s+sp!,)\s*\{([^}]*)\}", ins)
        if m:
            size += 4 * len([r for r in m.group(1).split(",") if r.strip()])
        m = re.match(r"sub(?:\.w)?\s+sp,\s*(?:sp,\s*)?#(\d+)", ins)
        if m:
            size += int(m.group(1))
        m = re.search(r"\[sp,\s*#-(\d+)\]!", ins)
        if m:
            size += int(m.group(1))
    return size


def library_calls(insns):
    return {
        m.group(1)
        for ins in insns
        for m in [re.search(r"\bb(?:l|\.w)?\s+[0-9a-f]+ <([^>+]+)>", ins)]
        if m
    }


def worst_stack(elf: str, objdir: Path):
    frames, calls, dynamic = read_graph(objdir)
    insns = disassembly(elf)
    by_short = {}
    for title in frames:
        by_short.setdefault(short(title), title)

    def resolve(name):
        if name in frames:
            return name
        return by_short.get(short(name), name)

    def frame_of(name):
        if name in frames:
            return frames[name]
        base = short(name).replace("__builtin_", "")
        return prologue_frame(insns.get(base, []))

    def callees(name):
        if name in frames:
            out = {resolve(c) for c in calls.get(name, ()) if c != "__indirect_call"}
            out |= {resolve(c) for c in INDIRECT.get(short(name), ())}
            if "__indirect_call" in calls.get(name, ()) and short(name) not in INDIRECT:
                raise SystemExit(
                    f"error: {short(name)} makes an indirect call the analysis does not know"
                )
            return out
        base = short(name).replace("__builtin_", "")
        return {resolve(c) for c in library_calls(insns.get(base, [])) if c != base and c in insns}

    memo = {}

    def deepest(name, path):
        if name in path:
            raise SystemExit("error: recursion: " + " -> ".join(short(p) for p in path + [name]))
        if name in memo:
            return memo[name]
        best, chain = 0, []
        for c in sorted(callees(name)):
            if short(c).replace("__builtin_", "") not in insns and c not in frames:
                continue  # not in the image (inlined or collected away)
            d, ch = deepest(c, path + [name])
            if d > best:
                best, chain = d, ch
        memo[name] = (frame_of(name) + best, [short(name)] + chain)
        return memo[name]

    reached = [d for d in dynamic if short(d) in insns]
    if reached:
        raise SystemExit("error: dynamic stack frames: " + ", ".join(map(short, reached)))
    levels = {}
    total = FRAME * (len(LEVELS) - 1)
    for level in LEVELS:
        for entry in level:
            levels[entry] = deepest(resolve(entry), [])
        total += max(levels[entry][0] for entry in level)
    fault = deepest(resolve(FAULT), [])[0] + FRAME
    return max(total, fault), levels, fault


def sections(elf: str) -> dict:
    out = subprocess.run(
        ["arm-none-eabi-size", "-A", elf], capture_output=True, text=True, check=True
    ).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("elf")
    ap.add_argument("--obj", required=True, type=Path)
    ap.add_argument("--flash-budget", type=int, required=True)
    ap.add_argument("--ram-budget", type=int, required=True)
    ap.add_argument("--stack-budget", type=int, required=True)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    s = sections(args.elf)
    flash = sum(s.get(k, 0) for k in (".isr_vector", ".text", ".ARM.exidx", ".data"))
    sram = sum(s.get(k, 0) for k in (".stack", ".noinit", ".data", ".bss"))
    ccm = 0
    stack, levels, fault = worst_stack(args.elf, args.obj)
    rows = [
        ("flash", flash, args.flash_budget, "of 1048576"),
        (
            "RAM (SRAM)",
            sram,
            args.ram_budget,
            f"of 131072; CCM {ccm} of 65536",
        ),
        (
            "worst-case stack",
            stack,
            args.stack_budget,
            f"of the {s.get('.stack', 0)} reserved at the bottom of the SRAM",
        ),
    ]
    over = False
    for name, used, budget, note in rows:
        flag = "ok" if used <= budget else "OVER BUDGET"
        over |= used > budget
        print(
            f"  {name:<18} {used:>7} B  budget {budget:>7} B  "
            f"{100.0 * used / budget:5.1f} %  {flag}  ({note})"
        )
    for entry, (depth, chain) in levels.items():
        print(f"    {entry:<18} {depth:>5} B  " + " > ".join(chain))
    print(f"    {'fault handler':<18} {fault:>5} B  (on the reset stack pointer)")
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {
                    "flash": flash,
                    "sram": sram,
                    "ccm": ccm,
                    "ram": sram + ccm,
                    "stack": stack,
                    "budgets": {
                        "flash": args.flash_budget,
                        "ram": args.ram_budget,
                        "stack": args.stack_budget,
                    },
                    "levels": {k: v[0] for k, v in levels.items()},
                },
                indent=2,
            )
            + "\n"
        )
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
