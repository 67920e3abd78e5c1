"""The salient-object models the subject stage can run: the one that ships, and known ones.

A model is described by :class:`SubjectModel`: where its ONNX file is and how its input is
prepared (side, mean, std). :func:`shipped_model` is the small model inside the package, so
that ``--subject auto`` works offline on a fresh install.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: The folder of the models that ship with the package (and their NOTICE)
MODELS_DIR = Path(__file__).with_name("models")


@dataclass(frozen=True)
class SubjectModel:
    """A salient-object segmentation model in ONNX form: one 1x3xHxW input, a saliency out.

    Attributes
    ----------
    name : str
        What ``subject.method`` says after ``model:`` (``u2netp-d3`` for the shipped one).
    path : str
        The local ``.onnx`` file.
    size : int
        The side of the square input, pixels.
    mean, std : tuple of 3 floats
        The input normalisation, per RGB channel, of values in [0, 1].
    """

    name: str
    path: str
    size: int = 320
    mean: tuple = (0.485, 0.456, 0.406)
    std: tuple = (0.229, 0.224, 0.225)


def shipped_model() -> SubjectModel:
    """The model that ships with the package: U²-Net-p, coarse (its side output d3; NOTICE)."""
    return SubjectModel("u2netp-d3", str(MODELS_DIR / "u2netp-d3.onnx"))
