"""The interface between the power-flow solver and the contact loss models.

The solver (:mod:`gearloss_core.evaluation.powerflow`) knows speeds and forces; a loss model turns them into
power losses of one gear mesh or one planet bearing. All arrays are 1-D over operating points
(vectorised: a loss map or a drive cycle is one call per mesh and bearing per iteration).

Models are registered by name in :mod:`gearloss_core.losses.registry`; :class:`LossModel` itself is the
lossless model (``"none"``).

The split follows the paper's model: the power flow with losses (§2.3) needs, per iteration,
the power loss of every mesh (sliding and rolling, Eqs. 14 and 16) and planet bearing (Eq. 19)
at the current mesh forces; the speeds and the oil temperature are fixed for the solve.

References
----------
Janakiraman, V., Kahraman, A., Talbot, D. (2017). A power flow model for the analysis of
multi-stage planetary gear trains with mechanical power losses. J. Adv. Mech. Des. Syst. Manuf.
11(6), DOI 10.1299/jamdsm.2017jamdsm0080 (§2.3 iteration; Eqs. 14, 16 mesh and 19 bearing
losses).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..gearbox.transmission_data import Mesh, PlanetBearing, Stage


@dataclass(frozen=True)
class MeshOperatingState:
    """Operating state of one mesh kind of a stage, arrays of shape (n,), SI units.

    Speeds are in the carrier frame of the stage (the frame in which the mesh is a fixed-axis
    gear pair): ``omega_a * z_a = ∓ omega_b * z_b`` (− external, + internal mesh).

    Parameters
    ----------
    omega_a, omega_b : numpy.ndarray
        Speeds of gears a and b relative to the carrier, rad/s.
    torque_a : numpy.ndarray
        Torque one mesh exerts on gear a (signed), N·m.
    tangential_force : numpy.ndarray
        Magnitude of the transverse tangential force at the operating pitch circle, N.
    oil_temperature_c : numpy.ndarray
        Oil inlet temperature, °C.
    """

    omega_a: np.ndarray  #: rad/s, gear a relative to the carrier
    omega_b: np.ndarray  #: rad/s, gear b relative to the carrier
    torque_a: np.ndarray  #: N·m, torque one mesh exerts on gear a (signed)
    tangential_force: np.ndarray  #: N, |transverse tangential force| at the operating pitch circle
    oil_temperature_c: np.ndarray  #: °C, oil inlet temperature


@dataclass(frozen=True)
class MeshLoss:
    """Losses of ONE mesh (the solver multiplies by the number of planet branches), shape (n,).

    Parameters
    ----------
    sliding, rolling : numpy.ndarray
        Sliding (Eq. 14) and rolling (Eq. 16) power loss of the mesh, W.
    min_film_parameter : numpy.ndarray
        Smallest Λ = h_min/S_co over the contact, − (NaN: no contact).
    mean_friction_coefficient : numpy.ndarray
        Load-weighted mean friction coefficient over the contact, − (NaN: no contact).
    """

    sliding: np.ndarray  #: W
    rolling: np.ndarray  #: W
    min_film_parameter: np.ndarray  #: -, smallest Λ = h/S_co over the contact (NaN: no contact)
    mean_friction_coefficient: np.ndarray  #: -, load-weighted mean μ over the contact (NaN: none)


@dataclass(frozen=True)
class BearingOperatingState:
    """Operating state of one planet bearing, arrays of shape (n,), SI units.

    Parameters
    ----------
    omega_planet : numpy.ndarray
        Planet speed relative to the carrier (the pin, the inner race, is fixed), rad/s.
    omega_carrier : numpy.ndarray
        Absolute carrier speed, rad/s (centrifugal load of the planet).
    radial_load : numpy.ndarray
        Magnitude of the bearing load (mesh forces and centrifugal force), N.
    oil_temperature_c : numpy.ndarray
        Oil inlet temperature, °C.
    """

    omega_planet: np.ndarray  #: rad/s, planet relative to the carrier (inner race = pin fixed)
    omega_carrier: np.ndarray  #: rad/s, absolute carrier speed
    radial_load: np.ndarray  #: N, magnitude of the bearing load (meshes + centrifugal force)
    oil_temperature_c: np.ndarray  #: °C


@dataclass(frozen=True)
class BearingLoss:
    """Loss of ONE planet bearing, shape (n,).

    Parameters
    ----------
    total : numpy.ndarray
        Power loss (Eq. 19 race rolling plus the model's load term), W.
    min_film_parameter : numpy.ndarray
        Smallest Λ over the roller–race contacts, − (NaN where not computed).
    """

    total: np.ndarray  #: W
    min_film_parameter: np.ndarray  #: -, NaN where not computed


class LossModel:
    """Base class of loss models. Subclasses override :meth:`mesh_loss` and :meth:`bearing_loss`.

    The lossless base implementation returns zeros; it is the model called ``"none"``.
    """

    name = "none"

    def mesh_loss(self, mesh: Mesh, state: MeshOperatingState) -> MeshLoss:
        """Losses of one mesh.

        Parameters
        ----------
        mesh : Mesh
            The mesh (geometry, materials, roughness; one of the stage's identical meshes).
        state : MeshOperatingState
            Speeds (rad/s), torque (N·m), force (N) and oil temperature (°C), arrays (n,).

        Returns
        -------
        MeshLoss
            Sliding and rolling loss (W), film parameter and mean μ; the lossless model: 0 W
            and NaN.
        """
        z = np.zeros_like(np.asarray(state.omega_a, dtype=float))
        nan = np.full_like(z, np.nan)
        return MeshLoss(z, z.copy(), nan, nan.copy())

    def mesh_losses(self, meshes, states) -> list[MeshLoss]:
        """Losses of several meshes (the solver's one call per iteration). The default calls
        :meth:`mesh_loss` per mesh; models override it to evaluate all meshes at once.

        Parameters
        ----------
        meshes : sequence of Mesh
        states : sequence of MeshOperatingState
            One per mesh, arrays (n,) (SI, °C).

        Returns
        -------
        list of MeshLoss
        """
        return [self.mesh_loss(m, s) for m, s in zip(meshes, states)]

    def bearing_loss(self, stage: Stage, bearing: PlanetBearing | None,
                     state: BearingOperatingState) -> BearingLoss:
        """Loss of one planet bearing.

        Parameters
        ----------
        stage : Stage
            The stage whose planets it carries.
        bearing : PlanetBearing or None
            Bearing data (None: none in the file: no loss).
        state : BearingOperatingState
            Speeds (rad/s), radial load (N) and oil temperature (°C), arrays (n,).

        Returns
        -------
        BearingLoss
            Power (W) and film parameter; the lossless model: 0 W and NaN.
        """
        z = np.zeros_like(np.asarray(state.omega_planet, dtype=float))
        return BearingLoss(z, np.full_like(z, np.nan))

    def bearing_losses(self, stages, bearings, states) -> list[BearingLoss]:
        """Losses of several planet bearings (the solver's one call per iteration). The default
        calls :meth:`bearing_loss` per bearing; models override it to evaluate all at once.

        Parameters
        ----------
        stages : sequence of Stage
        bearings : sequence of PlanetBearing or None
        states : sequence of BearingOperatingState
            One per bearing, arrays (n,) (SI, °C).

        Returns
        -------
        list of BearingLoss
        """
        return [self.bearing_loss(st, b, s) for st, b, s in zip(stages, bearings, states)]

    @property
    def needs_geometry(self) -> bool:
        """Whether the model needs gear geometry (centre distance etc.) from the file."""
        return False

    def prepare_meshes(self, meshes, omega_a, omega_b, oil_temperature_c,
                       active) -> "PreparedMeshLosses":
        """Mesh losses at fixed speeds and oil temperatures, for loads that change (the solver's
        iteration changes only the mesh forces). Models override this to compute the
        load-independent factors once (see :class:`gearloss_core.losses.models.EHLLossModel`).

        Parameters
        ----------
        meshes : sequence of Mesh
            k meshes.
        omega_a, omega_b : numpy.ndarray
            Speeds of gears a and b relative to the carrier, rad/s, (k, n).
        oil_temperature_c : numpy.ndarray
            Oil inlet temperature, °C, (k, n).
        active : numpy.ndarray
            bool (k, n): the (mesh, point) pairs that get a loss.

        Returns
        -------
        PreparedMeshLosses
            ``evaluate(tangential_force N, torque_a N·m)`` per iteration.
        """
        return PreparedMeshLosses(self, meshes, omega_a, omega_b, oil_temperature_c, active)

    def prepare_bearings(self, stages, bearings, omega_planet, omega_carrier,
                         oil_temperature_c) -> "PreparedBearingLosses":
        """Planet-bearing losses at fixed speeds and oil temperatures for changing radial loads
        (see :meth:`prepare_meshes`).

        Parameters
        ----------
        stages : sequence of Stage
            The stage of each of the B bearings.
        bearings : sequence of PlanetBearing
        omega_planet, omega_carrier : numpy.ndarray
            Planet speed relative to the carrier and absolute carrier speed, rad/s, (B, n).
        oil_temperature_c : numpy.ndarray
            Oil inlet temperature, °C, (n,).

        Returns
        -------
        PreparedBearingLosses
            ``evaluate(radial_load N)`` per iteration.
        """
        return PreparedBearingLosses(self, stages, bearings, omega_planet, omega_carrier,
                                     oil_temperature_c)


class PreparedMeshLosses:
    """Losses of k meshes at n points with fixed speeds and temperatures (arrays (k, n)).

    :meth:`evaluate` takes the tangential forces and torques on gear a of one iteration and returns
    (sliding, rolling, min_film_parameter, mean_friction_coefficient), each (k, n): 0 W and NaN
    where a pair is not ``active``. This generic version calls :meth:`LossModel.mesh_losses`.
    """

    def __init__(self, model: LossModel, meshes, omega_a, omega_b, oil_temperature_c, active):
        self.model, self.meshes = model, tuple(meshes)
        self.omega_a, self.omega_b = np.asarray(omega_a), np.asarray(omega_b)
        self.oil_temperature_c = np.asarray(oil_temperature_c)
        self.active = np.asarray(active, dtype=bool)

    def take(self, idx) -> "PreparedMeshLosses":
        """The same meshes at the points ``idx`` only."""
        return type(self)(self.model, self.meshes, self.omega_a[:, idx], self.omega_b[:, idx],
                          self.oil_temperature_c[:, idx], self.active[:, idx])

    def evaluate(self, tangential_force, torque_a):
        """Losses at the mesh forces of one iteration.

        Parameters
        ----------
        tangential_force : numpy.ndarray
            |Transverse tangential force| per mesh, N, (k, n).
        torque_a : numpy.ndarray
            Torque one mesh exerts on gear a, N·m, (k, n).

        Returns
        -------
        sliding, rolling, min_film_parameter, mean_friction_coefficient : numpy.ndarray
            W, W, −, −; each (k, n).
        """
        sliding, rolling, outputs = self.evaluate_losses(tangential_force, torque_a)
        return (sliding, rolling) + outputs()

    def evaluate_losses(self, tangential_force, torque_a):
        """(sliding, rolling, outputs) of :meth:`evaluate`, with ``outputs()`` returning its
        (min_film_parameter, mean_friction_coefficient): a model may defer these to the
        iteration's last step (the solver calls this)."""
        states = [MeshOperatingState(self.omega_a[j], self.omega_b[j], torque_a[j],
                                     tangential_force[j], self.oil_temperature_c[j])
                  for j in range(len(self.meshes))]
        out = self.model.mesh_losses(self.meshes, states)
        a = self.active
        film = np.where(a, [m.min_film_parameter for m in out], np.nan)
        mu = np.where(a, [m.mean_friction_coefficient for m in out], np.nan)
        return (np.where(a, [m.sliding for m in out], 0.0),
                np.where(a, [m.rolling for m in out], 0.0), lambda: (film, mu))


class PreparedBearingLosses:
    """Losses of B planet bearings at n points with fixed speeds and temperatures.

    :meth:`evaluate` takes the radial loads (B, n) of one iteration and returns
    (total W, min_film_parameter), each (B, n). This generic version calls
    :meth:`LossModel.bearing_losses`.
    """

    def __init__(self, model: LossModel, stages, bearings, omega_planet, omega_carrier,
                 oil_temperature_c):
        self.model, self.stages, self.bearings = model, list(stages), list(bearings)
        self.omega_planet, self.omega_carrier = np.asarray(omega_planet), np.asarray(omega_carrier)
        self.oil_temperature_c = np.asarray(oil_temperature_c)

    def take(self, idx) -> "PreparedBearingLosses":
        """The same bearings at the points ``idx`` only."""
        return type(self)(self.model, self.stages, self.bearings, self.omega_planet[:, idx],
                          self.omega_carrier[:, idx], self.oil_temperature_c[idx])

    def evaluate(self, radial_load):
        """Losses at the radial loads of one iteration.

        Parameters
        ----------
        radial_load : numpy.ndarray
            Bearing load magnitude, N, (B, n).

        Returns
        -------
        total, min_film_parameter : numpy.ndarray
            W and −, each (B, n).
        """
        states = [BearingOperatingState(self.omega_planet[i], self.omega_carrier[i],
                                        radial_load[i], self.oil_temperature_c)
                  for i in range(len(self.bearings))]
        out = self.model.bearing_losses(self.stages, self.bearings, states)
        return (np.array([b.total for b in out], dtype=float).reshape(radial_load.shape),
                np.array([b.min_film_parameter for b in out], dtype=float)
                .reshape(radial_load.shape))
