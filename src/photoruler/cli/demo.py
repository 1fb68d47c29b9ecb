"""``photoruler demo``: render the built-in example scene, measure it, compare with the truth."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import OutputExistsError

_STAMP = ".photoruler-demo"


@click.command()
@click.option(
    "--out", "out_dir", default="demo-out", show_default=True, help="Folder for the demo's files."
)
@click.option(
    "--force", is_flag=True, help="Write into an existing folder that is not a demo folder."
)
def demo(out_dir: str, force: bool) -> None:
    """Measure a built-in example photo (no photo or printer needed).

    Renders a synthetic phone photo of five objects and a 50 mm marker seen at about 30°,
    measures it, prints the table next to the true sizes, and writes the photo, the JSON,
    the CSV, the annotated image and the SVG/DXF outlines into --out.
    """
    import cv2

    from ..config import MeasureOptions
    from ..io import from_array
    from ..pipeline import measure_image
    from ..report.annotate import annotate
    from ..report.csv_report import write_csv
    from ..report.json_report import dumps
    from ..synth import demo_scene, render
    from .measure import print_table

    out = Path(out_dir)
    if out.exists() and any(out.iterdir()) and not (out / _STAMP).exists() and not force:
        raise OutputExistsError(
            f"{out} exists and is not a photoruler demo folder; use --out or --force"
        )
    out.mkdir(parents=True, exist_ok=True)
    (out / _STAMP).write_text("files in this folder are rewritten by 'photoruler demo'\n")
    scene = demo_scene()
    image, truth = render(scene)
    photo = out / "demo.png"
    cv2.imwrite(str(photo), image)
    (out / "truth.json").write_text(json.dumps(truth.to_dict(), indent=2))
    marker = scene.markers[0]
    m = measure_image(
        from_array(image, source=str(photo)),
        MeasureOptions(marker_size_mm=marker.size_mm, dictionary=marker.dictionary),
    )
    print_table(m, "mm")
    (out / "measurement.json").write_text(dumps(m))
    write_csv([m], out / "measurements.csv", force=True)
    cv2.imwrite(str(out / "annotated.jpg"), annotate(image, m), [cv2.IMWRITE_JPEG_QUALITY, 90])
    _write_outlines(m, out)
    click.echo("")
    click.echo("compared with the scene's exact truth (visible outline on the plane):")
    for t in truth.objects:
        best = _match(m, t.center_px)
        if best is None:
            click.echo(
                f"  {t.kind:<14} true {t.visible.length_mm:7.1f} x {t.visible.width_mm:6.1f} mm   NOT FOUND"
            )
            continue
        el = 100 * (best.length_mm - t.visible.length_mm) / t.visible.length_mm
        ew = 100 * (best.width_mm - t.visible.width_mm) / t.visible.width_mm
        click.echo(
            f"  {t.kind:<14} true {t.visible.length_mm:7.1f} x {t.visible.width_mm:6.1f} mm   "
            f"measured {best.length_mm:7.1f} x {best.width_mm:6.1f} mm   error {el:+.2f} % / {ew:+.2f} %"
        )
    click.echo(
        f"\nwrote {photo}, measurement.json, measurements.csv, annotated.jpg, outlines in {out}/"
    )


def _match(m, center_px):  # type: ignore[no-untyped-def]
    best, dist = None, float("inf")
    for o in m.objects:
        d = (o.center_px[0] - center_px[0]) ** 2 + (o.center_px[1] - center_px[1]) ** 2
        if d < dist:
            best, dist = o, d
    return best


def _write_outlines(m, out: Path) -> None:  # type: ignore[no-untyped-def]
    try:
        from ..report.outlines import write_dxf, write_svg
    except ImportError:
        return
    write_svg(m, out / "outlines.svg", force=True)
    write_dxf(m, out / "outlines.dxf", force=True)
