"""`fisheye targets --board N`: N board sheets (pipeline/boards/sheet.py) as boards.pdf, one
PNG a page and boards.csv, the layout of what is printed (board = page), in the board frame."""

import dataclasses
from pathlib import Path

from matplotlib.backends.backend_pdf import PdfPages

from pipeline.boards.sheet import count, layout_of, sheet_d_mm, sheets
from pipeline.boards.table import write_boards
from pipeline.use.sheets import (
    SheetFiles,
    _draw_page_furniture,
    _draw_target,
    _fit_whole_pixels,
    _page_figure,
)
from pipeline.use.targets import HEADER_MM, MARGIN_MM, Placement, page_size_mm


def board_page_mm(spec, d_mm):
    """The page (w, h) mm of `spec` in the orientation that holds more targets."""
    portrait = page_size_mm(spec)
    options = [portrait, portrait[::-1]]
    return max(options, key=lambda p: count(p, sheet_d_mm(p, d_mm)))


def write_board_sheets(n_pages, design, page_spec, dpi, out_dir, first_marker=0):
    """boards.pdf, boards_pNN.png and boards.csv in out_dir; returns (SheetFiles, sheets)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    page_mm = board_page_mm(page_spec, design.d_mm)
    pages = sheets(n_pages, page_mm, design.d_mm, design.n_codes(), first_marker)
    sheet_design = dataclasses.replace(design, d_mm=pages[0].d_mm)
    pdf_path, pngs, placements = out_dir / "boards.pdf", [], []
    with PdfPages(pdf_path) as pdf:
        for k, page in enumerate(pages):
            fig, ax = _page_figure(page_mm)
            on_page = [Placement(i, k, x, y, bool(c))
                       for i, x, y, c in zip(page.ids, page.x_mm, page.y_mm, page.coded)]
            for placement in on_page:
                _draw_target(ax, placement, sheet_design)
            _draw_page_furniture(ax, page_mm, k, len(pages), sheet_design, [])
            ax.texts[-1].set_text("")  # the id list: boards.csv has them
            ax.text(page_mm[0] - MARGIN_MM, MARGIN_MM + HEADER_MM / 2,
                    f"board {page.board}, {len(page.ids)} targets (boards.csv)", ha="right",
                    va="center", fontsize=8)
            pdf.savefig(fig)
            png = out_dir / f"boards_p{k + 1:02d}.png"
            _fit_whole_pixels(fig, ax, page_mm, dpi)
            fig.savefig(png, dpi=dpi, facecolor="white")
            pngs.append(png)
            placements += on_page
    csv_path = out_dir / "boards.csv"
    write_boards(csv_path, layout_of(pages))
    return SheetFiles(pdf_path, tuple(pngs), csv_path, tuple(placements), page_mm), pages
