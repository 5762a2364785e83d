#!/usr/bin/env python3
"""Cycles per estimator update on a Cortex-M4F and a Cortex-M7, from the
dynamic instruction mix of the firmware under QEMU.

Reads QEMU's `-d in_asm,exec,nochain` log (a file or a FIFO) of the firmware:
`in_asm` prints every translated block's instructions once, `exec` with
`nochain` prints every execution of a block with the name of the function it
lies in. The firmware calls a marker function `mark::<estimator>` before each
timed update and `mark::end` after it (see `src/main.rs`), so each executed
block between the two is charged to that estimator.

Each instruction is charged a cost in cycles by class (the tables below and
in the firmware README). Cortex-M4F costs are those of the Cortex-M4
Technical Reference Manual (r0p1, tables 3-1 and 7-1; integer divide and
branch refill at their upper values; neighbouring integer loads/stores
pipelined to one cycle). The Cortex-M7 has no published per-instruction
table: its column is a throughput model (dual issue of integer and memory
instructions, one FPU operation per cycle, divide and square root
unpipelined), an estimate and not a measurement.

    cycle_model.py TRACE [--json OUT]

prints one row per estimator: updates, instructions, M4F and M7 cycles per
update and the instruction classes that take the most M4F cycles.
"""
import json
import re
import sys
from collections import defaultdict

# Cycles per instruction class: (Cortex-M4F, Cortex-M7 model).
COSTS = {
    "alu": (1, 0.5),  # data processing, moves, compares, IT-block members
    "it": (0, 0),  # IT is folded into the instruction before it
    "mul": (1, 0.5),  # MUL, UMULL, SMULL, UMLAL, SMLAL, SMMUL
    "mla": (2, 0.5),  # MLA, MLS
    "div": (12, 12),  # SDIV, UDIV: 2..12 on the M4, upper value
    "mem": (2, 0.5),  # LDR/STR single: 2, or 1 right after another (pipelined)
    "mem_pipelined": (1, 0.5),
    "dual": (3, 1),  # LDRD, STRD
    "multi": (1, 0.5),  # LDM/STM/PUSH/POP: 1 + N (per register below)
    "multi_reg": (1, 0.5),
    "branch_taken": (3, 1),  # 1 + P, P = 2 (pipeline refill 1..3)
    "branch_not_taken": (1, 0.5),
    "fmem": (2, 0.5),  # VLDR, VSTR
    "fmulti": (1, 0.5),  # VLDM/VSTM/VPUSH/VPOP: 1 + N
    "fmulti_reg": (1, 0.5),
    "fsimple": (1, 1),  # VADD, VSUB, VMUL, VMOV, VNEG, VABS, VCMP, VCVT, VMRS
    "fmac": (3, 1),  # VMLA, VMLS, VNMLA, VNMLS, VFMA, VFMS, VFNMA, VFNMS
    "fdiv": (14, 14),  # VDIV, VSQRT
}

CONDITIONS = "eq|ne|cs|hs|cc|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|al"
COND_BRANCH = re.compile(rf"^b({CONDITIONS})$")
BX_COND = re.compile(rf"^bx({CONDITIONS})$")
INSN = re.compile(r"^0x([0-9a-f]+):\s+((?:[0-9a-f]{4} )+)\s*(\S+)\s*(.*)$")
MARK = re.compile(r"4mark(\d+)")


def registers(operands):
    """Registers in a `{r4, r5, lr}` or `{s16-s31}` list."""
    m = re.search(r"\{([^}]*)\}", operands)
    if not m:
        return 1
    n = 0
    for part in m.group(1).split(","):
        part = part.strip()
        r = re.match(r"([a-z]+)(\d+)\s*-\s*[a-z]+(\d+)", part)
        n += int(r.group(3)) - int(r.group(2)) + 1 if r else 1
    return n


def classify(mnemonic, operands):
    """(class, extra registers, is_branch, is_conditional_branch)."""
    base = mnemonic.split(".")[0]
    if base.startswith("v"):
        for prefix in ("vmla", "vmls", "vnmla", "vnmls", "vfma", "vfms", "vfnma", "vfnms"):
            if base.startswith(prefix):
                return "fmac", 0, False, False
        if base.startswith(("vdiv", "vsqrt")):
            return "fdiv", 0, False, False
        if base.startswith(("vldm", "vstm", "vpush", "vpop")):
            return "fmulti", registers(operands), False, False
        if base.startswith(("vldr", "vstr")):
            return "fmem", 0, False, False
        return "fsimple", 0, False, False
    if base in ("b", "bl", "blx", "bx") or BX_COND.match(base):
        return "branch", 0, True, bool(BX_COND.match(base))
    if base in ("cbz", "cbnz"):
        return "branch", 0, True, True
    if COND_BRANCH.match(base):
        return "branch", 0, True, True
    if base in ("tbb", "tbh"):
        return "branch", 0, True, False
    if re.match(r"^it[te]{0,3}$", base):
        return "it", 0, False, False
    if base.startswith(("push", "pop", "ldm", "stm")):
        pc = "pc" in operands.split("{")[-1]
        return "multi", registers(operands), pc, False
    if base.startswith(("ldrd", "strd")):
        return "dual", 0, False, False
    if base.startswith(("ldr", "str")):
        return "mem", 0, operands.startswith("pc"), False
    if base.startswith(("sdiv", "udiv")):
        return "div", 0, False, False
    if base.startswith(("mla", "mls")):
        return "mla", 0, False, False
    if base.startswith(("mul", "umull", "smull", "umlal", "smlal", "smmul")):
        return "mul", 0, False, False
    if base.startswith("mov") and operands.startswith("pc"):
        return "alu", 0, True, False
    return "alu", 0, False, False


class Block:
    """One translated block: its instructions' static costs, with the last
    instruction's branch left to the trace (taken or not)."""

    def __init__(self, insns):
        self.n = len(insns)
        self.classes = defaultdict(int)  # class -> count (cost units)
        self.fallthrough = None
        self.ends_in_branch = None  # None, "always" or "conditional"
        previous_mem = False
        for i, (pc, size, mnemonic, operands) in enumerate(insns):
            cls, extra, branch, conditional = classify(mnemonic, operands)
            last = i == len(insns) - 1
            if cls == "mem":
                cls = "mem_pipelined" if previous_mem else "mem"
            previous_mem = cls in ("mem", "mem_pipelined")
            if cls == "branch":
                if last:
                    self.ends_in_branch = "conditional" if conditional else "always"
                    self.fallthrough = pc + size
                else:
                    # A branch inside a block is one QEMU did not end the
                    # block at: count it as not taken.
                    self.classes["branch_not_taken"] += 1
                continue
            self.classes[cls] += 1
            if cls in ("multi", "fmulti"):
                self.classes[cls + "_reg"] += extra
            if branch and last:
                # POP {pc}, LDR pc, MOV pc: a taken branch on top.
                self.ends_in_branch = "always"
                self.fallthrough = pc + size


def mark_name(symbol):
    """`mark::lstm` from a mangled `_ZN11bn_firmware4mark4lstm17h…E`."""
    m = MARK.search(symbol)
    if not m:
        return None
    return symbol[m.end():m.end() + int(m.group(1))]


def analyse(lines):
    blocks = {}
    pending = None  # instructions of the block being read from `in_asm`
    spans = defaultdict(lambda: {"updates": 0, "instructions": 0,
                                 "classes": defaultdict(int)})
    current = None
    previous = None  # the last executed block, to tell a taken branch
    # The marker whose block ran last: a marker that QEMU translated as two
    # blocks (one that straddles a page boundary) opens one span, not two.
    last_mark = None
    for line in lines:
        if line.startswith("Trace "):
            if pending:
                blocks[pending[0][0]] = Block(pending)
                pending = None
            open_bracket = line.index("[")
            pc = int(line[open_bracket + 10:open_bracket + 18], 16)
            if "4mark" in line:
                name = mark_name(line[line.index("]") + 2:].strip())
                if name is not None:
                    current = None if name == "end" else name
                    if current is not None and name != last_mark:
                        spans[current]["updates"] += 1
                    last_mark = name
                    previous = None
                    continue
            last_mark = None
            if current is None:
                previous = None
                continue
            span = spans[current]
            if previous is not None and previous.ends_in_branch is not None:
                taken = (previous.ends_in_branch == "always"
                         or pc != previous.fallthrough)
                span["classes"]["branch_taken" if taken else "branch_not_taken"] += 1
            block = blocks.get(pc)
            if block is None:
                previous = None
                continue
            span["instructions"] += block.n
            for cls, count in block.classes.items():
                span["classes"][cls] += count
            previous = block
            continue
        m = INSN.match(line)
        if m:
            pc = int(m.group(1), 16)
            size = 2 * len(m.group(2).split())
            if pending is None:
                pending = []
            pending.append((pc, size, m.group(3), m.group(4)))
        elif pending and not line.strip():
            blocks[pending[0][0]] = Block(pending)
            pending = None
    out = {}
    for name, span in spans.items():
        n = max(span["updates"], 1)
        m4 = sum(COSTS[c][0] * k for c, k in span["classes"].items())
        m7 = sum(COSTS[c][1] * k for c, k in span["classes"].items())
        top = sorted(((COSTS[c][0] * k, c) for c, k in span["classes"].items()), reverse=True)
        out[name] = {
            "updates": span["updates"],
            "instructions_per_update": span["instructions"] / n,
            "m4f_cycles_per_update": m4 / n,
            "m7_cycles_per_update": m7 / n,
            "m4f_cycles_by_class": {c: v / n for v, c in top if v},
        }
    return out


def main():
    if len(sys.argv) not in (2, 4) or (len(sys.argv) == 4 and sys.argv[2] != "--json"):
        sys.exit(__doc__)
    with open(sys.argv[1], errors="replace") as f:
        result = analyse(f)
    if not result:
        sys.exit("FAIL: no marked estimator spans in the trace (no mark:: symbols?)")
    print(f"{'estimator':<13} {'updates':>7} {'instr/update':>13} {'M4F cycles':>11} "
          f"{'M7 cycles':>10}  largest M4F shares")
    for name, r in result.items():
        total = r["m4f_cycles_per_update"]
        shares = ", ".join(f"{c} {100 * v / total:.0f}%"
                           for c, v in list(r["m4f_cycles_by_class"].items())[:4])
        print(f"{name:<13} {r['updates']:>7} {r['instructions_per_update']:>13,.0f} "
              f"{total:>11,.0f} {r['m7_cycles_per_update']:>10,.0f}  {shares}")
    if len(sys.argv) == 4:
        with open(sys.argv[3], "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
