"""Blender Cycles peer of the render-speed benchmark.

Run with the bpy venv's python (see ``setup_cycles.sh``)::

    benchmarks/.venv-bpy/bin/python benchmarks/peers/cycles_render.py \
        --mesh MESH.(obj|ply) --cameras cams.json --spp 32 --out DIR --timings OUT.json [--threads N]

``cams.json``: ``{"views": [{"name": str, "c2w_opencv": 4x4, "fov_x_deg": float, "width": int, "height": int}, ...]}``
with the toolkit's conventions (gcdata/camera.py): world +Y up, OpenCV camera axes (x right, y down, z forward),
pinhole with the principal point at the image centre and square pixels.

What is rendered, per view, inside the one timed ``bpy.ops.render.render(write_still=True)`` call:

* ``DIR/NAME.png``: RGBA, 8 bit, sRGB ("Standard" view transform, no tone curve), straight alpha = coverage
  (film transparent: the constant white environment lights the garment but is not seen).
* ``DIR/NAME.exr`` (unless ``--no-exr``): multilayer float32 EXR written by the compositor, with layers
  ``Image`` (linear RGBA), ``Depth`` (Cycles Z pass: planar camera z-depth, 1e10 on background),
  ``Normal`` (world-space shading normal, Cycles flips it towards the viewer on back faces; averaged over the
  pixel's samples, so edge pixels are shorter than unit) and ``Alpha``.

The mesh is imported without axis conversion (forward +Y, up +Z is the identity mapping of Blender's importers),
so Blender's world frame *is* the file's frame (+Y up); only the camera needs converting:
``matrix_world = c2w_opencv @ diag(1, -1, -1, 1)`` (Blender cameras look down -Z with +Y up, i.e. OpenGL axes).
The world is a constant colour, so Blender's Z-up convention plays no part in the image.

Materials: a two-sided Diffuse BSDF fed by the OBJ's ``map_Kd`` texture (or its ``Kd`` colour when it has none),
or by the PLY's vertex colour attribute.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import sys
import time


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mesh", required=True, help="normalised mesh (.obj with .mtl/texture, or .ply with vertex colours)")
    p.add_argument("--cameras", required=True, help="cams.json")
    p.add_argument("--spp", type=int, default=32)
    p.add_argument("--out", required=True, help="output directory for the images")
    p.add_argument("--timings", required=True, help="where to write the timings JSON")
    p.add_argument("--threads", type=int, default=0, help="render threads (0 = all cores)")
    p.add_argument("--no-exr", action="store_true", help="skip the multilayer EXR with depth/normal/alpha passes")
    p.add_argument("--no-persistent-data", action="store_true",
                   help="rebuild scene data (BVH, images) for every view instead of keeping it between renders")
    p.add_argument("--max-bounces", type=int, default=2)
    p.add_argument("--diffuse-bounces", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save-blend", default=None, help="optionally save the set-up scene as a .blend (debugging)")
    return p.parse_args(argv)


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kilobytes


def _import_mesh(bpy, path: str):
    """Import with the identity axis mapping; returns the imported mesh objects."""
    ext = os.path.splitext(path)[1].lower()
    before = set(bpy.data.objects)
    if ext == ".obj":
        bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z", global_scale=1.0,
                              use_split_objects=False, use_split_groups=False)
    elif ext == ".ply":
        bpy.ops.wm.ply_import(filepath=path, forward_axis="Y", up_axis="Z", global_scale=1.0, import_colors="SRGB")
    else:
        raise SystemExit(f"unsupported mesh format {ext!r} (want .obj or .ply)")
    objs = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    if not objs:
        raise SystemExit(f"no mesh imported from {path}")
    for o in objs:  # the importers leave the object transform at identity with this mapping; make sure of it
        if any(abs(a - b) > 1e-9 for row_a, row_b in zip(o.matrix_world, ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)))
               for a, b in zip(row_a, row_b)):
            raise SystemExit(f"importer set a non-identity transform on {o.name}: {o.matrix_world}")
    return objs, ext


def _diffuse_material(bpy, name: str):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Roughness"].default_value = 0.0  # Lambertian
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat, nt, bsdf


def _setup_materials(bpy, objs, ext: str):
    for obj in objs:
        mesh = obj.data
        if ext == ".ply":
            attr = mesh.color_attributes.active_color or (mesh.color_attributes[0] if len(mesh.color_attributes) else None)
            mat, nt, bsdf = _diffuse_material(bpy, f"{obj.name}_vcol")
            if attr is not None:
                node = nt.nodes.new("ShaderNodeVertexColor")
                node.layer_name = attr.name
                nt.links.new(node.outputs["Color"], bsdf.inputs["Color"])
            else:
                print(f"warning: {obj.name} has no colour attribute, rendering it grey", file=sys.stderr)
                bsdf.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
            mesh.materials.clear()
            mesh.materials.append(mat)
            continue
        # OBJ: the importer made Principled BSDF materials; replace each by a Diffuse BSDF fed by the same map_Kd.
        for slot in obj.material_slots:
            old = slot.material
            image, colour = None, (0.8, 0.8, 0.8, 1.0)
            if old is not None and old.use_nodes:
                for n in old.node_tree.nodes:
                    if n.type == "TEX_IMAGE" and n.image is not None:
                        image = n.image
                    elif n.type == "BSDF_PRINCIPLED":
                        colour = tuple(n.inputs["Base Color"].default_value)
            mat, nt, bsdf = _diffuse_material(bpy, f"{old.name if old else obj.name}_diffuse")
            if image is not None:
                tex = nt.nodes.new("ShaderNodeTexImage")
                tex.image = image
                tex.interpolation = "Linear"
                tex.extension = "REPEAT"
                image.colorspace_settings.name = "sRGB"
                nt.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
            else:
                bsdf.inputs["Color"].default_value = colour
            slot.material = mat


def _setup_world_and_render(bpy, scene, args):
    world = bpy.data.worlds.new("constant_white")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    scene.world = world

    r = scene.render
    r.engine = "CYCLES"
    r.film_transparent = True
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.use_persistent_data = not args.no_persistent_data
    if args.threads > 0:
        r.threads_mode = "FIXED"
        r.threads = args.threads
    else:
        r.threads_mode = "AUTO"
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGBA"
    r.image_settings.color_depth = "8"
    r.image_settings.compression = 15
    scene.display_settings.display_device = "sRGB"
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0

    c = scene.cycles
    c.device = "CPU"
    c.samples = args.spp
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.use_preview_denoising = False
    c.seed = args.seed
    c.use_animated_seed = False
    c.max_bounces = args.max_bounces
    c.diffuse_bounces = args.diffuse_bounces
    c.glossy_bounces = 0
    c.transmission_bounces = 0
    c.volume_bounces = 0
    c.transparent_max_bounces = 0
    c.caustics_reflective = False
    c.caustics_refractive = False
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    c.use_light_tree = False  # only the world light
    try:
        bpy.context.preferences.addons["cycles"].preferences.compute_device_type = "NONE"
    except Exception:  # noqa: BLE001 -- preference missing in some builds; the scene's device is CPU regardless
        pass

    vl = scene.view_layers[0]
    vl.use_pass_combined = True
    vl.use_pass_z = True
    vl.use_pass_normal = True


def _setup_compositor(bpy, scene, write_exr: bool):
    """Composite = rendered RGBA (for the PNG); File Output = multilayer EXR of image/depth/normal/alpha."""
    scene.use_nodes = True
    scene.render.use_compositing = True
    nt = scene.node_tree
    nt.nodes.clear()
    rl = nt.nodes.new("CompositorNodeRLayers")
    comp = nt.nodes.new("CompositorNodeComposite")
    comp.use_alpha = True
    nt.links.new(rl.outputs["Image"], comp.inputs["Image"])
    if not write_exr:
        return None
    fo = nt.nodes.new("CompositorNodeOutputFile")
    fo.format.file_format = "OPEN_EXR_MULTILAYER"
    fo.format.color_depth = "32"
    fo.format.exr_codec = "ZIP"
    fo.layer_slots.clear()
    for name in ("Image", "Depth", "Normal", "Alpha"):
        fo.layer_slots.new(name)
        nt.links.new(rl.outputs[name], fo.inputs[name])
    return fo


def _set_camera(scene, cam_obj, view):
    from mathutils import Matrix

    c2w = view["c2w_opencv"]
    flip = (1.0, -1.0, -1.0, 1.0)  # c2w_opencv @ diag(1,-1,-1,1): columns y and z negated
    m = [[float(c2w[i][j]) * flip[j] for j in range(4)] for i in range(4)]
    cam_obj.matrix_world = Matrix(m)
    cam = cam_obj.data
    cam.type = "PERSP"
    cam.sensor_fit = "HORIZONTAL"
    cam.angle_x = math.radians(float(view["fov_x_deg"]))
    cam.shift_x = cam.shift_y = 0.0
    cam.clip_start = 1e-3
    cam.clip_end = 1e4
    scene.render.resolution_x = int(view["width"])
    scene.render.resolution_y = int(view["height"])


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)
    mesh_path = os.path.abspath(args.mesh)
    out_dir = os.path.abspath(args.out)
    os.makedirs(out_dir, exist_ok=True)
    with open(args.cameras) as f:
        views = json.load(f)["views"]
    if not views:
        raise SystemExit("cams.json has no views")
    names = [v["name"] for v in views]
    if len(set(names)) != len(names):
        raise SystemExit("view names must be unique")

    t0 = time.perf_counter()
    import bpy  # noqa: PLC0415 -- the import itself is part of the load time

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    objs, ext = _import_mesh(bpy, mesh_path)
    _setup_materials(bpy, objs, ext)
    _setup_world_and_render(bpy, scene, args)
    fo = _setup_compositor(bpy, scene, not args.no_exr)
    cam_data = bpy.data.cameras.new("cam")
    cam_obj = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    scene.frame_set(1)
    load_s = time.perf_counter() - t0
    if args.save_blend:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.save_blend))

    def render(view, png_path, exr_stem):
        _set_camera(scene, cam_obj, view)
        scene.render.filepath = png_path
        if fo is not None:
            fo.base_path = exr_stem
        t, c = time.perf_counter(), time.process_time()
        bpy.ops.render.render(write_still=True)
        return time.perf_counter() - t, time.process_time() - c

    # warm-up (excluded): kernel/scene/BVH/texture setup happens here
    warm_dir = os.path.join(out_dir, "_warmup")
    os.makedirs(warm_dir, exist_ok=True)
    warmup_s, _ = render(views[0], os.path.join(warm_dir, "warmup.png"), os.path.join(warm_dir, "warmup_"))

    per_view, per_view_cpu = [], []
    load_before = os.getloadavg()
    for v in views:
        png = os.path.join(out_dir, f"{v['name']}.png")
        stem = os.path.join(out_dir, f"{v['name']}_")
        wall, cpu = render(v, png, stem)
        per_view.append(wall)
        per_view_cpu.append(cpu)
        if fo is not None:  # File Output appends the frame number; give the EXR the view's name (outside the timing)
            produced = f"{stem}{scene.frame_current:04d}.exr"
            if os.path.exists(produced):
                os.replace(produced, os.path.join(out_dir, f"{v['name']}.exr"))
            else:
                print(f"warning: expected {produced}", file=sys.stderr)
        print(f"{v['name']}: {wall:.3f} s (cpu {cpu:.3f} s)", flush=True)

    timings = {
        "renderer": "blender-cycles",
        "per_view_s": per_view,
        "mean_s": sum(per_view) / len(per_view),
        "min_s": min(per_view),
        "median_s": sorted(per_view)[len(per_view) // 2],
        # process CPU seconds per view (all threads): robust to other load on the machine; cpu/threads is roughly
        # the wall time the view would take on otherwise idle cores
        "per_view_cpu_s": per_view_cpu,
        "mean_cpu_s": sum(per_view_cpu) / len(per_view_cpu),
        "loadavg_before": list(load_before),
        "loadavg_after": list(os.getloadavg()),
        "cpu_count": os.cpu_count(),
        "load_s": load_s,
        "warmup_s": warmup_s,
        "blender_version": bpy.app.version_string,
        "threads": scene.render.threads,
        "threads_mode": scene.render.threads_mode,
        "spp": args.spp,
        "peak_rss_mb": _peak_rss_mb(),
        "device": "CPU",
        "persistent_data": scene.render.use_persistent_data,
        "exr_passes": fo is not None,
        "max_bounces": args.max_bounces,
        "diffuse_bounces": args.diffuse_bounces,
        "filter": "box 1px",
        "mesh": mesh_path,
        "views": names,
        "resolution": [[int(v["width"]), int(v["height"])] for v in views],
    }
    os.makedirs(os.path.dirname(os.path.abspath(args.timings)), exist_ok=True)
    with open(args.timings, "w") as f:
        json.dump(timings, f, indent=2)
    print(json.dumps({k: timings[k] for k in ("mean_s", "min_s", "mean_cpu_s", "load_s", "warmup_s", "threads", "spp", "peak_rss_mb")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
