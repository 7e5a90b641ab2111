"""Run inside Blender (``blender -b --python read_bvh.py -- in.bvh out.json``): import a BVH with Blender's own
importer and write every frame's bone heads (world, Blender's Z-up metres) and the bone names as JSON."""
import builtins
import json
import sys

import bpy

_open = builtins.open


def _open_ru(file, mode="r", *args, **kwargs):
    # Blender 3.4's BVH importer opens with mode 'rU', which Python 3.11 no longer accepts
    return _open(file, mode.replace("U", ""), *args, **kwargs)


builtins.open = _open_ru
src, dst = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=src, global_scale=1.0, frame_start=1, use_fps_scale=False,
                        update_scene_fps=True, update_scene_duration=True, rotate_mode="NATIVE")
arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
scene = bpy.context.scene
frames = []
first, last = (int(round(v)) for v in arm.animation_data.action.frame_range)
for f in range(first, last + 1):
    scene.frame_set(f)
    frames.append({b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones})
with _open(dst, "w") as out:
    json.dump({"frames": frames, "version": bpy.app.version_string}, out)
