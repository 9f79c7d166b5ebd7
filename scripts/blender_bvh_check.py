# Opens a BVH in Blender (headless) and prints the armature and a few joint positions, to check
# that a file `coamd export-bvh` wrote imports there with the motion's joints:
#   blender -b --factory-startup --python scripts/blender_bvh_check.py -- motion.bvh
# Blender's axes are Z up: a coamd joint (x, y, z) shows as (x, -z, y), in metres (scale 0.01).
import builtins
import sys

import bpy

_open = builtins.open


def _open_without_u(file, mode="r", *args, **kwargs):
    return _open(file, mode.replace("U", ""), *args, **kwargs)


builtins.open = _open_without_u  # Blender 3.4's BVH importer opens with "rU", which Python 3.11 refuses

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=path, global_scale=0.01, frame_start=1, use_fps_scale=False,
                        rotate_mode="NATIVE", axis_forward="-Z", axis_up="Y")
armature = next(o for o in bpy.data.objects if o.type == "ARMATURE")
print("armature", armature.name, "with", len(armature.data.bones), "bones")
for frame in (1, 40, 80):
    bpy.context.scene.frame_set(frame)
    heads = {name: tuple(round(v, 4) for v in armature.matrix_world @ armature.pose.bones[name].head)
             for name in ("pelvis", "head", "l_wrist", "r_foot")}
    print("frame", frame, heads)
