"""Loading photos: formats, EXIF orientation, bit depths, and every refusal."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image, ImageOps

from photoruler.errors import ImageReadError
from photoruler.io import _jpeg_pixels, decode_image, from_array, load_image


def _png_bytes(arr: np.ndarray, mode: str | None = None) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr, mode=mode).save(buf, format="PNG")
    return buf.getvalue()


def _pattern(h=60, w=80) -> np.ndarray:
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[:10, :20] = (255, 0, 0)  # red block top-left
    return rgb


@pytest.mark.parametrize("fmt", ["PNG", "JPEG", "TIFF", "WEBP", "BMP"])
def test_formats_decode_to_bgr(tmp_path, fmt):
    path = tmp_path / f"x.{fmt.lower()}"
    Image.fromarray(_pattern()).save(
        path, format=fmt, **({"quality": 95} if fmt in ("JPEG", "WEBP") else {})
    )
    img = load_image(path)
    assert img.pixels.shape == (60, 80, 3) and img.pixels.dtype == np.uint8
    b, _g, r = img.pixels[5, 5].astype(int)
    assert r > 200 and b < 60  # BGR order


def test_exif_orientation_is_applied(tmp_path):
    im = Image.fromarray(_pattern())
    exif = Image.Exif()
    exif[274] = 6  # stored sideways: rotate 90° clockwise to view
    path = tmp_path / "rot.jpg"
    im.save(path, format="JPEG", exif=exif.tobytes(), quality=95)
    img = load_image(path)
    assert img.size_px == (60, 80)  # width and height swapped
    assert img.exif.orientation == 6
    b, _g, r = img.pixels[5, 55].astype(int)  # the red block is now top-right
    assert r > 200 and b < 60


@pytest.mark.parametrize("orientation", range(1, 9))
@pytest.mark.parametrize("mode", ["RGB", "L"])
def test_jpeg_fast_path_matches_pillow(orientation, mode):
    """JPEGs are decoded by simplejpeg straight into BGR; every EXIF orientation must come out as
    Pillow's exif_transpose gives it, pixel for pixel (both decoders are libjpeg-turbo)."""
    rng = np.random.default_rng(orientation)
    rgb = (rng.random((45, 70, 3)) * 255).astype(np.uint8)
    rgb[:8, :15] = (255, 0, 0)
    im = Image.fromarray(rgb).convert(mode)
    exif = Image.Exif()
    exif[274] = orientation
    buf = io.BytesIO()
    im.save(buf, format="JPEG", exif=exif.tobytes(), quality=90)
    data = buf.getvalue()
    got = decode_image(data).pixels
    assert _jpeg_pixels(data, Image.open(io.BytesIO(data)), orientation, "t") is not None
    ref = ImageOps.exif_transpose(Image.open(io.BytesIO(data))).convert("RGB")
    want = np.asarray(ref)[:, :, ::-1]
    assert got.shape == want.shape
    assert np.array_equal(got, want)


def test_mpo_fast_path_decodes_the_first_picture():
    """Phones write JPEGs with more pictures appended (Pillow calls them MPO): the photo is
    the first, as Pillow gives it."""
    rng = np.random.default_rng(3)
    first, second = (
        Image.fromarray((rng.random((50, 70, 3)) * 255).astype(np.uint8)) for _ in "ab"
    )
    buf = io.BytesIO()
    first.save(buf, format="MPO", save_all=True, append_images=[second])
    data = buf.getvalue()
    im = Image.open(io.BytesIO(data))
    assert im.format == "MPO" and _jpeg_pixels(data, im, 1, "t") is not None
    want = np.asarray(im.convert("RGB"))[:, :, ::-1]
    assert np.array_equal(decode_image(data).pixels, want)


def test_truncated_jpeg_is_refused_not_decoded_grey():
    good = io.BytesIO()
    Image.fromarray((np.random.default_rng(0).random((200, 300, 3)) * 255).astype(np.uint8)).save(
        good, format="JPEG"
    )
    data = good.getvalue()
    for cut in (len(data) // 2, len(data) - 2):  # mid-scan, and just the end marker missing
        with pytest.raises(ImageReadError, match="truncated"):
            decode_image(data[:cut])


def _noise_jpeg() -> bytes:
    buf = io.BytesIO()
    rng = np.random.default_rng(1)
    Image.fromarray((rng.random((240, 320, 3)) * 255).astype(np.uint8)).save(buf, format="JPEG")
    return buf.getvalue()


def test_damaged_jpeg_is_refused_even_with_its_end_marker():
    """Pillow and OpenCV decode these with grey or garbled rows and only libjpeg's line on
    stderr: a half-synced photo would be measured."""
    data = _noise_jpeg()
    half = len(data) // 2
    cut_and_closed = data[:half] + b"\xff\xd9"  # cut short, yet ending as a JPEG should
    zeroed = data[:half] + bytes(2000) + data[half + 2000 :]  # entropy-coded data damaged
    for bad in (cut_and_closed, zeroed):
        with pytest.raises(ImageReadError, match=r"truncated or corrupt .*Corrupt JPEG data"):
            decode_image(bad)


def test_stray_bytes_before_the_end_marker_still_decode():
    """Some cameras leave bytes before a marker: libjpeg warns, but every pixel is there."""
    data = _noise_jpeg()
    stray = data[:-2] + b"\x12\x34\x56" + data[-2:]
    want = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))[:, :, ::-1]
    assert np.array_equal(decode_image(stray).pixels, want)


def test_gray_rgba_and_16_bit():
    gray = np.full((40, 50), 77, np.uint8)
    assert decode_image(_png_bytes(gray)).pixels[0, 0].tolist() == [77, 77, 77]
    rgba = np.zeros((40, 50, 4), np.uint8)
    rgba[..., 3] = 0  # fully transparent -> white
    assert decode_image(_png_bytes(rgba)).pixels[0, 0].tolist() == [255, 255, 255]
    g16 = np.full((40, 50), 65535 // 2, np.uint16)
    px = decode_image(_png_bytes(g16)).pixels
    assert abs(int(px[0, 0, 0]) - 128) <= 1
    assert from_array(np.full((20, 20), 1.0)).pixels[0, 0, 0] == 255


def test_refusals(tmp_path):
    with pytest.raises(ImageReadError, match="file not found"):
        load_image(tmp_path / "missing.jpg")
    empty = tmp_path / "empty.jpg"
    empty.write_bytes(b"")
    with pytest.raises(ImageReadError, match="empty"):
        load_image(empty)
    text = tmp_path / "notes.jpg"
    text.write_text("hello, not an image")
    with pytest.raises(ImageReadError, match="not an image"):
        load_image(text)
    good = io.BytesIO()
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (200, 200, 3), dtype=np.uint8)).save(
        good, format="JPEG"
    )
    with pytest.raises(ImageReadError, match="truncated"):
        decode_image(good.getvalue()[: len(good.getvalue()) // 2])
    with pytest.raises(ImageReadError, match=r"= 0\.12 MP, over the limit of 0\.1 MP"):
        decode_image(_png_bytes(np.zeros((300, 400), np.uint8)), max_pixels=100_000)
    with pytest.raises(ImageReadError, match="directory"):
        load_image(tmp_path)


def test_real_phone_and_webcam_jpegs_decode_as_pillow_does(real_root):
    """The real photos beside the project (an iPhone photo with EXIF, webcam frames, a phone
    photo of a board) take the OpenCV path and come out as Pillow's exif_transpose gives them."""
    paths = sorted(real_root.glob("*/*.jpg"))
    assert paths
    for path in paths:
        data = path.read_bytes()
        assert _jpeg_pixels(data, Image.open(io.BytesIO(data)), 1, path.name) is not None, path.name
        want = np.asarray(ImageOps.exif_transpose(Image.open(io.BytesIO(data))).convert("RGB"))
        assert np.array_equal(load_image(path).pixels, want[:, :, ::-1]), path.name


def test_a_damaged_exif_block_is_read_past_without_a_raw_warning(recwarn):
    """An APP1 EXIF segment whose TIFF block is cut short and whose length field is wrong
    (16 bytes left over before the next marker): Pillow warns "Corrupt EXIF data" and
    simplejpeg refuses the header even when not strict; the photo still decodes, in one
    piece, with nothing printed."""
    rng = np.random.default_rng(3)
    pixels = rng.integers(0, 255, (64, 80, 3), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(pixels).save(buf, format="JPEG", quality=95)
    good = buf.getvalue()
    app1 = b"\xff\xe1\x00\x20Exif\x00\x00MM\x00\x2a\x00\x00\x00\x08\xff\xff" + b"\x00" * 12
    bad = good[:2] + app1 + good[2:]
    img = decode_image(bad, source="bad-exif.jpg")
    assert img.exif.orientation == 1 and img.pixels.shape == (64, 80, 3)
    same = decode_image(good).pixels
    assert np.abs(img.pixels.astype(int) - same.astype(int)).max() <= 1  # the same decode
    assert len(recwarn) == 0, [str(w.message) for w in recwarn]


def test_a_heic_photo_without_the_extra_names_the_extra(monkeypatch):
    from photoruler import io as image_io

    monkeypatch.setattr(image_io, "_heif_tried", True)
    monkeypatch.setattr(image_io, "_heif_opener", False)  # as where pillow-heif is absent
    heic = b"\x00\x00\x00\x18ftypheic\x00\x00\x00\x00mif1heic" + bytes(200)
    with pytest.raises(ImageReadError, match=r"HEIC/HEIF photo .* pip install pillow-heif"):
        decode_image(heic, source="IMG_0001.HEIC")
    with pytest.raises(ImageReadError, match="not an image file"):  # other bytes: as before
        decode_image(b"\x00\x00\x00\x18ftypisom" + bytes(200))


def test_a_heic_photo_measures_as_the_same_photo_in_jpeg(tmp_path):
    """The heic extra: an iPhone's HEIC, held sideways (EXIF 6), reads as its JPEG does."""
    pillow_heif = pytest.importorskip("pillow_heif")
    import photoruler
    from conftest import rendered

    image, _truth, scene = rendered(3, "flat", (960, 720))
    mk = scene.markers[0]
    rgb = np.ascontiguousarray(np.asarray(image)[:, :, ::-1])
    pillow_heif.register_heif_opener()
    exif = Image.Exif()
    exif[0x0112] = 6  # stored sideways: shown turned a quarter clockwise
    Image.fromarray(np.ascontiguousarray(np.rot90(rgb, 1))).save(
        tmp_path / "p.heic", quality=95, exif=exif.tobytes()
    )
    Image.fromarray(rgb).save(tmp_path / "p.jpg", quality=95)
    got = load_image(tmp_path / "p.heic")
    assert got.pixels.shape == (720, 960, 3)  # turned upright (pillow-heif turns it itself)
    assert got.exif.orientation == 6  # and the photo's own orientation kept for profiles
    heic = photoruler.measure(got, marker_size_mm=mk.size_mm, dictionary=mk.dictionary)
    jpeg = photoruler.measure(
        tmp_path / "p.jpg", marker_size_mm=mk.size_mm, dictionary=mk.dictionary
    )
    assert len(heic.objects) == len(jpeg.objects) >= 1
    for a, b in zip(heic.objects, jpeg.objects, strict=True):
        assert a.length_mm == pytest.approx(b.length_mm, rel=0.01)
        assert a.width_mm == pytest.approx(b.width_mm, rel=0.02)
        assert np.allclose(a.center_px, b.center_px, atol=2.0)


def test_arrays_too_small_all_nan_or_boolean():
    with pytest.raises(ImageReadError, match="only 2x2 px; too small"):
        from_array([[1, 2], [3, 4]])
    with pytest.raises(ImageReadError, match="no finite values"):
        from_array(np.full((40, 40, 3), np.nan, np.float32))
    part = np.full((40, 40), np.nan)
    part[:20] = 0.5  # NaN read as 0, the rest scaled from [0, 1]
    assert np.unique(from_array(part).pixels).tolist() == [0, 128]
    mask = np.zeros((40, 40), bool)
    mask[10:20, 10:20] = True
    assert np.unique(from_array(mask).pixels).tolist() == [0, 255]  # white where true
