"""Reads a giraf export the way a Blender user does and reports what Blender sees.

Run headless by tests/export_tools.rs (Debian's Blender 3.4):

    blender -b --factory-startup --python scripts/blender_check.py -- \
        --glb m.glb --bvh m.bvh --positions m.positions.json --out report.json

Blender imports the .glb with its bundled glTF importer and the .bvh with its BVH importer,
evaluates the armature (and the part's object) at several frames, converts Blender's Z-up world
back to glTF's Y-up, and writes the distances to the positions giraf's own forward kinematics
gives (`giraf export --out m.positions.json`). The test asserts on the report; this script only
measures, so a failure shows every number at once.
"""
import argparse
import json
import sys

import numpy as np

# Debian's Blender 3.4 glTF importer still says `np.bool`, which numpy 1.24 removed; Debian
# ships a newer numpy than the importer was written for.
if not hasattr(np, "bool"):
    np.bool = bool

import bpy  # noqa: E402
from mathutils import Matrix, Vector  # noqa: E402

# glTF (and BVH with axis_up=Y, axis_forward=-Z) Y-up → Blender Z-up: (x, y, z) → (x, -z, y).
BLENDER_FROM_GLTF = Matrix(((1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 0, 0, 1)))
GLTF_FROM_BLENDER = BLENDER_FROM_GLTF.inverted()


def to_gltf(v):
    g = GLTF_FROM_BLENDER @ Vector((v[0], v[1], v[2], 1.0))
    return np.array([g[0], g[1], g[2]])


def clear():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def armatures():
    return [o for o in bpy.data.objects if o.type == "ARMATURE"]


def action_of(obj):
    anim = obj.animation_data
    return anim.action if anim is not None else None


def key_count(action):
    return max((len(fc.keyframe_points) for fc in action.fcurves), default=0)


def probe_frames(n):
    return sorted({0, n // 4, n // 2, (3 * n) // 4, n - 1})


def joint_errors(arm, ref, frames, first_frame, names):
    """Largest distance (m) per probed frame between Blender's bone heads and ours, per joint."""
    scene = bpy.context.scene
    worst = {}
    per_frame = []
    for f in frames:
        scene.frame_set(int(first_frame) + f)
        bpy.context.view_layer.update()
        errs = {}
        for j, name in enumerate(ref["joint_names"]):
            if name not in names:
                continue
            pb = arm.pose.bones[names[name]]
            got = to_gltf(arm.matrix_world @ pb.head)
            errs[name] = float(np.linalg.norm(got - np.array(ref["positions"][f][j])))
        per_frame.append({"frame": f, "max_m": max(errs.values()), "worst": max(errs, key=errs.get)})
        for k, v in errs.items():
            worst[k] = max(worst.get(k, 0.0), v)
    return worst, per_frame


def check_glb(path, ref):
    clear()
    scene = bpy.context.scene
    # The importer turns glTF seconds into frames at the scene's rate: ask for the clip's.
    scene.render.fps = int(round(ref["fps"]))
    scene.render.fps_base = 1.0
    bpy.ops.import_scene.gltf(filepath=path)
    arms = armatures()
    out = {"armatures": len(arms)}
    if len(arms) != 1:
        return out
    arm = arms[0]
    names = {b.name: b.name for b in arm.data.bones}
    out["bones"] = len(arm.data.bones)
    out["missing_joints"] = [n for n in ref["joint_names"] if n not in names]
    out["meshes"] = sorted(o.name for o in bpy.data.objects if o.type == "MESH")
    act = action_of(arm)
    out["body_action"] = act.name if act else None
    if act is None:
        return out
    start, end = act.frame_range
    out["frame_range"] = [start, end]
    out["keys"] = key_count(act)
    out["scene_fps"] = scene.render.fps / scene.render.fps_base
    n = len(ref["positions"])
    frames = probe_frames(n)
    worst, per_frame = joint_errors(arm, ref, frames, start, names)
    out["joint_max_m"] = max(worst.values())
    out["wrist_max_m"] = max(worst.get("left_wrist", 0.0), worst.get("right_wrist", 0.0))
    out["per_frame"] = per_frame
    # The same probes five frames late: how far off a reading one step out of time would be,
    # so that a pass within 1 cm says something.
    late, _ = joint_errors(arm, ref, frames[:-1], start + 5, names)
    out["joint_max_m_5_frames_late"] = max(late.values())
    obj = ref.get("object")
    if obj:
        node = bpy.data.objects.get(obj["mesh_node"])
        out["part_node_found"] = node is not None
        if node is not None:
            # The part's action sits on the pivot (revolute) or the part itself (prismatic).
            holder = node if action_of(node) else node.parent
            out["part_action"] = action_of(holder).name if holder and action_of(holder) else None
            probes = [Vector((0, 0, 0, 1)), Vector((0.3, 0, 0, 1)), Vector((0, 0.3, 0, 1)), Vector((0, 0, 0.3, 1))]
            errs = []
            moved = []
            for f in frames:
                scene.frame_set(int(start) + f)
                bpy.context.view_layer.update()
                m_gltf = GLTF_FROM_BLENDER @ node.matrix_world @ BLENDER_FROM_GLTF
                want = np.array(obj["world_from_part"][f]).reshape(4, 4).T  # column-major
                e = 0.0
                for p in probes:
                    got = np.array(m_gltf @ p)[:3]
                    exp = (want @ np.array(p))[:3]
                    e = max(e, float(np.linalg.norm(got - exp)))
                errs.append(e)
                moved.append(obj["state"][f])
            out["part_max_m"] = max(errs)
            out["part_states_probed"] = moved
    return out


def check_bvh(path, ref):
    clear()
    # Debian's Blender 3.4 BVH importer opens the file with mode "rU", which Python 3.11 (the
    # one Debian's Blender runs) refuses; a module-level `open` that drops the "U" fixes it.
    from io_anim_bvh import import_bvh
    import builtins

    import_bvh.open = lambda file, mode="r", *a, **k: builtins.open(file, mode.replace("U", ""), *a, **k)
    bpy.ops.import_anim.bvh(
        filepath=path,
        global_scale=0.01,  # giraf's BVH is in centimetres
        frame_start=1,
        use_fps_scale=False,
        update_scene_fps=True,
        update_scene_duration=True,
        rotate_mode="NATIVE",
        axis_forward="-Z",
        axis_up="Y",
    )
    arms = armatures()
    out = {"armatures": len(arms)}
    if len(arms) != 1:
        return out
    arm = arms[0]
    scene = bpy.context.scene
    names = {b.name: b.name for b in arm.data.bones}
    out["bones"] = len(arm.data.bones)
    out["missing_joints"] = [n for n in ref["joint_names"] if n not in names]
    act = action_of(arm)
    if act is None:
        return out
    start, end = act.frame_range
    out["frame_range"] = [start, end]
    out["scene_fps"] = scene.render.fps / scene.render.fps_base
    n = len(ref["positions"])
    frames = probe_frames(n)
    worst, per_frame = joint_errors(arm, ref, frames, start, names)
    out["joint_max_m"] = max(worst.values())
    out["wrist_max_m"] = max(worst.get("left_wrist", 0.0), worst.get("right_wrist", 0.0))
    out["root_max_m"] = worst.get(ref["joint_names"][0], float("inf"))
    out["per_frame"] = per_frame
    return out


def main():
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    ap = argparse.ArgumentParser()
    ap.add_argument("--glb", required=True)
    ap.add_argument("--bvh", required=True)
    ap.add_argument("--positions", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    with open(a.positions) as f:
        ref = json.load(f)
    report = {"blender": bpy.app.version_string, "frames": len(ref["positions"]), "fps": ref["fps"]}
    report["glb"] = check_glb(a.glb, ref)
    report["bvh"] = check_bvh(a.bvh, ref)
    with open(a.out, "w") as f:
        json.dump(report, f, indent=1)


main()
