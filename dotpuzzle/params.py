"""The one parameter table of the pipeline.

Every tunable value of every stage lives in :class:`Params`, under a readable name, with the
paper's symbol (where the paper has one), its default and a one-line meaning. Lengths are in
pixels of the *working image* (the photo scaled so its long side is ``--work-size``, 1024 by
default), which is the scale the paper's defaults were chosen for.

``Params().replace_from_strings({"alpha": "5"})`` is what ``--set alpha=5`` does.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field



class ParameterError(ValueError):
    """A bad parameter name or value. :func:`dotpuzzle.api.params_from` says it as a
    :class:`~dotpuzzle.errors.UsageError` (this module imports nothing of dotpuzzle's)."""

    def __init__(self, message: str, param: str, value=None):
        super().__init__(message)
        self.message, self.param, self.value = message, param, value

    def __str__(self):
        return self.message if self.value is None else \
            f"{self.param}={self.value}: {self.message}"


def _p(default, symbol, meaning, stage, lo=None, hi=None, choices=None):
    return field(default=default, metadata=dict(symbol=symbol, meaning=meaning, stage=stage,
                                                lo=lo, hi=hi, choices=choices))


@dataclass(frozen=True)
class Params:
    """All pipeline parameters, with the paper's defaults (section 7)."""

    # -- edges: multi-level bilateral filtering (4.1) --
    levels: int = _p(3, "n", "number of detail levels", "edges", 1, 8)
    r_o: float = _p(1.0, "r_o", "domain sigma of the finest level F_n (px)", "edges", 0.3, 20)
    r_dec: float = _p(3.0, "r_dec", "domain sigma added per coarser level (px)", "edges", 0, 20)
    s_o: float = _p(10.0, "s_o", "range sigma of the finest level (CIELAB Delta E)", "edges", 0.5, 200)
    s_dec: float = _p(10.0, "s_dec", "range sigma added per coarser level (Delta E)", "edges", 0, 200)
    bilateral_iterations: int = _p(5, "", "bilateral passes per level", "edges", 1, 20)
    bilateral_truncate: float = _p(2.0, "", "bilateral kernel radius in domain sigmas", "edges", 1, 4)
    # -- edges: flow-based difference of Gaussians (Kang, Lee & Chui 2007/2009) --
    etf_radius: int = _p(5, "mu", "edge tangent flow kernel radius (px)", "edges", 1, 15)
    etf_iterations: int = _p(3, "", "edge tangent flow refinement iterations", "edges", 0, 10)
    etf_eta: float = _p(1.0, "eta", "ETF magnitude weight steepness", "edges", 0, 10)
    sigma_c: float = _p(2.0, "sigma_c", "DoG centre sigma across the flow (px); sigma_s = 1.6 sigma_c",
                        "edges", 0.3, 5)
    sigma_m: float = _p(2.0, "sigma_m", "Gaussian sigma of the integration along the flow (px)",
                        "edges", 0.5, 10)
    rho: float = _p(0.99, "rho", "DoG surround weight (noise sensitivity; called tau in CLD 2007)",
                    "edges", 0.5, 1.0)
    tau: float = _p(0.35, "tau", "edge threshold on 1 + tanh(H), H in CIELAB L* units", "edges",
                    0.0, 1.0)
    dog_truncate: float = _p(3.0, "", "half-width of the DoG kernel across the flow, in sigma_s",
                             "edges", 1.0, 5.0)
    tau_mode: str = _p("tanh", "", "what tau thresholds: 1 + tanh(H) (tanh, CLD eq. 10) or H "
                       "min-max normalised per image (minmax)", "edges",
                       choices=("tanh", "minmax"))
    dog_sampling: str = _p("bilinear", "", "how the DoG across the flow reads the image between "
                           "pixels: bilinear, or nearest (one load per tap, as open CLD code does; "
                           "1.8x faster)",
                           "edges", choices=("bilinear", "nearest"))
    flow_sampling: str = _p("nearest", "", "how the integration along the flow follows its curve: "
                            "nearest (each unit step snapped to a pixel centre; oblique edges "
                            "drift off it), subpixel (sub-pixel positions, F and the flow read "
                            "at the nearest pixel, as the authors' CLD code) or bilinear "
                            "(sub-pixel positions, bilinear reads)",
                            "edges", choices=("nearest", "subpixel", "bilinear"))
    fdog_iterations: int = _p(3, "", "FDoG iterations per level (edges pasted back each time)",
                              "edges", 1, 10)
    min_segment_length: float = _p(12.0, "", "specks and spurs shorter than this are dropped (px)",
                                   "edges", 0, 1000)
    min_significance: float = _p(0.0, "", "segments whose colour contrast across them in F_1 "
                                 "(Delta E) x ln(length) is below this are dropped as texture; "
                                 "0 (the default) keeps all, as the paper; 26 (with tau 0.6) "
                                 "scores best on BSDS500", "edges", 0, 1000)
    min_kept_share: float = _p(0.25, "", "with min_significance: the most significant share of "
                               "segments is kept whatever it says (photos of low contrast)",
                               "edges", 0, 1)
    contrast_radius: float = _p(8.0, "", "with min_significance: distance of the two colour "
                                "samples either side of a segment (px)", "edges", 1, 50)
    # -- classification (4.2) --
    classify_share: float = _p(0.8, "", "share of a segment's pixels that must be black in M_i",
                               "classification", 0.01, 1.0)
    classify_tolerance: int = _p(1, "", "pixels of slack when testing a segment against M_i",
                                 "classification", 0, 5)
    # -- graph (4.3) --
    merge_distance: float = _p(3.0, "", "endpoints closer than this become one vertex (px)",
                               "graph", 0, 50)
    corner_tolerance: float = _p(2.0, "", "scale of the corner test: turns are measured between "
                                 "chords of 2 x this + 1 px (px)",
                                 "graph", 0.1, 20)
    corner_angle: float = _p(60.0, "", "turns sharper than this split a segment (degrees)",
                             "graph", 1, 180)
    h: float = _p(25.0, "h", "subdivision length for V' (px)", "graph", 2, 1000)
    alpha: float = _p(4.0, "alpha", "penalty on T(V') edges (eq. 2)", "graph", 1, 100)
    beta: float = _p(20.0, "beta", "longest degree-one repair edge (px)", "graph", 0, 1000)
    beta_angle: float = _p(30.0, "", "largest turn of a degree-one repair edge (degrees)",
                           "graph", 0, 180)
    # -- semi-Eulerization (5.1) and path (5.2) --
    eulerize: str = _p("matching", "", "semi-Eulerization: matching (optimal T-join) or greedy "
                       "(the paper's)", "path", choices=("matching", "greedy"))
    kappa: float = _p(3.0, "kappa", "a direct edge replaces a path longer than kappa x its chord",
                      "path", 1, 100)
    epsilon: float = _p(100.0, "epsilon", "longest direct auxiliary edge (px)", "path", 0, 10000)
    short_duplicate: float = _p(8.0, "", "duplicated edges shorter than this are dropped with "
                                "their original when the graph stays connected (px)", "path",
                                0, 1000)
    matching_k: int = _p(10, "", "candidate partners per odd vertex in the sparse matching",
                         "path", 1, 200)
    matching_radius: float = _p(600.0, "", "path-length radius of the matching's candidate search "
                                "(px; pairs beyond it are joined nearest-first)", "path", 10, 1e9)
    path_search: str = _p("splice", "", "how the Eulerian path is found: splice (matched "
                          "transitions, linear), classic (the paper's Fleury with bridge tests) "
                          "or hierholzer (ignores directions; a baseline); formerly `fleury`",
                          "path", choices=("splice", "classic", "hierholzer"))
    # -- line (6) --
    gamma: float = _p(0.12, "gamma", "trimming share of an edge's length (eq. 4)", "line", 0, 0.5)
    lam: float = _p(25.0, "lambda", "largest trimming distance (px, eq. 4)", "line", 0, 1000)
    aux_trim: float = _p(0.0, "", "d_trim of an auxiliary edge: where an edge meets one it is "
                         "trimmed by min(this, d_trim(edge)); the paper uses lambda (25)", "line",
                         0, 1000)
    trim_end: float = _p(10.0, "", "d_trim at the two ends of the line (px)", "line", 0, 1000)
    line_ends: str = _p("vertex", "", "the line's two ends: vertex (trimmed by trim_end, then "
                        "carried on to the walk's end vertices, where a puzzle's first and last "
                        "dots sit) or trimmed (left trimmed, the paper's 6.2)", "line",
                        choices=("vertex", "trimmed"))
    corner_keep: float = _p(50.0, "", "where two drawn edges meet at a turn sharper than this, the "
                            "connecting curve passes through their vertex (degrees; 180 = never, "
                            "the paper's way)", "line", 0, 180)
    smooth_sigma: float = _p(1.5, "", "Gaussian smoothing of edge polylines (px)", "line", 0, 20)
    edge_curves: str = _p("spline", "", "how a drawn edge is traced: spline (resampled to knots "
                          "of the line's one Catmull-Rom spline) or polyline (its own trimmed "
                          "polyline; Catmull-Rom only for the connecting curves, auxiliary and "
                          "duplicate edges, the paper's 6.3)", "line",
                          choices=("spline", "polyline"))
    spline_alpha: float = _p(0.5, "", "Catmull-Rom knot parametrisation: 0 uniform (the "
                             "paper's [CR74]), 0.5 centripetal (no cusps or self-loops between "
                             "unevenly spaced knots), 1 chordal", "line", 0, 1)
    duplicate_offset: float = _p(2.5, "", "largest sideways shift of a duplicate's control "
                                 "points (px)", "line", 0, 100)
    duplicate_tolerance: float = _p(2.0, "", "polygon tolerance for a duplicate's curvature-change "
                                    "points (px)", "line", 0.1, 50)
    aux_tolerance: float = _p(12.0, "", "an auxiliary connection bends through the vertices of its "
                              "path only where they stray further than this (px)", "line", 0, 1e4)
    curl_angle: float = _p(45.0, "", "curl when arccos|o_(i-1).o_(i+2)| exceeds this (degrees, "
                           "eq. 6)", "line", 0, 90)
    curl_neighbour: str = _p("right_angle", "", "eq. 6 where e_(i-1) or e_(i+2) is an auxiliary "
                             "connection: right_angle (it counts as 90 degrees, so the pair "
                             "curls) or connection (the connection's own direction where it "
                             "meets the pair); at the line's two ends both count as 90 degrees",
                             "line", choices=("right_angle", "connection"))
    cusp_rotation: float = _p(60.0, "", "rotation of the tip tangents of a cusp (degrees)", "line",
                              0, 89)
    curl_width: float = _p(0.35, "", "width of a curl's loop as a share of its edge length",
                           "line", 0.05, 2)
    # -- the puzzle's drawing and dots (not in the paper) --
    detail_tolerance_mm: float = _p(1.0, "", "how closely a puzzle's dots should follow a "
                                    "contour on the page: a contour costs the dots of its "
                                    "polygon at this tolerance, and the subject's contours are "
                                    "chosen within K dots (mm)", "puzzle", 0.1, 20)
    subject_method: str = _p("model", "", "how --subject auto and a rectangle find the mask: "
                             "model (the salient-object model, --subject-model) or saliency "
                             "(the classical saliency and graph cut, no model; also used when "
                             "onnxruntime is missing)", "subject", choices=("model", "saliency"))
    outline_snap: float = _p(3.0, "", "how far a point of the subject mask's outline moves "
                             "onto the nearest FDoG line (px)", "puzzle", 0, 20)
    dot_placement: str = _p("shape", "", "shape: the K dots whose chords follow the line best "
                            "(optimal polygon, Perez & Vidal 1994), numbers shrunk to fit; arc: "
                            "dots along the arc, corners first, dots dropped where numbers find "
                            "no room", "puzzle", choices=("shape", "arc"))

    # ------------------------------------------------------------------
    @classmethod
    def table(cls):
        """``(name, symbol, default, meaning, stage)`` for every parameter, in order."""
        return [(f.name, f.metadata["symbol"], f.default, f.metadata["meaning"], f.metadata["stage"])
                for f in dataclasses.fields(cls)]

    def replace_from_strings(self, overrides: dict[str, str]) -> "Params":
        """A copy with ``NAME=VALUE`` strings parsed and checked.

        A bad one raises ParameterError: ``param="set"`` for an unknown name, else the parameter's
        name with the text given (``alpha=x: expected a number``).
        """
        fields = {f.name: f for f in dataclasses.fields(self)}
        # `lambda` is a Python keyword; accept the paper's spelling too, and old names
        aliases = {"lambda": "lam", "fleury": "path_search"}
        new = {}
        for raw_name, text in overrides.items():
            name = aliases.get(raw_name, raw_name)
            if name not in fields:
                raise ParameterError(f"unknown parameter '{raw_name}' (see docs/parameters.md)",
                                 param="set")
            new[name] = _parse(fields[name], text)
        return dataclasses.replace(self, **new)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            _check(f, getattr(self, f.name))


# The paper's way, one entry per row of docs/paper.md (the row numbers). `--paper` applies
# these first, then `--set`.
PAPER = {
    "sigma_c": 1.0,                  # 1: FDoG of Kang et al. 2009 (4.1)
    "sigma_m": 3.0,                  # 2
    "tau": 0.79,                     # 3: the authors' 0.5 on 0..255 grey, in L* units
    "etf_radius": 4,                 # 4
    "etf_iterations": 2,
    "flow_sampling": "subpixel",     # 5
    "dog_sampling": "nearest",       # 6
    "classify_tolerance": 0,         # 7: the 80 % test without slack (4.2)
    "min_segment_length": 0.0,       # 8: every thinned segment kept
    "min_significance": 0.0,         # 9
    "eulerize": "greedy",            # 10: greedy semi-Eulerization (5.1)
    "path_search": "classic",        # 11: Fleury with eq. 3 at each step (5.2)
    "aux_trim": 25.0,                # 12: = lam, the paper's lambda (6.2)
    "corner_keep": 180.0,            # 13: every junction trimmed
    "line_ends": "trimmed",          # 14: the line's ends left trimmed (6.2)
    "edge_curves": "polyline",       # 15: Catmull-Rom only on the connecting curves (6.3)
    "smooth_sigma": 0.0,             # 16: edges drawn as detected (6.3)
    "spline_alpha": 0.0,             # 17: uniform Catmull-Rom [CR74]
    "aux_tolerance": 0.0,            # 18
    "curl_neighbour": "connection",  # 19: eq. 6 with the connection's own direction (6.4)
}


def paper_params(base: Params | None = None) -> Params:
    """``base`` (default ``Params()``) with the paper's values of :data:`PAPER`.

    ``aux_trim`` follows ``base.lam`` (the paper's d_trim of an auxiliary edge is lambda).
    """
    base = Params() if base is None else base
    return dataclasses.replace(base, **{**PAPER, "aux_trim": base.lam})


def paper_sets() -> tuple[str, ...]:
    """:data:`PAPER` as ``NAME=VALUE`` strings, to go before the ``--set`` ones."""
    return tuple(f"{k}={v}" for k, v in PAPER.items())


def _parse(f, text):
    typ = type(f.default)
    try:
        value = typ(text) if typ is not int else int(text, 10)
    except ValueError:
        expected = {int: "a whole number", float: "a number"}.get(typ, typ.__name__)
        raise ParameterError(f"expected {expected}", param=f.name, value=text) from None
    if typ is float and value != value:  # NaN
        raise ParameterError("expected a number", param=f.name, value=text)
    _check(f, value)
    return value


def _check(f, value):
    m = f.metadata
    if m["choices"] is not None and value not in m["choices"]:
        raise ParameterError(f"choose one of {', '.join(m['choices'])}", param=f.name, value=value)
    if m["lo"] is not None and not (m["lo"] <= value <= m["hi"]):
        raise ParameterError(f"must lie in [{m['lo']}, {m['hi']}]", param=f.name, value=value)


def parse_set_options(items) -> dict[str, str]:
    """``["a=1", "b=2"]`` -> ``{"a": "1", "b": "2"}``; a missing ``=`` is a usage error."""
    out = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ParameterError("expected NAME=VALUE", param="set", value=item)
        out[name.strip()] = value.strip()
    return out


DOC_HEAD = """# Parameters

Every value of the pipeline, as `dotpuzzle.Params` holds it. Override any with
`--set NAME=VALUE` (repeatable) on every command, or `Params().replace_from_strings(...)` /
`dataclasses.replace(Params(), ...)` in Python. An unknown name or a value outside the range is
a usage error (exit 2). `lambda` may be spelled `lambda` or `lam`; `path_search` is still
accepted by its old name `fleury` (deprecated).

Lengths are in pixels of the **working image** (the photo scaled to a long side of
`--work-size`, 1024 by default), the scale the paper's defaults were chosen for.

Units of the bilateral range sigma: the filter compares colours in CIELAB scaled by 2.55, so
that L* spans 0..255 like the 8-bit images the paper filtered; `s_o` = 10 is a CIE76
Delta E of about 3.9. FDoG thresholds `1 + tanh(H)` with `H` in L* (0..100) units: a pixel is
an edge where H < 0 and 1 + tanh(H) < `tau` (Kang et al. 2007, eq. 10). `rho` is the DoG's
surround weight (which Kang et al. 2007 call tau). The FDoG defaults (`sigma_c` 2.0, `sigma_m` 2.0,
`tau` 0.35, `dog_truncate` 3) were tuned on BSDS500 val (docs/benchmarks.md).

This table is generated: `python -m dotpuzzle.params`.

"""


def markdown_table() -> str:
    """docs/parameters.md: every parameter with its symbol, default and meaning."""
    lines = ["| stage | name | paper symbol | default | meaning |", "|---|---|---|---|---|"]
    for name, symbol, default, meaning, stage in Params.table():
        sym = f"${symbol}$" if symbol else ""
        lines.append(f"| {stage} | `{name}` | {sym} | `{default}` | {meaning} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    # python -m dotpuzzle.params > docs/parameters.md
    print(DOC_HEAD + markdown_table(), end="")
