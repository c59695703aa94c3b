"""Constant-efficiency mesh model (registered ``"constant-efficiency"``).

Each gear mesh passes a fixed fraction η of the power that enters it, in the carrier frame of its
stage (the frame in which the mesh is a fixed-axis gear pair); planet bearings lose nothing unless
a drag torque is given. This is the assumption of the classical efficiency analyses of epicyclic
trains (a "basic" or "ordinary" efficiency per mesh, Müller 1982; Pennestri & Freudenstein 1993)
and of lumped driveline models in which a planetary set is given meshing efficiencies. It is a
quick-study model: no load, speed, temperature or lubricant dependence.

Combined with the power flow's ``loss_allocation="carrier"`` the train efficiencies are those of
the basic-ratio (Willis) method exactly: a stage whose meshes pass η_1, η_2 … in series has the
basic efficiency η0 = Π η_k, applied as η0 or 1/η0 by the direction of the carrier-frame power.
"""

from __future__ import annotations

import numpy as np

from .lossmodel import (BearingLoss, BearingOperatingState, LossModel, MeshLoss,
                        MeshOperatingState)
from ..gearbox.transmission_data import Mesh, PlanetBearing, Stage

#: Default efficiency of one loaded mesh, each kind: a typical value of a ground, well-lubricated
#: spur or helical mesh at full load (textbook range about 0.98–0.995, e.g. Niemann & Winter,
#: Maschinenelemente II). An assumption: set the values of the gear set studied.
DEFAULT_MESH_EFFICIENCY = 0.99


class ConstantEfficiencyModel(LossModel):
    """Each mesh loses (1 − η) of the power entering it in the carrier frame.

    Parameters
    ----------
    sun_planet_efficiency : float, default 0.99
        η of an external sun–(inner) planet mesh, in (0, 1].
    planet_planet_efficiency : float, default 0.99
        η of an external planet–planet mesh of a double-planet stage, in (0, 1].
    ring_planet_efficiency : float, default 0.99
        η of an internal (outer) planet–ring mesh, in (0, 1].
    bearing_drag_torque : float, default 0
        Drag torque of one planet bearing, N·m (a Coulomb drag: loss T_d |ω_p − ω_c|). 0 is a
        lossless bearing, the usual assumption of the classical analyses.

    Notes
    -----
    The solver passes the torque τ_a the mesh's tooth force exerts on gear a and the carrier-frame
    speed ω'_a (:class:`~gearloss_core.losses.lossmodel.MeshOperatingState`). It applies each mesh loss
    as a loss torque on the driving gear (Eqs. 11a/11b of Janakiraman et al. 2017, or the
    carrier-frame couple, see :mod:`gearloss_core.evaluation.powerflow`), outside the tooth force, so
    |τ_a ω'_a| is the power the mesh delivers to the driven gear, P_out. With P_in = P_out + P̂
    and P_out = η P_in:

        P̂ = (1 − η) P_in = (1/η − 1) |τ_a ω'_a|.

    (Where the paper's rule moves a loss to the driven gear, because the driving one is fixed in
    the ground frame, the tooth force is the driving side's and the loss is (1/η − 1) P_in.)
    The whole loss is reported as sliding loss; film parameter and friction coefficient are NaN.

    References
    ----------
    Müller, H. W. (1982). Epicyclic Drive Trains: Analysis, Synthesis and Applications. Wayne
    State University Press.
    Pennestri, E., Freudenstein, F. (1993). The mechanical efficiency of epicyclic gear trains.
    ASME J. Mech. Des. 115(3), 645–651.
    """

    name = "constant-efficiency"

    def __init__(self, sun_planet_efficiency: float = DEFAULT_MESH_EFFICIENCY,
                 planet_planet_efficiency: float = DEFAULT_MESH_EFFICIENCY,
                 ring_planet_efficiency: float = DEFAULT_MESH_EFFICIENCY,
                 bearing_drag_torque: float = 0.0):
        self.efficiency = {"sun_planet": sun_planet_efficiency,
                           "planet_planet": planet_planet_efficiency,
                           "ring_planet": ring_planet_efficiency}
        for kind, eta in self.efficiency.items():
            if not (isinstance(eta, (int, float)) and 0.0 < eta <= 1.0):
                raise ValueError(f"{kind}_efficiency must be in (0, 1], got {eta!r}")
        if not (isinstance(bearing_drag_torque, (int, float)) and bearing_drag_torque >= 0.0):
            raise ValueError(f"bearing_drag_torque must be >= 0 N·m, got {bearing_drag_torque!r}")
        self.bearing_drag_torque = float(bearing_drag_torque)

    def mesh_loss(self, mesh: Mesh, state: MeshOperatingState) -> MeshLoss:
        delivered = np.abs(np.asarray(state.torque_a, dtype=float)
                           * np.asarray(state.omega_a, dtype=float))
        loss = (1.0 / self.efficiency[mesh.kind] - 1.0) * delivered
        nan = np.full_like(loss, np.nan)
        return MeshLoss(loss, np.zeros_like(loss), nan, nan.copy())

    def bearing_loss(self, stage: Stage, bearing: PlanetBearing | None,
                     state: BearingOperatingState) -> BearingLoss:
        wpc = np.abs(np.asarray(state.omega_planet, dtype=float))
        return BearingLoss(self.bearing_drag_torque * wpc, np.full_like(wpc, np.nan))

