"""The registry of loss models by name (in the manner of pvlib's model names).

``"none"`` is the lossless :class:`~gearloss_core.losses.lossmodel.LossModel`; the contact models of
:mod:`gearloss_core.losses.models` (``"ehl"``, ``"ehl-uncalibrated"``, ``"paper"``, ``"xu2007"``) and
:mod:`gearloss_core.losses.constant_efficiency` (``"constant-efficiency"``) are registered here. Further
models can be added with :func:`register_loss_model`. The model modules themselves know nothing of
the registry, so that it sits above them and the solver below it (layers point one way).
"""

from __future__ import annotations

from typing import Callable

from . import constant_efficiency
from . import models
from .lossmodel import LossModel

#: The default loss model: the calibrated published-physics model of :mod:`gearloss_core.losses.models`.
DEFAULT_LOSS_MODEL = "ehl"

#: name -> ``factory(**params)`` -> LossModel.
LOSS_MODELS: dict[str, Callable[..., LossModel]] = {
    "none": LossModel,
    "ehl": models.calibrated_ehl,
    "ehl-uncalibrated": models.UncalibratedEHLLossModel,
    "paper": models.PaperRegressionModel,
    "xu2007": models.Xu2007Model,
    "constant-efficiency": constant_efficiency.ConstantEfficiencyModel,
}


def register_loss_model(name: str, factory: Callable[..., LossModel]) -> None:
    """Register a loss model factory under ``name``."""
    LOSS_MODELS[name] = factory


def get_loss_model(name: str = "none", **params) -> LossModel:
    """Build a registered loss model by name.

    Raises
    ------
    ValueError
        Unknown model name (the message lists the known ones).
    """
    if name not in LOSS_MODELS:
        raise ValueError(f"unknown loss model {name!r}; known: {', '.join(sorted(LOSS_MODELS))}")
    return LOSS_MODELS[name](**params)
