"""How long the corpus's compound clips hold the part open between opening and closing.

    .cache/venv-read/bin/python scripts/corpus_holds.py /work/data/corpus20 [SHARDS]

Per action (open_close, take_out, put_in; training split, the first SHARDS shards, default 8):
the clip's length, the first frame the part moves (more than 5 % of its range per second), the
frame of its peak, and the hold: from the peak to the next frame it moves. docs/training.md
("Does the network carry a motion on?") quotes it.
"""
import collections
import json
import sys

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
import giraf_read as g  # noqa: E402

root = sys.argv[1]
shards = int(sys.argv[2]) if len(sys.argv) > 2 else 8
manifest = json.load(open(f"{root}/manifest.json"))
fps = manifest["fps"]
by_shard = collections.defaultdict(list)
for s in manifest["sequences"]:
    if s["split"] == "train" and s["action"] in ("open_close", "take_out", "put_in"):
        by_shard[s["shard"]].append(s)
rows = collections.defaultdict(list)
for shard, seqs in sorted(by_shard.items())[:shards]:
    data = g.read_shard(f"{root}/{shard}")
    for s in seqs:
        state = data[s["index"]]["object_state"].astype(float)
        span = state.max() - state.min()
        if span < 1e-3:
            continue
        moving = np.where(np.abs(np.diff(state)) / span * fps > 0.05)[0]
        peak = int(np.argmax(state))
        after = moving[moving > peak]
        rows[s["action"]].append((
            len(state) / fps,
            moving[0] / fps if len(moving) else np.nan,
            peak / fps,
            (after[0] - peak) / fps if len(after) else np.nan,
        ))
for action, r in sorted(rows.items()):
    a = np.array(r)
    print(f"{action}: {len(a)} clips; length {np.median(a[:, 0]):.1f} s, first motion "
          f"{np.nanmedian(a[:, 1]):.1f} s, peak at {np.median(a[:, 2]):.1f} s, hold "
          f"{np.nanmedian(a[:, 3]):.1f} s (p90 {np.nanpercentile(a[:, 3], 90):.1f}) — medians")
