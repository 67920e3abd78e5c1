"""Stage 7, page: the puzzle as print files.

PDF (reportlab, invariant mode so the same puzzle gives the same bytes, fonts embedded):
page 1 the worksheet (dots and numbers, the line hidden; a dashed ring round each dot the
pencil is lifted before), page 2 the answer key (the solved picture: the chords between the dots
bold, the smooth line faint beneath, dots and numbers small). SVG and PNG of the worksheet page. Book pages reuse the same
drawing functions.
"""
from __future__ import annotations

import io
from datetime import datetime, timezone

from ..drawing.fonts import BOLD, REGULAR, font_path, register_fonts
from ..output import write_bytes, write_text
from .layout import PT_MM, Puzzle

MM = 72.0 / 25.4
FIXED_DATE = datetime(2000, 1, 1, tzinfo=timezone.utc)


def _hex(c):
    from reportlab.lib.colors import HexColor
    return HexColor(c)


class _Page:
    """mm from the top-left -> reportlab points from the bottom-left."""

    def __init__(self, c, h_mm):
        self.c = c
        self.h = h_mm

    def xy(self, x, y):
        return x * MM, (self.h - y) * MM


LIFT_NOTE = "Lift your pencil before each dot in a dashed ring."


def instructions(p: Puzzle, key: bool = False) -> str:
    """The line under the title: the template's instructions (and, when the puzzle has jumps,
    that the pencil is lifted before a ringed dot), or the key's count of dots."""
    if key:
        return f"Answer key: {p.n_dots} dots."
    text = p.template.instructions or ""
    return f"{text} {LIFT_NOTE}".strip() if p.lifted.any() else text


def strokes(p: Puzzle):
    """The straight chords a correct solver draws, as runs of dots: a new run begins at each
    dot reached with the pencil lifted."""
    cuts = [0] + [i for i in range(1, p.n_dots) if p.lifted[i]] + [p.n_dots]
    return [p.dots[a:b] for a, b in zip(cuts[:-1], cuts[1:]) if b - a >= 2]


def _header(pg: _Page, p: Puzzle, title: str, key: bool = False):
    c, t, lay = pg.c, p.template, p.layout
    left, top, right, _ = lay.margins_mm
    w = lay.size_mm[0]
    if t.title_band:
        band_h = t.title_font_pt * PT_MM + 6.0
        c.setFillGray(0.9)
        x, y = pg.xy(left, top + band_h)
        c.rect(x, y, (w - left - right) * MM, band_h * MM, stroke=0, fill=1)
    c.setFillGray(0)
    c.setFont(BOLD, t.title_font_pt)
    c.drawCentredString(*pg.xy(w / 2, lay.title_baseline), title)
    c.setFont(REGULAR, t.text_font_pt)
    text = instructions(p, key)
    c.drawCentredString(*pg.xy(w / 2, lay.instructions_baseline), _fit(text, t.text_font_pt,
                                                                       w - left - right))
    if t.name_date and lay.name_date_baseline is not None and not key:
        y = lay.name_date_baseline
        c.drawString(*pg.xy(left, y), "Name:")
        x0 = left + 14
        c.setLineWidth(0.5)
        c.line(*pg.xy(x0, y + 0.5), *pg.xy(left + (w - left - right) * 0.62, y + 0.5))
        xd = left + (w - left - right) * 0.68
        c.drawString(*pg.xy(xd, y), "Date:")
        c.line(*pg.xy(xd + 12, y + 0.5), *pg.xy(w - right, y + 0.5))


def _fit(text, size, width_mm):
    from reportlab.pdfbase.pdfmetrics import stringWidth
    while text and stringWidth(text, REGULAR, size) * PT_MM > width_mm:
        text = text[:-2].rstrip() + "\u2026" if not text.endswith("\u2026") else text[:-2] + "\u2026"
    return text


def _footer(pg: _Page, p: Puzzle, number):
    lay = p.layout
    if number is None:
        return
    # a template without a footer still gets its number (in a book) in the bottom margin
    y = lay.footer_baseline if lay.footer_baseline is not None else \
        lay.size_mm[1] - 0.45 * lay.margins_mm[3]
    pg.c.setFillGray(0.3)
    pg.c.setFont(REGULAR, min(p.template.text_font_pt, 10))
    pg.c.drawCentredString(*pg.xy(lay.size_mm[0] / 2, y), str(number))
    pg.c.setFillGray(0)


def _markers(pg, p: Puzzle, gray=0.0, width=0.35):
    c, r = pg.c, p.dot_radius_mm
    c.setStrokeGray(gray)
    c.setLineWidth(width * MM)
    x, y = pg.xy(*p.dots[0])
    c.circle(x, y, 1.9 * r * MM, stroke=1, fill=0)
    x, y = pg.xy(*p.dots[-1])
    s = 1.9 * r * MM
    c.rect(x - s, y - s, 2 * s, 2 * s, stroke=1, fill=0)
    if p.lifted.any():
        c.setDash(0.6 * MM, 0.45 * MM)
        for x, y in p.dots[p.lifted]:
            c.circle(*pg.xy(x, y), 1.6 * r * MM, stroke=1, fill=0)
        c.setDash()


DETAIL_MM, DETAIL_GRAY = 0.3, 0.15      # given details: thin, dark enough to print


def _details(pg, p: Puzzle):
    """The given details, as printed dot-to-dot books give an eye: thin lines, no dots."""
    c = pg.c
    c.setStrokeGray(DETAIL_GRAY)
    c.setLineWidth(DETAIL_MM * MM)
    c.setLineCap(1)
    c.setLineJoin(1)
    for d in p.details_mm:
        path = c.beginPath()
        path.moveTo(*pg.xy(*d[0]))
        for xy in d[1:]:
            path.lineTo(*pg.xy(*xy))
        c.drawPath(path, stroke=1, fill=0)
    c.setStrokeGray(0)


def draw_worksheet(c, p: Puzzle, title=None, page_number=None):
    """Page 1: dots and numbers, and the given details."""
    register_fonts()
    pg = _Page(c, p.layout.size_mm[1])
    _header(pg, p, p.title if title is None else title)
    _details(pg, p)
    r = p.dot_radius_mm
    c.setFillGray(0)
    for x, y in p.dots:
        c.circle(*pg.xy(x, y), r * MM, stroke=0, fill=1)
    _markers(pg, p)
    _labels(pg, p, p.label_font_pt, faint=False)
    _footer(pg, p, page_number)


def _labels(pg, p: Puzzle, size, faint):
    c = pg.c
    k = p.n_dots
    for n, (box, col) in enumerate(zip(p.labels, p.colors), start=1):
        font = BOLD if n in (1, k) else REGULAR
        c.setFont(font, size)
        if faint:
            c.setFillGray(0.45)
        else:
            c.setFillColor(_hex(col))
        if size == p.label_font_pt:
            c.drawString(*pg.xy(box[0], box[3]), str(n))
        else:
            c.drawCentredString(*pg.xy((box[0] + box[2]) / 2, (box[1] + box[3]) / 2
                                       + 0.36 * size * PT_MM), str(n))
    c.setFillGray(0)


def draw_key(c, p: Puzzle, title=None, page_number=None):
    """Page 2: the answer key, the solved picture: the straight chords a correct solver draws,
    bold, over the smooth line, faint; dots and numbers small."""
    register_fonts()
    pg = _Page(c, p.layout.size_mm[1])
    _header(pg, p, p.title if title is None else title, key=True)
    c.setLineCap(1)
    c.setLineJoin(1)
    c.setStrokeGray(0.72)
    c.setLineWidth(0.3 * MM)
    bz = p.line_mm
    if len(bz):
        path = c.beginPath()
        path.moveTo(*pg.xy(*bz[0, 0]))
        for seg in bz:
            path.curveTo(*pg.xy(*seg[1]), *pg.xy(*seg[2]), *pg.xy(*seg[3]))
        c.drawPath(path, stroke=1, fill=0)
    _details(pg, p)
    c.setStrokeGray(0)
    c.setLineWidth(0.6 * MM)
    for run in strokes(p):
        path = c.beginPath()
        path.moveTo(*pg.xy(*run[0]))
        for xy in run[1:]:
            path.lineTo(*pg.xy(*xy))
        c.drawPath(path, stroke=1, fill=0)
    r = p.dot_radius_mm
    c.setFillGray(0.35)
    for x, y in p.dots:
        c.circle(*pg.xy(x, y), 0.8 * r * MM, stroke=0, fill=1)
    _markers(pg, p, gray=0.5, width=0.25)
    _labels(pg, p, max(5.0, 0.7 * p.label_font_pt), faint=True)
    _footer(pg, p, page_number)


def new_canvas(buf, size_mm, title, subject=""):
    from reportlab.pdfgen import canvas
    register_fonts()
    # the initial font is Vera too, so no unembedded Helvetica is referenced
    c = canvas.Canvas(buf, pagesize=(size_mm[0] * MM, size_mm[1] * MM), invariant=1,
                      pageCompression=1, initialFontName=REGULAR, initialFontSize=10)
    c.setTitle(title)
    c.setAuthor("dotpuzzle")
    c.setSubject(subject or "Connect-the-dots puzzle with answer key")
    c.setCreator("dotpuzzle")
    c.setKeywords("connect the dots, dot to dot, puzzle")
    return c


def pdf_bytes(p: Puzzle) -> bytes:
    buf = io.BytesIO()
    c = new_canvas(buf, p.layout.size_mm, p.title)
    draw_worksheet(c, p, page_number=1 if p.template.page_numbers else None)
    c.showPage()
    draw_key(c, p, page_number=2 if p.template.page_numbers else None)
    c.showPage()
    c.save()
    return buf.getvalue()


def save_pdf(p: Puzzle, path):
    """Write the worksheet and its answer key as one PDF (atomically)."""
    write_bytes(path, pdf_bytes(p))


def _esc(s):
    return (str(s).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;"))


def svg_text(p: Puzzle) -> str:
    """The worksheet page as SVG (mm units)."""
    w, h = p.layout.size_mm
    t = p.template
    r = p.dot_radius_mm
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w}mm" height="{h}mm" '
           f'viewBox="0 0 {w} {h}" font-family="Bitstream Vera Sans, DejaVu Sans, sans-serif">',
           f'<rect width="{w}" height="{h}" fill="#fff"/>',
           f'<text x="{w / 2:.2f}" y="{p.layout.title_baseline:.2f}" text-anchor="middle" '
           f'font-weight="bold" font-size="{t.title_font_pt * PT_MM:.2f}">{_esc(p.title)}</text>',
           f'<text x="{w / 2:.2f}" y="{p.layout.instructions_baseline:.2f}" text-anchor="middle" '
           f'font-size="{t.text_font_pt * PT_MM:.2f}">{_esc(instructions(p))}</text>',
           '<g fill="#000">']
    out[-1:-1] = [f'<polyline points="{" ".join(f"{x:.2f},{y:.2f}" for x, y in d)}" fill="none" '
                  f'stroke="#262626" stroke-width="{DETAIL_MM}" stroke-linecap="round" '
                  f'stroke-linejoin="round"/>' for d in p.details_mm]
    out += [f'<circle cx="{x:.2f}" cy="{y:.2f}" r="{r:.2f}"/>' for x, y in p.dots]
    out.append("</g>")
    x, y = p.dots[0]
    out.append(f'<circle cx="{x:.2f}" cy="{y:.2f}" r="{1.9 * r:.2f}" fill="none" stroke="#000" '
               f'stroke-width="0.35"/>')
    x, y = p.dots[-1]
    s = 1.9 * r
    out.append(f'<rect x="{x - s:.2f}" y="{y - s:.2f}" width="{2 * s:.2f}" height="{2 * s:.2f}" '
               f'fill="none" stroke="#000" stroke-width="0.35"/>')
    out += [f'<circle cx="{x:.2f}" cy="{y:.2f}" r="{1.6 * r:.2f}" fill="none" stroke="#000" '
            f'stroke-width="0.35" stroke-dasharray="0.6 0.45"/>' for x, y in p.dots[p.lifted]]
    fs = p.label_font_pt * PT_MM
    k = p.n_dots
    for n, (b, col) in enumerate(zip(p.labels, p.colors), start=1):
        weight = ' font-weight="bold"' if n in (1, k) else ""
        out.append(f'<text x="{b[0]:.2f}" y="{b[3]:.2f}" font-size="{fs:.2f}" fill="{col}"'
                   f'{weight}>{n}</text>')
    out.append("</svg>\n")
    return "\n".join(out)


def png_bytes(p: Puzzle, dpi=150, key=False) -> bytes:
    """The worksheet (or the key) page as PNG."""
    # imported here: a make without --png never draws one (Pillow's ImageFont, its
    # FreeType, and ImageDraw cost every make 20-50 ms to import)
    from PIL import Image, ImageDraw, ImageFont

    w, h = p.layout.size_mm
    k = dpi / 25.4
    img = Image.new("RGB", (round(w * k), round(h * k)), "white")
    d = ImageDraw.Draw(img)
    t = p.template
    bold = ImageFont.truetype(font_path(BOLD), max(1, round(t.title_font_pt * PT_MM * k)))
    reg = ImageFont.truetype(font_path(REGULAR), max(1, round(t.text_font_pt * PT_MM * k)))
    d.text((w / 2 * k, p.layout.title_baseline * k), p.title, fill="black", font=bold, anchor="ms")
    d.text((w / 2 * k, p.layout.instructions_baseline * k), instructions(p, key),
           fill="black", font=reg, anchor="ms")
    r = p.dot_radius_mm * k
    for dl in p.details_mm:
        d.line([tuple(q * k) for q in dl], fill=(38, 38, 38), width=max(1, round(DETAIL_MM * k)),
               joint="curve")
    if key:
        pts = [tuple(q * k) for q in p.path_mm]
        d.line(pts, fill=(184, 184, 184), width=max(1, round(0.3 * k)), joint="curve")
        for run in strokes(p):
            d.line([tuple(q * k) for q in run], fill="black", width=max(1, round(0.6 * k)),
                   joint="curve")
    dot_fill = (90, 90, 90) if key else "black"
    rd = 0.8 * r if key else r
    for x, y in p.dots * k:
        d.ellipse([x - rd, y - rd, x + rd, y + rd], fill=dot_fill)
    for x, y in p.dots[p.lifted] * k:
        d.ellipse([x - 1.6 * r, y - 1.6 * r, x + 1.6 * r, y + 1.6 * r], outline="black",
                  width=max(1, round(0.3 * k)))
    m = 1.9 * r
    x, y = p.dots[0] * k
    d.ellipse([x - m, y - m, x + m, y + m], outline="black", width=max(1, round(0.35 * k)))
    x, y = p.dots[-1] * k
    d.rectangle([x - m, y - m, x + m, y + m], outline="black", width=max(1, round(0.35 * k)))
    size = p.label_font_pt * (0.7 if key else 1.0)
    fr = ImageFont.truetype(font_path(REGULAR), max(1, round(size * PT_MM * k)))
    fb = ImageFont.truetype(font_path(BOLD), max(1, round(size * PT_MM * k)))
    kk = p.n_dots
    for n, (b, col) in enumerate(zip(p.labels, p.colors), start=1):
        f = fb if n in (1, kk) else fr
        fill = (110, 110, 110) if key else col
        if key:
            d.text(((b[0] + b[2]) / 2 * k, (b[1] + b[3]) / 2 * k), str(n), fill=fill, font=f,
                   anchor="mm")
        else:
            d.text((b[0] * k, b[3] * k), str(n), fill=fill, font=f, anchor="ls")
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


def save_svg(p: Puzzle, path):
    write_text(path, svg_text(p))


def save_png(p: Puzzle, path, dpi=150):
    write_bytes(path, png_bytes(p, dpi))
