#!/usr/bin/env python3
"""How a corpus's clips of one action move at their start: the root's displacement over the first
seconds, along the line from the start to the object and across it (metres, medians).

    python3 scripts/corpus_paths.py /work/data/corpus14 [--action open] [--seconds 2] [--clips 60]

Pure Python (no numpy): a safetensors shard is an 8-byte little-endian header length, a JSON
header naming each tensor's dtype, shape and byte range, then the raw little-endian data. Used
in issue #33 to check that the corpus's openings walk towards the object while the fine-tuned
models walked across its front (docs/training.md, stage 14)."""
import argparse
import json
import math
import statistics
import struct


def tensors(path, names):
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        out = {}
        for k in names:
            a, b = header[k]["data_offsets"]
            f.seek(8 + n + a)
            raw = f.read(b - a)
            fmt = {"F32": "f", "I64": "q", "U8": "B"}[header[k]["dtype"]]
            out[k] = struct.unpack("<%d%s" % (len(raw) // struct.calcsize(fmt), fmt), raw)
        return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("corpus")
    p.add_argument("--action", default="open")
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--clips", type=int, default=60)
    a = p.parse_args()
    manifest = json.load(open(f"{a.corpus}/manifest.json"))
    picked = [s for s in manifest["sequences"]
              if s["split"] == "train" and s["action"] == a.action
              and s["provenance"].get("generator") == "synth"][: a.clips]
    shards, rows = {}, []
    for s in picked:
        if s["shard"] not in shards:
            shards[s["shard"]] = tensors(f"{a.corpus}/{s['shard']}", ["frame_offsets", "root_translation"])
        d = shards[s["shard"]]
        first, end = d["frame_offsets"][s["index"]], d["frame_offsets"][s["index"] + 1]
        later = min(first + round(a.seconds * s["fps"]), end - 1)
        rt = d["root_translation"]
        x0, z0 = rt[3 * first], rt[3 * first + 2]
        x1, z1 = rt[3 * later], rt[3 * later + 2]
        ox, oz = s["placement"]["position_xz"]
        dist = math.hypot(ox - x0, oz - z0)
        ux, uz = (ox - x0) / dist, (oz - z0) / dist
        dx, dz = x1 - x0, z1 - z0
        rows.append((dist, dx * ux + dz * uz, abs(-dx * uz + dz * ux)))
    if not rows:
        raise SystemExit(f"{a.corpus}: no synthetic training clips of action {a.action!r}")
    med = lambda i: statistics.median(r[i] for r in rows)
    print(f"{a.corpus}: {len(rows)} {a.action} clips; start {med(0):.2f} m from the object; "
          f"in the first {a.seconds:g} s the root moves {med(1):.2f} m towards it and {med(2):.2f} m across (medians)")


if __name__ == "__main__":
    main()
