"""The Python API (docs/python.md) against the command line it wraps: the same files, the same
pixels, the same messages. Run by ctest (tests/CMakeLists.txt) with PYTHONPATH at the built module
and PRISM_BINARY at the prism executable."""
import gc
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import prism

SOURCE = pathlib.Path(os.environ.get("PRISM_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
PRISM = os.environ.get("PRISM_BINARY", str(SOURCE / "build/cli/prism"))
CYCLES_SET = SOURCE / "tests/data/cycles-set/passes.exr"


def run_prism(*args, cwd=None):
    return subprocess.run([PRISM, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def cli_error(result):
    """The message the CLI printed after 'prism: error: ', as prism.Error carries it."""
    assert result.returncode == 2, result.stderr
    lines = [l for l in result.stderr.splitlines() if l.startswith("prism: error: ")]
    assert lines, result.stderr
    return lines[-1][len("prism: error: "):]


def same_bits(a, b):
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


# ---- read and write ---------------------------------------------------------------------------

def test_the_cycles_set_round_trips_bit_for_bit(tmp_path):
    image = prism.read(CYCLES_SET)
    assert len(image.channels) > 40 and "ViewLayer.Normal" in image.layers
    out = tmp_path / "copy.exr"
    prism.write(out, image)
    again = prism.read(out)
    assert again.channels == image.channels
    for name in image.channels:
        assert same_bits(image.channel(name), again.channel(name)), name
    assert again.header == image.header
    # The header as data: the windows and every string attribute, JSON ones parsed. Cycles writes
    # no camera that prism reads (camera.json carries it); a prism render's is checked below.
    h = image.header
    assert h["camera"] is None
    assert h["data_window"] == (0, 0, image.width, image.height)
    manifests = [k for k in h["attributes"] if k.endswith("/manifest")]
    assert manifests and all(isinstance(h["attributes"][k], dict) for k in manifests)
    # And the CLI agrees that nothing changed.
    assert run_prism("diff", CYCLES_SET, out, "--max-abs", "0").returncode == 0


def test_layers_are_arrays_and_a_dict_of_arrays_writes(tmp_path):
    rng = np.random.default_rng(7)
    diffuse = rng.random((6, 8, 3), dtype=np.float32)
    depth = rng.random((6, 8), dtype=np.float32)
    beauty = rng.random((6, 8, 4), dtype=np.float32)
    file = tmp_path / "passes.exr"
    prism.write(file, {"diffuse": diffuse, "depth.Z": depth, "beauty": beauty}, compression="piz")
    image = prism.read(file)
    assert set(image.layers) == {"beauty", "diffuse", "depth"}
    assert same_bits(image["diffuse"], diffuse)
    assert same_bits(image["beauty"], beauty)
    assert same_bits(image["depth"][:, :, 0], depth)
    assert same_bits(image.channel("depth.Z"), depth)
    assert image["diffuse"].shape == (6, 8, 3) and image["diffuse"].dtype == np.float32
    with pytest.raises(prism.Error, match="expected an \\(H, W, 3\\) or \\(H, W, 4\\) array"):
        prism.write(tmp_path / "bad.exr", {"diffuse": np.zeros((6, 8, 2), np.float32)})
    with pytest.raises(prism.Error, match="no layer 'specular'"):
        image["specular"]
    assert not (tmp_path / "bad.exr").exists()


def test_arrays_outlive_their_image_and_views_are_read_only():
    image = prism.read(CYCLES_SET)
    view = image.channel("ViewLayer.Depth.Z")
    single = image["ViewLayer.Depth"]
    kept = view.copy()
    assert not view.flags.writeable and not single.flags.writeable
    with pytest.raises(ValueError):
        view[0, 0] = 1.0
    # A one-channel layer is a view of the image's own buffer, not a copy.
    assert np.shares_memory(view, single)
    del image
    gc.collect()
    assert same_bits(view, kept) and same_bits(single[:, :, 0], kept)


# ---- graphs -----------------------------------------------------------------------------------

def small_sets(graph_file):
    """--set values that make each render node of a graph cheap, the same for the CLI and the API."""
    nodes = json.loads(pathlib.Path(graph_file).read_text())["nodes"]
    sets = []
    for name, node in nodes.items():
        if node["op"] == "render":
            sets += [f"{name}.spp=1", f"{name}.width=48", f"{name}.height=36"]
    return sets


GRAPHS = sorted((SOURCE / "graphs").glob("*.json"))


@pytest.mark.parametrize("graph_file", GRAPHS, ids=[g.stem for g in GRAPHS])
def test_evaluate_equals_prism_run_bit_for_bit(graph_file, tmp_path):
    sets = small_sets(graph_file)
    out = tmp_path / "out"
    r = run_prism("run", graph_file, "--out-dir", out, "-q", *[a for s in sets for a in ("--set", s)])
    assert r.returncode == 0, r.stderr
    g = prism.Graph.load(graph_file, sets=sets, out_dir=out / "api")
    writes = {n["name"]: n for n in g.describe()["nodes"] if n["op"] == "write"}
    assert writes
    for name, node in writes.items():
        written = out / pathlib.Path(node["params"]["file"]).name
        evaluated = g.evaluate(name)
        if written.suffix == ".exr":
            fromfile = prism.read(written)
            # A write node evaluates to its input; the file holds the layers its `layers` picks.
            picked = node["params"].get("layers") or []
            wanted = [c for c in evaluated.channels
                      if not picked or (c.rsplit(".", 1)[0] if "." in c else "beauty") in picked]
            assert sorted(fromfile.channels) == sorted(wanted), name
            half = node["params"].get("pixel_type") == "half"
            for c in wanted:
                a = evaluated.channel(c)
                assert same_bits(a.astype(np.float16).astype(np.float32) if half else a, fromfile.channel(c)), (name, c)
        else:
            # A preview: the same bytes through the same display transform.
            mine = tmp_path / ("api_" + written.name)
            prism.write(mine, evaluated)
            assert mine.read_bytes() == written.read_bytes(), name
    # run() writes what prism run wrote.
    files = g.run()
    assert sorted(pathlib.Path(f).name for f in files) == sorted(p.name for p in out.iterdir() if p.is_file())


def test_run_in_bands_of_any_height_writes_the_same_bytes(tmp_path):
    written = {}
    for rows in (64, 1, 100000):
        g = prism.Graph.load(SOURCE / "graphs/cycles_rebuild.json", out_dir=tmp_path / str(rows))
        files = g.run(band_rows=rows)
        assert files
        written[rows] = {pathlib.Path(f).name: pathlib.Path(f).read_bytes() for f in files}
    assert written[1] == written[64] == written[100000]
    with pytest.raises(prism.Error, match="band_rows: expected a band of at least 1 row, got 0"):
        g.run(band_rows=0)


def test_a_sweep_reads_the_exr_once_and_an_edit_recomputes_only_downstream():
    g = prism.Graph.load(SOURCE / "graphs/cycles_lightmix.json")
    before = g.evaluate("exr")
    lights = g.document["nodes"]["mix"]["lights_after"]
    energies = []
    for scale in (0.5, 2.0, 3.0):
        edited = json.loads(json.dumps(lights))
        for light in edited.values():
            light["blender"]["energy"] *= scale
        g.set("mix.lights_after", edited)
        energies.append(float(np.mean(g.evaluate("exr")["ViewLayer.Combined"])))
    counts = g.compute_counts()
    assert counts["passes"] == 1  # the EXR was read once for the whole sweep
    assert counts["mix"] == 4
    assert energies[0] < float(np.mean(before["ViewLayer.Combined"])) < energies[1] < energies[2]


# ---- Python ops -------------------------------------------------------------------------------

@prism.op(inputs=["image"], params={"gain": 2.0, "clip": False})
def py_gain(image, gain, clip):
    """Multiplies by gain; clips to [0, 1] if asked."""
    out = image * np.float32(gain)
    return np.clip(out, 0, 1) if clip else out


def test_a_python_op_validates_hashes_and_caches_like_a_built_in(tmp_path):
    plate = np.arange(4 * 5 * 3, dtype=np.float32).reshape(4, 5, 3) / 60
    prism.write(tmp_path / "plate.exr", {"beauty": plate})
    doc = {"prism_graph": 1, "nodes": {
        "plate": {"op": "read", "file": "plate.exr"},
        "g": {"op": "py_gain", "image": "plate", "gain": 3.0},
        "b": {"op": "grade", "input": "g", "offset": 0.25}}}
    g = prism.Graph.from_dict(doc, base_dir=tmp_path, out_dir=tmp_path)
    b = g.evaluate("b")
    assert np.allclose(b["beauty"], plate * 3 + 0.25, atol=0, rtol=1e-6)
    g.evaluate("b")
    assert g.compute_counts() == {"plate": 1, "g": 1, "b": 1}  # the second evaluation hit the cache
    g.set("g.gain", 0.5)
    assert np.allclose(g.evaluate("b")["beauty"], plate * 0.5 + 0.25, rtol=1e-6)
    assert g.compute_counts() == {"plate": 1, "g": 2, "b": 2}  # missed after the change, not upstream
    # Validated as any op: a parameter of the wrong type, an unknown one.
    with pytest.raises(prism.Error, match="node 'g': parameter 'gain'"):
        g.set("g.gain", "loud")
    with pytest.raises(prism.Error, match="node 'g'.*'volume'"):
        g.set("g.volume", 1)
    assert g.document["nodes"]["g"]["gain"] == 0.5  # a refused edit changes nothing
    # Listed with the built-in ops.
    spec = next(o for o in prism.nodes() if o["name"] == "py_gain")
    assert [p["name"] for p in spec["params"]] == ["clip", "gain"] or [p["name"] for p in spec["params"]] == ["gain", "clip"]
    assert "Multiplies by gain" in spec["summary"]


def test_a_python_op_that_fails_or_returns_a_wrong_shape_names_its_node(tmp_path):
    @prism.op(inputs=["image"], name="py_broken", params={"mode": "raise"})
    def broken(image, mode):
        if mode == "raise":
            raise ValueError("no light here")
        return image[:, :, :1]

    prism.write(tmp_path / "plate.exr", {"beauty": np.ones((2, 3, 3), np.float32)})
    doc = {"prism_graph": 1, "nodes": {"plate": {"op": "read", "file": "plate.exr"},
                                       "x": {"op": "py_broken", "image": "plate"}}}
    g = prism.Graph.from_dict(doc, base_dir=tmp_path)
    with pytest.raises(prism.Error, match="node 'x': the Python function raised ValueError: no light here"):
        g.evaluate("x")
    g.set("x.mode", "shape")
    with pytest.raises(prism.Error, match=r"node 'x': the Python function must return an array of shape \(2, 3, 3\)"):
        g.evaluate("x")


# ---- errors are the CLI's ---------------------------------------------------------------------

# The cases of tests/test_graph_errors.cpp (the CLI's bad-input tests), each beside a valid write
# node as there, and a few of the file's own (syntax, version, top level).
POINT_SCENE = str(SOURCE / "tests/data/light_point.json")
RENDER = {"op": "render", "scene": POINT_SCENE}
BAD_NODES = {
    "unknown_op": {"x": {"op": "sharpen"}},
    "unknown_param": {"g": {"op": "grade", "input": "early_src", "gian": 2}, "w": {"op": "write", "input": "g", "file": "g.exr"}},
    "missing_input": {"m": {"op": "multiply", "a": "early_src"}},
    "missing_required": {"w": {"op": "write", "input": "early_src"}},
    "dangling_node": {"sum": {"op": "add", "inputs": ["early_src", "nope.diffuse"]}},
    "dangling_layer": {"passes": RENDER, "sum": {"op": "add", "inputs": ["passes.diffuse", "passes.difuse"]}},
    "wrong_colour": {"g": {"op": "grade", "input": "early_src", "gain": "bright"}},
    "out_of_range": {"m": {"op": "mix", "a": "early_src", "b": "early_src", "factor": 2}},
    "bad_choice": {"w": {"op": "write", "input": "early_src", "file": "x.exr", "compression": "lzw"}},
    "not_an_array": {"s": {"op": "add", "inputs": "early_src"}},
    "not_an_integer": {"r": {"op": "render", "scene": POINT_SCENE, "spp": 1.5}},
    "cycle": {"a": {"op": "add", "inputs": ["early_src", "b"]}, "b": {"op": "grade", "input": "a"},
              "w": {"op": "write", "input": "b", "file": "w.exr"}},
    "frames_differ": {"big": {"op": "constant", "width": 8, "height": 4}, "sum": {"op": "add", "inputs": ["early_src", "big"]}},
    "channels_differ": {"passes": RENDER, "m": {"op": "multiply", "a": "passes.diffuse", "b": "passes.N"}},
    "missing_file": {"r": {"op": "read", "file": "missing.exr"}},
    "colour_space": {"c": {"op": "colorspace", "input": "early_src", "from": "linear", "to": "sRBG"}},
    "colour_spelling": {"c": {"op": "constant", "width": 2, "height": 2, "colour": 1}},
}
BAD_FILES = {
    "version": '{"prism_graph": 2, "nodes": {}}',
    "syntax": '{"prism_graph": 1, "nodes": {"a": {"op": "constant",}}}',
    "duplicate_key": '{"prism_graph": 1, "nodes": {"a": {"op": "constant", "op": "grade"}}}',
    "top_level": '{"prism_graph": 1, "nodes": {"a": {"op": "constant", "width": 2, "height": 2}}, "extra": 1}',
    "too_deep": '{"prism_graph": 1, "nodes": {"a": {"op": "constant", "value": ' + "[" * 300 + "]" * 300 + "}}}",
}


def bad_graph_text(case):
    if case in BAD_FILES:
        return BAD_FILES[case]
    nodes = dict(BAD_NODES[case])
    nodes["early"] = {"op": "write", "input": "early_src", "file": "early.exr"}
    nodes["early_src"] = {"op": "constant", "width": 4, "height": 4}
    return json.dumps({"prism_graph": 1, "nodes": nodes}, indent=2)


@pytest.mark.parametrize("case", sorted(BAD_NODES) + sorted(BAD_FILES))
def test_every_bad_graph_raises_the_clis_message(case, tmp_path):
    file = tmp_path / "bad.json"
    file.write_text(bad_graph_text(case))
    expected = cli_error(run_prism("run", file, "--out-dir", tmp_path / "out"))
    assert not (tmp_path / "out").exists()
    with pytest.raises(prism.Error) as raised:
        prism.Graph.load(file, out_dir=tmp_path / "out")
    # This process knows the ops registered above too, and an unknown op's message lists them.
    python_ops = [o["name"] for o in prism.nodes() if o["name"].startswith("py_")]
    message = str(raised.value)
    for name in python_ops:
        message = message.replace(", " + name, "")
    assert message == expected


@pytest.mark.parametrize("bad_set", ["exr.compression=zippy", "nope.gain=2", "exr.nope=1", "exr.compression"])
def test_a_bad_set_raises_the_clis_message(bad_set, tmp_path):
    graph = SOURCE / "graphs/cycles_rebuild.json"
    expected = cli_error(run_prism("run", graph, "--set", bad_set, "--out-dir", tmp_path))
    with pytest.raises(prism.Error) as raised:
        prism.Graph.load(graph, sets=[bad_set], out_dir=tmp_path)
    assert str(raised.value) == expected
    # And the same edit through Graph.set, where it is one: the message of the loader's check.
    if "=" in bad_set and not bad_set.startswith("nope"):
        g = prism.Graph.load(graph, out_dir=tmp_path)
        target, value = bad_set.split("=")
        with pytest.raises(prism.Error, match=target.split(".")[1]):
            g.set(target, value)


def test_a_bad_file_raises_the_clis_message(tmp_path):
    expected = cli_error(run_prism("info", tmp_path / "none.exr"))
    with pytest.raises(prism.Error) as raised:
        prism.read(tmp_path / "none.exr")
    assert str(raised.value) == expected


# ---- render -----------------------------------------------------------------------------------

def test_render_equals_prism_render(tmp_path):
    scene = SOURCE / "graphs/scenes/lecture.json"
    out = tmp_path / "lecture.exr"
    r = run_prism("render", scene, "-o", out, "--spp", 1, "--size", "64x48", "--passes", "beauty,N,depth", "-q")
    assert r.returncode == 0, r.stderr
    image = prism.render(scene, passes=["beauty", "N", "depth"], spp=1, size=(64, 48))
    cli = prism.read(out)
    assert image.channels == cli.channels
    assert image.header["camera"]["width"] == 64 and image.header["camera"] == cli.header["camera"]
    again = tmp_path / "again.exr"
    prism.write(again, cli)
    assert prism.read(again).header == cli.header
    for c in image.channels:
        assert same_bits(image.channel(c), cli.channel(c)), c
    # A scene as a dict renders too.
    as_dict = json.loads(scene.read_text())
    with pytest.raises(prism.Error):
        prism.render({**as_dict, "camera": "nowhere"})


def test_threads_can_be_set_and_results_do_not_depend_on_them():
    scene = SOURCE / "graphs/scenes/lecture.json"
    prism.set_threads(1)
    one = prism.render(scene, passes=["beauty"], spp=1, size=(32, 24))
    prism.set_threads(0)
    many = prism.render(scene, passes=["beauty"], spp=1, size=(32, 24))
    assert prism.threads() == 0
    assert same_bits(one["beauty"], many["beauty"])
    with pytest.raises(prism.Error):
        prism.set_threads(-1)


def test_evaluate_writes_no_fit_file_and_run_writes_it(tmp_path):
    # Looking at a graph writes no file (prism view, evaluate); a run writes the relight's fit_file
    # beside its images and lists it with them.
    g = prism.Graph.load(SOURCE / "graphs/cycles_relight_nogroups.json", out_dir=tmp_path)
    g.evaluate("relit")
    assert not (tmp_path / "cycles_relight_fit.json").exists()
    files = g.run()
    assert str(tmp_path / "cycles_relight_fit.json") in files
    fit = json.loads((tmp_path / "cycles_relight_fit.json").read_text())
    assert len(fit["materials"]) == 6 and fit["fit"]["3"]["metal"] is True


def test_evaluate_at_a_size_samples_the_full_result_and_previews_at_that_size():
    # size=(w, h) is the picture prism view draws at a zoom: each pixel the full result's under its
    # centre, exactly; a drag's preview of a shadowed, bounced relight is computed at that size
    # instead (from its inputs' samples, the last bounce sampled), so it is near, not equal.
    g = prism.Graph.load(SOURCE / "graphs/relight.json",
                         sets=["passes.width=80", "passes.height=60", "passes.spp=1", "relit_sss.bounce=true"])
    full = g.evaluate("relit_sss", ["R", "G", "B"])["beauty"][:, :, :3]
    small = g.evaluate("relit_sss", ["R", "G", "B"], size=(40, 30))["beauty"][:, :, :3]
    assert small.shape == (30, 40, 3)
    assert np.array_equal(small, full[1::2, 1::2])
    # A light moved, as in a drag: the full result held for the last edit would be shown otherwise.
    lights = g.document["nodes"]["relit_sss"]["lights"]
    lights[0]["from"] = [1, 4, 5]
    g.set("relit_sss.lights", lights)
    preview_full = g.evaluate("relit_sss", ["R", "G", "B"], preview=True)["beauty"][:, :, :3]
    preview_small = g.evaluate("relit_sss", ["R", "G", "B"], preview=True, size=(40, 30))["beauty"][:, :, :3]
    sampled = preview_full[1::2, 1::2]
    rmse = float(np.sqrt(np.mean((preview_small - sampled) ** 2)))
    assert 0 < rmse < 0.06 * float(sampled.mean())
    with pytest.raises(prism.Error, match="proxy frame 0x30"):
        g.evaluate("relit_sss", size=(0, 30))


def test_a_layer_asked_for_as_a_channel_is_refused_naming_its_channels():
    g = prism.Graph.load(SOURCE / "graphs/cycles_relight.json")
    with pytest.raises(prism.Error, match=r"has no channel 'residual' \(a layer: its channels are residual\.R, "
                                          r"residual\.G, residual\.B\)"):
        g.evaluate("relit", ["residual"])


def test_nodes_names_every_node_inputs_first():
    g = prism.Graph.load(SOURCE / "graphs/cycles_relight.json")
    assert set(g.nodes) == set(g.document["nodes"])
    assert g.nodes.index("passes") < g.nodes.index("relit") < g.nodes.index("exr")


def test_a_relights_kept_shadow_geometry_follows_a_header_camera_that_changes(tmp_path):
    """The shadows' planes and chords are kept across edits, keyed on where the camera comes from:
    with no 'camera' parameter, an albedo whose header carries another camera is another camera, and
    the edited graph answers as a fresh one does (found by a hostile review: the key named only the
    parameter and N, P)."""
    scene = json.loads((SOURCE / "graphs/scenes/lecture.json").read_text())
    scene["lights"] = [{"type": "point", "name": "key", "from": [-4, 6, 5], "intensity": 32}]
    scene["objects"] = [{"type": "plane", "name": "ground", "size": 30, "material": "ground"},
                        {"type": "sphere", "name": "ball", "center": [0, 1.5, 0], "radius": 1.5, "material": "lambert"}]
    passes = ["N", "P", "albedo", "material", "depth"]
    a = prism.render(scene, passes=passes, spp=1, size=(160, 120))
    prism.write(tmp_path / "np.exr", {"N": a["N"], "P": a["P"]})
    assert prism.read(tmp_path / "np.exr").header["camera"] is None
    prism.write(tmp_path / "cam_a.exr", a)
    scene["camera"]["from"] = [0, 2.0, 30.0]
    prism.write(tmp_path / "cam_b.exr", prism.render(scene, passes=passes, spp=1, size=(160, 120)))
    light = {"type": "point", "name": "key", "from": [-4, 6, 5], "intensity": 40,
             "screen_space_shadows": True, "steps": 48, "thickness": 0.05}

    def graph(camera_file):
        return {"prism_graph": 1, "nodes": {
            "np": {"op": "read", "file": "np.exr"},
            "cam": {"op": "read", "file": camera_file},
            "relit": {"op": "relight", "N": "np.N", "P": "np.P", "albedo": "cam.albedo",
                      "material": {"model": "lambert"}, "lights": [light]}}}

    channels = ["diffuse.R", "diffuse.G", "diffuse.B"]
    edited = prism.Graph.from_dict(graph("cam_a.exr"), base_dir=tmp_path)
    first = edited.evaluate("relit", channels=channels)
    edited.set("cam.file", "cam_b.exr")
    after = edited.evaluate("relit", channels=channels)
    assert edited.counters("relit")["shadow_chords_kept"] == 0
    assert edited.counters("relit")["shadow_planes_kept"] == 0
    fresh = prism.Graph.from_dict(graph("cam_b.exr"), base_dir=tmp_path).evaluate("relit", channels=channels)
    assert not same_bits(np.asarray(first["diffuse"]), np.asarray(fresh["diffuse"])), "the cameras must differ"
    assert same_bits(np.asarray(after["diffuse"]), np.asarray(fresh["diffuse"]))
