"""``harness targets print``: a targets file as a print-ready sheet at true scale.

Every marker is drawn with its white quiet zone and a thin grey cut line around it, labelled
with its id and printed size; each page carries a 50 mm check line (measure it after printing:
the printer must not have scaled the page) and the file's bars, so a lab can print, stick,
measure the bars with calipers and enter the numbers as ``length_mm``. When every marker is
placed on the turntable and the ring fits the page, the first page is that layout at true
scale, centred on a cross for the turntable axis: stick it on the disc and cut around it.
PDF (vector outlines, marker cells as exact one-texel-per-cell images) or PNG at ``dpi``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from harness.targets.markers import cells, marker_bitmap, quiet_side_mm
from harness.targets.spec import Targets

PAPERS = {"a4": (210.0, 297.0), "letter": (215.9, 279.4)}
MARGIN_MM = 12.0
CHECK_MM = 50.0
LABEL_MM = 4.0  # room under a marker for its label


def _page(paper: tuple[float, float]):
    from matplotlib.figure import Figure  # no pyplot: the caller's backend and figures are left alone

    w, h = paper
    fig = Figure(figsize=(w / 25.4, h / 25.4))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.axis("off")
    return fig, ax


def _marker(ax, targets: Targets, marker, centre, rotation_deg: float = 0.0) -> None:
    """One marker with its quiet zone and cut line, centred at ``centre`` (mm), turned."""
    import matplotlib.patches as patches
    from matplotlib.transforms import Affine2D

    n = cells(targets.dictionary)
    side = quiet_side_mm(marker, n)
    x, y = centre
    turn = Affine2D().rotate_deg_around(x, y, rotation_deg) + ax.transData
    cut = patches.Rectangle((x - side / 2 - 0.5, y - side / 2 - 0.5), side + 1, side + 1, fill=False,
                            linewidth=0.3, edgecolor="0.6")
    cut.set_transform(turn)
    ax.add_patch(cut)
    img = marker_bitmap(targets.dictionary, marker.id, 1)  # one texel per cell: exact at any zoom
    im = ax.imshow(img, cmap="gray", vmin=0, vmax=255, interpolation="none",
                   extent=(x - side / 2, x + side / 2, y - side / 2, y + side / 2))
    im.set_transform(turn)


def _check_line(ax, x0: float, y: float) -> None:
    ax.plot([x0, x0 + CHECK_MM], [y, y], color="black", linewidth=0.4)
    for x in (x0, x0 + CHECK_MM):
        ax.plot([x, x], [y - 2, y + 2], color="black", linewidth=0.4)
    ax.text(x0 + CHECK_MM + 3, y, f"{CHECK_MM:g} mm: measure it; print at 100 % (no fit to page)",
            va="center", fontsize=7)


def _header(ax, targets: Targets, name: str, paper, page: int, pages: int) -> None:
    w, h = paper
    ax.text(MARGIN_MM, h - MARGIN_MM, f"{name}: {targets.dictionary}, {len(targets.markers)} markers "
            f"(page {page} of {pages})", fontsize=8, va="top")
    bars = "; ".join(f"{b.name}: {b.start}->{b.end}" + (f" {b.length_mm:g} mm" if b.length_mm else "")
                     for b in targets.bars)
    ax.text(MARGIN_MM, h - MARGIN_MM - 4.5, f"bars (reference {targets.reference}): {bars}"[:160], fontsize=6,
            va="top")
    _check_line(ax, MARGIN_MM, MARGIN_MM)


def layout_fits(targets: Targets, paper) -> bool:
    """Whether every marker is on the turntable and the ring fits inside the page's margins."""
    if not targets.markers or any(m.on != "turntable" for m in targets.markers):
        return False
    n = cells(targets.dictionary)
    reach = max(math.hypot(*m.at_mm) + quiet_side_mm(m, n) / math.sqrt(2) + 1 for m in targets.markers)
    w, h = paper
    return 2 * reach <= min(w, h - 30.0) - 2 * MARGIN_MM


def grid(targets: Targets, paper) -> list[list[tuple[object, tuple[float, float]]]]:
    """Pages of ``(marker, centre)`` rows filled left to right, top to bottom."""
    w, h = paper
    n = cells(targets.dictionary)
    pages, page = [], []
    x, y, row_h = MARGIN_MM, h - MARGIN_MM - 12.0, 0.0
    for m in targets.markers:
        side = quiet_side_mm(m, n) + 1
        if x + side > w - MARGIN_MM:
            x, y, row_h = MARGIN_MM, y - row_h - LABEL_MM - 3, 0.0
        if y - side < MARGIN_MM + 10:
            pages.append(page)
            page, x, y, row_h = [], MARGIN_MM, h - MARGIN_MM - 12.0, 0.0
        page.append((m, (x + side / 2, y - side / 2)))
        x += side + 3
        row_h = max(row_h, side)
    if page:
        pages.append(page)
    return pages


def print_sheet(targets: Targets, out: Path, name: str = "targets", paper: str = "a4", dpi: int = 600) -> int:
    """Write the sheet to ``out`` (``.pdf``: every page; ``.png``: the first page at ``dpi``);
    returns the number of pages."""
    from matplotlib.backends.backend_pdf import PdfPages

    size = PAPERS[paper]
    pages = grid(targets, size)
    layout = layout_fits(targets, size)
    total = len(pages) + layout
    figures = []
    if layout:
        fig, ax = _page(size)
        cx, cy = size[0] / 2, (size[1] - 20.0) / 2 + MARGIN_MM
        ax.plot([cx - 5, cx + 5], [cy, cy], color="black", linewidth=0.3)
        ax.plot([cx, cx], [cy - 5, cy + 5], color="black", linewidth=0.3)
        ax.text(cx + 1, cy + 1, "turntable axis (x right, y up)", fontsize=5)
        for m in targets.markers:
            _marker(ax, targets, m, (cx + m.at_mm[0], cy + m.at_mm[1]), m.rotation_deg)
            ax.text(cx + m.at_mm[0], cy + m.at_mm[1] - quiet_side_mm(m, cells(targets.dictionary)) / 2 - 2.5,
                    f"{m.id}", fontsize=5, ha="center")
        _header(ax, targets, name, size, 1, total)
        figures.append(fig)
    for i, page in enumerate(pages):
        fig, ax = _page(size)
        for m, (x, y) in page:
            _marker(ax, targets, m, (x, y))
            ax.text(x, y - quiet_side_mm(m, cells(targets.dictionary)) / 2 - 2.5, f"id {m.id}, {m.size_mm:g} mm",
                    fontsize=5, ha="center")
        _header(ax, targets, name, size, i + 1 + layout, total)
        figures.append(fig)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".png":
        figures[0].savefig(out, dpi=dpi)
    else:
        with PdfPages(out) as pdf:
            for fig in figures:
                pdf.savefig(fig)
    return total


def sheet_scale_check(png: Path, targets: Targets, dpi: int) -> dict[int, float]:
    """Each detected marker's side in mm on a PNG sheet (for tests: it must be its size_mm)."""
    import cv2

    from harness.targets.detect import detect_markers

    img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    found = detect_markers(img, targets.dictionary)
    return {mid: float(np.mean(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1))) * 25.4 / dpi
            for mid, c in found.items()}
