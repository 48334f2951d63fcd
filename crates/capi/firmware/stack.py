"""Worst-case stack of the C interface's entry points on thumbv7em, read from the
linked test image's disassembly (llvm-objdump -d): each function's frame from its
prologue (push/push.w lists, vpush lists, sub sp immediates), the call graph from its
bl/b.w/b targets (a branch to another function's start is a tail call: the caller's
frame is gone by then), and an indirect call (blx rN) taken as the deepest function
whose address is stored in the image's data (vtables). Recursion is reported, not
followed. Usage: stack.py IMAGE.elf DISASSEMBLY.txt ROOT=BOUND... (bytes); exits 1
when a root's worst path exceeds its bound."""
import re
import struct
import sys

elf, dis, roots = sys.argv[1], sys.argv[2], sys.argv[3:]

funcs, order = {}, []
cur = None
for line in open(dis):
    m = re.match(r'^([0-9a-f]+) <(.*)>:$', line)
    if m:
        cur = m.group(2)
        funcs[cur] = {'addr': int(m.group(1), 16), 'frame': 0, 'calls': set(), 'tails': set(), 'indirect': False}
        order.append(cur)
        continue
    if cur is None:
        continue
    f = funcs[cur]
    m = re.search(r'\spush(?:\.w)?\s+\{([^}]*)\}', line)
    if m:
        f['frame'] += 4 * len(m.group(1).split(','))
        continue
    m = re.search(r'\svpush\s+\{([^}]*)\}', line)
    if m:
        n = 0
        regs = [r.strip() for r in m.group(1).split(',')]
        for r in regs:
            if '-' in r:
                a, b = r.split('-')
                n += int(b.strip()[1:]) - int(a.strip()[1:]) + 1
            else:
                n += 1
        f['frame'] += (8 if regs[0].startswith('d') else 4) * n
        continue
    m = re.search(r'\ssub(?:\.w|w)?\s+sp,\s*(?:sp,\s*)?#(\d+)', line)
    if m:
        f['frame'] += int(m.group(1))
        continue
    if re.search(r'\ssub(?:\.w)?\s+sp,\s*(?:sp,\s*)?r\d+', line):
        f['frame'] += 1 << 30  # a dynamic frame: unbounded here
        continue
    m = re.search(r'\s(bl|b\.w|b|bne|beq|b[a-z]{2}\.w|b[a-z]{2})\s+0x[0-9a-f]+ <([^+>]+)>', line)
    if m and m.group(2) != cur:
        (f['calls'] if m.group(1) == 'bl' else f['tails']).add(m.group(2))
        continue
    if re.search(r'\sblx\s+r\d+', line):
        f['indirect'] = True

# functions whose address (with the Thumb bit) is stored in the image's sections
b = open(elf, 'rb').read()
shoff, = struct.unpack_from('<I', b, 0x20)
shentsize, shnum, _ = struct.unpack_from('<HHH', b, 0x2E)
by_addr = {f['addr']: n for n, f in funcs.items()}
taken = set()
for i in range(shnum):
    _, typ, flags, _, off, size = struct.unpack_from('<IIIIII', b, shoff + i * shentsize)
    if typ != 1 or flags & 0x4:  # PROGBITS, not executable
        continue
    for k in range(off, off + size - 3, 4):
        w, = struct.unpack_from('<I', b, k)
        if w & 1 and (w & ~1) in by_addr and not by_addr[w & ~1].startswith('gw_'):
            taken.add(by_addr[w & ~1])

memo, recursive = {}, set()


def depth(n, stack=()):
    if n in memo:
        return memo[n]
    if n in stack:
        recursive.add(n)
        return 0
    f = funcs.get(n)
    if f is None:
        return 0
    s = stack + (n,)
    deep = max([depth(c, s) for c in f['calls']] + [0])
    if f['indirect']:
        deep = max(deep, max([depth(t, s) for t in taken] + [0]))
    tail = max([depth(t, s) for t in f['tails']] + [0])
    memo[n] = max(f['frame'] + deep, tail)
    return memo[n]


ok = True
print('| entry point | own frame | worst path |')
print('|---|---|---|')
for r in roots:
    name, bound = r.split('=')
    if name not in funcs:
        print(f'| `{name}` | not in the image | |')
        ok = False
        continue
    d = depth(name)
    print(f'| `{name}` | {funcs[name]["frame"]} | {d} |')
    if d > int(bound):
        print(f'stack: {name} needs {d} bytes, above its bound {bound}', file=sys.stderr)
        ok = False
if recursive:
    print('recursion (not followed): ' + ', '.join(sorted(recursive)[:5]), file=sys.stderr)
sys.exit(0 if ok else 1)
