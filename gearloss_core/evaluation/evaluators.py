"""Loss evaluators: the exact power-flow solver and the loss table behind one interface.

Layer: above the solver (:mod:`gearloss_core.evaluation.powerflow`) and the tables
(:mod:`gearloss_core.evaluation.losstable`), below the :class:`~gearloss_core.chain.TransmissionModel`
facade. Both evaluators answer a *sample series* — arrays of gears, input speeds, input torques
and oil temperatures, as a drive cycle, a ROS callback's queue or a loss map gives them — with
per-component loss arrays in a :class:`SampleLosses`:

>>> ev = TransmissionModel(None, "ehl", evaluator="table").evaluator     # doctest: +SKIP
>>> out = ev.evaluate(gears, speeds_rad_s, torques_nm, oil_c)           # doctest: +SKIP
>>> out.components[:, out.layout.index("RS1.sun_planet.sliding")]       # doctest: +SKIP

``out.evaluator[i]`` says which one produced sample i (``"exact"``, ``"table"``; ``""`` where no
loss was computed). The table answers inside its domain; outside it, the exact solver does. In
scope "total" the table interpolates the load-dependent components (solved with the drag
torques in the power flow) and the open elements' drag (its per-gear drag tabulation,
:class:`~gearloss_core.evaluation.losstable.ElementDragTable`, aligned to the drag's regime boundaries);
the other load-independent parts (bearing no-load drag, seals) are closed forms in speed and
oil temperature, evaluated per point (:class:`SpinPlan`). A table without drag tabulation (or a
speed outside it) leaves all load-independent parts to the exact evaluation
(:meth:`ExactEvaluator.spin_columns`; see :mod:`gearloss_core.evaluation.losstable`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..losses.lossmodel import LossModel
from ..physics import bearing as brg
from .losstable import SPIN_PREFIX, ComponentLayout, ElementDragTable, LossTable
from .powerflow import (DEFAULT_LOSS_ALLOCATION, DEFAULT_MAX_ITERATIONS,
                        DEFAULT_TORQUE_TOLERANCE, GearTrain, PowerFlowResult)
from ..losses.spinloss import SpinLossModel
from ..gearbox.transmission_data import Transmission
from ..units import RPM
from ..gearbox.validity import DEFAULT_MIN_POWER_FOR_EFFICIENCY, efficiency, is_one_of

EXACT = "exact"
TABLE = "table"
_NONE = np.zeros(0)
#: Sample series up to this size are answered point by point (:meth:`TableEvaluator.evaluate`):
#: below it the per-point path is cheaper than setting up the arrays of the vectorised one
#: (measured on the bundled 8-speed: ~15 µs per point against ~0.5 ms for a vectorised call of
#: 16 points; about equal at 32–64). A live node's batches are mostly of 1 to a few samples.
SMALL_BATCH = 32


@dataclass
class SampleLosses:
    """Losses of n samples (arrays over samples; SI). Invalid samples (no loss computed: neutral,
    unknown gear, non-finite input or ``valid`` False on input) hold NaN."""

    layout: ComponentLayout
    loss_model: str
    gear: np.ndarray  #: int
    input_speed: np.ndarray  #: rad/s
    input_torque: np.ndarray  #: N·m, applied to the input by the outside
    oil_temperature_c: np.ndarray  #: °C
    output_speed: np.ndarray  #: rad/s
    output_torque: np.ndarray  #: N·m, delivered to the load
    components: np.ndarray  #: (n, C) W, columns ``layout.components``
    indicators: np.ndarray  #: (n, I), columns ``layout.indicators`` (film parameter, μ, N)
    loaded: np.ndarray  #: (n, S) bool per stage
    carrier_speed: np.ndarray  #: (n, S) rad/s
    planet_speed: np.ndarray  #: (n, S) rad/s, (inner) planet relative to its carrier
    valid: np.ndarray  #: bool: a loss was computed
    converged: np.ndarray  #: bool (table samples: True)
    iterations: np.ndarray  #: int (table samples: 0)
    residual: np.ndarray  #: N·m (table samples: 0)
    evaluator: np.ndarray  #: str per sample: "exact", "table" or ""
    #: (n, E) rad/s: relative speed of each shift element with drag data
    #: (``layout.open_elements``; member 0 minus member 1 or the housing); NaN where the
    #: element is engaged in the sample's gear (or no loss was computed)
    element_slip: np.ndarray | None = None
    #: bool: the gear is held only by overrunning one-way clutches (exact solver: no torque
    #: transmitted; :class:`~gearloss_core.evaluation.powerflow.PowerFlowResult` ``freewheeling``); False where
    #: not known (table samples)
    freewheeling: np.ndarray | None = None
    status: np.ndarray | None = None  #: uint8 validity Status per sample (maps; else None)
    reason: np.ndarray | None = None  #: status text per sample (maps; else None)
    min_power_for_efficiency: float = DEFAULT_MIN_POWER_FOR_EFFICIENCY  #: W

    def __len__(self) -> int:
        return self.gear.size

    @property
    def total_loss(self) -> np.ndarray:
        """Σ components, W."""
        return self.components.sum(axis=1)

    @property
    def input_power(self) -> np.ndarray:
        return self.input_speed * self.input_torque

    @property
    def output_power(self) -> np.ndarray:
        return self.output_speed * self.output_torque

    @property
    def efficiency(self) -> np.ndarray:
        """P_out/P_in in drive, P_in/P_out in coast; NaN where undefined (the rule of
        :func:`gearloss_core.gearbox.validity.efficiency`)."""
        return efficiency(self.input_power, self.output_power, self.min_power_for_efficiency)

    def component(self, name: str) -> np.ndarray:
        """One component (W) or indicator column by name."""
        i = self.layout.index(name)
        return (self.components if name in self.layout.components else self.indicators)[:, i]

    def stage_loss(self) -> np.ndarray:
        """(n, S) W: total loss of each stage."""
        return np.column_stack([self.components[:, cols].sum(axis=1)
                                for cols in self.layout.stage_columns])

    def _sum(self, keep) -> np.ndarray:
        return self.components[:, [i for i, c in enumerate(self.layout.components)
                                   if keep(c)]].sum(axis=1)

    def mesh_kind_w(self, stage: str, kinds, part: str) -> np.ndarray:
        """W: the ``part`` ("sliding" or "rolling") loss of all meshes of a stage whose kind is
        in ``kinds`` ("sun_planet", "planet_planet", "ring_planet"; a name or a tuple). A
        compound (Ravigneaux) stage has several meshes of one kind, keyed ``kind:a-b``
        (:func:`gearloss_core.gearbox.transmission_data.mesh_key`): all of them are summed."""
        kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
        return self.components[:, self.layout.mesh_kind_columns(stage, kinds, part)].sum(axis=1)

    @property
    def mesh_loss(self) -> np.ndarray:
        return self._sum(lambda c: not c.startswith(SPIN_PREFIX) and not c.endswith(".bearings"))

    @property
    def bearing_loss(self) -> np.ndarray:
        """Load-dependent planet-bearing losses, W."""
        return self._sum(lambda c: not c.startswith(SPIN_PREFIX) and c.endswith(".bearings"))

    @property
    def load_dependent_loss(self) -> np.ndarray:
        """Meshes and planet bearings (the paper's scope), W."""
        return self.components[:, :self.layout.n_load_dependent].sum(axis=1)

    @property
    def load_independent_loss(self) -> np.ndarray:
        """Open-clutch/brake drag, bearing no-load drag and seals, W (0 in the load-dependent
        scope)."""
        return self.components[:, self.layout.n_load_dependent:].sum(axis=1)

    def _spin_kind(self, kind: str) -> np.ndarray:
        return self.components[:, self.layout.spin_kind_columns(kind)].sum(axis=1)

    @property
    def clutch_drag_loss(self) -> np.ndarray:
        """Drag of the open clutches and brakes, W."""
        return self._spin_kind("clutch_drag")

    @property
    def bearing_no_load_loss(self) -> np.ndarray:
        """Palmgren M0 of planet and support bearings, W."""
        return self._spin_kind("bearing_no_load")

    @property
    def seal_loss(self) -> np.ndarray:
        return self._spin_kind("seal")

    @property
    def element_loss(self) -> np.ndarray:
        """(n, E) W: drag loss of each shift element of ``layout.open_elements``."""
        cols = [self.layout.index(f"{SPIN_PREFIX}elements.{e}") for e in self.layout.open_elements]
        return self.components[:, cols]

    @property
    def element_drag(self) -> np.ndarray:
        """(n, E) N·m: drag torque (magnitude) of each shift element, loss / |slip|; NaN where
        it is engaged, 0 where it does not slip."""
        assert self.element_slip is not None   # set by every evaluator
        slip = np.abs(self.element_slip)
        moving = slip > 0
        # NaN (engaged) stays NaN, 0 where it does not slip; loss / |slip| where it slips
        drag = np.where(np.isnan(slip), np.nan, 0.0)
        np.divide(self.element_loss, slip, out=drag, where=moving)
        return drag

    def open_elements(self, i: int) -> list[str]:
        """The open shift elements (with drag data) of sample i, in layout order."""
        slip = self.element_slip
        assert slip is not None   # set by every evaluator
        return [e for k, e in enumerate(self.layout.open_elements) if not np.isnan(slip[i, k])]


@dataclass
class PointLosses:
    """Losses of one sample (:meth:`TableEvaluator.evaluate_point`), SI; columns as in
    :class:`SampleLosses`."""

    components: np.ndarray  #: (C,) W
    indicators: np.ndarray  #: (I,)
    output_speed: float
    output_torque: float
    loaded: np.ndarray  #: (S,) bool, read-only (shared by the points of a gear)
    carrier_speed: np.ndarray  #: (S,) rad/s
    planet_speed: np.ndarray  #: (S,) rad/s
    evaluator: str
    converged: bool
    element_slip: np.ndarray | None = None  #: (E,) rad/s, as in SampleLosses (NaN: engaged)

    @property
    def total_loss(self) -> float:
        return float(self.components.sum())


def balanced_output(input_speed, input_torque, total_loss, ratio):
    """(output speed ω_I/i, rad/s; output torque, N·m) from the energy balance
    P_out = ω_I T_I − Σ P_c, exact by construction (the table evaluator's output); at
    standstill no power flows and the lossless torque ratio T_out = i T_I holds. Arrays or
    floats."""
    w_out = np.divide(input_speed, ratio)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_out = np.where(w_out != 0, (np.multiply(input_speed, input_torque) - total_loss)
                         / np.where(w_out != 0, w_out, 1.0), np.multiply(input_torque, ratio))
    return w_out, t_out


def _empty(layout: ComponentLayout, loss_model: str, gears, w, t, temp) -> SampleLosses:
    n, s = gears.size, len(layout.stages)
    nan = np.full(n, np.nan)
    return SampleLosses(
        layout=layout, loss_model=loss_model, gear=gears, input_speed=w, input_torque=t,
        oil_temperature_c=temp, output_speed=nan.copy(), output_torque=nan.copy(),
        components=np.full((n, len(layout.components)), np.nan),
        indicators=np.full((n, len(layout.indicators)), np.nan),
        loaded=np.zeros((n, s), dtype=bool), carrier_speed=np.full((n, s), np.nan),
        planet_speed=np.full((n, s), np.nan), valid=np.zeros(n, dtype=bool),
        converged=np.zeros(n, dtype=bool), iterations=np.zeros(n, dtype=int),
        residual=nan.copy(), evaluator=np.full(n, "", dtype="<U5"),
        element_slip=np.full((n, len(layout.open_elements)), np.nan),
        freewheeling=np.zeros(n, dtype=bool))


def _samples(gears, input_speeds, input_torques, oil_temperatures_c, valid, known_gears):
    gears = np.asarray(gears, dtype=int).ravel()
    # copies: the evaluators write into them (the solver's input torque, e.g. freewheeling)
    w = np.array(input_speeds, dtype=float).ravel()
    t = np.array(input_torques, dtype=float).ravel()
    temp = np.array(np.broadcast_to(np.asarray(oil_temperatures_c, dtype=float), gears.shape))
    ok = np.ones(gears.shape, dtype=bool) if valid is None else np.asarray(valid, bool).copy()
    ok &= np.isfinite(w) & np.isfinite(t) & np.isfinite(temp)
    # sample gears are numbers; named ranges (M1, L) of the file are not addressed by them (and
    # a mixed list would make np.isin compare strings and match nothing)
    numbered = [g for g in known_gears if isinstance(g, int)]
    ok &= is_one_of(gears, numbered)
    return gears, w, t, temp, ok


class ExactEvaluator:
    """The converged power flow with losses (:meth:`GearTrain.solve`) per sample: the
    reference for ``solve``, ``validate`` and ``calibrate``. Caches one GearTrain per gear."""

    name = EXACT

    def __init__(self, transmission: Transmission, loss_model: LossModel, *,
                 torque_tolerance: float = DEFAULT_TORQUE_TOLERANCE,
                 max_iterations: int = DEFAULT_MAX_ITERATIONS,
                 unloaded_stage_bearing_loss: bool = False,
                 loss_allocation: str = DEFAULT_LOSS_ALLOCATION,
                 spin_loss_model: SpinLossModel | None = None):
        self.transmission, self.loss_model = transmission, loss_model
        self.torque_tolerance, self.max_iterations = torque_tolerance, max_iterations
        self.unloaded_stage_bearing_loss = unloaded_stage_bearing_loss
        self.loss_allocation, self.spin_loss_model = loss_allocation, spin_loss_model
        self.layout = ComponentLayout.of(transmission, spin=spin_loss_model is not None)
        self._trains: dict[int | str, GearTrain] = {}
        #: the transmission's numbered gears, once (the property sorts them on every call)
        self._numbered_gears = list(transmission.numbered_gears)

    def train(self, gear: int | str) -> GearTrain:
        """The cached :class:`GearTrain` of a gear."""
        if gear not in self._trains:
            self._trains[gear] = GearTrain(self.transmission, gear)
        return self._trains[gear]

    def solve(self, gear: int, input_speed, input_torque=None, *, output_torque=None,
              oil_temperature_c=90.0, raise_on_nonconvergence: bool = True) -> PowerFlowResult:
        return self.train(gear).solve(
            input_speed, input_torque, output_torque=output_torque,
            oil_temperature_c=oil_temperature_c, loss_model=self.loss_model,
            torque_tolerance=self.torque_tolerance, max_iterations=self.max_iterations,
            raise_on_nonconvergence=raise_on_nonconvergence,
            unloaded_stage_bearing_loss=self.unloaded_stage_bearing_loss,
            loss_allocation=self.loss_allocation, spin_loss_model=self.spin_loss_model)

    def spin_columns(self, gear: int, input_speed, input_torque, oil_temperature_c):
        """(load-independent components (n, C_spin) W, element slips (n, E) rad/s) of one
        gear at these points, evaluated directly (:meth:`GearTrain.spin_losses`); empty
        columns in the load-dependent scope."""
        n = np.size(input_speed)
        spin = (self.train(gear).spin_losses(
            self.spin_loss_model, input_speed, input_torque, oil_temperature_c,
            self.loss_model, self.unloaded_stage_bearing_loss)
            if self.spin_loss_model is not None else None)
        return self.layout.spin_columns(spin, n), self.layout.element_slips(spin, n)

    def fill(self, out: SampleLosses, idx: np.ndarray, res: PowerFlowResult) -> None:
        """Write a PowerFlowResult of the samples idx into ``out``."""
        comps, inds = self.layout.columns(res)
        out.components[idx], out.indicators[idx] = comps, inds
        out.output_speed[idx], out.output_torque[idx] = res.output_speed, res.output_torque
        # the solver's input torque: the given one, or 0 where the gear freewheels (no torque
        # can be transmitted), so that P_in - P_out = sum of the components holds per sample
        out.input_torque[idx] = res.input_torque
        assert out.freewheeling is not None   # allocated with the samples
        out.freewheeling[idx] = (res.freewheeling if res.freewheeling is not None
                                 else False)
        out.loaded[idx] = np.column_stack([st.loaded for st in res.stages])
        out.carrier_speed[idx] = np.column_stack([st.carrier_speed for st in res.stages])
        out.planet_speed[idx] = np.column_stack([st.planet_speed for st in res.stages])
        out.converged[idx], out.residual[idx] = res.converged, res.residual
        out.iterations[idx] = res.point_iterations
        assert out.element_slip is not None   # allocated with the samples
        out.element_slip[idx] = self.layout.element_slips(res.spin, len(res))
        out.valid[idx] = True
        out.evaluator[idx] = EXACT

    def evaluate_point(self, gear: int, input_speed: float, input_torque: float,
                       oil_temperature_c: float) -> "PointLosses":
        """One sample (same interface as :meth:`TableEvaluator.evaluate_point`). Raises
        ValueError for an unknown gear."""
        gear = int(gear)
        if gear not in self.transmission.gears:
            raise ValueError(f"unknown gear {gear}")
        one = self.evaluate([gear], [float(input_speed)], [float(input_torque)],
                            [float(oil_temperature_c)])
        assert one.element_slip is not None
        return PointLosses(one.components[0], one.indicators[0], float(one.output_speed[0]),
                           float(one.output_torque[0]), one.loaded[0], one.carrier_speed[0],
                           one.planet_speed[0], EXACT, bool(one.converged[0]),
                           one.element_slip[0])

    def evaluate(self, gears, input_speeds, input_torques, oil_temperatures_c,
                 valid=None) -> SampleLosses:
        """Losses of a sample series (arrays, or scalars broadcast): grouped by gear, each
        group one vectorised solve; points that do not converge keep their result with
        ``converged`` False."""
        gears, w, t, temp, ok = _samples(gears, input_speeds, input_torques, oil_temperatures_c,
                                         valid, self._numbered_gears)
        out = _empty(self.layout, self.loss_model.name, gears, w, t, temp)
        for g in np.unique(gears[ok]):
            idx = np.flatnonzero(ok & (gears == g))
            self.fill(out, idx, self.solve(int(g), w[idx], t[idx], oil_temperature_c=temp[idx],
                                           raise_on_nonconvergence=False))
        return out


class SpinPlan:
    """The load-independent columns of one gear and load case (sign of the input torque, or
    zero torque) as functions of the input speed ω_I and the oil temperature, for the table
    evaluator.

    Within a gear every relative speed is c ω_I with a constant c, and which planet bearings
    get Palmgren M0 depends only on which stages the lossless flow loads (the case;
    :mod:`gearloss_core.losses.spinloss`). The plan takes c, the parts that lose and their data from
    one exact evaluation at ω_I = 1 rad/s (:meth:`GearTrain.spin_losses`, the solver's code
    path: the same parts, the same idle-shaft rule) and evaluates

    - open elements: P = (τ_e/ω_I) ω_I |c_e ω_I|, τ_e/ω_I from the gear's
      :class:`~gearloss_core.evaluation.losstable.ElementDragTable`;
    - planet and support bearings: P = z_p M0(ν, n) |c ω_I|, n = |c ω_I| in rpm, Palmgren's
      M0 = 1e-7 f0 (ν n)^(2/3) d_m³ for ν n ≥ 2000 (ν in mm²/s), 160e-7 f0 d_m³ below
      (N·mm, d_m in mm; :func:`gearloss_core.physics.bearing.palmgren_moments`; A. Palmgren, *Ball and
      Roller Bearing Engineering*, 3rd ed. (1959)), z_p the planets of the stage (1 for a
      support bearing);
    - seals: P = τ_s |c ω_I| (constant friction torque).

    One point costs a few float operations per part (:meth:`point`); :meth:`evaluate` is the
    same on arrays.
    """

    def __init__(self, exact: ExactEvaluator, gear: int, case: int,
                 drag: ElementDragTable | None):
        model = exact.spin_loss_model
        assert model is not None   # only built in scope "total"
        train = exact.train(gear)
        tr = exact.transmission
        ref = train.spin_losses(model, 1.0, float(case), 90.0, exact.loss_model,
                                exact.unloaded_stage_bearing_loss)
        layout = exact.layout
        self.n_columns = len(layout.spin_parts)
        self.drag = drag
        #: (column, |c|, element index in the drag table) of each open element that drags
        self.elements: list[tuple[int, float, int]] = []
        #: (column, |c|, planets (1: support bearing), Palmgren f0, d_m m) per bearing
        self.bearings: list[tuple[int, float, float, float, float]] = []
        self.seals: list[tuple[int, float, float]] = []  #: (column, |c|, τ_s)
        names = drag.elements if drag is not None else ()
        stages = {key: st for st, _, key in model.gear_parts(tr, train.engaged)[1]}
        support = {b.name: b for b in tr.support_bearings}
        for k, (group, name) in enumerate(layout.spin_parts):
            part = getattr(ref, group).get(name)
            if part is None or not part.torque[0] > 0.0:
                continue  # engaged element, M0 not added in this case, no slip, idle shaft
            c = abs(float(part.relative_speed[0]))
            if group == "elements":
                if name not in names:
                    raise ValueError(f"the drag table of gear {gear} has no element {name!r}")
                self.elements.append((k, c, names.index(name)))
            elif group == "seals":
                self.seals.append((k, c, float(part.torque[0])))
            else:
                if group == "planet_bearings":
                    d_m, f0 = stages[name].bearing.pitch_diameter, model.planet_bearing_f0
                else:
                    d_m, f0 = support[name].pitch_diameter, support[name].f0
                self.bearings.append((k, c, float(part.branches), float(f0), float(d_m)))
        #: (E,) rad/s per unit input speed: the element slips (NaN where engaged)
        self.slip = np.full(len(layout.open_elements), np.nan)
        for k, e in enumerate(layout.open_elements):
            part = ref.elements.get(e)
            if part is not None:
                self.slip[k] = float(part.relative_speed[0])

    def point(self, speed: float, nu_cst: float, z: float) -> tuple[list[float], np.ndarray]:
        """(spin columns (C_spin,) W as a list, element slips (E,) rad/s) at one point: ω_I
        rad/s, ν mm²/s and ln η0 of the oil (floats)."""
        cols = [0.0] * self.n_columns
        if self.elements:
            assert self.drag is not None
            per_speed = self.drag.point(speed, z)
            for k, c, e in self.elements:
                cols[k] = per_speed[e] * speed * (c * speed)
        for k, c, mult, f0, d_m in self.bearings:
            w = c * speed
            if w > 0.0:   # M0 N·mm -> N·m
                m0 = 1e-3 * brg.palmgren_m0_point(nu_cst * (w / RPM), f0, d_m * 1e3)
                cols[k] = mult * m0 * w
        for k, c, tau in self.seals:
            cols[k] = tau * c * speed
        return cols, self.slip * speed

    def evaluate(self, speed: np.ndarray, nu_cst: np.ndarray, z: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`point` on arrays (n,): (n, C_spin) W and (n, E) rad/s."""
        cols = np.zeros((speed.size, self.n_columns))
        if self.elements:
            assert self.drag is not None
            per_speed = self.drag.evaluate(speed, z)
            for k, c, e in self.elements:
                cols[:, k] = per_speed[:, e] * speed * (c * speed)
        for k, c, mult, f0, d_m in self.bearings:
            w = c * speed
            m0, _ = brg.palmgren_moments(0.0, w / RPM, nu_cst, d_m * 1e3, f0=f0)  # N·mm, 0 at rest
            cols[:, k] = mult * 1e-3 * m0 * w
        for k, c, tau in self.seals:
            cols[:, k] = tau * c * speed
        return cols, speed[:, None] * self.slip


class TableEvaluator:
    """Losses from a :class:`~gearloss_core.evaluation.losstable.LossTable` where it covers the sample,
    from the exact solver elsewhere (or everywhere if ``table`` is None: a configuration
    without a table, e.g. overridden roughness)."""

    name = TABLE

    def __init__(self, exact: ExactEvaluator, table: LossTable | None):
        self.exact, self.table = exact, table
        self.transmission, self.loss_model, self.layout = (exact.transmission, exact.loss_model,
                                                           exact.layout)
        self._kinematics: dict[tuple[int, int], tuple] = {}
        self._plans: dict[tuple[int, int], SpinPlan | None] = {}
        self._oil: dict[float, tuple[float, float]] = {}
        self._stacked: dict[tuple[int, int], tuple] = {}
        self._numbered_gears = exact._numbered_gears
        #: speeds the drag tabulation covers (besides 0), rad/s
        self._drag_speed_range = ((table.domain.min_input_speed, table.domain.max_input_speed)
                                  if table is not None else (math.inf, -math.inf))

    def spin_plan(self, gear: int, case: int) -> SpinPlan | None:
        """The :class:`SpinPlan` of a gear and case (sign of the input torque, 0 for zero
        torque), cached; None where the table has no drag tabulation for the gear's open
        elements (then :meth:`ExactEvaluator.spin_columns` answers)."""
        key = (gear, case)
        if key not in self._plans:
            plan = None
            spin = self.exact.spin_loss_model
            if spin is not None and self.table is not None:
                engaged = set(self.transmission.gears[gear])
                has_open = any(el.drag is not None and n not in engaged
                               for n, el in self.transmission.shift_elements.items())
                drag = self.table.drag.get(gear)
                if drag is not None or not has_open:
                    plan = SpinPlan(self.exact, gear, case, drag)
            self._plans[key] = plan
        return self._plans[key]

    def _oil_state(self, oil_temperature_c: float) -> tuple[float, float]:
        """(ν mm²/s, ln η0 Pa·s) of the spin-loss model's oil at one temperature, memoised per
        value (a live stream repeats its oil temperature)."""
        hit = self._oil.get(oil_temperature_c)
        if hit is None:
            lub = self.exact.spin_loss_model.lubricant   # type: ignore[union-attr]
            if len(self._oil) > 4096:
                self._oil.clear()
            hit = self._oil[oil_temperature_c] = (
                float(lub.kinematic_viscosity(oil_temperature_c)) * 1e6,
                math.log(float(lub.dynamic_viscosity(oil_temperature_c))))
        return hit

    def _spin_in_range(self, speed) -> np.ndarray | bool:
        """Where the drag tabulation covers the speed (0 or inside the table domain)."""
        d = self.table.domain   # type: ignore[union-attr]
        return (speed == 0.0) | ((speed >= d.min_input_speed) & (speed <= d.max_input_speed))

    def _gear_kinematics(self, gear: int, sign: int):
        """(ratio, loaded stages (S,), carrier and planet speeds per unit input speed (S,)) of a
        gear and sign of the input power, from one lossless solve (cached)."""
        key = (gear, sign)
        if key not in self._kinematics:
            res = self.exact.train(gear).solve(1.0, float(sign))
            self._kinematics[key] = (res.ratio, np.array([st.loaded[0] for st in res.stages]),
                                     np.array([st.carrier_speed[0] for st in res.stages]),
                                     np.array([st.planet_speed[0] for st in res.stages]))
        return self._kinematics[key]

    def evaluate_point(self, gear: int, input_speed: float, input_torque: float,
                       oil_temperature_c: float) -> "PointLosses":
        """One sample (the live path of a node that answers sample by sample): the table if it
        covers the point, else the exact solver. Raises ValueError for an unknown gear."""
        gear = int(gear)
        if gear not in self.transmission.gears:
            raise ValueError(f"unknown gear {gear}")
        w, t = float(input_speed), float(input_torque)
        point = self._table_point(gear, w, t, float(oil_temperature_c))
        return point if point is not None else self.exact.evaluate_point(gear, w, t,
                                                                          oil_temperature_c)

    def _table_point(self, gear: int, w: float, t: float, c: float) -> PointLosses | None:
        """:meth:`evaluate_point` from the table (floats; a known gear), None where the table
        does not cover the point."""
        hit = (self.table.interpolate_point(gear, w, t, c) if self.table is not None
               else None)
        if hit is None:
            return None
        load_dependent, inds = hit
        if self.exact.spin_loss_model is None:  # the load-dependent scope: no spin columns
            comps, slip = load_dependent, _NONE
        else:
            lo, hi = self._drag_speed_range
            plan = None
            if w == 0.0 or lo <= w <= hi:
                case = (t > 0.0) - (t < 0.0)
                plan = self._plans[(gear, case)] if (gear, case) in self._plans else \
                    self.spin_plan(gear, case)
            if plan is not None:
                spin, slip = plan.point(w, *self._oil_state(c))
            else:
                spins, slips = self.exact.spin_columns(gear, w, t, c)
                spin, slip = spins[0], slips[0]
            comps = np.empty(len(self.layout.components))
            n_ld = load_dependent.size
            comps[:n_ld], comps[n_ld:] = load_dependent, spin
        ratio, (loaded, at_rest), unit_speeds = self._point_kinematics(gear,
                                                                      1 if t >= 0 else -1)
        w_out = w / ratio
        # the energy balance P_out = P_in − Σ P_c (balanced_output, here on floats)
        t_out = (w * t - sum(comps.tolist())) / w_out if w_out != 0 else t * ratio
        speeds = w * unit_speeds   # carrier and planet speeds of every stage
        return PointLosses(comps, inds, w_out, t_out, loaded if w != 0 and t != 0 else at_rest,
                           speeds[0], speeds[1], TABLE, True, slip)

    def _point_kinematics(self, gear: int, sign: int):
        """:meth:`_gear_kinematics` for the one-point path, cached: the ratio, the loaded
        stages when power flows and at rest (read-only (S,) arrays that every point of the gear
        shares), carrier and planet speeds per unit input speed stacked (2, S) (one product per
        point)."""
        key = (gear, sign)
        hit = self._stacked.get(key)
        if hit is None:
            ratio, loaded, wc, wp = self._gear_kinematics(gear, sign)
            flows, rest = loaded.copy(), np.zeros_like(loaded)
            flows.flags.writeable = rest.flags.writeable = False
            hit = self._stacked[key] = (ratio, (flows, rest), np.vstack([wc, wp]))
        return hit

    def evaluate(self, gears, input_speeds, input_torques, oil_temperatures_c,
                 valid=None) -> SampleLosses:
        gears, w, t, temp, ok = _samples(gears, input_speeds, input_torques, oil_temperatures_c,
                                         valid, self._numbered_gears)
        out = _empty(self.layout, self.loss_model.name, gears, w, t, temp)
        by_point = np.zeros(gears.size, dtype=bool)  # answered by the one-point path
        if gears.size <= SMALL_BATCH and self.table is not None:
            # a live node's batch of one: the one-point path, no array set-up per component
            for i in np.flatnonzero(ok):
                point = self._table_point(int(gears[i]), float(w[i]), float(t[i]),
                                          float(temp[i]))
                if point is not None:
                    self._fill_point(out, int(i), point)
                    by_point[i] = True
        todo = ok & ~by_point
        for g in (np.unique(gears[todo]) if todo.any() else ()):
            g = int(g)
            idx = np.flatnonzero(todo & (gears == g))
            covered = (self.table.covers(g, w[idx], t[idx], temp[idx]) if self.table is not None
                       else np.zeros(idx.size, dtype=bool))
            rest = idx[~covered]
            if rest.size:
                self.exact.fill(out, rest, self.exact.solve(
                    g, w[rest], t[rest], oil_temperature_c=temp[rest],
                    raise_on_nonconvergence=False))
            here = idx[covered]
            if here.size:
                self._fill_table(out, g, here)
        return out

    @staticmethod
    def _fill_point(out: SampleLosses, i: int, p: PointLosses) -> None:
        """Write a table point (:meth:`_table_point`) into row i of ``out``."""
        assert out.element_slip is not None   # allocated with the samples
        out.components[i], out.indicators[i] = p.components, p.indicators
        out.output_speed[i], out.output_torque[i] = p.output_speed, p.output_torque
        out.loaded[i], out.carrier_speed[i], out.planet_speed[i] = (p.loaded, p.carrier_speed,
                                                                    p.planet_speed)
        if p.element_slip is not None and p.element_slip.size:
            out.element_slip[i] = p.element_slip
        out.valid[i] = out.converged[i] = True
        out.iterations[i], out.residual[i] = 0, 0.0
        out.evaluator[i] = TABLE

    def _fill_table(self, out: SampleLosses, gear: int, idx: np.ndarray) -> None:
        w, t = out.input_speed[idx], out.input_torque[idx]
        assert self.table is not None and out.element_slip is not None   # callers checked
        temp = out.oil_temperature_c[idx]
        load_dependent, inds = self.table.interpolate(gear, w, t, temp)
        # load-independent parts: the drag tabulation and closed forms (SpinPlan) per case,
        # the exact evaluation where there is none
        spin = np.zeros((idx.size, len(self.layout.spin_parts)))
        slip = np.full((idx.size, len(self.layout.open_elements)), np.nan)
        case = np.sign(t).astype(int)
        in_range = np.asarray(self._spin_in_range(w), dtype=bool)
        rest = ~in_range
        for k in (1, -1, 0):
            sel = in_range & (case == k)
            if not sel.any():
                continue
            plan = self.spin_plan(gear, k)
            if plan is None:
                rest |= sel
                continue
            lub = self.exact.spin_loss_model.lubricant   # type: ignore[union-attr]
            tc = temp[sel]
            spin[sel], slip[sel] = plan.evaluate(w[sel], lub.kinematic_viscosity(tc) * 1e6,
                                                 np.log(lub.dynamic_viscosity(tc)))
        if rest.any():
            spin[rest], slip[rest] = self.exact.spin_columns(gear, w[rest], t[rest], temp[rest])
        out.element_slip[idx] = slip
        comps = np.hstack([load_dependent, spin])
        out.components[idx], out.indicators[idx] = comps, inds
        for sign in (1, -1):
            sel = (t >= 0) if sign > 0 else (t < 0)
            if not sel.any():
                continue
            ratio, loaded, wc, wp = self._gear_kinematics(gear, sign)
            ws = w[sel]
            out.loaded[idx[sel]] = loaded & (ws != 0)[:, None] & (t[sel] != 0)[:, None]
            out.carrier_speed[idx[sel]] = ws[:, None] * wc
            out.planet_speed[idx[sel]] = ws[:, None] * wp
            out.output_speed[idx[sel]], out.output_torque[idx[sel]] = balanced_output(
                ws, t[sel], comps[sel].sum(axis=1), ratio)
        out.valid[idx] = True
        out.converged[idx] = True
        out.iterations[idx] = 0
        out.residual[idx] = 0.0
        out.evaluator[idx] = TABLE
