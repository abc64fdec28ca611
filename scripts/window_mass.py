#!/usr/bin/env python3
"""What the training draws teach about one situation: a person standing still 1.2-2.5 m from a
closed part, which is where every generation of an opening starts. For each kind of clip, the
share of the draw mass whose window starts in that situation, and how often the window then
walks more than 0.5 m towards the object.

    python3 scripts/window_mass.py /work/data/corpus14 \
        [--weights '{"close": 3, "open_close": 2.5, "take_out": 2, "put_in": 2}'] \
        [--p-interaction 0.85] [--start-fraction 0.3] [--locomotion-pool object_free|task_free]

It mirrors `train::dataset` (windows of 60 model frames at 15 fps, a hop of 4; a window is an
interaction window when any frame is near the object, by the shard's locomotion mask; interaction
batches draw a sequence by its action weight, then its first frame with --start-fraction or one
of its interaction windows; locomotion batches draw any locomotion window alike). Rows marked
`L:` are locomotion-pool windows. Found in issue #33: in corpus12+ every interaction clip ends in
1.5-5 s of standing with the part back where it started, and those idle tails sit in the
locomotion pool, where they teach "standing near a closed part: stay" (docs/training.md,
stage 14g). Pure Python: the shard reader is scripts/corpus_paths.py's."""
import argparse
import collections
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from corpus_paths import tensors  # noqa: E402

WINDOW, HOP, STRIDE = 60, 4, 2  # model frames, model frames, corpus frames per model frame


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("corpus")
    p.add_argument("--weights", default='{"close": 3.0, "open_close": 2.5, "take_out": 2.0, "put_in": 2.0}')
    p.add_argument("--p-interaction", type=float, default=0.85)
    p.add_argument("--start-fraction", type=float, default=0.3)
    p.add_argument("--locomotion-pool", choices=["all", "object_free", "task_free"], default="all")
    a = p.parse_args()
    weights = json.loads(a.weights)
    manifest = json.load(open(f"{a.corpus}/manifest.json"))
    shards, runs, loco, free_loco = {}, [], [], 0
    names = ["frame_offsets", "root_translation", "object_state", "locomotion_mask"]
    for s in manifest["sequences"]:
        if s["split"] != "train":
            continue
        if s["shard"] not in shards:
            shards[s["shard"]] = tensors(f"{a.corpus}/{s['shard']}", names)
        d = shards[s["shard"]]
        first, end = d["frame_offsets"][s["index"]], d["frame_offsets"][s["index"] + 1]
        idx = list(range(first, end, STRIDE))
        n = len(idx)
        rt, state, near_mask = d["root_translation"], d["object_state"], d["locomotion_mask"]
        has_object = s.get("object") is not None
        if has_object:
            ox, oz = s["placement"]["position_xz"]
            full = s["object"]["params"]["max_opening"]

        def situation(w):
            """(standing still, part closed, distance, metres walked towards the object)."""
            i, j, k = idx[w], idx[min(w + WINDOW - 1, n - 1)], idx[min(w + 3, n - 1)]
            x, z = rt[3 * i], rt[3 * i + 2]
            speed = math.hypot(rt[3 * k] - x, rt[3 * k + 2] - z) / (3 / 15)
            dist = math.hypot(ox - x, oz - z)
            later = math.hypot(ox - rt[3 * j], oz - rt[3 * j + 2])
            return speed < 0.15, state[i] / full < 0.05 if full else True, dist, dist - later

        inter, loc = [], []
        last, w = max(n - WINDOW, 0), 0
        while True:
            e = min(w + WINDOW, n)
            (inter if has_object and any(near_mask[idx[f]] == 0 for f in range(w, e)) else loc).append(w)
            if w >= last:
                break
            w = min(w + HOP, last)
        detail = s["provenance"].get("detail", "")
        kind = detail.split(" ")[2] if detail.startswith("scene") else s["action"]
        if not has_object:
            free_loco += len(loc)
            continue
        if inter:
            runs.append((weights.get(s["action"], 1.0), kind, [situation(0)], [situation(w) for w in inter]))
        if a.locomotion_pool == "all" or (a.locomotion_pool == "task_free" and s["action"] == "locomotion"):
            loco += [("L:" + kind, situation(w)) for w in loc]
    total_loco = len(loco) + free_loco
    total_weight = sum(r[0] for r in runs)
    mass, walks = collections.Counter(), collections.Counter()
    hit = lambda t: t[0] and t[1] and 1.2 < t[2] < 2.5
    for weight, kind, starts, windows in runs:
        for pool, share in ((starts, a.start_fraction), (windows, 1 - a.start_fraction)):
            for t in pool:
                if hit(t):
                    m = a.p_interaction * weight / total_weight * share / len(pool)
                    mass[kind] += m
                    walks[kind] += m * (t[3] > 0.5)
    for kind, t in loco:
        if hit(t):
            m = (1 - a.p_interaction) / total_loco
            mass[kind] += m
            walks[kind] += m * (t[3] > 0.5)
    total = sum(mass.values())
    if total == 0:
        raise SystemExit(f"{a.corpus}: no window starts standing 1.2-2.5 m from a closed part")
    print(f"{a.corpus}: {total * 100:.2f} % of the drawn windows start standing 1.2-2.5 m from a closed "
          f"part; {sum(walks.values()) / total * 100:.0f} % of those walk > 0.5 m towards it")
    for kind, m in mass.most_common():
        if m == 0:
            continue
        print(f"  {kind:18s} {m / total * 100:5.1f} % of them, {walks[kind] / m * 100:4.0f} % walk towards it")


if __name__ == "__main__":
    main()
