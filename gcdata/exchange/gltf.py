"""The toolkit's own GLB writer: mesh parts -> binary glTF through trimesh (one mesh and material per part).

Used for the embedded sample garments and for the ground-truth mesh every rendered asset carries
(``ASSET/mesh.glb``). Materials are two-sided, non-metallic, rough: baseColorFactor = the part's linear base colour
(which glTF readers, trimesh included, keep as 8-bit: :meth:`gcdata.layout.render.AssetDir.load_mesh` restores the
exact value from ``meta.json``), baseColorTexture = its sRGB texture as PNG; vertex colours go to COLOR_0 as the
8-bit values the toolkit reads them as. Positions are stored as float32, what the renderer uses. The same parts give
the same bytes.
"""
from __future__ import annotations

from pathlib import Path
from typing import cast

import numpy as np

from ..asset import MeshPart
from ..imageio import write_bytes_atomic


def glb_bytes(parts: list[MeshPart]) -> bytes:
    import trimesh
    from PIL import Image

    scene = trimesh.Scene()
    names = [p.name for p in parts]
    for i, p in enumerate(parts):
        name = p.name if names.count(p.name) == 1 else f"{p.name}_{i:03d}"  # scene names must be unique
        m = p.material
        visual: trimesh.visual.ColorVisuals | trimesh.visual.TextureVisuals
        factor = [255, 255, 255, 255] if np.allclose(m.base_color, 1.0) else [*np.clip(m.base_color, 0, 1), 1.0]
        if p.vertex_colors is not None:
            rgba = np.concatenate([np.clip(np.rint(p.vertex_colors * 255), 0, 255), np.full((len(p.vertices), 1), 255)], 1)
            visual = trimesh.visual.ColorVisuals(vertex_colors=rgba.astype(np.uint8))
        else:
            material = trimesh.visual.material.PBRMaterial(
                name=m.name,
                baseColorTexture=Image.fromarray(cast(np.ndarray, m.texture), mode="RGB") if p.textured else None,
                baseColorFactor=factor, metallicFactor=0.0, roughnessFactor=1.0, doubleSided=True)
            visual = trimesh.visual.TextureVisuals(uv=p.uv if p.textured else None, material=material)
        mesh = trimesh.Trimesh(vertices=p.vertices, faces=p.faces, visual=visual, process=False)
        scene.add_geometry(mesh, geom_name=name, node_name=name)
    return bytes(scene.export(file_type="glb"))


def write_glb(parts: list[MeshPart], path: str | Path) -> Path:
    path = Path(path)
    write_bytes_atomic(path, glb_bytes(parts))
    return path
