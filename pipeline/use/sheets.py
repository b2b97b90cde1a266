"""Draw target sheets with matplotlib: one PDF (vector, page size in points) and one PNG per
page at the chosen dpi (the dpi stored in the file), plus targets.csv of where each disc is.

Only matplotlib's object API is used (no pyplot), so drawing leaves no global state behind.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure
from matplotlib.patches import Circle, PathPatch, Rectangle
from matplotlib.path import Path as MplPath

from pipeline.io import write_csv
from pipeline.use.targets import FOOTER_MM, HEADER_MM, MARGIN_MM, cell_size_mm, layout

MM_PER_INCH = 25.4
PT_PER_MM = 72.0 / MM_PER_INCH
BLACK, WHITE, CUT_GREY = "0.0", "1.0", "0.75"


@dataclass(frozen=True)
class SheetFiles:
    pdf: Path
    pngs: tuple
    csv: Path
    placements: tuple
    page_mm: tuple


def _squares_path(corners_mm, side_mm):
    """One compound path of many squares: rasterised as a whole, so no seams between them."""
    verts, codes = [], []
    for x, y in corners_mm:
        verts += [(x, y), (x + side_mm, y), (x + side_mm, y + side_mm), (x, y + side_mm), (x, y)]
        codes += [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.LINETO,
                  MplPath.CLOSEPOLY]
    return MplPath(verts, codes)


def _draw_target(ax, placement, design):
    d, x, y = design.d_mm, placement.x_mm, placement.y_mm
    if design.polarity == "bright":
        ax.add_patch(Rectangle((x - d, y - d), 2 * d, 2 * d, facecolor=BLACK, linewidth=0))
        ax.add_patch(Circle((x, y), d / 2, facecolor=WHITE, linewidth=0))
    else:
        ax.add_patch(Circle((x, y), d / 2, facecolor=BLACK, linewidth=0))
    if placement.coded:
        side = design.marker_side * d
        white = design.marker_modules(placement.target_id)
        module = side / white.shape[0]
        x0, y0 = x - side / 2, y + design.marker_offset * d - side / 2  # page y runs down
        ax.add_patch(Rectangle((x0, y0), side, side, facecolor=BLACK, linewidth=0))
        rows, cols = np.nonzero(white)
        corners = np.c_[x0 + cols * module, y0 + rows * module]
        ax.add_patch(PathPatch(_squares_path(corners, module), facecolor=WHITE, linewidth=0))


def _draw_cell_frame(ax, placement, design, cell):
    half, above, _ = design.extent_mm(placement.coded)
    top = placement.y_mm - above - design.d_mm / 2
    ax.add_patch(Rectangle((placement.x_mm - cell[0] / 2, top), cell[0], cell[1], fill=False,
                           edgecolor=CUT_GREY, linewidth=0.3, linestyle=(0, (4, 4))))
    label_y = top + cell[1] - design.d_mm / 4
    ax.text(placement.x_mm, label_y, placement.target_id, ha="center", va="center",
            fontsize=min(0.3 * design.d_mm, 6.0) * PT_PER_MM, color="0.3")


def _draw_page_furniture(ax, page_mm, page_index, n_pages, design, ids_on_page):
    width, height = page_mm
    ax.text(MARGIN_MM, MARGIN_MM + HEADER_MM / 2, f"{design.dictionary}, d = {design.d_mm:g} mm, "
            f"{design.polarity}; page {page_index + 1}/{n_pages}; print at 100 % (actual size)",
            ha="left", va="center", fontsize=8)
    bar = 100.0 if width - 2 * MARGIN_MM >= 140.0 else 50.0
    base = height - MARGIN_MM - FOOTER_MM / 2
    ax.add_patch(Rectangle((MARGIN_MM, base - 0.75), bar, 1.5, facecolor=BLACK, linewidth=0))
    for tick in np.arange(0.0, bar + 1e-9, 10.0):
        tall = 3.0 if tick % 50 == 0 else 2.0
        ax.add_patch(Rectangle((MARGIN_MM + tick - 0.15, base - tall), 0.3, tall,
                               facecolor=BLACK, linewidth=0))
        if tick % 50 == 0:
            ax.text(MARGIN_MM + tick, base + 3.5, f"{tick:g}", ha="center", va="center",
                    fontsize=6)
    ax.text(MARGIN_MM + bar + 4.0, base, f"{bar:g} mm scale bar: measure it after printing",
            ha="left", va="center", fontsize=7)
    ax.text(width - MARGIN_MM, base, "ids " + ", ".join(ids_on_page), ha="right", va="center",
            fontsize=7, color="0.3")


def _page_figure(page_mm):
    fig = Figure(figsize=(page_mm[0] / MM_PER_INCH, page_mm[1] / MM_PER_INCH), facecolor="white")
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_xlim(0.0, page_mm[0])
    ax.set_ylim(page_mm[1], 0.0)  # page coordinates: y down from the top edge
    ax.set_axis_off()
    return fig, ax


def _fit_whole_pixels(fig, ax, page_mm, dpi):
    """Round the figure to whole pixels and let the axes span exactly that, so that a PNG
    pixel is exactly 25.4 / dpi mm everywhere (matplotlib truncates a fractional size)."""
    pixels = np.round(np.asarray(page_mm) / MM_PER_INCH * dpi)
    fig.set_size_inches((pixels + 1e-6) / dpi)  # a hair over, so truncation keeps pixels
    size_mm = pixels / dpi * MM_PER_INCH
    ax.set_xlim(0.0, size_mm[0])
    ax.set_ylim(size_mm[1], 0.0)


def write_sheets(ids, design, page_spec, dpi, out_dir):
    """targets.pdf, targets_pNN.png and targets.csv in out_dir; returns the SheetFiles."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    page_mm, cell, placements = layout(ids, design, page_spec)
    n_pages = placements[-1].page + 1
    pdf_path, pngs = out_dir / "targets.pdf", []
    with PdfPages(pdf_path) as pdf:
        for page in range(n_pages):
            fig, ax = _page_figure(page_mm)
            on_page = [p for p in placements if p.page == page]
            for placement in on_page:
                _draw_cell_frame(ax, placement, design, cell_size_mm(design, any(
                    q.coded for q in placements)))
                _draw_target(ax, placement, design)
            _draw_page_furniture(ax, page_mm, page, n_pages, design,
                                 [p.target_id for p in on_page])
            pdf.savefig(fig)
            png = out_dir / f"targets_p{page + 1:02d}.png"
            _fit_whole_pixels(fig, ax, page_mm, dpi)
            fig.savefig(png, dpi=dpi, facecolor="white")
            pngs.append(png)
    csv_path = out_dir / "targets.csv"
    write_csv(csv_path, ["id", "page", "x_mm", "y_mm", "coded"],
              ([p.target_id, p.page + 1, p.x_mm, p.y_mm, int(p.coded)] for p in placements))
    return SheetFiles(pdf_path, tuple(pngs), csv_path, tuple(placements), page_mm)
