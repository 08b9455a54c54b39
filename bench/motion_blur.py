# Blender's Vector Blur compositor node on make_motion.py's passes, the peer of prism's vectorblur
# (docs/motion-blur.md). Run by bench/motion_blur.sh:
#
#   blender -b --factory-startup --python bench/motion_blur.py -- SHOT_DIR
#
# Composites SHOT_DIR/passes.exr (Combined, Depth, Vector: what the node reads) through the node
# with its defaults and over a grid of its settings (samples, blur factor, speed min/max, curved),
# and writes each result as SHOT_DIR/blender_vectorblur_<settings>.exr (the defaults' as
# blender_vectorblur_default.exr), with blender_vectorblur_times.json: each setting's median
# compositing time over three runs, less the same graph's time without the node.
import bpy, json, os, sys, time

shot = sys.argv[sys.argv.index("--") + 1]
sc = bpy.context.scene
sc.use_nodes = True
tree = sc.node_tree
for n in list(tree.nodes):
    tree.nodes.remove(n)
img = bpy.data.images.load(os.path.join(shot, "passes.exr"))
src = tree.nodes.new("CompositorNodeImage")
src.image = img
src.layer = "ViewLayer"
vb = tree.nodes.new("CompositorNodeVecBlur")
out = tree.nodes.new("CompositorNodeComposite")
tree.links.new(src.outputs["Depth"], vb.inputs["Z"])
tree.links.new(src.outputs["Vector"], vb.inputs["Speed"])
tree.links.new(src.outputs["Combined"], vb.inputs["Image"])

info = json.load(open(os.path.join(shot, "camera.json")))
w, h = info["width"], info["height"]
r = sc.render
r.resolution_x, r.resolution_y, r.resolution_percentage = w, h, 100
r.use_compositing = True
r.use_sequencer = False
r.engine = "BLENDER_WORKBENCH"
r.image_settings.file_format = "OPEN_EXR"
r.image_settings.color_depth = "32"
r.image_settings.exr_codec = "ZIP"
# The compositor needs a camera to render the (empty) scene whose result it does not use.
cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
sc.collection.objects.link(cam)
sc.camera = cam


def composite(path, through_node=True):
    tree.links.new(vb.outputs["Image"] if through_node else src.outputs["Combined"], out.inputs["Image"])
    r.filepath = path
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    return time.perf_counter() - t0


def median3(f):
    return sorted(f() for _ in range(3))[1]


scratch = os.path.join(shot, "blender_vectorblur_none.exr")
base = median3(lambda: composite(scratch, False))
os.remove(scratch)
defaults = dict(samples=vb.samples, factor=vb.factor, speed_min=vb.speed_min, speed_max=vb.speed_max,
                use_curved=vb.use_curved)
# make_motion.py's shutter is 0.5 frames; the node's blur factor is its shutter in frames.
grid = [defaults]
for samples in (32, 128):
    for factor in (0.25, 0.5, 0.75, 1.0):
        for curved in (False, True):
            grid.append(dict(samples=samples, factor=factor, speed_min=0, speed_max=0, use_curved=curved))
grid.append(dict(samples=32, factor=0.5, speed_min=0, speed_max=64, use_curved=False))
grid.append(dict(samples=32, factor=0.5, speed_min=1, speed_max=0, use_curved=False))
times = {}
for i, g in enumerate(grid):
    for k, v in g.items():
        setattr(vb, k, v)
    name = "default" if i == 0 else "s%d_f%g_min%d_max%d_%s" % (
        g["samples"], g["factor"], g["speed_min"], g["speed_max"], "curved" if g["use_curved"] else "straight")
    path = os.path.join(shot, "blender_vectorblur_%s.exr" % name)
    times[name] = dict(settings=g, seconds=max(0.0, median3(lambda: composite(path)) - base))
json.dump(times, open(os.path.join(shot, "blender_vectorblur_times.json"), "w"), indent=1)
