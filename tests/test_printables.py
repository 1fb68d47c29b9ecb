"""Printables are exact: markers, sheets, mats and boards rendered and measured back.

Convention: page coordinates are mm from the sheet's top-left corner, x right, y down. In a
raster at ``dpi``, pixel ``i`` covers page x in ``[i, i + 1) * 25.4 / dpi`` mm, so a point at
pixel-centre coordinate ``u`` (OpenCV's convention) is at ``(u + 0.5) * 25.4 / dpi`` mm.

PDFs are rasterised with poppler's ``pdftoppm -r 600`` (the test is skipped where it is
missing; ``.ci/run`` installs poppler-utils); SVGs are checked from their own coordinates.
"""

from __future__ import annotations

import itertools
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from numpy.typing import NDArray
from PIL import Image

from photoruler.errors import ConfigError, OutputExistsError
from photoruler.layouts import (
    DICTIONARY_NAMES,
    MAT_DICTIONARY,
    MAT_FREE_AREA_MM,
    MAT_LAYOUTS,
    MAT_SPECS,
    MAT_TEXT_BAND_MM,
    canonical_dictionary_name,
    dictionary_by_name,
    dictionary_size,
    find_layout,
    get_layout,
    mat_ids,
)
from photoruler.printables import (
    PAPER_SIZES_MM,
    Fill,
    PrintInfo,
    Text,
    mat_page,
    write_board,
    write_marker,
    write_mat,
    write_sheet,
)
from photoruler.printables.compose import END_TICK_MM, quiet_zone_mm

DPI = 600
PX_MM = 25.4 / DPI
TUTORIAL_DICT = Path(__file__).resolve().parents[2] / (
    "shared/data/real/opencv_contrib_aruco_tutorial/tutorial_dict.yml"
)


# --------------------------------------------------------------------------- helpers


def _pdftoppm() -> str:
    exe = shutil.which("pdftoppm")
    if exe is None:
        pytest.skip("pdftoppm (poppler-utils) is not installed")
    return exe


def render_pdf(
    pdf: Path, box_mm: tuple[float, float, float, float], dpi: int = DPI
) -> tuple[NDArray[np.uint8], tuple[int, int]]:
    """Rasterise the page region ``(x0, y0, x1, y1)`` mm; return greyscale and its px offset."""
    exe = _pdftoppm()
    x0, y0 = (max(0, int(np.floor(v * dpi / 25.4))) for v in box_mm[:2])
    x1, y1 = (int(np.ceil(v * dpi / 25.4)) for v in box_mm[2:])
    out = pdf.with_suffix("")
    subprocess.run(
        [
            exe,
            "-r",
            str(dpi),
            "-gray",
            "-singlefile",
            "-x",
            str(x0),
            "-y",
            str(y0),
            "-W",
            str(x1 - x0),
            "-H",
            str(y1 - y0),
            str(pdf),
            str(out),
        ],
        check=True,
        capture_output=True,
    )
    image = cv2.imread(str(out) + ".pgm", cv2.IMREAD_GRAYSCALE)
    assert image is not None
    return image, (x0, y0)


def detect(
    gray: NDArray[np.uint8], dictionary: str, offset_px: tuple[int, int] = (0, 0), dpi: int = DPI
) -> dict[int, NDArray[np.float64]]:
    """Detected markers' corners (TL, TR, BR, BL) in page mm."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(dictionary_by_name(dictionary), params)
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return {}
    off = np.asarray(offset_px, dtype=np.float64)
    return {
        int(i): (np.asarray(c, dtype=np.float64).reshape(4, 2) + off + 0.5) * 25.4 / dpi
        for c, i in zip(corners, ids.ravel(), strict=True)
    }


def sides_mm(corners: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)


def dark_runs(profile: NDArray[np.float64], threshold: float = 0.05) -> list[float]:
    """Darkness-weighted centroids (pixel-centre coordinates) of the dark runs of a profile."""
    dark = profile > threshold
    out: list[float] = []
    idx = 0
    for is_dark, group in itertools.groupby(dark):
        n = len(list(group))
        if is_dark:
            xs = np.arange(idx, idx + n, dtype=np.float64)
            w = profile[idx : idx + n]
            out.append(float((xs * w).sum() / w.sum()))
        idx += n
    return out


def ruler_ends_mm(pdf: Path, info: PrintInfo) -> tuple[float, float]:
    """Page x (mm) of the check ruler's 0 and 100 mm ticks, found in a 600 dpi raster.

    A row 5 mm above the baseline crosses only the two end ticks (6 mm tall, the others
    at most 4 mm).
    """
    assert info.ruler_mm is not None
    x0, x1, base = info.ruler_mm
    row_mm = base - (END_TICK_MM - 1.0)
    gray, (ox, oy) = render_pdf(pdf, (x0 - 3, row_mm - 0.5, x1 + 3, row_mm + 0.5))
    row = round(row_mm / PX_MM - 0.5) - oy
    profile = (255.0 - gray[row].astype(np.float64)) / 255.0
    runs = dark_runs(profile)
    assert len(runs) == 2, f"expected the two end ticks only, found {len(runs)} dark runs"
    left, right = ((ox + c + 0.5) * PX_MM for c in runs)
    return left, right


def border_width_mm(pdf: Path, corners: NDArray[np.float64], size_mm: float, cells: int) -> float:
    """Width of the marker's top border row, integrated across a 600 dpi raster's darkness."""
    module = size_mm / cells
    x0, y0 = corners[0]
    y_mid = y0 + module / 2
    gray, (_, oy) = render_pdf(pdf, (x0 - 3, y_mid - 0.5, x0 + size_mm + 3, y_mid + 0.5))
    row = round(y_mid / PX_MM - 0.5) - oy
    darkness = (255.0 - gray[row].astype(np.float64)) / 255.0
    return float(darkness.sum() * PX_MM)


# --------------------------------------------------------------------------- dictionaries


def test_dictionary_names_all_load() -> None:
    assert "DICT_APRILTAG_36H11" in DICTIONARY_NAMES
    assert "DICT_ARUCO_MIP_36H12" in DICTIONARY_NAMES
    assert all(name == name.upper() for name in DICTIONARY_NAMES)
    assert len(DICTIONARY_NAMES) == 22
    for name in DICTIONARY_NAMES:
        assert dictionary_size(dictionary_by_name(name)) > 0


@pytest.mark.parametrize(
    ("given", "canonical"),
    [
        ("dict_apriltag_36h11", "DICT_APRILTAG_36H11"),
        ("DICT_APRILTAG_36h11", "DICT_APRILTAG_36H11"),
        ("DICT_ARUCO_MIP_36h12", "DICT_ARUCO_MIP_36H12"),
        ("5x5_100", "DICT_5X5_100"),
        (" DICT_4X4_50 ", "DICT_4X4_50"),
    ],
)
def test_dictionary_spellings(given: str, canonical: str) -> None:
    assert canonical_dictionary_name(given) == canonical
    d = dictionary_by_name(given)
    ref = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, canonical))
    assert np.array_equal(d.bytesList, ref.bytesList)


def test_unknown_dictionary_lists_valid_ones() -> None:
    with pytest.raises(ConfigError, match=r"unknown dictionary 'DICT_9X9_5'.*DICT_4X4_50"):
        dictionary_by_name("DICT_9X9_5")


def test_custom_yaml_dictionary(tmp_path: Path) -> None:
    if not TUTORIAL_DICT.is_file():
        pytest.skip("the OpenCV tutorial dictionary is not in ../shared")
    d = dictionary_by_name(str(TUTORIAL_DICT))
    assert dictionary_size(d) == 35
    assert d.markerSize == 6
    info = write_marker(tmp_path / "custom.svg", ids=34, sizes_mm=40, dictionary=str(TUTORIAL_DICT))
    assert info.dictionary == str(TUTORIAL_DICT)
    png = write_marker(
        tmp_path / "custom.png", ids=34, sizes_mm=40, dictionary=str(TUTORIAL_DICT), dpi=200
    )
    with Image.open(png.path) as image:
        gray = np.asarray(image)
    found = detect(gray, str(TUTORIAL_DICT), dpi=200)
    assert list(found) == [34]
    with pytest.raises(ConfigError, match=r"outside tutorial_dict\.yml: its ids are 0-34"):
        write_marker(tmp_path / "x.svg", ids=35, sizes_mm=40, dictionary=str(TUTORIAL_DICT))


def test_bad_dictionary_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        dictionary_by_name(str(tmp_path / "none.yml"))
    bad = tmp_path / "bad.yml"
    bad.write_text("%YAML:1.0\nfoo: 1\n")
    with pytest.raises(ConfigError, match="cannot read dictionary file"):
        dictionary_by_name(str(bad))


# --------------------------------------------------------------------------- mat layouts


def test_mat_ids_disjoint_and_in_dictionary() -> None:
    n = dictionary_size(dictionary_by_name(MAT_DICTIONARY))
    id_sets = {name: set(layout.corners_mm) for name, layout in MAT_LAYOUTS.items()}
    for (a, ids_a), (b, ids_b) in itertools.combinations(id_sets.items(), 2):
        assert not ids_a & ids_b, f"{a} and {b} share ids"
    for ids in id_sets.values():
        assert min(ids) >= 50  # never a DICT_5X5_50 marker (photoruler's single-marker default)
        assert max(ids) < n
    assert set(MAT_LAYOUTS) == {"mat-a4", "mat-letter", "mat-a3"}


@pytest.mark.parametrize("name", sorted(MAT_SPECS))
def test_mat_markers_inside_margins_without_overlap(name: str) -> None:
    layout = MAT_LAYOUTS[name]
    spec = MAT_SPECS[name]
    assert layout.paper_size_mm == PAPER_SIZES_MM[spec.paper]
    w, h = spec.paper_size_mm
    quiet = quiet_zone_mm(spec.marker_mm, dictionary_by_name(MAT_DICTIONARY))
    boxes = []
    for corners in layout.corners_mm.values():
        assert np.allclose(sides_mm(corners), spec.marker_mm)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        assert lo.min() >= 10.0 and hi[0] <= w - 10.0 and hi[1] <= h - 10.0
        boxes.append((lo, hi))
    for (lo_a, hi_a), (lo_b, hi_b) in itertools.combinations(boxes, 2):
        gap = np.maximum(lo_b - hi_a, lo_a - hi_b).max()  # > 0: separated along some axis
        assert gap >= 2 * quiet, f"markers closer than two quiet zones ({gap:.1f} mm)"
    x0, y0, x1, y1 = MAT_FREE_AREA_MM[name]
    assert x1 - x0 > 100 and y1 - y0 > 150
    for lo, hi in boxes:  # no marker reaches into the free middle
        assert hi[0] <= x0 or lo[0] >= x1 or hi[1] <= y0 or lo[1] >= y1
    assert 8 <= len(layout.corners_mm) <= 14


@pytest.mark.parametrize("name", sorted(MAT_SPECS))
def test_mat_page_draws_the_layout_and_keeps_the_middle_free(name: str) -> None:
    spec = MAT_SPECS[name]
    page = mat_page(paper=spec.paper)
    assert page.size_mm == spec.paper_size_mm
    layout = MAT_LAYOUTS[name]
    assert sorted(page.markers_mm) == sorted(layout.corners_mm)
    bx0, by0, bx1, by1 = MAT_TEXT_BAND_MM[name]
    quiet = quiet_zone_mm(spec.marker_mm, dictionary_by_name(MAT_DICTIONARY))
    for item in page.items:
        if isinstance(item, Fill) and item.tag.startswith("marker-"):
            corners = layout.corners_mm[int(item.tag.split("-")[1])]
            rects = np.array(item.rects)
            assert np.allclose(rects[:, :2].min(axis=0), corners[0])
            assert np.allclose((rects[:, :2] + rects[:, 2:]).max(axis=0), corners[2])
        elif isinstance(item, Fill):  # the ruler: inside the text band, off the quiet zones
            rects = np.array(item.rects)
            assert rects[:, 0].min() >= bx0 + quiet and rects[:, 1].min() >= by0
            assert (rects[:, 0] + rects[:, 2]).max() <= bx1 - quiet
            assert (rects[:, 1] + rects[:, 3]).max() <= by1
        else:
            assert isinstance(item, Text)
            half = item.width_mm() / 2
            assert bx0 + quiet <= item.x_mm - half and item.x_mm + half <= bx1 - quiet
            assert by0 < item.y_mm <= by1


def test_mat_layout_is_frozen() -> None:
    """Printed mats are out there: these coordinates must never change."""
    a4 = get_layout("mat-a4").corners_mm
    assert sorted(a4) == list(range(50, 60))
    assert a4[50].tolist() == [[12, 12], [42, 12], [42, 42], [12, 42]]
    assert a4[53][0].tolist() == [168, 12]
    assert a4[56][0].tolist() == [168, 255]
    assert a4[59][0].tolist() == [12, 93]
    letter = get_layout("mat-letter").corners_mm
    assert sorted(letter) == list(range(60, 70))
    assert letter[66][0].tolist() == [173.9, 237.4]
    a3 = get_layout("mat-a3").corners_mm
    assert sorted(a3) == list(range(70, 83))
    assert a3[74][0].tolist() == [245, 12]
    assert a3[75][2].tolist() == [285, 141]


def test_get_layout_names_and_dictionaries() -> None:
    assert get_layout("A4") is MAT_LAYOUTS["mat-a4"]
    assert get_layout("Letter").name == "mat-letter"
    other = get_layout("mat-a3", "dict_6x6_100")
    assert other.dictionary == "DICT_6X6_100"
    assert np.array_equal(other.corners_mm[70], MAT_LAYOUTS["mat-a3"].corners_mm[70])
    with pytest.raises(ConfigError, match="unknown layout 'B5'"):
        get_layout("B5")
    with pytest.raises(ConfigError, match="A3 mat needs marker ids 70-82 but DICT_4X4_50"):
        get_layout("A3", "DICT_4X4_50")


def test_find_layout() -> None:
    for name, layout in MAT_LAYOUTS.items():
        for marker_id in layout.corners_mm:  # any single id tells the paper
            found = find_layout([marker_id], MAT_DICTIONARY)
            assert found is not None and found.name == name
        found = find_layout(layout.corners_mm.keys(), "DICT_5X5_1000")
        assert found is not None and found.name == name and found.dictionary == "DICT_5X5_1000"
    assert find_layout([], MAT_DICTIONARY) is None
    assert find_layout([7], MAT_DICTIONARY) is None  # a loose marker, no mat
    assert find_layout([50, 60], MAT_DICTIONARY) is None  # an A4 and a letter id: no one mat
    assert find_layout([7, 50], MAT_DICTIONARY) is None
    loose = find_layout([7, 50], MAT_DICTIONARY, strict=False)
    assert loose is not None and loose.name == "mat-a4"
    assert find_layout([50], "DICT_4X4_50") is None  # that dictionary cannot hold the ids
    assert mat_ids([1, 82, 70, 55]) == {"mat-a4": [55], "mat-a3": [70, 82]}


# --------------------------------------------------------------------------- PDF, exact size


@pytest.mark.parametrize(
    ("marker_id", "size_mm", "dictionary", "paper"),
    [
        (7, 50.0, "DICT_5X5_50", "A4"),
        (3, 50.8, "DICT_4X4_50", "letter"),
        (23, 123.0, "DICT_APRILTAG_36H11", "A3"),
        (0, 15.0, "DICT_6X6_250", "A4"),
    ],
)
def test_marker_pdf_exact_size(
    tmp_path: Path, marker_id: int, size_mm: float, dictionary: str, paper: str
) -> None:
    pdf = tmp_path / "marker.pdf"
    info = write_marker(pdf, ids=marker_id, sizes_mm=size_mm, dictionary=dictionary, paper=paper)
    assert pdf.read_bytes().startswith(b"%PDF")
    expected = info.markers_mm[marker_id]
    quiet = quiet_zone_mm(size_mm, dictionary_by_name(dictionary))
    lo, hi = expected.min(axis=0) - quiet, expected.max(axis=0) + quiet
    gray, offset = render_pdf(pdf, (*lo, *hi))
    found = detect(gray, dictionary, offset)
    assert list(found) == [marker_id]
    side = sides_mm(found[marker_id])
    assert np.all(np.abs(side - size_mm) < 0.1), side
    assert np.abs(found[marker_id] - expected).max() < 0.1
    cells = dictionary_by_name(dictionary).markerSize + 2
    assert abs(border_width_mm(pdf, expected, size_mm, cells) - size_mm) < 0.02
    left, right = ruler_ends_mm(pdf, info)
    assert abs((right - left) - 100.0) < 0.02
    assert info.ruler_mm is not None
    assert abs(left - info.ruler_mm[0]) < 0.05


def test_sheet_pdf(tmp_path: Path) -> None:
    pdf = tmp_path / "sheet.pdf"
    ids, sizes = [1, 2, 3, 4, 5], [60.0, 40.0, 30.0, 30.0, 20.0]
    info = write_sheet(pdf, ids=ids, sizes_mm=sizes, dictionary="DICT_4X4_50")
    assert sorted(info.markers_mm) == ids
    w, h = info.page_size_mm
    gray, offset = render_pdf(pdf, (0, 0, w, h))
    found = detect(gray, "DICT_4X4_50", offset)
    assert sorted(found) == ids
    for marker_id, size in zip(ids, sizes, strict=True):
        assert np.all(np.abs(sides_mm(found[marker_id]) - size) < 0.1)
        assert np.abs(found[marker_id] - info.markers_mm[marker_id]).max() < 0.1
    boxes = [(c.min(axis=0), c.max(axis=0)) for c in info.markers_mm.values()]
    for (lo_a, hi_a), (lo_b, hi_b) in itertools.combinations(boxes, 2):
        assert np.maximum(lo_b - hi_a, lo_a - hi_b).max() >= 8.0  # both quiet zones stay white


@pytest.mark.parametrize("paper", ["A4", "letter", "A3"])
def test_mat_pdf(tmp_path: Path, paper: str) -> None:
    pdf = tmp_path / "mat.pdf"
    info = write_mat(pdf, paper=paper)
    layout = get_layout(paper)
    assert info.page_size_mm == layout.paper_size_mm
    w, h = info.page_size_mm
    gray, offset = render_pdf(pdf, (0, 0, w, h))
    found = detect(gray, MAT_DICTIONARY, offset)
    assert sorted(found) == sorted(layout.corners_mm)
    for marker_id, corners in found.items():
        assert np.abs(corners - layout.corners_mm[marker_id]).max() < 0.1
    found_layout = find_layout(found, MAT_DICTIONARY)
    assert found_layout is not None and found_layout.name == layout.name
    left, right = ruler_ends_mm(pdf, info)
    assert abs((right - left) - 100.0) < 0.02


def test_board_pdf(tmp_path: Path) -> None:
    pdf = tmp_path / "board.pdf"
    info = write_board(
        pdf, squares=(7, 5), square_mm=30.0, marker_mm=22.0, dictionary="DICT_5X5_100"
    )
    assert info.page_size_mm == (297.0, 210.0)  # 210 x 150 mm only fits A4 landscape
    w, h = info.page_size_mm
    gray, offset = render_pdf(pdf, (0, 0, w, h), dpi=300)
    found = detect(gray, "DICT_5X5_100", offset, dpi=300)
    assert sorted(found) == list(range(17))
    for marker_id, corners in found.items():
        assert np.abs(corners - info.markers_mm[marker_id]).max() < 0.15
    board = cv2.aruco.CharucoBoard((7, 5), 30.0, 22.0, dictionary_by_name("DICT_5X5_100"))
    charuco = cv2.aruco.CharucoDetector(board)
    ch_corners, ch_ids, _, _ = charuco.detectBoard(gray)
    assert ch_ids is not None and len(ch_ids) == 24  # (7 - 1) * (5 - 1) chessboard corners
    origin = info.markers_mm[0][0] - (30.0 + 4.0, 4.0)  # marker 0 sits in square (1, 0)
    ids = ch_ids.ravel()
    expected = origin + 30.0 * np.stack([ids % 6 + 1, ids // 6 + 1], axis=1)
    got = (ch_corners.reshape(-1, 2) + np.asarray(offset) + 0.5) * 25.4 / 300
    assert np.abs(got - expected).max() < 0.15
    left, right = ruler_ends_mm(pdf, info)
    assert abs((right - left) - 100.0) < 0.02


# --------------------------------------------------------------------------- SVG and PNG


def _svg_rects(d: str) -> list[tuple[float, float, float, float]]:
    nums = r"(-?[\d.]+)"
    pattern = rf"M{nums} {nums}H{nums}V{nums}H{nums}Z"
    out = []
    for x0, y0, x1, y1, x2 in re.findall(pattern, d):
        assert x2 == x0
        out.append((float(x0), float(y0), float(x1), float(y1)))
    return out


def test_svg_coordinates(tmp_path: Path) -> None:
    svg = tmp_path / "marker.svg"
    info = write_marker(svg, ids=7, sizes_mm=50, dictionary="DICT_5X5_50", paper="letter")
    root = ET.parse(svg).getroot()
    ns = "{http://www.w3.org/2000/svg}"
    assert root.get("width") == "215.9mm" and root.get("height") == "279.4mm"
    assert root.get("viewBox") == "0 0 215.9 279.4"
    paths = {p.get("id") or p.get("class"): p.get("d", "") for p in root.iter(f"{ns}path")}
    rects = np.array(_svg_rects(paths["marker-7"]))
    lo = rects[:, :2].min(axis=0)
    hi = rects[:, 2:].max(axis=0)
    expected = info.markers_mm[7]
    assert np.allclose(lo, expected[0], atol=1e-4) and np.allclose(hi, expected[2], atol=1e-4)
    assert np.allclose(hi - lo, 50.0, atol=1e-4)
    # paint the path's own rectangles and read the marker back
    scale = 20.0  # px per mm
    canvas = np.full((int(279.4 * scale), int(215.9 * scale)), 255, np.uint8)
    for x0, y0, x1, y1 in rects:
        canvas[round(y0 * scale) : round(y1 * scale), round(x0 * scale) : round(x1 * scale)] = 0
    found = detect(canvas, "DICT_5X5_50", dpi=round(25.4 * scale))
    assert list(found) == [7]
    ruler = np.array(_svg_rects(paths["check-ruler"]))
    tall = ruler[(ruler[:, 3] - ruler[:, 1]) > END_TICK_MM - 0.5]  # end ticks (+ baseline bar)
    centres = sorted((tall[:, 0] + tall[:, 2]) / 2)
    assert info.ruler_mm is not None
    assert np.allclose(centres, [info.ruler_mm[0], info.ruler_mm[1]], atol=1e-4)
    assert "print at 100 % / Actual size" in svg.read_text()


@pytest.mark.parametrize("dpi", [300, 600])
def test_png_size_and_dpi(tmp_path: Path, dpi: int) -> None:
    png = tmp_path / "marker.png"
    info = write_marker(png, ids=7, sizes_mm=50, dictionary="DICT_5X5_50", dpi=dpi)
    assert info.dpi == dpi
    with Image.open(png) as image:
        assert image.size == (round(210 * dpi / 25.4), round(297 * dpi / 25.4))
        assert image.info["dpi"] == pytest.approx((dpi, dpi), abs=0.01)
        gray = np.asarray(image.convert("L"))
    found = detect(gray, "DICT_5X5_50", dpi=dpi)
    assert list(found) == [7]
    assert np.all(np.abs(sides_mm(found[7]) - 50.0) < 2.2 * 25.4 / dpi)


def test_mat_svg_and_png(tmp_path: Path) -> None:
    info = write_mat(tmp_path / "mat.svg", paper="A4")
    root = ET.parse(info.path).getroot()
    ids = {p.get("id") for p in root.iter("{http://www.w3.org/2000/svg}path")}
    assert {f"marker-{i}" for i in range(50, 60)} <= ids
    png = write_mat(tmp_path / "mat.png", paper="A4", dpi=150)
    with Image.open(png.path) as image:
        found = detect(np.asarray(image), MAT_DICTIONARY, dpi=150)
    assert sorted(found) == list(range(50, 60))


# --------------------------------------------------------------------------- library errors


def test_library_refuses_existing_output(tmp_path: Path) -> None:
    target = tmp_path / "m.pdf"
    target.write_bytes(b"keep")
    with pytest.raises(OutputExistsError, match="exists: use --force"):
        write_marker(target, ids=1, sizes_mm=50, dictionary="DICT_5X5_50")
    assert target.read_bytes() == b"keep"
    write_marker(target, ids=1, sizes_mm=50, dictionary="DICT_5X5_50", force=True)
    assert target.read_bytes().startswith(b"%PDF")
    assert [p.name for p in tmp_path.iterdir()] == ["m.pdf"]  # no temporary file left


def test_library_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not fit on A4"):
        write_marker(tmp_path / "a.pdf", ids=1, sizes_mm=200, dictionary="DICT_5X5_50")
    with pytest.raises(ConfigError, match="do not fit on one A4 sheet"):
        write_sheet(tmp_path / "a.pdf", ids=list(range(12)), sizes_mm=80, dictionary="DICT_4X4_50")
    with pytest.raises(ConfigError, match="given twice"):
        write_sheet(tmp_path / "a.pdf", ids=[1, 1], sizes_mm=20, dictionary="DICT_4X4_50")
    with pytest.raises(ConfigError, match="positive"):
        write_marker(tmp_path / "a.pdf", ids=1, sizes_mm=-3, dictionary="DICT_4X4_50")
    with pytest.raises(ConfigError, match="folder"):
        write_marker(tmp_path / "no" / "a.pdf", ids=1, sizes_mm=30, dictionary="DICT_4X4_50")
    with pytest.raises(ConfigError, match="needs 40 markers but DICT_APRILTAG_16H5 has only 30"):
        write_board(
            tmp_path / "b.pdf",
            squares=(10, 8),
            square_mm=15,
            marker_mm=11,
            dictionary="DICT_APRILTAG_16H5",
        )
    assert not any(tmp_path.iterdir())


# --------------------------------------------------------------------------- CLI


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    from photoruler.cli import cli

    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    return lambda *args: runner.invoke(cli, list(args))


def test_cli_marker_mat_board(run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    result = run("marker", "--id", "7", "--size", "5cm", "--dict", "DICT_5X5_50", "-o", "m.pdf")
    assert result.exit_code == 0, result.stderr
    assert "print at 100 %" in result.stdout
    assert (tmp_path / "m.pdf").read_bytes().startswith(b"%PDF")
    result = run(
        "marker", "--id", "1,2", "--id", "3", "--size", "2in,30,30", "--sheet", "-o", "s.svg"
    )
    assert result.exit_code == 0, result.stderr
    text = (tmp_path / "s.svg").read_text()
    assert all(f'id="marker-{i}"' in text for i in (1, 2, 3))
    result = run("marker", "--id", "4", "-o", "m.png", "--dpi", "200")
    assert result.exit_code == 0, result.stderr
    with Image.open(tmp_path / "m.png") as image:
        assert image.size == (1654, 2339)
    for paper in ("A4", "letter", "A3"):
        result = run("mat", "--paper", paper, "-o", f"mat-{paper}.svg")
        assert result.exit_code == 0, result.stderr
    result = run(
        "board", "--squares", "5x4", "--square-size", "3cm", "--marker-size", "22", "-o", "b.pdf"
    )
    assert result.exit_code == 0, result.stderr
    result = run("marker", "--id", "7", "-o", "m.pdf", "--force")
    assert result.exit_code == 0, result.stderr
    result = run("marker", "--id", "55", "--dict", "DICT_5X5_100", "-o", "n.pdf")
    assert result.exit_code == 0 and "also on the mat-a4 measuring mat" in result.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["marker", "--dict", "DICT_9X9_1", "-o", "a.pdf"], "unknown dictionary 'DICT_9X9_1'"),
        (["marker", "--id", "50", "-o", "a.pdf"], "marker id 50 is outside DICT_5X5_50"),
        (["marker", "--id", "-1", "-o", "a.pdf"], "marker id -1 is outside DICT_5X5_50"),
        (["marker", "--size", "300", "-o", "a.pdf"], "a 300 mm marker does not fit on A4"),
        (
            ["marker", "--size", "20cm", "--paper", "letter", "-o", "a.pdf"],
            "does not fit on letter",
        ),
        (["marker", "--size", "-5", "-o", "a.pdf"], "must be positive, got '-5'"),
        (["marker", "--size", "0", "-o", "a.pdf"], "must be positive, got '0'"),
        (["marker", "--size", "abc", "-o", "a.pdf"], "cannot read length 'abc'"),
        (["marker", "-o", "exists.pdf"], "output 'exists.pdf' exists: use --force"),
        (["mat", "-o", "exists.pdf"], "output 'exists.pdf' exists: use --force"),
        (["marker", "--id", "1,2", "-o", "a.pdf"], "add --sheet"),
        (["marker", "--paper", "B5", "-o", "a.pdf"], "unknown paper 'B5'"),
        (["marker", "-o", "a.jpg"], "name the output .pdf, .svg or .png"),
        (["marker"], "give the output file with -o/--output"),
        (["marker", "--dpi", "10", "-o", "a.png"], "--dpi must be between 72 and 2400"),
        (["mat", "--dict", "DICT_4X4_50", "-o", "a.pdf"], "needs marker ids 50-59"),
        (["mat", "--dict", "nope", "-o", "a.pdf"], "unknown dictionary 'nope'"),
        (["board", "--marker-size", "30", "-o", "a.pdf"], "must be smaller than the square size"),
        (["board", "--squares", "7by5", "-o", "a.pdf"], "cannot read --squares '7by5'"),
        (["board", "--square-size", "60", "-o", "a.pdf"], "does not fit on A4"),
    ],
)
def test_cli_bad_input(run, tmp_path: Path, args: list[str], message: str) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "exists.pdf").write_bytes(b"keep")
    result = run(*args)
    assert result.exit_code == 2
    assert result.stderr.startswith("Error: ") and result.stderr.count("\n") == 1
    assert message in result.stderr
    assert result.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exists.pdf"]
    assert (tmp_path / "exists.pdf").read_bytes() == b"keep"
