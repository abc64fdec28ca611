#!/usr/bin/env python3
"""Where the person goes in generated motion JSONs (giraf sample / giraf eval success): the
pelvis (x, z) and heading every second for the first 4 s and at the end, and the part's state
at the start, its peak and at the end. The object stands at the origin facing +z, so a walk up
to it is z falling towards 0 with the heading near ±180°.

    python3 scripts/root_paths.py DIR

Used in issue #33 to tell a drift (facing the object, 0.1-0.8 m in 4 s), a walk past (the
heading turning away) and an approach apart (docs/training.md, stages 14-16)."""
import glob
import json
import math
import sys


def heading(r6):
    """Degrees about +y of the pelvis's forward axis (its 6D rotation's third column)."""
    a, b = r6[0:3], r6[3:6]
    na = math.sqrt(sum(x * x for x in a))
    a = [x / na for x in a]
    d = sum(x * y for x, y in zip(a, b))
    b = [y - d * x for x, y in zip(a, b)]
    nb = math.sqrt(sum(x * x for x in b))
    b = [x / nb for x in b]
    c = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    return math.degrees(math.atan2(c[0], c[2]))


def main():
    files = [f for f in sorted(glob.glob(sys.argv[1] + "/*.json")) if not f.endswith("success.json")]
    for f in files:
        d = json.load(open(f))
        if "root_translation" not in d:
            continue
        rt, r6, fps, st = d["root_translation"], d["rotations_6d"], d["fps"], d["object_state"]
        n = len(rt)
        at = [i for i in (0, round(fps), round(2 * fps), round(3 * fps), round(4 * fps), n - 1) if i < n]
        path = " ".join(f"({rt[i][0]:+.2f},{rt[i][2]:+.2f} h{heading(r6[i]):+4.0f})" for i in at)
        print(f"{f.split('/')[-1][:36]:36s} {path} state {st[0]:.2f}->{max(st):.2f}->{st[-1]:.2f}")


if __name__ == "__main__":
    main()
