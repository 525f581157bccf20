#!/usr/bin/env python3
"""Worst stack of one control tick: servo_apply<S> and everything it calls, from the call graphs
that GCC writes with -fcallgraph-info=su (.ci files: every function's frame and its callees).

Usage: stack_report.py OBJ_DIR [ELF]
Functions outside the call graphs (libgcc's soft-float double helpers, memset) are costed from
the ELF's disassembly when it is given (elf_frames), else shown as unknown. A frame GCC marks "dynamic" (not bounded) fails the
report: the worst case would not be known.
"""
import glob
import os
import re
import subprocess
import sys

NODE = re.compile(r'^node: \{ title: "([^"]+)" label: "([^"]*)"')
EDGE = re.compile(r'^edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
FRAME = re.compile(r'\\n(\d+) bytes \(([^)]+)\)')


def load(obj_dir):
    nodes, edges = {}, {}
    for ci in glob.glob(os.path.join(obj_dir, "**", "*.ci"), recursive=True):
        for line in open(ci):
            m = NODE.match(line)
            if m:
                title, label = m.groups()
                f = FRAME.search(label)
                name = label.split("\\n")[0]
                if f or title not in nodes:
                    nodes[title] = (name, int(f.group(1)) if f else None, f.group(2) if f else None)
                continue
            m = EDGE.match(line)
            if m:
                edges.setdefault(m.group(1), set()).add(m.group(2))
    return nodes, edges


def elf_frames(elf):
    """Worst stack of each function of the ELF from its disassembly: the prologue's push, vpush,
    pre-decrementing store and sub sp, plus the worst of what it calls (bl) or falls through
    to; for the library routines that have no call graph of their own (libgcc, newlib)."""
    objdump = os.environ.get("OBJDUMP", "arm-none-eabi-objdump")
    out = subprocess.run([objdump, "-d", elf], capture_output=True, text=True, check=True).stdout
    order, own, calls, falls = [], {}, {}, {}
    cur, n, last = None, 0, ""
    for line in out.splitlines():
        m = re.match(r'^[0-9a-f]+ <([^>]+)>:', line)
        if m:
            if cur is not None:
                falls[cur] = not re.match(r'(b|b\.w|bx|pop\S*\s.*pc|ldr\S*\s+pc|ldmia\S*\s.*pc)\b', last)
            cur, n, last = m.group(1), 0, ""
            order.append(cur)
            own[cur], calls[cur] = 0, set()
            continue
        ins = line.split("\t")
        if cur is None or len(ins) < 3:
            continue
        op = ins[2].strip()
        args = ins[3].strip() if len(ins) > 3 else ""
        if op != "nop":
            last = (op + " " + args).strip()
        c = re.search(r'<([^>+]+)>', args)
        if op in ("bl", "blx") and c:
            calls[cur].add(c.group(1))
        n += 1
        if n > 8:
            continue
        regs = re.search(r'\{([^}]*)\}', args)
        if op.startswith(("push", "vpush")) or (op.startswith("stmdb") and args.startswith("sp!")):
            count = 0
            for r in regs.group(1).split(",") if regs else []:
                r = r.strip()
                if "-" in r:
                    a, b = r.split("-")
                    count += int(re.sub(r'\D', '', b)) - int(re.sub(r'\D', '', a)) + 1
                else:
                    count += 1
            own[cur] += count * (8 if regs and regs.group(1).strip().startswith("d") else 4)
        m = re.match(r'str\S*\s+\S+,\s*\[sp,\s*#-(\d+)\]!', last)
        if m:
            own[cur] += int(m.group(1))
        m = re.match(r'sub(?:\.w)?\s+sp,\s*(?:sp,\s*)?#(\d+)', last)
        if m:
            own[cur] += int(m.group(1))
    if cur is not None:
        falls[cur] = False
    nxt = {a: b for a, b in zip(order, order[1:])}
    memo = {}

    def worst(f, seen=()):
        if f in memo:
            return memo[f]
        if f in seen or f not in own:
            return None
        subs = [worst(c, seen + (f,)) for c in calls[f]]
        if falls.get(f) and f in nxt:
            subs.append(worst(nxt[f], seen + (f,)))
        if any(x is None for x in subs):
            memo[f] = None
        else:
            memo[f] = own[f] + max(subs, default=0)
        return memo[f]

    frames = {f: worst(f) for f in order}
    # Aliases (__aeabi_dadd = __adddf3): every name at an address gets that address's frame.
    nm = os.environ.get("NM", "arm-none-eabi-nm")
    by_addr = {}
    for line in subprocess.run([nm, elf], capture_output=True, text=True, check=True).stdout.splitlines():
        parts = line.split()
        if len(parts) == 3:
            by_addr.setdefault(parts[0], []).append(parts[2])
    for names in by_addr.values():
        known = [frames[x] for x in names if frames.get(x) is not None]
        for x in names:
            if known and frames.get(x) is None:
                frames[x] = max(known)
    return frames


def main():
    obj_dir = sys.argv[1]
    elf = sys.argv[2] if len(sys.argv) > 2 else None
    nodes, edges = load(obj_dir)
    leaves = elf_frames(elf) if elf else {}
    unbounded = []

    def frame(t):
        name, b, kind = nodes.get(t, (t, None, None))
        if b is not None:
            if kind and "dynamic" in kind and "bounded" not in kind:
                unbounded.append(name)
            return b, name
        return leaves.get(t), name

    memo = {}

    def worst(t, stack=()):
        if t in stack:
            raise SystemExit(f"recursion through {nodes.get(t, (t,))[0]}: no bound")
        if t in memo:
            return memo[t]
        b, name = frame(t)
        best, path = 0, []
        for c in sorted(edges.get(t, ())):
            cb, cp = worst(c, stack + (t,))
            if cb is None:
                best, path = None, cp
                break
            if cb > best:
                best, path = cb, cp
        total = None if b is None or best is None else b + best
        memo[t] = (total, [(name, b)] + path)
        return memo[t]

    roots = [t for t, (name, b, k) in nodes.items() if "servo_apply(" in name and b is not None]
    if not roots:
        raise SystemExit("no servo_apply in the call graphs of " + obj_dir)
    ok = True
    for r in sorted(roots, key=lambda t: nodes[t][0]):
        total, path = worst(r)
        set_name = re.search(r'\[with S = (.*)\]', nodes[r][0])
        print(f"servo_apply<{set_name.group(1) if set_name else '?'}>: worst stack of one tick "
              f"{total if total is not None else 'unknown'} bytes")
        for name, b in path:
            print(f"    {b if b is not None else '?':>5}  {name[:110]}")
        ok = ok and total is not None
    if unbounded:
        print("unbounded (dynamic) frames: " + ", ".join(sorted(set(unbounded))))
        ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
