"""The defaults against the paper's way (``--paper``), and each departure of docs/paper.md
alone, measured on photos in one run.

    python benchmarks/paper.py --photos DIR [--gt DIR --scorer boundary_f.py]
                               [--samples DIR] [--limit N] [--rows-limit M] [--out DIR]

For every photo of ``--photos`` (a folder of photos, or a BSDS500-style folder with
``images/`` and ``groundTruth/``) and of ``--samples``: the defaults, ``--paper``, and one
variant per row of docs/paper.md's departures table (the defaults with that row's
``name=value`` of its "paper's way" column). Variants take turns photo by photo, and
stages whose parameters a variant shares with the defaults are computed once (edges,
graph, path, line: the stages of docs/parameters.md), so a row of the line stage costs a
line, not a pipeline. Rows of the edge stage run on the first ``--rows-limit`` photos only
(each costs a whole pipeline).

Figures of the level-n line (every contour): segments (thinned, classified; and how many in
each level, the table "segments per level"), retraced length (drawn duplicates, photo px),
auxiliary length (the drawn connections, photo px), curls and cusps, and the CPU seconds of
each stage (one thread: ``DOTPUZZLE_THREADS=1`` unless set, so a loaded machine slows the wall
clock, not these). With ``--gt`` and ``--scorer`` (/work/shared/tools/boundary_f.py or the
like), the BSDS F (ODS / OIS) of the classified segments (levels as strengths, as
benchmarks/bsds.py) and of the level-n line drawn 1 px wide. Prints Markdown tables.
"""
import argparse
import dataclasses
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("DOTPUZZLE_THREADS", "1")

import numpy as np                                       # noqa: E402
from PIL import Image, ImageDraw                         # noqa: E402

import dotpuzzle as dp                                   # noqa: E402
from dotpuzzle.drawing.line import draw_line             # noqa: E402
from dotpuzzle.image.edges import detect_edges           # noqa: E402
from dotpuzzle.params import Params, paper_params       # noqa: E402
from dotpuzzle.walk.graph import graph_from_edges        # noqa: E402
from dotpuzzle.walk.path import find_path                # noqa: E402

STAGES = (("edges", ("edges", "classification")), ("graph", ("graph",)),
          ("path", ("path",)), ("line", ("line",)))
DOC = pathlib.Path(__file__).parents[1] / "docs" / "paper.md"


def _args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--photos", required=True, help="photos, or a folder with images/")
    ap.add_argument("--gt", help="BSDS500 groundTruth/ (default: PHOTOS/groundTruth if any)")
    ap.add_argument("--scorer", help="boundary_f.py, for the BSDS F")
    ap.add_argument("--samples", help="more photos measured without F (e.g. samples/)")
    ap.add_argument("--limit", type=int, default=0, help="first N photos of --photos")
    ap.add_argument("--rows-limit", type=int, default=20,
                    help="rows of the edge stage on the first M photos only (default 20)")
    ap.add_argument("--work-size", type=int, default=1024)
    ap.add_argument("--out", help="keep the PNGs scored here")
    a = ap.parse_args(argv)
    root = pathlib.Path(a.photos)
    if (root / "images").is_dir():
        a.gt = a.gt or (str(root / "groundTruth") if (root / "groundTruth").is_dir() else None)
        root = root / "images"
    a.photo_dir = root
    return a


def paper_rows():
    """``[(row, {name: value})]`` from docs/paper.md's departures table."""
    rows = []
    for line in DOC.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 7 and cells[0].isdigit():
            pairs = dict(re.findall(r"`(\w+)=([^`\s]+)`", cells[5]))
            if pairs:
                rows.append((int(cells[0]), pairs))
    return rows


def variants():
    """``[(label, Params)]``: defaults, paper, then one per row."""
    out = [("defaults", Params()), ("paper", paper_params())]
    for row, pairs in paper_rows():
        out.append((f"row {row}", Params().replace_from_strings(pairs)))
    return out


def _stage_keys(params):
    """One key per stage: the values of its parameters and of every earlier stage's."""
    fields = {f.name: f.metadata["stage"] for f in dataclasses.fields(Params)}
    keys, acc = [], ()
    for _, stages in STAGES:
        acc = acc + tuple(getattr(params, n) for n, s in fields.items() if s in stages)
        keys.append(acc)
    return keys


def run_variant(photo, params, cache):
    """The level-n line of ``photo`` under ``params``, reusing ``cache``'s stages.

    Returns ``(edges, line, path, seconds per stage)``; a reused stage keeps the seconds it
    took when computed."""
    keys = _stage_keys(params)
    made, secs = [], {}
    fns = (lambda: detect_edges(photo.image, params),
           lambda: graph_from_edges(made[0], params),
           lambda: find_path(made[1], params),
           lambda: draw_line(made[2].graph, made[2].walk, params.levels, params))
    for (name, _), key, fn in zip(STAGES, keys, fns):
        if (name, key) not in cache:
            t0 = time.process_time()
            value = fn()
            cache[(name, key)] = (value, time.process_time() - t0)
        value, secs[name] = cache[(name, key)]
        made.append(value)
    return made[0], made[3], made[2], secs


def _figures(photo, edges, line, path, secs):
    scale = float(np.mean(photo.scale))
    return {"segments": len(edges.segments), "graph_edges": int(path.graph.n_edges),
            "line_length": line.stats["line_length"] * scale,
            "retraced": line.stats["retraced_length"] * scale,
            "aux": line.stats["auxiliary_length"] * scale,
            "curls": line.stats["curls"], "cusps": line.stats["cusps"],
            "per_level": np.bincount(np.asarray(edges.levels, int),
                                     minlength=edges.n_levels + 1)[1:].tolist(), **secs}


def _save_maps(photo, edges, line, params, folder, stem):
    """The classified segments (levels as strengths) and the line, 1 px, at the photo's size."""
    n = params.levels
    for kind in ("edges", "line"):
        img = Image.new("L", (photo.width, photo.height), 0)
        draw = ImageDraw.Draw(img)
        if kind == "edges":
            for k in np.argsort(-edges.levels, kind="stable"):
                pts = photo.to_source(edges.segments[k])
                draw.line([tuple(p) for p in pts], fill=int(round(255 * (n + 1 - edges.levels[k])
                                                                  / n)), width=1)
        else:
            draw.line([tuple(p) for p in photo.to_source(line.points)], fill=255, width=1)
        d = os.path.join(folder, kind)
        os.makedirs(d, exist_ok=True)
        img.save(os.path.join(d, stem + ".png"))


def measure(names, photo_dir, vs, work_size, rows_limit, out=None):
    """``{label: [figures per photo]}`` (a variant left out of a photo has no entry)."""
    res = {label: [] for label, _ in vs}
    edge_rows = {label for label, p in vs[2:]
                 if _stage_keys(p)[0] != _stage_keys(Params())[0]}
    for i, name in enumerate(names):
        photo = dp.load_photo(os.path.join(photo_dir, name), work_size)
        cache = {}
        for k in np.roll(np.arange(len(vs)), -i):
            label, p = vs[k]
            if label in edge_rows and i >= rows_limit:
                continue
            edges, line, path, secs = run_variant(photo, p, cache)
            fig = _figures(photo, edges, line, path, secs)
            res[label].append({"photo": name, **fig})
            if out:
                _save_maps(photo, edges, line, p, os.path.join(out, label.replace(" ", "-")),
                           os.path.splitext(name)[0])
        print(f"# {i + 1}/{len(names)} {name}", file=sys.stderr, flush=True)
    return res


def score(scorer, folder, gt, levels, kind, only=None):
    """(ODS, OIS) of the PNGs of ``folder/kind`` (or of those of the photos ``only``)."""
    pred = os.path.join(folder, kind)
    if not os.path.isdir(pred):
        return None
    th = ",".join(str(round(255 * (levels + 1 - i) / levels - 1)) for i in range(levels, 0, -1)) \
        if kind == "edges" else "128"
    stems = sorted(os.path.splitext(f)[0] for f in os.listdir(pred))
    if only is not None:
        stems = [s for s in stems if s in {os.path.splitext(n)[0] for n in only}]
    with tempfile.TemporaryDirectory() as sub:
        for d in ("pred", "gt"):
            os.mkdir(os.path.join(sub, d))
        for s in stems:
            os.symlink(os.path.join(os.path.abspath(pred), s + ".png"),
                       os.path.join(sub, "pred", s + ".png"))
            os.symlink(os.path.join(os.path.abspath(gt), s + ".mat"),
                       os.path.join(sub, "gt", s + ".mat"))
        r = subprocess.run([sys.executable, scorer, "--pred", os.path.join(sub, "pred"),
                            "--gt", os.path.join(sub, "gt"), "--thresholds", th],
                           check=True, capture_output=True, text=True)
    m = re.search(r"ODS=([\d.]+)\s+OIS=([\d.]+)", r.stdout)
    return (float(m.group(1)), float(m.group(2))) if m else None


def _total(rows, key):
    return sum(r[key] for r in rows)


def _cpu(r):
    return sum(r[s] for s, _ in STAGES)


def table_both(res, per_photo):
    """Markdown: defaults against paper, per photo (samples) or summed (a set)."""
    head = ("| photos | way | segments | graph edges | line length | retraced | auxiliary | "
            "curls / cusps | CPU s (edges + graph + path + line) |")
    lines = [head, "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    groups = [(r["photo"], [r], [s]) for r, s in zip(res["defaults"], res["paper"])] \
        if per_photo else [(f"{len(res['defaults'])} photos (sums; CPU: median per photo)",
                            res["defaults"], res["paper"])]
    for name, d, p in groups:
        for way, rows in (("defaults", d), ("paper", p)):
            cpu = [statistics.median(r[s] for r in rows) for s, _ in STAGES]
            lines.append(f"| {name} | {way} | {_total(rows, 'segments')} | "
                         f"{_total(rows, 'graph_edges')} | {_total(rows, 'line_length'):.0f} | "
                         f"{_total(rows, 'retraced'):.0f} | {_total(rows, 'aux'):.0f} | "
                         f"{_total(rows, 'curls')} / {_total(rows, 'cusps')} | "
                         f"{sum(cpu):.2f} ({' + '.join(f'{c:.2f}' for c in cpu)}) |")
    return "\n".join(lines)


def _pct(new, old):
    return f"{100 * (new - old) / old:+.0f} %" if old else ("0" if new == old else "new")


def table_rows(res, scores):
    """Markdown: each variant against the defaults on the same photos."""
    lines = ["| variant | photos | segments | retraced | auxiliary | curls / cusps | "
             "F segments ODS (defaults) | F line ODS (defaults) | CPU s per photo (median) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for label, rows in res.items():
        if not rows:
            continue
        seen = {r["photo"] for r in rows}
        base = [r for r in res["defaults"] if r["photo"] in seen]
        sub = "defaults-sub" if len(base) < len(res["defaults"]) else "defaults"
        fe, fl = scores.get((label, "edges")), scores.get((label, "line"))
        be, bl = scores.get((sub, "edges")), scores.get((sub, "line"))
        cells = [label, str(len(rows))]
        for key in ("segments", "retraced", "aux"):
            cells.append(_pct(_total(rows, key), _total(base, key)) if label != "defaults"
                         else f"{_total(rows, key):.0f}")
        cells.append(f"{_total(rows, 'curls')} / {_total(rows, 'cusps')}")
        for f, b in ((fe, be), (fl, bl)):
            cells.append(f"{f[0]:.3f} ({b[0]:.3f})" if f and b and label != "defaults" else
                         (f"{f[0]:.3f}" if f else ""))
        cells.append(f"{statistics.median(_cpu(r) for r in rows):.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table_levels(res):
    """Markdown: segments per level, summed, each variant beside the defaults on its photos."""
    lines = ["| variant | photos | segments per level (1, 2, ...) | "
             "against the defaults on those photos |", "|---|---:|---|---|"]
    for label, rows in res.items():
        if not rows:
            continue
        seen = {r["photo"] for r in rows}
        base = [r for r in res["defaults"] if r["photo"] in seen]
        tot, btot = _level_sums(rows), _level_sums(base)
        vs = " / ".join(_pct(t, b) for t, b in zip(tot, btot)) \
            if label != "defaults" and len(tot) == len(btot) else ""
        lines.append(f"| {label} | {len(rows)} | {' / '.join(map(str, tot))} | {vs} |")
    return "\n".join(lines)


def _level_sums(rows):
    n = max(len(r["per_level"]) for r in rows)
    return [sum(r["per_level"][k] for r in rows if k < len(r["per_level"])) for k in range(n)]


def main(argv=None):
    a = _args(argv)
    vs = variants()
    out = a.out or tempfile.mkdtemp(prefix="paper-")
    names = sorted(f for f in os.listdir(a.photo_dir) if f.lower().endswith((".jpg", ".png")))
    names = names[: a.limit] if a.limit else names
    t0 = time.perf_counter()
    print(f"# {len(vs)} variants: " + "; ".join(
        f"{label}: " + ", ".join(f"{k}={v}" for k, v in pairs.items())
        for (label, _), (_, pairs) in zip(vs[2:], paper_rows())), flush=True)
    if a.samples:
        snames = sorted(f for f in os.listdir(a.samples) if f.lower().endswith((".jpg", ".png")))
        sres = measure(snames, a.samples, vs, a.work_size, len(snames))
        print("\n## Samples: defaults and --paper\n\n" + table_both(sres, True))
        print("\n## Samples: each row alone\n\n" + table_rows(sres, {}))
        print("\n## Samples: segments per level\n\n" + table_levels(sres), flush=True)
    res = measure(names, a.photo_dir, vs, a.work_size, a.rows_limit, out)
    scores = {}
    if a.gt and a.scorer:
        for label, p in vs:
            for kind in ("edges", "line"):
                if kind == "edges" and label.startswith("row") and \
                        _stage_keys(p)[0] == _stage_keys(Params())[0]:
                    continue
                scores[(label, kind)] = score(a.scorer, os.path.join(out, label.replace(" ", "-")),
                                              a.gt, p.levels, kind)
        if a.rows_limit < len(names):
            for kind in ("edges", "line"):
                scores[("defaults-sub", kind)] = score(a.scorer, os.path.join(out, "defaults"),
                                                       a.gt, Params().levels, kind,
                                                       names[:a.rows_limit])
    print(f"\n## {a.photo_dir}: defaults and --paper\n\n" + table_both(res, False))
    print(f"\n## {a.photo_dir}: each row alone (rows of the edge stage: the first "
          f"{a.rows_limit} photos, against the defaults on those)\n\n" + table_rows(res, scores))
    print(f"\n## {a.photo_dir}: segments per level\n\n" + table_levels(res))
    f = {k: v for k, v in scores.items() if v}
    if f:
        print("\n## BSDS F (ODS / OIS)\n\n| variant | segments | line |\n|---|---:|---:|")
        for label, _ in vs:
            e, ln = f.get((label, "edges")), f.get((label, "line"))
            print(f"| {label} | {'%.4f / %.4f' % e if e else ''} | "
                  f"{'%.4f / %.4f' % ln if ln else ''} |")
    print(f"\n# {time.perf_counter() - t0:.0f} s wall", flush=True)


if __name__ == "__main__":
    main()
