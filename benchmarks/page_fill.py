"""How a subject fills the page: dots placed against K at hard and expert, photo by photo.

    python benchmarks/page_fill.py [--photos DIR --masks DIR] [--ids ID,ID,...]
                                   [--difficulties hard,expert] [--check check_outputs.py]
                                   [--out DIR] > out.md

For the three samples (``--subject auto``) and each photo ``ID.jpg`` of ``--photos`` with a
mask ``ID.png`` in ``--masks`` (``--subject MASK.png``; e.g. small subjects of BSDS500 val),
``make`` at each difficulty with the defaults (one process per puzzle, as the command line
runs it): dots placed and asked, whether the range's least is met, numbers unclear
(``stats.labels_unclear``), the median and 10th percentile of the spacing between
consecutive dots on the page (mm), the dots' radius and the numbers' size, the page's
orientation and the subject's box on the page (mm). With ``--check``, the contract checker's
misattached and merged numbers of each puzzle. Run it with the code to compare on
``PYTHONPATH`` (``git archive`` of the other commit) for a before and after.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
LEAST = {"easy": 20, "medium": 50, "hard": 100, "expert": 300}
K = {"easy": 30, "medium": 75, "hard": 150, "expert": 450}


def one(photo, difficulty, subject, out: Path, check=None) -> dict:
    """One ``dotpuzzle make`` and the figures of its JSON."""
    stem = out / f"{Path(photo).stem}-{difficulty}"
    cmd = [sys.executable, "-c", "import sys; from dotpuzzle.cli.main import entry; "
           "sys.argv[0] = 'dotpuzzle'; sys.exit(entry())", "make", str(photo),
           "-o", f"{stem}.pdf", "--json", f"{stem}.json", "--difficulty", difficulty,
           "--subject", str(subject)]
    subprocess.run(cmd, check=True, capture_output=True)
    j = json.loads(Path(f"{stem}.json").read_text())
    xy = np.array([[d["x"], d["y"]] for d in j["dots"]])
    gaps = np.hypot(*np.diff(xy, axis=0).T)
    (w, h), pic = j["page"]["size_mm"], j["page"]["picture_mm"]
    bx = j["subject"]["bbox"]
    mm_px = (pic[2] - pic[0]) / j["source"]["width"]
    row = {"photo": Path(photo).stem, "subject": j["subject"]["mode"]
           + (" (fallback)" if j["subject"]["fallback"] else ""), "dots": len(xy),
           "asked": K[difficulty], "least": len(xy) >= LEAST[difficulty],
           "unclear": j["stats"].get("labels_unclear", 0),
           "gap": f"{np.median(gaps):.2f} / {np.percentile(gaps, 10):.2f}",
           "r": j["dot_radius_mm"], "pt": j["label_font_pt"],
           "page": "landscape" if w > h else "portrait",
           "box": f"{(bx[2] - bx[0]) * mm_px:.0f} x {(bx[3] - bx[1]) * mm_px:.0f}"}
    if check:
        r = subprocess.run([sys.executable, check, "make", f"{stem}.json", f"{stem}.pdf"],
                           capture_output=True, text=True)
        fig = dict(re.findall(r"(\w+)=([\d.]+)", r.stdout.splitlines()[-1]))
        row["misattached / merged"] = f"{fig.get('misattached')} / {fig.get('merged')}"
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=Path)
    ap.add_argument("--masks", type=Path)
    ap.add_argument("--ids", default="", help="only these photo ids of --photos")
    ap.add_argument("--difficulties", default="hard,expert")
    ap.add_argument("--check", help="the contract checker, check_outputs.py")
    ap.add_argument("--out", type=Path, help="keep the PDFs and JSONs here")
    a = ap.parse_args(argv)
    jobs = [(SAMPLES / f"{s}.jpg", "auto") for s in ("astronaut", "chelsea", "motorcycle")]
    if a.photos and a.masks:
        ids = [i for i in a.ids.split(",") if i] or sorted(p.stem for p in a.masks.glob("*.png"))
        jobs += [(a.photos / f"{i}.jpg", a.masks / f"{i}.png") for i in ids]
    out = a.out or Path(tempfile.mkdtemp(prefix="page-fill-"))
    out.mkdir(parents=True, exist_ok=True)
    for difficulty in a.difficulties.split(","):
        rows = [one(p, difficulty, s, out, a.check) for p, s in jobs]
        keys = list(rows[0])
        print(f"\n{difficulty}\n\n| " + " | ".join(keys) + " |\n|" + "---|" * len(keys))
        for r in rows:
            print("| " + " | ".join(str(r[k]) for k in keys) + " |")
        exact = sum(r["dots"] == r["asked"] for r in rows)
        print(f"\nexactly K on {exact} of {len(rows)}, the least of the range on "
              f"{sum(r['least'] for r in rows)}")


if __name__ == "__main__":
    main()
