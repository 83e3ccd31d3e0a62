"""Run in the nerfstudio venv (setup_nerfstudio.sh), never in the project's: load a gcdata render folder with
nerfstudio's own dataparser (``NerfstudioDataParser``, its default ``depth_unit_scale_factor``) and its depth loader
(``get_depth_image_from_path`` with the scale ``DepthDataset`` gives it), and save what it loaded for
benchmarks/nerfstudio_check.py to compare with the toolkit's own readers.

    nerfstudio_load.py RENDER/ASSET OUT.npz
"""
import argparse
from pathlib import Path

import numpy as np
from nerfstudio.data.dataparsers.nerfstudio_dataparser import NerfstudioDataParserConfig
from nerfstudio.data.utils.data_utils import get_depth_image_from_path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("folder", type=Path)
    ap.add_argument("out", type=Path)
    a = ap.parse_args()
    # the poses as written (no re-orientation, centring or scaling), every frame; depth units: nerfstudio's default
    cfg = NerfstudioDataParserConfig(data=a.folder, orientation_method="none", center_method="none",
                                     auto_scale_poses=False, scale_factor=1.0, eval_mode="all")
    out = cfg.setup().get_dataparser_outputs("train")
    depth_files = out.metadata["depth_filenames"]
    scale = out.metadata["depth_unit_scale_factor"] * out.dataparser_scale  # exactly as DepthDataset scales them
    cams = out.cameras
    depths = []
    for i, f in enumerate(depth_files):
        h, w = int(cams.height[i]), int(cams.width[i])
        depths.append(get_depth_image_from_path(filepath=Path(f), height=h, width=w, scale_factor=scale)[..., 0].numpy())
    np.savez(a.out, names=np.array([Path(f).stem for f in out.image_filenames]), depth=np.stack(depths),
             c2w=cams.camera_to_worlds.numpy(), fx=cams.fx.numpy()[:, 0], fy=cams.fy.numpy()[:, 0],
             cx=cams.cx.numpy()[:, 0], cy=cams.cy.numpy()[:, 0], scale=np.float64(scale),
             depth_unit_scale_factor=np.float64(out.metadata["depth_unit_scale_factor"]))
    print(f"nerfstudio loaded {len(depths)} frames with depth from {a.folder} (scale {scale:g})")


if __name__ == "__main__":
    main()
