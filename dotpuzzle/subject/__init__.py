"""Stage 2, subject: a mask of the photo's subject, between the image stage and the walk.

See :func:`find_subject`. Submodules, one per algorithm: :mod:`.superpixels` (SLIC and region
statistics), :mod:`.saliency` (boundary connectivity, Zhu et al. 2014; minimum barrier
distance and MB+ backgroundness, Zhang et al. 2015; manifold ranking, Yang et al. 2013),
:mod:`.graphcut` (GrabCut, Rother et al. 2004, on superpixels then pixels), :mod:`.maxflow`
(Boykov-Kolmogorov), :mod:`.mask` (cleaning, judgement, loading).
"""
import lazy_loader

# Names are imported on first use (PEP 562, as the package's own __init__): make's subject
# thread imports subject.model and its first model pass begins before the classical stage's
# modules (scipy.sparse, the graph cut) are loaded, if ever.
_LAZY = {
    "find": ("MODES", "Subject", "find_subject", "subject_mask"),
    "mask": ("Verdict", "load_mask", "save_mask"),
}
__getattr__, _lazy_dir, _ = lazy_loader.attach(__name__, submod_attrs=_LAZY)


def __dir__():
    return sorted(set(globals()) | set(_lazy_dir()))


__all__ = ["MODES", "Subject", "Verdict", "find_subject", "load_mask", "save_mask",
           "subject_mask"]
