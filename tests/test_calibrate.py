"""Camera calibration from synthesized ChArUco views, camera profiles, and measuring with them."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from photoruler.calibrate import calibrate_charuco, charuco_board
from photoruler.errors import CalibrationError
from photoruler.profiles import fit_to_image, load_camera, save_profile
from photoruler.types import CameraModel

W, H = 1280, 960
FX = 1000.0
K1, K2 = -0.18, 0.03
SQUARES, SQUARE_MM, MARKER_MM = (7, 5), 30.0, 22.0


def _rot(rx, ry, rz):
    r, _ = cv2.Rodrigues(np.array([rx, ry, rz], float))
    return r


def synth_views(n: int, seed: int = 0) -> list[np.ndarray]:
    """Board photos through a pinhole camera with radial distortion (exact geometry)."""
    rng = np.random.default_rng(seed)
    board = charuco_board(SQUARES, SQUARE_MM, MARKER_MM, "DICT_5X5_50")
    ppm = 8.0  # board image px per mm
    bw, bh = int(SQUARES[0] * SQUARE_MM * ppm), int(SQUARES[1] * SQUARE_MM * ppm)
    art = board.generateImage((bw, bh), marginSize=0, borderBits=1)
    art = cv2.copyMakeBorder(art, 80, 80, 80, 80, cv2.BORDER_CONSTANT, value=255)
    k = np.array([[FX, 0, (W - 1) / 2], [0, FX, (H - 1) / 2], [0, 0, 1]])
    dist = np.array([K1, K2, 0, 0, 0])
    # for every output (distorted) pixel, where it looks in the ideal image
    grid = np.stack(
        np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32)), axis=-1
    )
    ideal = cv2.undistortPoints(grid.reshape(-1, 1, 2), k, dist, P=k).reshape(H, W, 2)
    views = []
    for _ in range(n):
        r = _rot(rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.4, 0.4))
        t = np.array([rng.uniform(-60, 60) - 105, rng.uniform(-40, 40) - 75, rng.uniform(330, 450)])
        # board mm (x, y) -> camera: r @ [x, y, 0] + t; image = K (...)
        g = k @ np.column_stack([r[:, 0], r[:, 1], t])
        # board image px (pixel centre convention, 80 px border) -> mm
        s = np.array([[1 / ppm, 0, (0.5 - 80) / ppm], [0, 1 / ppm, (0.5 - 80) / ppm], [0, 0, 1]])
        hom = g @ s
        ss = 2
        up = np.diag([ss, ss, 1.0]) @ np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1]])
        up[0, 2] = up[1, 2] = (ss - 1) / 2
        big = cv2.warpPerspective(
            art, up @ hom, (W * ss, H * ss), flags=cv2.INTER_LINEAR, borderValue=255
        )
        img = cv2.resize(big, (W, H), interpolation=cv2.INTER_AREA)
        img = cv2.remap(img, ideal[..., 0], ideal[..., 1], cv2.INTER_LINEAR, borderValue=255)
        img = cv2.GaussianBlur(img, (0, 0), 0.6)
        views.append(img)
    return views


@pytest.fixture(scope="module")
def views():
    return synth_views(20)


def test_calibration_recovers_focal_length_and_distortion(views):
    res = calibrate_charuco(
        views, squares=SQUARES, square_mm=SQUARE_MM, marker_mm=MARKER_MM, dictionary="DICT_5X5_50"
    )
    cam = res.camera
    assert res.rms_px < 0.5
    # the target: fx and k1 within 1 % from 10-20 views (20 views: 0.03 % and 0.3 %)
    assert cam.focal_px == pytest.approx(FX, rel=0.01)
    assert cam.distortion[0] == pytest.approx(K1, rel=0.01)
    assert cam.principal_px[0] == pytest.approx((W - 1) / 2, abs=8)
    assert all(v.rms_px is not None for v in res.views)


def test_too_few_views_are_refused(views):
    blank = np.full((H, W), 255, np.uint8)
    with pytest.raises(CalibrationError, match="only 2 of 5 photo"):
        calibrate_charuco(
            views[:2] + [blank] * 3, squares=SQUARES, square_mm=SQUARE_MM, marker_mm=MARKER_MM
        )


def test_profile_round_trip_and_size_checks(tmp_path, monkeypatch):
    monkeypatch.setenv("PHOTORULER_CONFIG_DIR", str(tmp_path))
    cam = CameraModel(
        focal_px=1000.0,
        principal_px=(639.5, 479.5),
        focal_source="profile",
        distortion=(-0.2, 0.03, 0, 0, 0),
        image_size_px=(1280, 960),
    )
    save_profile(cam, "pixel7")
    back = load_camera(name="pixel7")
    assert back.focal_px == 1000.0 and back.distortion == cam.distortion and back.name == "pixel7"
    with pytest.raises(Exception, match="exists"):
        save_profile(cam, "pixel7")
    half = fit_to_image(back, (640, 480))
    assert half.focal_px == pytest.approx(500.0) and half.principal_px == pytest.approx(
        (319.5, 239.5)
    )
    with pytest.raises(CalibrationError, match="calibrated at 1280x960"):
        fit_to_image(back, (960, 1280))
    with pytest.raises(Exception, match="no camera profile 'nexus'"):
        load_camera(name="nexus")


def test_calibrate_command_saves_a_profile(views, tmp_path, monkeypatch):
    from photoruler.cli import cli

    monkeypatch.setenv("PHOTORULER_CONFIG_DIR", str(tmp_path / "cfg"))
    paths = []
    for i, v in enumerate(views[:10]):
        p = tmp_path / f"view{i:02d}.png"
        cv2.imwrite(str(p), v)
        paths.append(str(p))
    out = tmp_path / "cam.json"
    r = CliRunner().invoke(
        cli, ["calibrate", *paths, "--name", "synthcam", "-o", str(out)], catch_exceptions=False
    )
    assert r.exit_code == 0, r.stderr
    assert "RMS reprojection error" in r.stdout
    assert json.loads(out.read_text())["focal_px"] == pytest.approx(FX, rel=0.02)
    assert (tmp_path / "cfg" / "cameras" / "synthcam.json").exists()


def test_measuring_with_the_lens_profile_removes_distortion_error():
    import photoruler
    from photoruler.synth import random_scene, render

    scene = random_scene(3, "lens", image_size_px=(1280, 960))
    img, truth = render(scene)
    mk = truth.markers[0]
    k = np.asarray(truth.camera.K)
    cam = CameraModel(
        focal_px=float(k[0, 0]),
        principal_px=(float(k[0, 2]), float(k[1, 2])),
        focal_source="profile",
        distortion=tuple(truth.camera.distortion),
        aspect=float(k[1, 1] / k[0, 0]),
    )
    plain = photoruler.measure(
        img, marker_size_mm=mk.size_mm, dictionary=mk.dictionary, fit_lens=False
    )
    fixed = photoruler.measure(img, marker_size_mm=mk.size_mm, dictionary=mk.dictionary, camera=cam)

    def err(m):
        out = []
        for t in truth.objects:
            o = min(
                m.objects,
                key=lambda o: np.hypot(
                    o.center_px[0] - t.center_px[0], o.center_px[1] - t.center_px[1]
                ),
            )
            out.append(abs(o.length_mm - t.length_mm) / t.length_mm)
        return float(np.mean(out))

    assert err(fixed) < 0.008
    assert err(fixed) < err(plain) / 2
    assert fixed.to_dict()["camera"]["focal_source"] == "profile"
