"""Reading giraf's files in Python with numpy (and safetensors for corpus shards) only.

    import giraf_read as g
    m = g.read_motion("clip.json")               # giraf-motion-v1 (giraf sample / the page)
    m["root_translation"]                        # (T, 3) pelvis, metres, Y up
    m["rotations"]                               # (T, 52, 3, 3) parent-relative rotations
    p = g.read_positions("clip.positions.json")  # giraf export --out clip.positions.json
    p["positions"]                               # (T, 52, 3) world joints
    a = g.read_amass("clip.amass.npz")           # giraf export --out clip.amass.npz
    j = g.amass_joints(a, g.read_smplx_model("clip.smplx_body.npz"))  # (T, 55, 3), Y up
    seqs = g.read_shard("corpus/shard-000.safetensors")  # per-sequence dicts of arrays

Everything follows the layouts written in the code (motion_file.rs, export/positions.rs,
export/amass.rs, data/shard.rs); the forward kinematics of `amass_joints` is written from the
AMASS / SMPL-X layout (axis-angle per joint, parents from kintree_table, joints regressed from
the template, pelvis = J_0 + trans, Z up), not from giraf's code, so it checks our exporter
independently (tests/export_tools.rs runs `python3 scripts/giraf_read.py check …` in a venv).
"""
import json
import sys

import numpy as np

# The giraf skeleton's joints in SMPL-X's order minus jaw and eyes (skeleton/joints.rs).
SMPLX_INDEX = list(range(22)) + [i + 3 for i in range(22, 52)]


def matrix_from_6d(r6):
    """PyTorch3D's 6D rotation (first two rows) → 3×3, as giraf writes it."""
    r6 = np.asarray(r6, dtype=np.float64)
    a1, a2 = r6[..., 0:3], r6[..., 3:6]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    a2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = a2 / np.linalg.norm(a2, axis=-1, keepdims=True)
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-2)


def read_motion(path):
    with open(path) as f:
        m = json.load(f)
    if m.get("format") != "giraf-motion-v1":
        raise ValueError(f"{path}: format {m.get('format')!r}, expected 'giraf-motion-v1'")
    out = dict(m)
    out["root_translation"] = np.asarray(m["root_translation"], dtype=np.float64)
    r6 = np.asarray(m["rotations_6d"], dtype=np.float64).reshape(len(m["rotations_6d"]), -1, 6)
    out["rotations"] = matrix_from_6d(r6)
    out["object_state"] = np.asarray(m.get("object_state", []), dtype=np.float64)
    return out


def read_positions(path):
    with open(path) as f:
        p = json.load(f)
    if p.get("format") != "giraf-positions-v1":
        raise ValueError(f"{path}: format {p.get('format')!r}, expected 'giraf-positions-v1'")
    out = dict(p)
    out["positions"] = np.asarray(p["positions"], dtype=np.float64)
    if p.get("object"):
        o = dict(p["object"])
        o["world_from_part"] = np.asarray(o["world_from_part"]).reshape(-1, 4, 4).transpose(0, 2, 1)
        out["object"] = o
    return out


def read_amass(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def read_smplx_model(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def rodrigues(v):
    """Axis-angle (..., 3) → rotation matrices (..., 3, 3)."""
    v = np.asarray(v, dtype=np.float64)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    axis = np.where(angle > 1e-12, v / np.maximum(angle, 1e-12), 0.0)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=-1).reshape(v.shape[:-1] + (3, 3))
    a = angle[..., None]
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + np.sin(a) * k + (1 - np.cos(a)) * (k @ k)


def amass_joints(motion, model):
    """The 55 SMPL-X joints per frame, Y up (AMASS is Z up), from an AMASS npz and a model."""
    j_rest = model["J_regressor"] @ model["v_template"]  # (55, 3)
    parents = model["kintree_table"][0].astype(np.int64)
    parents[0] = -1
    poses = motion["poses"].reshape(len(motion["poses"]), -1, 3)
    rot = rodrigues(poses)  # (T, 55, 3, 3)
    t = len(poses)
    world = np.zeros((t, 55, 3, 3))
    pos = np.zeros((t, 55, 3))
    for j in range(55):
        p = parents[j]
        if p < 0:
            world[:, j] = rot[:, j]
            pos[:, j] = j_rest[j] + motion["trans"]
        else:
            world[:, j] = world[:, p] @ rot[:, j]
            pos[:, j] = pos[:, p] + np.einsum("tab,b->ta", world[:, p], j_rest[j] - j_rest[p])
    # Z up → Y up: (x, y, z) → (x, z, −y).
    yup_from_zup = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    return pos @ yup_from_zup.T


def read_shard(path):
    """A corpus shard: one dict of arrays per sequence (frame ranges from frame_offsets)."""
    from safetensors.numpy import load_file

    t = load_file(path)
    offsets = t["frame_offsets"]
    per_frame = [k for k, v in t.items() if k not in ("frame_offsets", "object_distances")]
    seqs = []
    for s in range(len(offsets) - 1):
        a, b = int(offsets[s]), int(offsets[s + 1])
        d = {k: t[k][a:b] for k in per_frame}
        if "object_distances" in t:
            d["object_distances"] = t["object_distances"][s]
        seqs.append(d)
    return seqs


def check(amass_path, model_path, positions_path, tolerance_m=0.01):
    """The AMASS export's joints (our numpy FK) against giraf's positions: max error, metres."""
    joints = amass_joints(read_amass(amass_path), read_smplx_model(model_path))
    ours = read_positions(positions_path)["positions"]
    err = np.linalg.norm(joints[:, SMPLX_INDEX] - ours, axis=-1)
    return float(err.max())


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "check":
        e = check(*sys.argv[2:5])
        print(json.dumps({"max_joint_error_m": e}))
        sys.exit(0 if e < 0.01 else 1)
    if len(sys.argv) == 3 and sys.argv[1] == "motion":
        m = read_motion(sys.argv[2])
        print(json.dumps({"frames": len(m["root_translation"]), "fps": m["fps"],
                          "joints": m["rotations"].shape[1], "prompt": m["prompt"]}))
        sys.exit(0)
    if len(sys.argv) == 3 and sys.argv[1] == "shard":
        seqs = read_shard(sys.argv[2])
        print(json.dumps({"sequences": len(seqs), "frames": int(sum(len(s["root_translation"]) for s in seqs)),
                          "rotations_6d": list(seqs[0]["rotations_6d"].shape[1:]) if seqs else []}))
        sys.exit(0)
    print(__doc__)
    sys.exit(2)
