"""gearloss_core — mechanical power losses of multi-stage planetary gear trains.

Pure numpy/scipy; never imports ROS. Implements the generalized power-flow model of Janakiraman,
Kahraman & Talbot (2017), JAMDSM 11(6), DOI 10.1299/jamdsm.2017jamdsm0080, with contact-level
loss models of gear meshes and planet bearings.
"""

from .gearbox.transmission import (  # noqa: F401
    ClutchDrag, Gear, Material, Mesh, PlanetBearing, Seal, ShiftElement, Stage, SupportBearing,
    Transmission, TransmissionError, gallery, gear_label, gear_sort_key, load_transmission,
    parse_gear,
)
from .gearbox.validity import (  # noqa: F401
    OperatingLimits, OperatingPointError, SampleVerdict, Status, Timeouts, check_point,
    check_samples, efficiency,
)
from .losses.lossmodel import (  # noqa: F401
    BearingLoss, BearingOperatingState, LossModel, MeshLoss, MeshOperatingState,
)
from .losses.registry import DEFAULT_LOSS_MODEL, LOSS_MODELS, get_loss_model, register_loss_model  # noqa: F401
from ._version import __version__  # noqa: F401
