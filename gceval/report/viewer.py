"""The page's interactive 3D viewer: the ground-truth mesh and each run's reconstruction side by side, one camera
for all (so turning one turns every one), in one WebGL canvas with a viewport per mesh.

three.js (MIT) is vendored in ``vendor/three/`` (``scripts/vendor_three.sh`` re-vendors it from the npm registry;
``SOURCES.json`` holds the version and hashes) and embedded in the page through an import map of data URLs, so the
page works offline, from ``file://``, with nothing fetched. The meshes are embedded as GLB: the ground truth's
``mesh.glb``, and each run's ``mesh.glb`` (``gceval run`` writes it beside ``mesh.ply``; for an older run it is
made here from ``mesh.ply`` with the same writer).
"""
from __future__ import annotations

import base64
import json
from importlib import resources
from pathlib import Path

from .runs import Run

VENDOR = "vendor/three"
#: import-map name -> vendored file; GLTFLoader's one relative import is pointed at its map name (the file itself is
#: kept byte-identical to upstream, see SOURCES.json)
MODULES = {"three": "three.module.min.js",
           "three/addons/utils/BufferGeometryUtils.js": "BufferGeometryUtils.js",
           "three/addons/loaders/GLTFLoader.js": "GLTFLoader.js",
           "three/addons/controls/OrbitControls.js": "OrbitControls.js"}
RELATIVE_IMPORTS = {"'../utils/BufferGeometryUtils.js'": "'three/addons/utils/BufferGeometryUtils.js'"}
#: meshes larger than this in total are not embedded (the viewer says so instead): the page must stay openable
MAX_EMBED_BYTES = 48 * 1024 * 1024
#: a reconstruction with more faces is embedded decimated to this many (quadric edge collapse, pymeshlab; its vertex
#: colours kept): the viewer is for looking, the scores come from the full mesh. A Poisson mesh at depth 8-9 has
#: 0.3-0.5 M faces (~8 MB of GLB each), which made a 16-asset page ~38 MB.
VIEWER_MAX_FACES = 100_000


def _vendored(name: str) -> str:
    return resources.files(__package__).joinpath(VENDOR, name).read_text(encoding="utf-8")


def import_map() -> str:
    """The ``<script type="importmap">`` body mapping each module name to a data URL of the vendored file."""
    imports = {}
    for key, name in MODULES.items():
        src = _vendored(name)
        for old, new in RELATIVE_IMPORTS.items():
            src = src.replace(old, new)
        imports[key] = "data:text/javascript;base64," + base64.b64encode(src.encode()).decode()
    return json.dumps({"imports": imports})


def three_version() -> str:
    return json.loads(_vendored("SOURCES.json"))["version"]


def reconstruction_glb(run: Run, asset: str) -> bytes | None:
    """The run's reconstruction of ``asset`` as GLB bytes: its ``mesh.glb``, else made from its ``mesh.ply``."""
    from ..results import RunDir

    res = RunDir(run.root).asset(asset)
    if res.glb_path.is_file():
        return res.glb_path.read_bytes()
    if not res.mesh_path.is_file():
        return None
    from gcdata.exchange import load_asset
    from gcdata.exchange.gltf import glb_bytes

    return glb_bytes(load_asset(res.mesh_path, asset).parts)


def decimated_glb(glb: bytes, max_faces: int = VIEWER_MAX_FACES) -> tuple[bytes, int | None]:
    """A vertex-coloured (untextured) GLB with more than ``max_faces`` faces, decimated to that many for the viewer;
    others as they are. Returns (GLB bytes, the face count before, or None when nothing was done)."""
    import tempfile

    import numpy as np
    import pymeshlab

    from gcdata.asset import MeshPart
    from gcdata.exchange import load_asset
    from gcdata.exchange.gltf import glb_bytes

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mesh.glb"
        path.write_bytes(glb)
        asset = load_asset(path, "viewer")
    if any(p.textured for p in asset.parts) or any(p.vertex_colors is None for p in asset.parts):
        return glb, None
    v, f, _ = asset.merged()
    if len(f) <= max_faces:
        return glb, None
    colors = np.concatenate([p.vertex_colors for p in asset.parts])
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(v, np.float64), face_matrix=np.asarray(f, np.int32),
                               v_color_matrix=np.concatenate([np.clip(colors, 0, 1), np.ones((len(v), 1))], 1)))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(max_faces), preservenormal=True)
    m = ms.current_mesh()
    part = MeshPart("reconstruction", np.asarray(m.vertex_matrix(), np.float64), np.asarray(m.face_matrix(), np.int64),
                    asset.parts[0].material,
                    vertex_colors=np.clip(np.asarray(m.vertex_color_matrix(), np.float64)[:, :3], 0, 1))
    return glb_bytes([part]), len(f)


def viewer_meshes(runs: list[Run], gt_root: Path | None, asset: str) -> tuple[list[dict], str]:
    """[{label, glb (base64), unlit}] for the ground truth and each run that has a mesh of ``asset``, and a note (what is
    missing, or why nothing is embedded)."""
    items, missing = [], []
    gt = Path(gt_root) / asset / "mesh.glb" if gt_root is not None else None
    if gt is not None and gt.is_file():
        items.append(("ground truth", gt.read_bytes(), False))  # lit; the reconstructions unlit
    decimated = []
    for r in runs:
        b = reconstruction_glb(r, asset)
        if b is None:
            missing.append(r.name)
        else:
            b, before = decimated_glb(b)
            if before is not None:
                decimated.append(f"{r.name} ({before:,} faces)")
            items.append((r.name, b, True))
    total = sum(len(b) for _, b, _ in items)
    if total > MAX_EMBED_BYTES:
        return [], f"the meshes of {asset} total {total / 2**20:.0f} MiB, more than the page embeds"
    notes = ([f"no mesh for {', '.join(missing)}"] if missing else []) + (
        [f"shown decimated to {VIEWER_MAX_FACES:,} faces (scored in full): {', '.join(decimated)}"] if decimated
        else [])
    note = "; ".join(notes)
    return [{"label": label, "glb": base64.b64encode(b).decode(), "unlit": unlit} for label, b, unlit in items], note


VIEWER_JS = r"""
import * as THREE from 'three';
import {GLTFLoader} from 'three/addons/loaders/GLTFLoader.js';
import {OrbitControls} from 'three/addons/controls/OrbitControls.js';

const root = document.getElementById('viewer');
const canvas = root.querySelector('canvas');
const items = JSON.parse(document.getElementById('viewer-data').textContent);
const renderer = new THREE.WebGLRenderer({canvas, antialias: true, preserveDrawingBuffer: true});
renderer.setPixelRatio(window.devicePixelRatio || 1);
renderer.setScissorTest(true);
const camera = new THREE.PerspectiveCamera(30, 1, 0.01, 100);
camera.position.set(0, 0.15, 2.6);  // the frontal view (azimuth 0 looks at the front, +Z)
const controls = new OrbitControls(camera, canvas);
controls.target.set(0, 0, 0);
const scenes = items.map(() => {
  const s = new THREE.Scene();
  s.background = new THREE.Color(0xffffff);
  s.add(new THREE.HemisphereLight(0xffffff, 0x8a8a8a, 2.2));
  const key = new THREE.DirectionalLight(0xffffff, 1.4);
  key.position.set(1.5, 2.5, 3.0);
  s.add(key);
  return s;
});
function render() {
  const w = canvas.clientWidth, h = canvas.clientHeight, n = Math.max(scenes.length, 1);
  if (canvas.width !== Math.floor(w * renderer.getPixelRatio())) renderer.setSize(w, h, false);
  camera.aspect = (w / n) / h;
  camera.updateProjectionMatrix();
  scenes.forEach((s, i) => {
    const x = Math.floor(i * w / n), vw = Math.floor((i + 1) * w / n) - x;
    renderer.setViewport(x, 0, vw, h);
    renderer.setScissor(x, 0, vw, h);
    renderer.render(s, camera);
  });
}
const loader = new GLTFLoader();
const decode = (b64) => Uint8Array.from(atob(b64), (c) => c.charCodeAt(0)).buffer;
let loaded = 0;
items.forEach((item, i) => {
  loader.parse(decode(item.glb), '', (gltf) => {
    gltf.scene.traverse((o) => {
      if (!o.isMesh) return;
      const colors = o.geometry.getAttribute('color');
      if (colors) {  // the toolkit stores sRGB vertex colours in COLOR_0, which glTF reads as linear
        const c = new THREE.Color();
        for (let k = 0; k < colors.count; k++) {
          c.setRGB(colors.getX(k), colors.getY(k), colors.getZ(k), THREE.SRGBColorSpace);
          colors.setXYZ(k, c.r, c.g, c.b);
        }
      }
      if (item.unlit) {  // a reconstruction's colours carry the shading it saw: shown unlit, as the protocol scores it
        o.material = new THREE.MeshBasicMaterial({vertexColors: !!colors, map: o.material.map || null,
                                                  side: THREE.DoubleSide});
      } else if ('metalness' in o.material) {
        o.material.metalness = 0;  // glTF's default is fully metallic; without an environment metal shows black
      }
    });
    scenes[i].add(gltf.scene);
    loaded += 1;
    render();
    if (loaded === items.length) root.dataset.loaded = String(loaded);
  }, (err) => { console.error('viewer: ' + item.label + ': ' + err); root.dataset.failed = item.label; });
});
controls.addEventListener('change', render);
window.addEventListener('resize', render);
render();
"""
