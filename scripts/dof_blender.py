# Blender's compositor Defocus node on the passes bench_dof --dump wrote, with the same lens.
#
#   blender -b --factory-startup -P scripts/dof_blender.py -- DIR [--runs 5] [--no-focus-shift] [--no-check]
#
# Reads DIR/sharp.exr (R G B A + Z = depth along the viewing axis) and DIR/camera.json, builds
# Image -> Defocus (disc, Z-buffer, scene camera) -> Composite, and writes:
#   DIR/blender.exr          the defocused image (float EXR, R G B A)
#   DIR/blender_time.txt     median seconds of one compositing run (bpy.ops.render.render with only the
#                            compositor to run; no Render Layers node, so no 3D render)
#   DIR/blender_radius.exr   a diagnostic: the same node given the thin lens's radius map instead of Z
#                            (no depth-to-radius conversion, no post-blur of the radius; see 2b below),
#                            and its time in DIR/blender_radius_time.txt
#   DIR/blender_timing.json  every run, and the same for an Image -> Composite tree (the pipeline's own
#                            overhead), the Defocus settings and the CoC check below
#   DIR/coc_check.txt        a single bright pixel on black at constant depths, through the same node:
#                            the disc's second-moment radius against the thin lens's circle of confusion
#
# The Defocus node's circle of confusion (Blender 3.4, COM_ConvertDepthToRadiusOperation):
#   aperture = 0.5 * (lens / (aspect * sensor)) / f_stop,  aspect = min(W,H) / max(W,H)
#   dof_sp   = min(W,H) / ((sensor / 2) / lens)        (= H / tan(fovY/2) for a vertical 24 mm fit, H < W)
#   radius   = 0.5 * |aperture * (dof_sp * (1/focus - 1/z) - 1)|
# so radius = (aperture * dof_sp / 2) * |1/focus - 1/dof_sp - 1/z|. The node's f_stop is not the
# camera's physical f-number: `aperture` is a lens radius in scene units only through this formula.
# The thin lens (prism) is A * pixels_per_tan * |1/F - 1/z| with pixels_per_tan = H / (2 tan(fovY/2)).
# They are made equal by aperture = 2 A pixels_per_tan / dof_sp (f_stop solved from it) and
# 1/focus = 1/F + 1/dof_sp (the "- 1" term moves Blender's zero-blur depth off the focus distance;
# --no-focus-shift leaves focus = F).
import json
import math
import os
import statistics
import sys
import time

import bpy

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
if not argv:
    sys.exit("usage: blender -b --factory-startup -P scripts/dof_blender.py -- DIR [--runs N] [--no-focus-shift] [--no-check]")
DIR = os.path.abspath(argv[0])
RUNS = int(argv[argv.index("--runs") + 1]) if "--runs" in argv else 5
FOCUS_SHIFT = "--no-focus-shift" not in argv
CHECK = "--no-check" not in argv

cam_json = json.load(open(os.path.join(DIR, "camera.json")))
W, H = cam_json["resolution"]
A = cam_json["aperture_radius"]
F = cam_json["focus_distance"]
LENS = cam_json["focal_length_mm"]
SENSOR = cam_json["sensor_height_mm"]
PPT = cam_json["pixels_per_tan"]
MAX_R = cam_json["max_radius"]

# Blender's own terms (see the header).
aspect = min(W, H) / max(W, H)
dof_sp = min(W, H) / ((SENSOR / 2.0) / LENS)
blender_aperture = 2.0 * A * PPT / dof_sp
node_fstop = 0.5 * (LENS / (aspect * SENSOR)) / blender_aperture
blender_focus = 1.0 / (1.0 / F + 1.0 / dof_sp) if FOCUS_SHIFT else F


def blender_radius(z):
    """The Defocus node's radius before its post-blur and clamp."""
    return 0.5 * abs(blender_aperture * (dof_sp * (1.0 / blender_focus - 1.0 / z) - 1.0))


def thin_lens_radius(z):
    return A * PPT * abs(1.0 / F - 1.0 / z)


scene = bpy.context.scene
for ob in list(scene.objects):
    if ob.type != "CAMERA":
        bpy.data.objects.remove(ob, do_unlink=True)
camera = scene.camera
cd = camera.data
cd.type = "PERSP"
cd.lens_unit = "MILLIMETERS"
cd.lens = LENS
cd.sensor_fit = "VERTICAL"
cd.sensor_height = SENSOR
cd.sensor_width = SENSOR * W / H
cd.shift_x = cd.shift_y = 0.0
cd.dof.use_dof = True
cd.dof.focus_object = None
cd.dof.focus_distance = blender_focus
cd.dof.aperture_fstop = cam_json["fstop"]  # the physical f-number (Cycles' convention); the node ignores it
scene.unit_settings.system = "METRIC"
scene.unit_settings.scale_length = 1.0

r = scene.render
r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, 100
r.pixel_aspect_x = r.pixel_aspect_y = 1.0
r.use_border = False
r.use_compositing = True
r.use_sequencer = False
r.image_settings.file_format = "OPEN_EXR"
r.image_settings.color_mode = "RGBA"
r.image_settings.color_depth = "32"
r.image_settings.exr_codec = "ZIP"
scene.view_settings.view_transform = "Standard"
scene.view_settings.look = "None"
scene.view_settings.exposure = 0.0
scene.view_settings.gamma = 1.0
scene.sequencer_colorspace_settings.name = "Linear"

scene.use_nodes = True
tree = scene.node_tree
tree.render_quality = "HIGH"
tree.use_opencl = False


def clear_tree():
    for n in list(tree.nodes):
        tree.nodes.remove(n)


def defocus_node():
    d = tree.nodes.new("CompositorNodeDefocus")
    d.bokeh = "CIRCLE"
    d.angle = 0.0
    d.use_zbuffer = True
    d.use_preview = False  # the preview samples every few pixels
    d.use_gamma_correction = False
    d.f_stop = node_fstop
    d.blur_max = MAX_R
    d.scene = None  # the render scene's active camera
    # threshold: Blender's default (1.0)
    return d


def composite_node():
    c = tree.nodes.new("CompositorNodeComposite")
    c.use_alpha = True
    return c


def image_node(image):
    """A fresh tree holding only `image`: its Image node."""
    clear_tree()
    node = tree.nodes.new("CompositorNodeImage")
    node.image = image
    return node


def defocus_to_composite(image_socket, z_socket):
    """Image -> Defocus (Z from z_socket) -> Composite, the node set up as defocus_node(); returns it."""
    d = defocus_node()
    tree.links.new(image_socket, d.inputs["Image"])
    tree.links.new(z_socket, d.inputs["Z"])
    tree.links.new(d.outputs["Image"], composite_node().inputs["Image"])
    return d


def render_times(runs):
    bpy.ops.render.render()  # warm-up: loads the image, builds the operations once
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        bpy.ops.render.render()
        ts.append(time.perf_counter() - t0)
    return ts


def save_result(path):
    bpy.data.images["Render Result"].save_render(filepath=path, scene=scene)


def timed_result(name):
    """Runs the tree RUNS times; writes DIR/name.exr and the median seconds to DIR/name_time.txt."""
    times = render_times(RUNS)
    save_result(os.path.join(DIR, name + ".exr"))
    with open(os.path.join(DIR, name + "_time.txt"), "w") as f:
        f.write(f"{statistics.median(times):.6f}\n")
    return times


def read_pixels(path):
    import numpy as np
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Linear"
    px = np.empty(img.size[0] * img.size[1] * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    out = px.reshape(img.size[1], img.size[0], 4)  # bottom row first
    bpy.data.images.remove(img)
    return out


sharp = bpy.data.images.load(os.path.join(DIR, "sharp.exr"), check_existing=False)
sharp.colorspace_settings.name = "Linear"
if tuple(sharp.size) != (W, H):
    sys.exit(f"{DIR}/sharp.exr is {tuple(sharp.size)}, camera.json says {W}x{H}")

report = {
    "blender": bpy.app.version_string,
    "camera": {"lens_mm": cd.lens, "sensor_fit": cd.sensor_fit, "sensor_height_mm": cd.sensor_height,
               "dof_focus_distance": cd.dof.focus_distance, "aperture_fstop": cd.dof.aperture_fstop},
    "defocus": {"bokeh": "CIRCLE", "use_zbuffer": True, "use_preview": False, "f_stop": node_fstop,
                "blur_max": MAX_R, "threshold": 1.0, "use_gamma_correction": False},
    "derived": {"aspect": aspect, "dof_sp": dof_sp, "aperture": blender_aperture,
                "radius_post_blur_sigma": min(blender_aperture * 128.0, MAX_R),
                "focus_shift": FOCUS_SHIFT, "thin_lens_focus": F},
    "tree": {"execution_mode": getattr(tree, "execution_mode", "TILED"), "render_quality": tree.render_quality},
    "threads": r.threads,
}

# 1. Image -> Composite: the pipeline's overhead, and a check that what goes in comes out unchanged
#    (orientation, colour management, alpha).
img_node = image_node(sharp)
tree.links.new(img_node.outputs["Image"], composite_node().inputs["Image"])
pass_times = render_times(RUNS)
pass_path = os.path.join(DIR, "blender_passthrough.exr")
save_result(pass_path)

# 2. Image (colour + Depth) -> Defocus -> Composite.
img_node = image_node(sharp)
depth_socket = img_node.outputs.get("Depth") or img_node.outputs.get("Z")
if depth_socket is None or not depth_socket.enabled:
    sys.exit(f"{DIR}/sharp.exr: the Image node has no Depth output (outputs: {[o.name for o in img_node.outputs]})")
defocus_to_composite(img_node.outputs["Image"], depth_socket)
times = timed_result("blender")
report["seconds"] = {"defocus_runs": times, "defocus_median": statistics.median(times),
                     "passthrough_runs": pass_times, "passthrough_median": statistics.median(pass_times)}

# 2b. A diagnostic, not Blender's depth path: the thin lens's own radius map computed from the same
#     depth with Math nodes, A * ppt * |1/F - 1/Z|, given to the node as a radius (use_zbuffer off,
#     z_scale 1), which also skips the node's Gaussian post-blur of the radius (MIN overlay). Only the
#     node's gather differs from zdefocus then.
img_node = image_node(sharp)
depth_socket = img_node.outputs.get("Depth") or img_node.outputs.get("Z")


def math_node(op, a=None, b=None):
    m = tree.nodes.new("CompositorNodeMath")
    m.operation = op
    m.use_clamp = False
    for i, v in enumerate((a, b)):
        if isinstance(v, (int, float)):
            m.inputs[i].default_value = v
        elif v is not None:
            tree.links.new(v, m.inputs[i])
    return m.outputs[0]


inv_z = math_node("DIVIDE", 1.0, depth_socket)
coc = math_node("MULTIPLY", math_node("ABSOLUTE", math_node("SUBTRACT", 1.0 / F, inv_z)), A * PPT)
dnode = defocus_to_composite(img_node.outputs["Image"], coc)
dnode.use_zbuffer = False
dnode.z_scale = 1.0
radius_times = timed_result("blender_radius")
report["seconds"]["radius_map_runs"] = radius_times
report["seconds"]["radius_map_median"] = statistics.median(radius_times)

import numpy as np  # noqa: E402  (Blender's Python has numpy)

a = read_pixels(pass_path)
b = np.empty(W * H * 4, dtype=np.float32)
sharp.pixels.foreach_get(b)
report["passthrough_max_abs_difference"] = float(np.abs(a - b.reshape(H, W, 4)).max())

# 3. The circle of confusion: one bright pixel on black, the whole frame at one depth (so the node's
#    post-blur of the radius changes nothing), through the same Defocus node.
if CHECK:
    dot = bpy.data.images.new("dot", W, H, alpha=True, float_buffer=True)
    dot.colorspace_settings.name = "Linear"
    px = np.zeros((H, W, 4), dtype=np.float32)
    px[..., 3] = 1.0
    cy, cx = H // 2, W // 2
    px[cy, cx, :3] = 1.0
    dot.pixels.foreach_set(px.ravel())
    dot.update()
    img_node = image_node(dot)
    zval = tree.nodes.new("CompositorNodeValue")
    defocus_to_composite(img_node.outputs["Image"], zval.outputs[0])
    yy, xx = np.mgrid[0:H, 0:W]
    lines = [f"Blender {bpy.app.version_string} Defocus: f_stop {node_fstop:.5f}, camera lens {LENS:.4f} mm, "
             f"sensor VERTICAL {SENSOR} mm, focus {blender_focus:.5f} (thin lens focus {F:.5f}), {W}x{H}",
             "radius: second moment, sqrt(2 E[rho^2]) of the disc (a flat disc of radius R has E[rho^2] = R^2/2);",
             "edge: farthest lit pixel from the dot; predicted: thin lens A*ppt*|1/F-1/z| and Blender's formula;",
             "discrete: the second-moment radius of the pixel centres strictly inside the thin-lens circle;",
             "window: the same, less what the node's search window [x - int(r), x + int(r)) leaves out",
             f"{'depth':>9} {'thin_lens':>9} {'blender_f':>9} {'discrete':>9} {'window':>9} {'measured':>9} {'edge':>6} {'energy':>8} {'dx':>6} {'dy':>6}"]
    check = []
    # Thin-lens radii in pixels (< 0: in front of the focus plane); behind it no circle exceeds A*ppt/F.
    behind_max = A * PPT / F
    # Just above whole pixels, and halfway between (where the node's search window, int(radius) pixels,
    # drops the last column and row on one side: see "window" below).
    targets = [-20.001, -12.001, -12.5, -6.001, -6.5, -3.001, -3.5]
    targets += [t for t in (3.001, 3.5, 6.001) if t < 0.95 * behind_max]
    if behind_max * 0.8 > 1.5:
        targets.append(round(0.8 * behind_max, 2))
    for t in targets:
        inv = 1.0 / F - t / (A * PPT)  # t < 0: in front of the focus plane
        z = 1.0 / inv
        zval.outputs[0].default_value = z
        bpy.ops.render.render()
        path = os.path.join(DIR, "coc_dot.exr")
        save_result(path)
        out = read_pixels(path)[::-1, :, 0]  # top row first, like the dot's (y down)
        img_y = (H - 1 - cy)  # the dot in top-first rows
        e = float(out.sum())
        w = np.clip(out, 0, None)
        mx = float((w * xx).sum() / w.sum()) - cx
        my = float((w * yy).sum() / w.sum()) - img_y
        rho2 = (xx - cx - mx) ** 2 + (yy - img_y - my) ** 2
        measured = math.sqrt(2.0 * float((w * rho2).sum() / w.sum()))
        # What a disc sampled at pixel centres (those strictly within the radius, as the node's gather
        # takes them) measures, for the thin lens's radius: the discretisation alone.
        R = thin_lens_radius(z)
        k = int(math.ceil(R)) + 1
        gy, gx = np.mgrid[-k:k + 1, -k:k + 1]
        inside = (gx * gx + gy * gy) < R * R
        discrete = math.sqrt(2.0 * float((gx * gx + gy * gy)[inside].mean()))
        # The node gathers over [x - m, x + m) with m = int(largest radius): the dot reaches the output
        # pixels at offsets -(m - 1) .. m from it (Blender's rows run bottom-up), inside the circle.
        m = int(R)
        win = inside & (gx >= -(m - 1)) & (gx <= m) & (gy >= -(m - 1)) & (gy <= m)
        ox, oy = gx[win].mean(), gy[win].mean()
        window = math.sqrt(2.0 * float(((gx - ox) ** 2 + (gy - oy) ** 2)[win].mean()))
        lit = w > 1e-3 * w.max()
        edge = float(np.sqrt(((xx - cx) ** 2 + (yy - img_y) ** 2)[lit]).max())
        row = {"depth": z, "thin_lens": R, "blender_formula": blender_radius(z), "discrete_disc": discrete, "discrete_window": window,
               "measured_second_moment": measured, "edge": edge, "energy": e, "centroid_dx": mx, "centroid_dy": my}
        check.append(row)
        lines.append(f"{z:9.4f} {R:9.3f} {row['blender_formula']:9.3f} {discrete:9.3f} {window:9.3f} {measured:9.3f} {edge:6.2f} "
                     f"{e:8.5f} {mx:6.3f} {my:6.3f}")
    os.remove(os.path.join(DIR, "coc_dot.exr"))
    report["coc_check"] = check
    with open(os.path.join(DIR, "coc_check.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))

with open(os.path.join(DIR, "blender_timing.json"), "w") as f:
    json.dump(report, f, indent=2)
print(f"dof_blender: Defocus compositing median {statistics.median(times):.4f} s over {RUNS} runs "
      f"(Image -> Composite alone {statistics.median(pass_times):.4f} s, the radius-map diagnostic "
      f"{statistics.median(radius_times):.4f} s); wrote {DIR}/blender.exr, {DIR}/blender_radius.exr")
