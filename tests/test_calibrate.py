"""Camera calibration from synthesized ChArUco views, camera profiles, and measuring with them."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from conftest import true_camera
from photoruler.calibrate import calibrate_charuco, charuco_board
from photoruler.errors import CalibrationError, ConfigError
from photoruler.profiles import fit_to_image, load_camera, save_profile, turned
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
    assert json.loads(out.read_text())["exif_orientation"] == 1  # how its photos were held
    assert (tmp_path / "cfg" / "cameras" / "synthcam.json").exists()
    # the same calibration as OpenCV writes it, for OpenCV's own tools, and read back
    yml = tmp_path / "cam.yml"
    r = CliRunner().invoke(cli, ["calibrate", *paths, "-o", str(yml)], catch_exceptions=False)
    assert r.exit_code == 0, r.stderr
    fs = cv2.FileStorage(str(yml), cv2.FILE_STORAGE_READ)
    k, d = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat()
    assert fs.getNode("image_width").real() == W and fs.getNode("image_height").real() == H
    assert k[0, 0] == pytest.approx(FX, rel=0.02) and d.shape == (1, 5)
    assert d[0, 0] == pytest.approx(K1, rel=0.05)
    fs.release()
    back, saved = load_camera(path=yml), load_camera(path=out)
    assert back.focal_px == saved.focal_px and back.principal_px == saved.principal_px
    assert back.aspect == pytest.approx(saved.aspect, rel=1e-15)
    assert back.distortion == saved.distortion and back.image_size_px == (W, H)


def test_calibration_photos_may_be_held_either_way(views, tmp_path):
    """A phone held upright stores the sensor's landscape pixels and an EXIF orientation
    that turns them for display: such photos mixed with landscape ones calibrate as if all
    were landscape (they were refused as photos of other sizes), and the profile says so."""
    from PIL import Image

    from photoruler.cli import cli

    paths = []
    for i, v in enumerate(views[:10]):
        p = tmp_path / f"view{i:02d}.jpg"
        exif = Image.Exif()
        exif[274] = (1, 6, 8, 3)[i % 4]  # as stored, turned either way for display, upside down
        exif[271], exif[272] = "Google", "Pixel 7"  # make, model
        Image.fromarray(v[:, :, ::-1] if v.ndim == 3 else v).save(
            p, quality=97, exif=exif.tobytes()
        )
        paths.append(str(p))
    out = tmp_path / "cam.json"
    r = CliRunner().invoke(cli, ["calibrate", *paths, "-o", str(out)], catch_exceptions=False)
    assert r.exit_code == 0, r.stderr
    cam = load_camera(path=out)
    assert cam.image_size_px == (W, H) and cam.exif_orientation == 1
    assert cam.exif_camera == "Google Pixel 7"
    # the same kept in OpenCV's format, beside what OpenCV reads
    yml = tmp_path / "cam.yml"
    r = CliRunner().invoke(cli, ["calibrate", *paths, "-o", str(yml)], catch_exceptions=False)
    assert r.exit_code == 0, r.stderr
    again = load_camera(path=yml)
    assert (again.exif_orientation, again.exif_camera) == (1, "Google Pixel 7")
    assert again.focal_px == cam.focal_px and again.distortion == cam.distortion
    assert cam.focal_px == pytest.approx(FX, rel=0.01)
    assert cam.distortion[0] == pytest.approx(K1, rel=0.02)
    assert cam.principal_px == pytest.approx((W / 2 - 0.5, H / 2 - 0.5), abs=3.0)


def test_measuring_with_the_lens_profile_removes_distortion_error():
    import photoruler
    from photoruler.synth import random_scene, render

    scene = random_scene(3, "lens", image_size_px=(1280, 960))
    img, truth = render(scene)
    mk = truth.markers[0]
    cam = true_camera(truth)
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


# --- calibration files written by OpenCV (cv::FileStorage) and ROS -------------------------

_K = np.array([[1000.5, 0.0, 640.25], [0.0, 1010.0, 479.75], [0.0, 0.0, 1.0]])
_DIST8 = (-0.18, 0.03, 1e-4, -2e-4, 0.01, 0.002, -0.001, 0.0005)


def _write_opencv(path, k=_K, dist=_DIST8[:5], size=(1280, 960), *, matrix_key="camera_matrix"):  # type: ignore[no-untyped-def]
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if size:
        fs.write("image_width", size[0])
        fs.write("image_height", size[1])
    if k is not None:
        fs.write(matrix_key, np.asarray(k, float))
    if dist is not None:
        fs.write("distortion_coefficients", np.asarray(dist, float).reshape(1, -1))
    fs.release()
    return path


def _write_text(path, text):  # type: ignore[no-untyped-def]
    path.write_text(text)
    return path


@pytest.mark.parametrize("suffix", [".yml", ".xml", ".json"])
@pytest.mark.parametrize("n_coeffs", [5, 8])
def test_an_opencv_calibration_file_reads_as_it_was_written(tmp_path, suffix, n_coeffs):
    path = _write_opencv(tmp_path / f"webcam{suffix}", dist=_DIST8[:n_coeffs])
    cam = load_camera(path=path)
    assert cam.focal_px == 1000.5 and cam.principal_px == (640.25, 479.75)
    assert cam.aspect == 1010.0 / 1000.5
    assert cam.distortion == _DIST8[:n_coeffs]  # every coefficient kept (no silent cut to 5)
    assert cam.image_size_px == (1280, 960)
    assert cam.name == "webcam" and cam.distortion_source == "profile"


def test_an_opencv_file_written_is_read_back_and_never_written_over(tmp_path):
    from photoruler.errors import OutputExistsError
    from photoruler.profiles import write_opencv_file

    cam = load_camera(path=_write_opencv(tmp_path / "in.yml", dist=_DIST8))
    out = tmp_path / "out.xml"
    write_opencv_file(cam, out, rms_px=0.25)
    again = load_camera(path=out)
    assert (again.focal_px, again.principal_px, again.distortion) == (
        cam.focal_px,
        cam.principal_px,
        cam.distortion,
    )
    before = out.read_bytes()
    with pytest.raises(OutputExistsError):
        write_opencv_file(cam, out)
    assert out.read_bytes() == before
    write_opencv_file(cam, out, rms_px=0.5, force=True)
    assert out.read_bytes() != before
    with pytest.raises(ConfigError, match=r"\.yml, \.yaml or \.xml"):
        write_opencv_file(cam, tmp_path / "out.json")


def test_other_names_opencv_samples_use_and_no_image_size(tmp_path):
    cam = load_camera(path=_write_opencv(tmp_path / "c.yaml", size=None, matrix_key="cameraMatrix"))
    assert cam.focal_px == 1000.5 and cam.image_size_px is None


def test_a_ros_camera_info_file(tmp_path):
    path = tmp_path / "head_camera.yaml"  # what ROS's camera_calibration writes: no %YAML line
    path.write_text(
        "image_width: 640\nimage_height: 480\ncamera_name: head_camera\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [452.5, 0, 317.7, 0, 456.8, 277.8, 0, 0, 1]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.12, -1.08, 0.0001, -0.0004, 2.95]\n"
    )
    cam = load_camera(path=path)
    assert (cam.focal_px, cam.principal_px, cam.image_size_px) == (
        452.5,
        (317.7, 277.8),
        (640, 480),
    )
    assert cam.aspect == 456.8 / 452.5
    assert cam.distortion == (0.12, -1.08, 0.0001, -0.0004, 2.95)
    assert cam.name == "head_camera"


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: _write_opencv(p, k=None), "holds no 3x3 camera matrix"),
        (
            lambda p: _write_opencv(p, k=[[1000, 3, 640], [0, 1000, 480], [0, 0, 1]]),
            "not \\[\\[fx, 0, cx\\]",
        ),
        (lambda p: _write_opencv(p, dist=_DIST8[:6]), "4, 5, 8, 12 or 14"),
        (
            lambda p: _write_text(p, "just a note, not a calibration\n"),
            "not a calibration OpenCV can parse",
        ),
    ],
)
def test_a_bad_opencv_calibration_file_is_refused_in_one_line(tmp_path, make, message):
    path = make(tmp_path / "cam.yml")
    with pytest.raises(CalibrationError, match=message) as err:
        load_camera(path=path)
    assert "\n" not in str(err.value) and "cam.yml" in str(err.value)


def test_a_profile_with_a_distortion_opencv_has_no_model_for_is_refused(tmp_path):
    # six numbers used to be cut to five without a word
    path = tmp_path / "cam.json"
    path.write_text(
        json.dumps({"focal_px": 1000.0, "principal_px": [640, 480], "distortion": [0.1] * 6})
    )
    with pytest.raises(CalibrationError, match="4, 5, 8, 12 or 14"):
        load_camera(path=path)


def test_measure_with_an_opencv_calibration_file_as_with_the_same_json_profile(tmp_path):
    from photoruler.cli import cli
    from photoruler.profiles import camera_to_dict
    from photoruler.synth import random_scene, render

    scene = random_scene(3, "lens", image_size_px=(1280, 960))
    img, truth = render(scene)
    mk = truth.markers[0]
    photo = tmp_path / "lens.png"
    cv2.imwrite(str(photo), img)
    k = np.asarray(truth.camera.K, float)
    dist = tuple(float(v) for v in truth.camera.distortion)
    yml = _write_opencv(tmp_path / "cam.yml", k=k, dist=dist, size=(1280, 960))
    # the rational model with k4 = k5 = k6 = 0 is the same lens
    rational = _write_opencv(tmp_path / "rational.xml", k=k, dist=dist + (0.0, 0.0, 0.0))
    js = tmp_path / "cam.json"
    js.write_text(json.dumps(camera_to_dict(load_camera(path=yml))))
    docs = {}
    for f in (yml, rational, js):
        r = CliRunner().invoke(
            cli,
            ["measure", str(photo), "--marker-size", str(mk.size_mm), "--dict", mk.dictionary,
             "--calibration", str(f), "--json"],
        )  # fmt: skip
        assert r.exit_code == 0, r.output
        docs[f.suffix] = json.loads(r.stdout)
    assert docs[".yml"]["camera"]["distortion_source"] == "profile"
    assert docs[".yml"]["objects"] == docs[".json"]["objects"]
    for a, b in zip(docs[".yml"]["objects"], docs[".xml"]["objects"], strict=True):
        assert a["length_mm"] == pytest.approx(b["length_mm"], rel=1e-9)
        assert a["width_mm"] == pytest.approx(b["width_mm"], rel=1e-9)
    # and the lens is taken out: every object within 1 % of its true length
    for t in truth.objects:
        o = min(
            docs[".yml"]["objects"],
            key=lambda o: np.hypot(
                o["center_px"][0] - t.center_px[0], o["center_px"][1] - t.center_px[1]
            ),
        )
        assert o["length_mm"] == pytest.approx(t.length_mm, rel=0.01)


def test_the_real_webcams_opencv_calibration_reads_and_helps(real_root):  # type: ignore[no-untyped-def]
    from realdata import PHOTOS, measured_errors

    cam = load_camera(path=real_root / "opencv_contrib_aruco_tutorial/tutorial_camera_charuco.yml")
    assert cam.focal_px == pytest.approx(452.5107, abs=1e-4)
    assert cam.image_size_px == (640, 480) and len(cam.distortion) == 5
    photos = [p for p in PHOTOS if p.calibration]
    assert len(photos) == 5
    without = np.concatenate([measured_errors(p, real_root) for p in photos])
    with_cal = np.concatenate([measured_errors(p, real_root, calibrated=True) for p in photos])
    # measured 1.44 % without and 1.16 % with (benchmarks/real_photos.py)
    assert np.median(with_cal) < np.median(without)
    assert np.median(with_cal) < 0.013


# --- a profile for photos held otherwise, or resized ---------------------------------------


def _turn_px(pts, size, q):  # type: ignore[no-untyped-def]
    """Pixels of a W x H photo turned clockwise q times, as a viewer turns it: (H-1-y, x)."""
    pts = np.asarray(pts, float)
    w, h = size
    for _ in range(q % 4):
        pts = np.stack([h - 1 - pts[:, 1], pts[:, 0]], axis=1)
        w, h = h, w
    return pts


@pytest.mark.parametrize("q", [1, 2, 3])
@pytest.mark.parametrize("n_coeffs", [5, 8, 12])
def test_a_turned_camera_sees_the_turned_photo(q, n_coeffs):
    # off-centre principal point, fx != fy, tangential and thin-prism terms: every part turns
    dist = (
        -0.21,
        0.05,
        0.0031,
        -0.0017,
        0.01,
        0.002,
        -0.001,
        0.0005,
        0.0012,
        -0.0004,
        -0.0009,
        0.0003,
    )
    cam = CameraModel(
        focal_px=1010.0,
        aspect=0.985,
        principal_px=(652.3, 471.8),
        focal_source="profile",
        distortion=dist[:n_coeffs],
        image_size_px=(1280, 960),
    )
    rng = np.random.default_rng(q)
    ideal = rng.uniform([40, 30], [1240, 930], (200, 2))
    shown = cam.distort(ideal)
    t = turned(cam, q)
    assert t.image_size_px == ((960, 1280) if q % 2 else (1280, 960))
    got = t.distort(_turn_px(ideal, (1280, 960), q))
    assert np.max(np.abs(got - _turn_px(shown, (1280, 960), q))) < 1e-9
    back = t.undistort(_turn_px(shown, (1280, 960), q))
    assert np.max(np.abs(back - _turn_px(ideal, (1280, 960), q))) < 1e-6
    assert turned(t, 4 - q) == cam  # and back again


def test_the_profile_fits_a_photo_held_otherwise_resized_or_refuses_it():
    base = CameraModel(
        focal_px=1000.0,
        principal_px=(652.3, 471.8),
        focal_source="profile",
        distortion=(-0.2, 0.03, 0.002, -0.001, 0.0),
        image_size_px=(1280, 960),
    )
    held1 = fit_to_image(base, (1280, 960), orientation=1)
    assert held1 == base
    # not saying how its photos were held: taken as held as stored; a photo shown turned by
    # its EXIF (6: one turn clockwise, 8: three) gets the profile turned the same way
    assert fit_to_image(base, (960, 1280), orientation=6) == turned(base, 1)
    assert fit_to_image(base, (960, 1280), orientation=8) == turned(base, 3)
    # ... resized as well: turned, then scaled
    small = fit_to_image(base, (480, 640), orientation=6)
    assert small.focal_px == pytest.approx(500.0) and small.image_size_px == (480, 640)
    assert small.principal_px == pytest.approx(
        ((959 - 471.8 + 0.5) / 2 - 0.5, (652.3 + 0.5) / 2 - 0.5)
    )
    # a profile of photos held as orientation 6: a photo held the same way takes it as it is,
    # a photo as stored takes it turned back
    portrait = dataclasses.replace(turned(base, 1), exif_orientation=6)
    assert fit_to_image(portrait, (960, 1280), orientation=6) == portrait
    back = fit_to_image(portrait, (1280, 960), orientation=1)
    assert back.principal_px == pytest.approx(base.principal_px)
    assert back.distortion == pytest.approx(base.distortion)
    mirrored = dataclasses.replace(base, exif_orientation=2)  # held as its own photos were
    assert fit_to_image(mirrored, (640, 480), orientation=2).focal_px == pytest.approx(500.0)
    for size, orientation in (((960, 1280), 1), ((960, 1280), 5), ((1000, 1000), 1)):
        with pytest.raises(CalibrationError, match="calibrated at 1280x960 px"):
            fit_to_image(base, size, orientation=orientation)


def test_measure_fits_the_profile_to_a_resized_photo_and_to_one_held_sideways(tmp_path):
    from PIL import Image

    import photoruler
    from photoruler.cli import cli
    from photoruler.profiles import camera_to_dict
    from photoruler.synth import random_scene, render

    scene = random_scene(3, "lens", image_size_px=(1280, 960))
    img, truth = render(scene)
    mk = truth.markers[0]
    cam = true_camera(truth, image_size_px=(1280, 960))
    true_len = truth.objects[0].length_mm

    def length(image) -> float:  # type: ignore[no-untyped-def]
        m = photoruler.measure(
            image, marker_size_mm=mk.size_mm, dictionary=mk.dictionary, camera=cam
        )
        assert len(m.objects) == 1
        return m.objects[0].length_mm

    full = length(img)
    assert full == pytest.approx(true_len, rel=0.005)
    # the photo exported at half size: the profile scaled with it (read 10.5 % short when it
    # was not)
    half = cv2.resize(img, (640, 480), interpolation=cv2.INTER_AREA)
    assert length(half) == pytest.approx(true_len, rel=0.02)
    # stored as the camera took it, shown turned by its EXIF (portrait): the profile turned
    for orientation in (6, 8):
        path = tmp_path / f"held{orientation}.jpg"
        exif = Image.Exif()
        exif[274] = orientation
        Image.fromarray(img[:, :, ::-1]).save(path, quality=97, exif=exif.tobytes())
        assert length(path) == pytest.approx(full, rel=0.003)
    # turned by an editor, without EXIF: no way to tell how, refused in one line
    turned_px = tmp_path / "turned.png"
    cv2.imwrite(str(turned_px), cv2.rotate(img, cv2.ROTATE_90_CLOCKWISE))
    prof = tmp_path / "cam.json"
    prof.write_text(json.dumps(camera_to_dict(cam)))
    r = CliRunner().invoke(
        cli,
        ["measure", str(turned_px), "--marker-size", str(mk.size_mm), "--dict", mk.dictionary,
         "--calibration", str(prof)],
    )  # fmt: skip
    assert r.exit_code == 3
    assert "calibrated at 1280x960 px, but the photo is 960x1280 px" in r.stderr


def test_a_photo_from_another_camera_than_the_profiles_is_warned_of():
    import photoruler
    from photoruler.profiles import exif_camera
    from photoruler.synth import random_scene, render
    from photoruler.types import ExifInfo, LoadedImage

    assert exif_camera(ExifInfo(make="Apple", model="iPhone 11")) == "Apple iPhone 11"
    assert exif_camera(ExifInfo(make="NIKON", model="NIKON D750")) == "NIKON D750"
    assert exif_camera(ExifInfo()) is None
    scene = random_scene(3, "lens", image_size_px=(1280, 960))
    img, truth = render(scene)
    mk = truth.markers[0]
    cam = true_camera(truth, name="pixel7", exif_camera="Google Pixel 7")

    def warnings(**exif):  # type: ignore[no-untyped-def]
        photo = LoadedImage(pixels=img, exif=ExifInfo(**exif))
        m = photoruler.measure(
            photo, marker_size_mm=mk.size_mm, dictionary=mk.dictionary, camera=cam
        )
        return [w for w in m.warnings if "calibrated on photos from" in w]

    other = warnings(make="Apple", model="iPhone 11")
    assert other == [
        "camera profile 'pixel7' was calibrated on photos from: Google Pixel 7; this photo's "
        "EXIF says: Apple iPhone 11; its focal length and distortion may not fit (pass that "
        "camera's profile, or calibrate it)"
    ]
    assert warnings(make="Google", model="Pixel 7") == []
    assert warnings() == []  # a photo whose EXIF names no camera: nothing to compare
