import json

import numpy as np
import pytest

from gcdata.camera import (Camera, Intrinsics, look_at, opencv_to_opengl, orbit_camera, orbit_position,
                           relative_pose)
from gcdata.trajectory import (build_views, circular, count_views, random_views, table_views, zigzag,
                               zigzag_azimuths)
from gcdata.views import Rig, View


def test_intrinsics_from_fov():
    k = Intrinsics.from_fov(90.0, 200, 100)
    assert k.fx == pytest.approx(100.0) and k.cx == 100.0 and k.cy == 50.0
    assert k.fov_x_deg == pytest.approx(90.0)
    with pytest.raises(ValueError):
        Intrinsics.from_fov(0.0, 100)


def test_look_at_is_right_handed_opencv():
    c2w = look_at(np.array([0.0, 0.0, 2.0]))
    r = c2w[:3, :3]
    assert np.allclose(r.T @ r, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    # from +Z looking at the origin: image right is world +X, image down is world -Y, forward is -Z
    assert np.allclose(r[:, 0], [1, 0, 0]) and np.allclose(r[:, 1], [0, -1, 0]) and np.allclose(r[:, 2], [0, 0, -1])


def test_project_unproject_roundtrip_and_pixel_centres():
    cam = orbit_camera(Intrinsics.from_fov(40, 64, 48), 37.0, 12.0, 2.5)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.4, 0.4, size=(100, 3))
    uv, z = cam.project(pts)
    back = cam.unproject(uv, z)
    assert np.allclose(back, pts, atol=1e-12)
    # the origin projects to the principal point
    uv0, z0 = cam.project(np.zeros((1, 3)))
    assert np.allclose(uv0, [[32.0, 24.0]]) and z0[0] == pytest.approx(2.5)
    # rays go through pixel centres and are unit length
    o, d = cam.rays()
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    p = o + 2.0 * d
    uvp, _ = cam.project(p)
    assert np.allclose(uvp.reshape(48, 64, 2), cam.pixel_centers(), atol=1e-9)


def test_opengl_conversion_and_relative_pose():
    cam0 = orbit_camera(Intrinsics.from_fov(40, 32), 0.0, 0.0, 2.0)
    cam1 = orbit_camera(Intrinsics.from_fov(40, 32), 60.0, 0.0, 2.0)
    gl = opencv_to_opengl(cam0.c2w)
    assert np.allclose(gl[:3, 2], [0, 0, 1])  # OpenGL camera looks down -z: its +z points away from the scene
    R, T = relative_pose(cam0, cam1)
    x0 = cam0.world_to_camera(np.array([[0.1, 0.2, 0.3]]))[0]
    assert np.allclose(R @ x0 + T, cam1.world_to_camera(np.array([[0.1, 0.2, 0.3]]))[0])
    assert Camera.from_dict(cam1.to_dict()).c2w == pytest.approx(cam1.c2w)


RIG = Rig(Intrinsics.from_fov(40, 32), 2.0)


def test_trajectories():
    assert zigzag_azimuths(60) == [0, 60, -60, 120, -120, 180]
    assert zigzag_azimuths(90) == [0, 90, -90, 180]
    assert [v.azimuth_deg for v in circular(RIG, 60)] == [0, 60, 120, 180, 240, 300]
    from gceval.protocol import EVAL6_ANGLES, EVAL12_ANGLES

    tables = {"eval12": EVAL12_ANGLES, "eval6": EVAL6_ANGLES}  # the default protocol's view tables
    e12 = table_views(RIG, "eval12", EVAL12_ANGLES)
    assert len(e12) == 12 and [v.elevation_deg for v in e12[:4]] == [0, 20, 0, 20] and e12[1].name == "eval12_001"
    e6 = table_views(RIG, "eval6", EVAL6_ANGLES)
    assert [v.azimuth_deg for v in e6] == [0, 60, 120, 180, 240, 300] and all(v.elevation_deg == 20 for v in e6)
    angles = lambda views: [(v.azimuth_deg, v.elevation_deg) for v in views]
    r1 = random_views(RIG, np.random.default_rng(3), 50)
    r2 = random_views(RIG, np.random.default_rng(3), 50)
    assert angles(r1) == angles(r2)
    assert all(-30 <= v.elevation_deg <= 60 and -180 <= v.azimuth_deg < 180 for v in r1)
    names = [v.name for v in build_views(["zigzag", "random", "eval6"], RIG, np.random.default_rng(0), tables=tables)]
    assert len(names) == len(set(names)) == 6 + 4 + 6 == count_views(["zigzag", "random", "eval6"], tables=tables)
    with pytest.raises(ValueError, match="unknown trajectory 'spiral'"):
        build_views(["spiral"], RIG, np.random.default_rng(0))
    with pytest.raises(ValueError, match="unknown trajectory 'eval6'"):  # gcdata knows no protocol's views
        build_views(["eval6"], RIG, np.random.default_rng(0))
    with pytest.raises(ValueError, match="built-in trajectory"):
        build_views(["zigzag"], RIG, np.random.default_rng(0), tables={"zigzag": [(0, 0)]})
    # each view's camera sits at its angles, looking at the origin
    for v in build_views(["zigzag", "random", "eval12"], RIG, np.random.default_rng(1), tables=tables):
        assert np.allclose(v.camera.center, orbit_position(v.azimuth_deg, v.elevation_deg, 2.0))


def test_view_record_round_trip():
    from gcdata.layout.render import view_files

    v = zigzag(RIG)[2].rendered(1234, view_files("zigzag_002"))
    back = View.from_dict(json.loads(json.dumps(v.to_dict())))
    assert (back.name, back.trajectory, back.index, back.azimuth_deg, back.elevation_deg, back.seed, back.files) == \
        (v.name, v.trajectory, v.index, v.azimuth_deg, v.elevation_deg, v.seed, v.files)
    assert np.allclose(back.camera.c2w, v.camera.c2w) and back.camera.intrinsics == v.camera.intrinsics
