"""The command line as a user sees it: outputs, one-line errors and exit codes."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import click
import cv2
import numpy as np
import pytest
from click.testing import CliRunner

import photoruler
from conftest import demo, rendered
from photoruler.cli import cli

SCHEMA = Path(__file__).resolve().parent.parent / "src" / "photoruler" / "report" / "schema.json"


def run(args, **kw):
    return CliRunner().invoke(cli, args, catch_exceptions=False, **kw)


def one_error_line(result) -> str:
    lines = [ln for ln in result.stderr.splitlines() if ln.startswith("Error:")]
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.output + result.stderr
    return lines[0]


@pytest.fixture(scope="module")
def photo(tmp_path_factory) -> Path:
    image, _, _ = demo()
    p = tmp_path_factory.mktemp("cli") / "desk.png"
    cv2.imwrite(str(p), np.array(image))
    return p


def test_measure_prints_a_table(photo):
    r = run(["measure", str(photo), "--marker-size", "50"])
    assert r.exit_code == 0, r.stderr
    assert "length mm" in r.stdout and "width mm" in r.stdout
    assert r.stdout.count("\n") > 6


def test_json_validates_against_the_schema(photo):
    jsonschema = pytest.importorskip("jsonschema")
    r = run(["measure", str(photo), "--marker-size", "50", "--json"])
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    jsonschema.validate(doc, json.loads(SCHEMA.read_text()))
    assert doc["image"] == str(photo)
    assert len(doc["objects"]) == 5


def test_units_and_inches(photo):
    mm = json.loads(run(["measure", str(photo), "--marker-size", "50", "--json"]).stdout)
    r = run(["measure", str(photo), "--marker-size", "50mm", "--units", "in"])
    assert r.exit_code == 0 and "length in" in r.stdout
    big = max(mm["objects"], key=lambda o: o["length_mm"])["length_mm"]
    assert f"{big / 25.4:.3f}" in r.stdout
    # the marker size given in inches gives the same lengths in mm
    r2 = run(["measure", str(photo), "--marker-size", f"{50 / 25.4}in", "--json"])
    big2 = max(json.loads(r2.stdout)["objects"], key=lambda o: o["length_mm"])["length_mm"]
    assert big2 == pytest.approx(big, abs=0.01)


def test_csv_and_annotated_image_are_written(photo, tmp_path):
    csv_path, ann = tmp_path / "out.csv", tmp_path / "out.jpg"
    r = run(
        [
            "measure",
            str(photo),
            "--marker-size",
            "50",
            "--csv",
            str(csv_path),
            "--annotate",
            str(ann),
        ]
    )
    assert r.exit_code == 0, r.stderr
    rows = csv_path.read_text().strip().splitlines()
    assert rows[0].startswith("file,object_id,length_mm,width_mm")
    assert len(rows) == 6
    img = cv2.imread(str(ann))
    assert img is not None and img.shape[:2] == (1200, 1600)


@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
def test_outputs_go_into_new_folders_with_the_usual_mode(photo, tmp_path):
    umask = os.umask(0o022)
    try:
        out = tmp_path / "new" / "folder"
        names = ["t.csv", "t.jpg", "t.svg", "t.dxf", "t.pdf"]
        opts = ["--csv", "--annotate", "--svg", "--dxf", "--fit-test"]
        args = [a for opt, n in zip(opts, names, strict=True) for a in (opt, str(out / n))]
        r = run(["measure", str(photo), "--marker-size", "50", *args])
        assert r.exit_code == 0, r.stderr
        assert sorted(p.name for p in out.iterdir()) == sorted(names)  # no temporary left
        for n in names:  # readable by others, as any new file is (tempfile's would be 0o600)
            assert stat.S_IMODE((out / n).stat().st_mode) == 0o644, n
    finally:
        os.umask(umask)


@pytest.mark.parametrize(
    "opt,name", [("--csv", "o.csv"), ("--annotate", "o.jpg"), ("--svg", "o.svg")]
)
def test_an_output_the_system_refuses_is_one_line_and_exit_6(photo, tmp_path, opt, name):
    blocker = tmp_path / "taken"
    blocker.write_text("a file where the folder should be")
    r = run(["measure", str(photo), "--marker-size", "50", opt, str(blocker / name)])
    assert r.exit_code == 6
    assert one_error_line(r).startswith(f"Error: cannot write {str(blocker / name)!r}: ")
    assert blocker.read_text() == "a file where the folder should be"


def test_an_annotated_image_in_no_image_format_is_refused_before_measuring(photo, tmp_path):
    r = run(["measure", str(photo), "--marker-size", "50", "--annotate", str(tmp_path / "o.csv")])
    assert r.exit_code == 2
    assert "cannot write an annotated image as '.csv'" in one_error_line(r)
    assert r.stdout == "" and not (tmp_path / "o.csv").exists()


def test_a_photo_piped_in_on_standard_input(photo):
    r = run(["measure", "-", "--marker-size", "50", "--json"], input=photo.read_bytes())
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["image"] == "<stdin>" and len(doc["objects"]) == 5
    r = run(["measure", "-", str(photo), "--marker-size", "50"], input=photo.read_bytes())
    assert r.exit_code == 2 and "standard input) is for one photo" in one_error_line(r)
    r = run(["measure", "-", "--marker-size", "50"], input=b"")
    assert r.exit_code == 4 and "the file is empty" in one_error_line(r)


@pytest.mark.parametrize(
    "args,refused",
    [
        (["--marker-size", "5", "--units", "cm"], "--marker-size 5 has no unit"),  # 5 cm meant
        (["--marker-size", "1.97", "--units", "in"], "--marker-size 1.97 has no unit"),
        (["--marker-size", "5cm", "--units", "cm", "--object-height", "0:1"], "--object-height 1"),
        (["--marker-size", "50", "--units", "in"], None),  # 50 in is no marker: 50 mm
        (["--marker-size", "5cm", "--units", "cm"], None),
        (["--marker-size", "50", "--units", "in", "--object-height", "0:0.1in"], None),
    ],
)
def test_a_length_without_its_unit_beside_other_units_is_never_guessed(photo, args, refused):
    """--units only sets how sizes are shown: --marker-size 5 --units cm would be a 5 mm
    marker and read everything ten times too small, so a bare number that reads plausibly
    in the shown unit too is refused."""
    r = run(["measure", str(photo), *args])
    if refused is None:
        assert r.exit_code == 0, r.stderr
    else:
        assert r.exit_code == 2
        line = one_error_line(r)
        assert refused in line and "a number alone is mm" in line and r.stdout == ""


def test_existing_outputs_are_not_overwritten(photo, tmp_path):
    out = tmp_path / "keep.csv"
    out.write_text("mine")
    r = run(["measure", str(photo), "--marker-size", "50", "--csv", str(out)])
    assert r.exit_code == 2
    assert "exists" in one_error_line(r) and out.read_text() == "mine"
    r = run(["measure", str(photo), "--marker-size", "50", "--csv", str(out), "--force"])
    assert r.exit_code == 0 and out.read_text() != "mine"


def test_missing_and_broken_files_exit_4(tmp_path):
    r = run(["measure", str(tmp_path / "nope.jpg"), "--marker-size", "50"])
    assert r.exit_code == 4 and "file not found" in one_error_line(r)
    bad = tmp_path / "notes.jpg"
    bad.write_text("not a picture")
    r = run(["measure", str(bad), "--marker-size", "50"])
    assert r.exit_code == 4 and "not an image" in one_error_line(r)
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    r = run(["measure", str(empty), "--marker-size", "50"])
    assert r.exit_code == 4 and "empty" in one_error_line(r)


def test_too_many_pixels_exit_4(photo):
    r = run(["measure", str(photo), "--marker-size", "50", "--max-pixels", "1000000"])
    assert r.exit_code == 4 and "over the limit" in one_error_line(r)


def test_no_marker_and_wrong_dictionary_exit_3(photo, tmp_path):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((600, 800, 3), 235, np.uint8))
    r = run(["measure", str(blank), "--marker-size", "50"])
    assert r.exit_code == 3 and "no DICT_5X5_50 marker in blank.png" in one_error_line(r)
    r = run(["measure", str(photo), "--marker-size", "50", "--dict", "DICT_4X4_50"])
    line = one_error_line(r)
    assert r.exit_code == 3
    assert (
        line
        == "Error: no DICT_4X4_50 marker in desk.png — found 1 DICT_5X5_50; try --dict DICT_5X5_50"
    )


def test_marker_id_not_present_exit_3(photo):
    r = run(["measure", str(photo), "--marker-size", "50", "--marker-id", "3"])
    assert r.exit_code == 3 and "no marker with id 3" in one_error_line(r)


def test_usage_errors_exit_2_in_one_line(photo):
    for args in (
        ["measure", str(photo), "--marker-size", "-5"],
        ["measure", str(photo), "--marker-size", "fifty"],
        ["measure", str(photo), "--marker-size", "50", "--dict", "DICT_9X9_1"],
        ["measure", str(photo), "--marker-size", "50", "--no-such-option"],
        ["measure", str(photo), "--marker-size", "50", "--object-height", "-3"],
        ["measure", str(photo), "--marker-size", "50", "--units", "furlong"],
    ):
        r = run(args)
        assert r.exit_code == 2, (args, r.stderr)
        one_error_line(r)


def test_without_marker_size_a_single_marker_asks_for_it(photo):
    r = run(["measure", str(photo)])
    assert r.exit_code == 2 and "--marker-size" in one_error_line(r)


def test_nothing_on_the_sheet_exits_5_but_still_reports_the_marker(tmp_path):
    import dataclasses

    from photoruler.synth import random_scene, render

    scene = dataclasses.replace(
        random_scene(4, "flat", image_size_px=(960, 720)), objects=(), specks=()
    )
    img, _ = render(scene)
    p = tmp_path / "empty-sheet.png"
    cv2.imwrite(str(p), img)
    r = run(["measure", str(p), "--marker-size", str(scene.markers[0].size_mm), "--json"])
    assert r.exit_code == 5
    assert "no object found" in one_error_line(r)
    assert "warning: no object found" not in r.stderr  # said once, by the error line
    assert json.loads(r.stdout)["markers"][0]["reference"] is True


def test_other_markers_are_measured_with_marker_id(tmp_path):
    import dataclasses

    from photoruler.synth import SceneMarker, random_scene, render

    base = dataclasses.replace(random_scene(2, "flat", image_size_px=(1280, 960)), objects=())
    ref = base.markers[0]
    s = ref.size_mm
    for tl in ((0.0, 1.6 * s), (1.6 * s, 0.0), (0.0, -1.6 * s), (-1.6 * s, 0.0)):
        extra = SceneMarker(
            dictionary=ref.dictionary, id=ref.id + 1, size_mm=s, tl_mm=tl, rotation_deg=15.0
        )
        scene = dataclasses.replace(base, markers=(ref, extra))
        img, truth = render(scene)
        from photoruler.markers import detect_markers

        if len(detect_markers(img, dictionary=ref.dictionary)) == 2:
            break
    else:
        pytest.fail("no placement of a second marker was detected")
    p = tmp_path / "two.png"
    cv2.imwrite(str(p), img)
    r = run(
        ["measure", str(p), "--marker-size", str(ref.size_mm), "--marker-id", str(ref.id), "--json"]
    )
    assert r.exit_code in (0, 5), r.stderr
    doc = json.loads(r.stdout)
    other = next(m for m in doc["markers"] if m["id"] == extra.id)
    assert other["reference"] is False
    true_mm = np.asarray(truth.markers[1].corners_mm)
    assert np.allclose(other["corners_mm"], true_mm, atol=0.05 + 0.002 * ref.size_mm)


def test_demo_runs_and_refuses_a_foreign_folder(tmp_path):
    out = tmp_path / "demo-out"
    r = run(["demo", "--out", str(out)])
    assert r.exit_code == 0, r.stderr
    for name in ("demo.png", "measurement.json", "measurements.csv", "annotated.jpg", "truth.json"):
        assert (out / name).exists(), name
    assert "error" in r.stdout and "NOT FOUND" not in r.stdout
    again = run(["demo", "--out", str(out)])  # its own folder: rewritten
    assert again.exit_code == 0
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.docx").write_text("precious")
    r = run(["demo", "--out", str(foreign)])
    assert r.exit_code == 2 and "not a photoruler demo folder" in one_error_line(r)
    assert (foreign / "thesis.docx").read_text() == "precious"


def test_every_command_has_help():
    top = run(["--help"])
    names = cli.list_commands(click.Context(cli))
    assert set(names) == {"measure", "demo", "marker", "mat", "board", "calibrate"}
    for cmd in names:
        assert cmd in top.stdout
        r = run([cmd, "--help"])
        assert r.exit_code == 0 and "Usage:" in r.stdout, cmd


def test_version_prints_the_installed_version():
    r = run(["--version"])
    assert r.exit_code == 0
    assert r.stdout.strip() == f"photoruler, version {photoruler.__version__}"


def test_measuring_does_not_import_the_printables(tmp_path):
    """Commands load when they run: measuring a photo skips the printables' PDF, SVG and font
    code (and, in the measurement, scipy.ndimage), which a single photo's run would wait for."""
    code = (
        "import sys; from photoruler.cli import main\n"
        "try:\n    main(['demo', '--out', sys.argv[1]])\nexcept SystemExit:\n    pass\n"
        "print('LOADED:', *(m for m in ('photoruler.printables', 'scipy.ndimage') "
        "if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "demo-out")],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads((tmp_path / "demo-out" / "measurement.json").read_text())["objects"]
    assert out.stdout.splitlines()[-1] == "LOADED:", out.stdout[-300:]


def test_exif_rotated_photo_reports_points_in_the_rotated_frame(tmp_path):
    from PIL import Image

    img, truth, _ = rendered(1, "flat", (960, 720))
    stored = np.ascontiguousarray(np.rot90(np.array(img), k=1))  # stored sideways
    exif = Image.Exif()
    exif[274] = 6  # the viewer turns it 90° clockwise, back to the original
    p = tmp_path / "sideways.jpg"
    Image.fromarray(stored[:, :, ::-1]).save(p, quality=95, exif=exif.tobytes())
    r = run(["measure", str(p), "--marker-size", str(truth.markers[0].size_mm), "--json"])
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["image_size_px"] == [960, 720]
    got = np.array(doc["markers"][0]["corners_px"])
    assert np.allclose(got, truth.markers[0].corners_px, atol=0.6)


def test_a_negative_or_impossible_height_is_a_one_line_usage_error(photo):
    r = run(["measure", str(photo), "--marker-size", "50", "--object-height", "-5"])
    assert r.exit_code == 2
    assert r.output.strip().splitlines()[-1] == "Error: object height must not be negative, got -5"
    r = run(["measure", str(photo), "--marker-size", "50", "--object-height", "5000"])
    assert r.exit_code == 2
    assert "is not below the camera" in r.output and "Traceback" not in r.output


def test_an_absurd_exif_focal_length_is_ignored_with_a_warning():
    from photoruler.types import ExifInfo, LoadedImage

    image, _, _ = demo()
    m = photoruler.measure(
        LoadedImage(pixels=np.array(image), exif=ExifInfo(focal_length_35mm=2000.0)),
        marker_size_mm=50,
    )
    assert any("EXIF focal length 2000 mm" in w and "implausible" in w for w in m.warnings)
    assert m.plane.camera is not None and m.plane.camera.focal_source != "exif-35mm"


def test_an_objects_flags_are_said_in_words_on_its_annotated_label():
    from dataclasses import replace

    from photoruler.report.annotate import annotate, object_label

    image, _, _ = demo()
    m = photoruler.measure(np.ascontiguousarray(image), marker_size_mm=50)
    o = replace(m.objects[1], flags=())
    sig = o.sigma_mm
    assert sig is not None
    plain = (
        f"#{o.id} {o.length_mm:.1f} ± {1.96 * sig.length_mm:.1f} x "
        f"{o.width_mm:.1f} ± {1.96 * sig.width_mm:.1f} mm"
    )
    assert object_label(o, "mm") == plain
    flagged = replace(o, flags=("soft_outline", "likely_thick"))
    assert object_label(flagged, "mm") == plain + " (soft outline, looks thick)"
    # and it is drawn: the image with the flagged object differs where the labels are
    one = replace(m, objects=(o,))
    two = replace(m, objects=(flagged,))
    assert not np.array_equal(annotate(image, one), annotate(image, two))


def test_the_table_shows_every_flag_whole_and_the_lens_warning(tmp_path):
    """lens 60003 (a barrel lens its marker shows too weakly to correct): each object's
    flags, lens_uncorrected among them, are in the table whole (not cut to fit 80 columns),
    and the warning that says how far off the worst may read follows the table. Object 2's
    ambiguous_rectangle comes first, its comma after it: the column fits the two ("…" cut
    it when the column was only as wide as the name)."""
    from photoruler.synth import save_scene

    image, truth, scene = rendered(60003, "lens")
    png, _ = save_scene(tmp_path / "lens", image, truth)
    r = run(
        ["measure", str(png), "--marker-size", str(scene.markers[0].size_mm)], terminal_width=80
    )
    assert r.exit_code == 0, r.stderr
    assert r.stdout.count("lens_uncorrected") == 4 and "…" not in r.stdout
    assert "ambiguous_rectangle," in r.stdout
    assert "warning: the lens may distort" in r.stdout + r.stderr


def test_the_tone_correction_shows_in_the_json_and_can_be_turned_off(tmp_path):
    """A photo rendered as a camera does (its dark squares shrink 0.66 px at each edge): the
    JSON says what was measured and that the marker's sides moved out by it;
    ``--no-tone-correction`` takes every edge as it is."""
    from dataclasses import replace

    from photoruler.synth import random_scene, render

    jsonschema = pytest.importorskip("jsonschema")
    scene = replace(random_scene(1002, "flat"), tone_curve="srgb")
    image, truth = render(scene)
    p = tmp_path / "toned.png"
    cv2.imwrite(str(p), image)
    size = str(scene.markers[0].size_mm)
    r = run(["measure", str(p), "--marker-size", size, "--json"])
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    jsonschema.validate(doc, json.loads(SCHEMA.read_text()))
    shrink = doc["plane"]["edge_shrink"]
    assert shrink["applied"] and shrink["shrink_px"] > 0.3 and shrink["markers"] == 1
    assert doc["markers"][0]["edge_shift_px"] == pytest.approx(shrink["shrink_px"], abs=1e-3)
    r = run(["measure", str(p), "--marker-size", size, "--json", "--no-tone-correction"])
    plain = json.loads(r.stdout)
    assert "edge_shrink" not in plain["plane"] and plain["markers"][0]["edge_shift_px"] == 0
    (t,) = [o for o in truth.objects if not o.touches_border]
    (got,), (raw,) = doc["objects"], plain["objects"]
    assert abs(got["width_mm"] - t.visible.width_mm) < 0.5 * abs(
        raw["width_mm"] - t.visible.width_mm
    )


def test_labels_of_objects_side_by_side_are_drawn_apart_and_inside_the_image():
    """Small objects close together (clutter) once had their labels drawn over each other at
    their centres: each label now goes to the nearest free place, none over another or over
    a marker's id, and inside the image."""
    from dataclasses import replace

    from photoruler.report.annotate import annotate, place_labels

    image, _, _ = demo()
    m = photoruler.measure(np.ascontiguousarray(image), marker_size_mm=50)
    assert len(m.objects) >= 3
    # every object given one small outline near the right edge: their labels must part
    h, w = image.shape[:2]
    spot = np.array([[w - 50.0, h / 2.0], [w - 30.0, h / 2.0], [w - 30.0, h / 2.0 + 20.0]])
    crowded = replace(
        m,
        objects=tuple(
            replace(o, center_px=(w - 40.0, h / 2.0), contour_px=spot) for o in m.objects
        ),
    )
    drawn = annotate(np.full_like(image, 128), crowded)  # grey: white is only the labels
    white = np.all(drawn == 255, axis=2).astype(np.uint8)
    _, _, stats, _ = cv2.connectedComponentsWithStats(white)
    boxes = stats[1:][stats[1:, cv2.CC_STAT_AREA] > 200]
    assert len(boxes) == len(m.objects)
    assert (boxes[:, 0] >= 0).all() and (boxes[:, 0] + boxes[:, 2] <= w).all()

    # the placement itself: a lone label sits centred on its anchor; crowded ones apart,
    # off a taken box, all inside the image
    one = place_labels(np.array([[100.0, 50.0]]), np.array([[40.0, 10.0]]), (400, 300))
    assert np.allclose(one, [[80.0, 45.0]])
    sizes = np.full((4, 2), [60.0, 12.0])
    spots = place_labels(
        np.full((4, 2), [395.0, 150.0]), sizes, (400, 300), taken_px=np.array([[0, 140, 400, 160]])
    )
    rects = np.hstack([spots, spots + sizes])
    assert (rects[:, 0] >= 0).all() and (rects[:, 2] <= 400).all()
    assert (rects[:, 1] >= 0).all() and (rects[:, 3] <= 300).all()
    for a in range(4):
        assert not (rects[a, 1] < 160 and rects[a, 3] > 140)  # off the taken band
        for b in range(a):
            ra, rb = rects[a], rects[b]
            assert not (ra[0] < rb[2] and rb[0] < ra[2] and ra[1] < rb[3] and rb[1] < ra[3])


def test_a_label_that_would_hide_a_small_objects_outline_goes_below_it():
    """A label centred on an object smaller than itself hid the object's whole outline, the
    very thing a user checks: it now goes just below the object (above it at the image's
    foot), and stays centred only on an object it fits inside with room to spare."""
    from photoruler.report.annotate import label_anchor

    small = np.array([[100.0, 100.0], [140.0, 100.0], [140.0, 130.0], [100.0, 130.0]])
    x, y = label_anchor(small, (200.0, 20.0), (800, 600))
    assert x == pytest.approx(120.0) and y - 10.0 > 130.0  # the box's top below the object
    big = np.array([[100.0, 100.0], [500.0, 100.0], [500.0, 300.0], [100.0, 300.0]])
    assert label_anchor(big, (200.0, 20.0), (800, 600)) == pytest.approx((300.0, 200.0))
    low = small + np.array([0.0, 455.0])  # its foot 15 px above the image's
    x, y = label_anchor(low, (200.0, 20.0), (800, 600))
    assert y + 10.0 < 555.0  # the box's foot above the object
