"""Tabulated loss surfaces: one table per gear and torque sign, built from the exact solver.

The exact power-flow solve (:mod:`gearloss_core.evaluation.powerflow`) costs about a millisecond per
operating point; a live monitor and a drive-cycle analysis need microseconds. Within one gear
and one sign of the input torque the loaded stages and the driving gears do not change (the
paper's assumption (i), see :meth:`~gearloss_core.evaluation.powerflow.GearTrain.solve`), and every loss
component is a smooth function of three quantities. The nodes lie on

- x = √ω_I (input speed, rad/s),
- y = √|T_I| (input torque, N·m),
- z = ln η0(T_oil) (the lubricant's inlet viscosity, Pa·s; the EHL laws are power laws of η0,
  which makes this axis far more linear than the temperature itself).

The table stores ln(τ_c) of each component c's loss torque τ_c = P_c/ω_I (referred to the input)
at the nodes of a grid and interpolates it trilinearly in the coordinates (√ω_I, ln |T_I|,
ln η0) (:attr:`GearTable.coordinates`); P_c = ω_I exp(ln τ_c). The torque coordinate is
logarithmic because the losses are close to power laws of the load (sliding ∝ μ T, rolling
almost load independent): ln τ_c is then close to linear in ln |T_I|, whereas in √|T_I| it
carries the curvature of ln T, concave, and a linear interpolation of a concave function lies
below it everywhere in the cell. That systematic bias does not average out over a drive cycle:
interpolated in √|T_I|, the cold urban bag's RS4 sun–planet sliding energy was 0.63 % low
(0.41 % of it from the torque axis, 0.18 % from speed and 0.13 % from ln η0, measured by
interpolating the exact solution along one axis at a time); in ln |T_I| it is 0.39 % low. The
speed coordinate stays √ω_I: in ln ω_I the speed axis' share grew (0.18 % → 0.25 %; the friction
coefficient's fall with the film's growth is concave in ln ω). The speed and torque axes are
graded: geometric near their lower limit, uniform in √ above (see :func:`graded_nodes`).
Besides the 20 losses (per stage: sliding and rolling of each mesh kind,
planet bearings) the table holds the indicators the ROS message reports (minimum film parameter
and mean friction coefficient per mesh kind, bearing radial load and film parameter), also in ln.

Scope and load-independent losses. A table is built in its model's scope and loss-torque
allocation (both in the cache key): in scope "total" the drag torques of the open clutches and
brakes, bearing no-load drag and seals enter the power flow and change the mesh loads, so the
load-dependent components tabulated are those of the total-scope solve. The load-independent
(spin) losses are *not* components of the 3D table: they depend on the input speed and the oil
temperature only (not on the torque within a gear and torque sign), and open-clutch drag has
kinks that no fixed grid interpolates within the accuracy bounds — the peak where centrifugal
pumping starts to empty the gap, and the flooded/dry transition where the drag falls from
hundreds of W to the air shear within a few rpm or K (measured: a 3D table with them as
components, default grid, was off by up to 13× the point's total loss in direct drive).

Evaluating them exactly per point (:meth:`gearloss_core.evaluation.powerflow.GearTrain.spin_losses`)
cost about 0.5 ms, nearly all of it the open-clutch film-temperature solve (Newton and
bisection, :meth:`gearloss_core.losses.spinloss.SpinLossModel.open_elements_drag`), 25× the
interpolation. Since table format 2 the open elements' drag is therefore tabulated per gear
over (ω_I, T_oil) in a coordinate aligned to the kinks (:class:`ElementDragTable`): the two
regime boundary speeds of every open element (gap full → partly wetted, partly wetted → dry)
are found on the exact model at each temperature node, the nodes of each regime lie between
its boundaries, and a query interpolates the boundaries (cubic in ln η0) and then the drag
within its regime, so no cell straddles a kink. Measured against the exact model at points
concentrated within 0.01–1 % of the boundary speeds (tests/test_losstable.py,
``test_element_drag_table_near_the_regime_boundaries``): ≤ 1 W and ≤ 1 % of the element's
drag above 1 W. The other spin parts — Palmgren M0 of the planet bearings of unloaded stages
and of support bearings, seals — are closed forms in ω_I and ν(T_oil); the table evaluator
(:class:`gearloss_core.evaluation.evaluators.TableEvaluator`) evaluates them exactly per point and adds
both to the interpolated load-dependent components. A table without drag tabulation (the
load-dependent scope) leaves the spin losses to the exact evaluation, as before.

Exactness where it matters:

- zero input speed or zero input torque: no contact is loaded, the loss is exactly 0 (as in the
  exact solver);
- energy balance: the output torque follows from P_out = P_in − Σ P_c, and the total is the sum
  of the interpolated components, so P_in − P_out = Σ losses to round-off.

Outside the table's :class:`TableDomain` (speed, torque, oil temperature) the exact solver
answers (:class:`gearloss_core.evaluation.evaluators.TableEvaluator`).

Grid resolution (``DEFAULT_GRID``) was chosen by the convergence study in
``scripts/table_convergence.py`` (its docstring states the numbers).
"""

from __future__ import annotations

import bisect
import json
import math
import os
import signal
import sys
import time
from dataclasses import asdict, dataclass
from functools import cached_property, lru_cache
from typing import Any, cast

import numpy as np

from ..gearbox.lubricant import Lubricant
from ..gearbox.transmission_data import Transmission, gear_label, mesh_key

from ..units import RPM

#: Format version of the stored tables (bumped when the file layout changes). 2: the open-element
#: drag tabulation (:class:`ElementDragTable`) per gear.
TABLE_FORMAT = 2


@dataclass(frozen=True)
class TableDomain:
    """The operating range a loss table covers (SI; °C for the oil).

    Defaults (assumptions; the bundled 8-speed file states no limits): input speed up to
    7000 rpm (a passenger-car petrol engine's speed limit), input torque up to 500 N·m in drive
    and in coast (the paper's largest operating point is 450 N·m), oil from 20 °C (ambient cold
    start, as in the bundled drive cycles) to 120 °C (a hot ATF). The lower limits of speed and torque are the smallest values the
    table interpolates: between zero and them the exact solver answers (at exactly zero the loss
    is zero).

    Use :func:`table_domain` to derive one from a transmission's operating limits.
    """

    max_input_speed: float = 7000.0 * RPM  #: rad/s
    max_drive_torque: float = 500.0  #: N·m, largest positive input torque
    max_coast_torque: float = 500.0  #: N·m, largest |negative input torque|
    min_oil_temperature_c: float = 20.0
    max_oil_temperature_c: float = 120.0
    min_input_speed: float = 1.0 * RPM  #: rad/s, smallest |speed| interpolated
    min_input_torque: float = 0.05  #: N·m, smallest |torque| interpolated

    def __post_init__(self):
        for name in ("max_input_speed", "max_drive_torque", "max_coast_torque",
                     "min_input_speed", "min_input_torque"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"TableDomain.{name} must be positive and finite, got {v}")
        if not self.min_input_speed < self.max_input_speed:
            raise ValueError("TableDomain: min_input_speed must be below max_input_speed")
        if not self.min_input_torque < min(self.max_drive_torque, self.max_coast_torque):
            raise ValueError("TableDomain: min_input_torque must be below the torque limits")
        if not self.min_oil_temperature_c < self.max_oil_temperature_c:
            raise ValueError("TableDomain: min_oil_temperature_c must be below "
                             "max_oil_temperature_c")


def table_domain(max_input_speed: float | None = None, max_input_torque: float | None = None,
                 min_oil_temperature_c: float | None = None,
                 max_oil_temperature_c: float | None = None, **kw) -> TableDomain:
    """The table domain for a transmission's operating limits (rad/s, N·m, °C); ``None`` keeps
    the :class:`TableDomain` default. ``max_input_torque`` applies to drive and coast.

    This is the one place where limits become a table domain: pass the fields of the
    transmission's operating limits here.
    """
    d = TableDomain()
    vals = dict(max_input_speed=max_input_speed, max_drive_torque=max_input_torque,
                max_coast_torque=max_input_torque, min_oil_temperature_c=min_oil_temperature_c,
                max_oil_temperature_c=max_oil_temperature_c, **kw)
    return TableDomain(**{**asdict(d), **{k: float(v) for k, v in vals.items() if v is not None}})


@dataclass(frozen=True)
class TableGrid:
    """Node counts of the table axes.

    ``speed_nodes``/``torque_nodes``: uniform nodes in √ over [0, √max]; below the knee where
    the uniform step equals ``grading`` × the node value the nodes are geometric with ratio
    1 + ``grading`` down to the lower limit (:func:`graded_nodes`). ``temperature_nodes``:
    uniform in ln η0 over the oil temperature range.
    """

    speed_nodes: int = 20
    torque_nodes: int = 20
    temperature_nodes: int = 13
    grading: float = 0.15
    #: Open-element drag (:class:`ElementDragTable`): nodes uniform in ln η0 over the oil
    #: temperature range, and per regime (gap full, partly wetted, dry) nodes uniform in ln ω_I
    #: between its boundary speeds.
    drag_temperature_nodes: int = 61
    drag_full_nodes: int = 25
    drag_partial_nodes: int = 65
    drag_dry_nodes: int = 3


#: Resolution from the convergence study (scripts/table_convergence.py).
DEFAULT_GRID = TableGrid()


def graded_nodes(lower: float, upper: float, uniform: int, grading: float) -> np.ndarray:
    """Nodes in √ coordinates from √lower to √upper: ``uniform`` equal steps of √upper/uniform
    above the knee s_k = step/grading, geometric (ratio 1 + grading) from √lower up to it."""
    s_lo, s_hi = math.sqrt(lower), math.sqrt(upper)
    step = s_hi / uniform
    knee = step / grading
    if knee <= s_lo:
        n = max(int(math.ceil((s_hi - s_lo) / step)), 1)
        return np.linspace(s_lo, s_hi, n + 1)
    n_geo = max(int(math.ceil(math.log(knee / s_lo) / math.log1p(grading))), 1)
    geo = s_lo * (knee / s_lo) ** (np.arange(n_geo) / n_geo)
    n_uni = max(int(math.ceil((s_hi - knee) / step)), 1)
    return np.concatenate([geo, np.linspace(knee, s_hi, n_uni + 1)])


#: Groups of load-independent (spin) parts (:class:`gearloss_core.losses.spinloss.SpinLosses`) and the
#: loss kind each is reported under (message fields clutch_drag_loss, bearing_no_load_loss,
#: seal_loss).
SPIN_GROUPS = {"elements": "clutch_drag", "planet_bearings": "bearing_no_load",
               "support_bearings": "bearing_no_load", "seals": "seal"}
SPIN_PREFIX = "spin."


def spin_part_names(transmission) -> list[tuple[str, str]]:
    """(group, part name) of every load-independent part a transmission can have, in the order
    :meth:`gearloss_core.losses.spinloss.SpinLossModel.evaluate` creates them (shift elements with drag
    data — open or not, depending on the gear —, planet bearings per stage, support bearings,
    seals)."""
    out = [("elements", n) for n, el in transmission.shift_elements.items()
           if el.drag is not None]
    for st in transmission.stages:
        if st.bearing is None:
            continue
        for pm in st.pin_members:
            out.append(("planet_bearings",
                        st.name if len(st.pin_members) == 1 else f"{st.name}.{pm}"))
    out += [("support_bearings", b.name) for b in transmission.support_bearings]
    out += [("seals", x.name) for x in transmission.seals]
    return out


@dataclass(frozen=True)
class ComponentLayout:
    """Names of the loss components and indicators of a transmission, in a fixed order.

    Components (W): per stage, for each mesh kind ``"<stage>.<kind>.sliding"`` and
    ``".rolling"`` (all meshes of that kind), then ``"<stage>.bearings"`` (all planet bearings):
    the load-dependent losses. With ``spin`` (scope "total") the load-independent parts follow,
    ``"spin.<group>.<part>"`` (group: elements, planet_bearings, support_bearings, seals; see
    :data:`SPIN_GROUPS`); a shift element that is engaged in a gear has a zero column there.
    Indicators: ``"<stage>.<kind>.min_film_parameter"``, ``".mean_friction_coefficient"``,
    ``"<stage>.bearings.radial_load_n"``, ``"<stage>.bearings.min_film_parameter"``.
    """

    stages: tuple[str, ...]
    mesh_kinds: tuple[tuple[str, ...], ...]  #: per stage
    components: tuple[str, ...]
    indicators: tuple[str, ...]

    @classmethod
    def of(cls, transmission: Transmission, spin: bool = False) -> "ComponentLayout":
        comps, inds, kinds = [], [], []
        for st in transmission.stages:
            ks = tuple(mesh_key(st, m) for m in st.meshes)
            kinds.append(ks)
            for k in ks:
                comps += [f"{st.name}.{k}.sliding", f"{st.name}.{k}.rolling"]
                inds += [f"{st.name}.{k}.min_film_parameter",
                         f"{st.name}.{k}.mean_friction_coefficient"]
            comps.append(f"{st.name}.bearings")
            inds += [f"{st.name}.bearings.radial_load_n", f"{st.name}.bearings.min_film_parameter"]
        if spin:
            comps += [f"{SPIN_PREFIX}{g}.{n}" for g, n in spin_part_names(transmission)]
        return cls(tuple(st.name for st in transmission.stages), tuple(kinds), tuple(comps),
                   tuple(inds))

    def index(self, name: str) -> int:
        """Column of a component or indicator name in its array."""
        return self._columns[name]

    # Column selections are asked for every sample series (the node: every batch); they depend
    # on the layout only, so they are computed once per layout (lru_cache: layouts are few and
    # hashable) rather than by scanning the names again.
    @cached_property
    def _columns(self) -> dict[str, int]:
        return {**{n: i for i, n in enumerate(self.indicators)},
                **{n: i for i, n in enumerate(self.components)}}

    @lru_cache(maxsize=None)
    def mesh_kind_keys(self, stage: str, kinds: tuple[str, ...]) -> list[str]:
        """Keys (``kind`` or ``kind:a-b``) of every mesh of ``stage`` whose kind is in
        ``kinds`` (a compound stage has several meshes of one kind), in layout order."""
        return [k for k in self.mesh_kinds[self.stages.index(stage)]
                if k.split(":", 1)[0] in kinds]

    @lru_cache(maxsize=None)
    def mesh_kind_columns(self, stage: str, kinds: tuple[str, ...], part: str) -> list[int]:
        """Component columns of the ``part`` ("sliding", "rolling") of every mesh of ``stage``
        whose kind is in ``kinds`` (:meth:`mesh_kind_keys`)."""
        return [self.components.index(f"{stage}.{k}.{part}")
                for k in self.mesh_kind_keys(stage, kinds)]

    @cached_property
    def stage_columns(self) -> tuple[list[int], ...]:
        """Component columns of each stage (meshes and planet bearings), in stage order."""
        return tuple([i for i, c in enumerate(self.components) if c.split(".", 1)[0] == st]
                     for st in self.stages)

    @lru_cache(maxsize=None)
    def spin_kind_columns(self, kind: str) -> list[int]:
        """Component columns of the load-independent parts of a kind of :data:`SPIN_GROUPS`
        ("clutch_drag", "bearing_no_load", "seals")."""
        groups = {g for g, k in SPIN_GROUPS.items() if k == kind}
        return [i for i, c in enumerate(self.components) if c.startswith(SPIN_PREFIX)
                and c[len(SPIN_PREFIX):].split(".", 1)[0] in groups]

    # cached: a table point reads these for every sample (cached_property writes the instance
    # __dict__, which a frozen dataclass allows)
    @cached_property
    def spin_parts(self) -> tuple[tuple[str, str], ...]:
        """(group, part name) of the load-independent components, in column order."""
        return tuple(cast(tuple[str, str], tuple(c[len(SPIN_PREFIX):].split(".", 1)))
                     for c in self.components if c.startswith(SPIN_PREFIX))

    @cached_property
    def n_load_dependent(self) -> int:
        """The load-dependent components are the first columns."""
        return len(self.components) - len(self.spin_parts)

    @cached_property
    def open_elements(self) -> tuple[str, ...]:
        """Shift elements with drag data (columns of the element arrays of the evaluators)."""
        return tuple(n for g, n in self.spin_parts if g == "elements")

    def columns(self, result) -> tuple[np.ndarray, np.ndarray]:
        """(components (n, C) W, indicators (n, I)) of a PowerFlowResult."""
        comps, inds = [], []
        for st in result.stages:
            for k in self.mesh_kinds[self.stages.index(st.name)]:
                m = st.meshes[k]
                comps += [m.sliding_w, m.rolling_w]
                inds += [m.min_film_parameter, m.mean_friction_coefficient]
            comps.append(st.bearings_w)
            inds += [st.bearing_radial_load_n, st.bearing_min_film_parameter]
        return (np.column_stack(comps + [self.spin_columns(result.spin, len(result))]
                                ).astype(float), np.column_stack(inds).astype(float))

    def spin_columns(self, spin, n: int) -> np.ndarray:
        """(n, C_spin) W: the load-independent components of a
        :class:`~gearloss_core.losses.spinloss.SpinLosses` (None: none), zero for a part it does not
        have (an element engaged in the gear)."""
        out = np.zeros((n, len(self.spin_parts)))
        if spin is not None:
            for k, (group, name) in enumerate(self.spin_parts):
                part = getattr(spin, group).get(name)
                if part is not None:
                    out[:, k] = part.power_w
        return out

    def element_slips(self, spin, n: int) -> np.ndarray:
        """(n, E) rad/s: relative speed of each shift element of :attr:`open_elements` in a
        SpinLosses (NaN where the element is engaged, or without spin losses)."""
        out = np.full((n, len(self.open_elements)), np.nan)
        if spin is not None:
            for k, e in enumerate(self.open_elements):
                part = spin.elements.get(e)
                if part is not None:
                    out[:, k] = part.relative_speed
        return out


#: ln τ of a component that is exactly zero at a node where it is not zero elsewhere
#: (a floor: exp gives 1e-30 N·m, i.e. nothing).
_LN_FLOOR = math.log(1e-30)
#: ln τ of a component identically zero in a gear and sign, in the one-point layout
#: (:attr:`GearTable.flat_nodes`, float32): exp of it, weighted by any corner weights summing
#: to 1 (in float64), is 0.
_LN_ZERO = -3e38


@dataclass
class GearTable:
    """The nodes and values of one gear and torque sign."""

    gear: int
    sign: int  #: +1 drive (T_I > 0), −1 coast
    x: np.ndarray  #: √ω_I nodes
    y: np.ndarray  #: √|T_I| nodes
    z: np.ndarray  #: ln η0 nodes
    ln_loss_torque: np.ndarray  #: (nx, ny, nz, C) float32
    ln_indicator: np.ndarray  #: (nx, ny, nz, I) float32, NaN where not defined
    zero: np.ndarray  #: (C,) bool: component identically zero in this gear and sign
    nonconverged: int = 0  #: nodes whose exact solve did not converge (kept, flagged)

    @property
    def coordinates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Interpolation coordinates of the nodes: (ln ω_I, ln |T_I|, ln η0) (see the module
        docstring: the losses are close to power laws of speed, torque and viscosity, i.e.
        close to linear in these)."""
        coords = self.__dict__.get("_coordinates")
        if coords is None:
            coords = self._coordinates = (self.x, 2.0 * np.log(self.y), self.z)
        return coords

    @cached_property
    def flat_nodes(self) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """(ln τ and ln indicators of every node as rows (nx·ny·nz + 1, C + I), float32 as
        stored (a copy of ~3.6 MB per table of the bundled transmission) with the ln ω_I row
        last, the row offsets of the 8 corners of a cell from its lower corner, the row
        strides of the x and y axes): the layout of the gathers."""
        nx, ny, nz = self.ln_loss_torque.shape[:3]
        n_c, n_i = self.zero.size, self.ln_indicator.shape[-1]
        # one more row after the nodes' (index nx·ny·nz): 1 for each component, 0 for each
        # indicator. The one-point path gathers it as a ninth "corner" with weight ln ω_I, so
        # that one dot product gives ln τ + ln ω_I = ln P of the components (no separate
        # product by ω_I) and leaves the indicators alone
        flat = np.concatenate([
            np.concatenate([self.ln_loss_torque, self.ln_indicator], axis=-1).reshape(
                nx * ny * nz, -1),
            np.concatenate([np.ones((1, n_c), np.float32), np.zeros((1, n_i), np.float32)],
                           axis=1)])
        # a component identically zero: ln τ = −3e38, so that exp of any convex combination
        # of the corners is exactly 0 (no mask per point; −inf would give 0 · −inf = NaN)
        flat[:-1, :n_c][:, self.zero] = _LN_ZERO
        sx, sy = ny * nz, nz
        offsets = np.array([0, 1, sy, sy + 1, sx, sx + 1, sx + sy, sx + sy + 1])
        return flat, offsets, (sx, sy)

    @cached_property
    def point_rows(self) -> tuple[np.ndarray, np.ndarray, tuple[int, int], int]:
        """:attr:`flat_nodes` for :meth:`LossTable.interpolate_point`: the rows, the 8 corner
        offsets and a ninth slot (set to the ln ω_I row per point), the strides, the ln ω_I
        row's index."""
        flat, offsets, strides = self.flat_nodes
        return flat, np.append(offsets, 0), strides, flat.shape[0] - 1

    @cached_property
    def node_lists(self) -> tuple[list[float], list[float], list[float]]:
        """:attr:`coordinates` as Python lists (the one-point path bisects them)."""
        x, y, z = (c.tolist() for c in self.coordinates)
        return x, y, z

    def corner(self, axis: int, q: float) -> tuple[int, float]:
        """Lower node index and fraction of one query coordinate on an axis (0 √ω_I,
        1 ln |T_I|, 2 ln η0; :attr:`coordinates`)."""
        return _corner(self.node_lists[axis], q)


def _corner(nodes: list[float], q: float) -> tuple[int, float]:
    """Lower node index and fraction (clamped to [0, 1]) of one query in sorted nodes."""
    i = bisect.bisect_right(nodes, q) - 1
    i = 0 if i < 0 else len(nodes) - 2 if i > len(nodes) - 2 else i
    f = (q - nodes[i]) / (nodes[i + 1] - nodes[i])
    return i, (0.0 if f < 0.0 else 1.0 if f > 1.0 else f)


#: Regimes of an open wet clutch gap (:func:`gearloss_core.physics.drag.wetted_outer_radius`), in the
#: order they follow each other as the speed or the oil temperature rises.
DRAG_REGIMES = ("full", "partial", "dry")


@dataclass
class ElementDragTable:
    """Drag of the open shift elements of one gear over (input speed, oil temperature), with
    the regime boundaries of each element as node lines.

    Within a gear every member speed is proportional to the input speed ω_I, so an open
    element's drag torque τ_e depends on ω_I and the oil temperature only (not on the torque:
    :meth:`gearloss_core.losses.spinloss.SpinLossModel.open_elements_drag`). Its regime — gap full,
    partly wetted, dry (:func:`gearloss_core.physics.drag.wetted_outer_radius`) — changes at two
    boundary speeds ω_a(T) ≤ ω_b(T) (the drag peak where centrifugal pumping starts to empty
    the gap, and the onset of the dry gap); there τ_e has kinks that no fixed grid
    interpolates. The gap only gets drier with speed (K ∝ ω²) and with temperature (ν falls,
    the film temperature rises with the inlet's), so each regime is one interval of ω_I. The
    boundaries are found at build time on the exact model (bisection in ln ω_I to round-off at
    each temperature node; :meth:`build` checks that every node lies in the regime of its
    interval) and each temperature row has its nodes per regime, uniform in ω_I between the
    boundaries, so that no cell straddles a kink.

    A query (ω_I, T) interpolates the boundaries in z = ln η0(T) (cubic through four rows,
    :func:`_cubic_weights`), picks the regime of ω_I between them, and interpolates
    v = τ_e/ω_I bilinearly in (u, z), u the position within the regime (0 … nodes − 1).
    τ_e/ω_I is constant in a dry gap (air shear ∝ Δω), ∝ μ(T_f) in a full one and close to
    linear in ω_I in a partly wetted one (also next to the dry gap, where ln τ_e is not), so
    v is smooth inside each regime. Measured against the exact model: module docstring.
    """

    gear: int
    elements: tuple[str, ...]  #: open elements (with drag data) of the gear, in layout order
    z: np.ndarray  #: (nz,) ln η0 nodes (uniform)
    speed_range: tuple[float, float]  #: ω_I of the domain's lowest and highest speed, rad/s
    bounds: np.ndarray  #: (m, nz, 2) ω_a, ω_b (rad/s) per element and temperature node
    values: np.ndarray  #: (m, nz, nf + np + nd) τ_e/ω_I, N·m·s, per regime's nodes
    regime_nodes: tuple[int, int, int]  #: nodes per regime (full, partial, dry)
    zero: np.ndarray  #: (m,) bool: the element never slips in this gear (no drag)

    @cached_property
    def _scalar_layout(self):
        """The nodes as Python floats and lists for the one-point path (indexing a list is
        cheaper than indexing an array for a scalar): (z0, rows per unit z, nz, the speed
        range, the regime node counts, per element None (no drag) or (ω_a per row, ω_b per
        row, values per row))."""
        z0 = float(self.z[0])
        per = [None if zero else (b[:, 0].tolist(), b[:, 1].tolist(), v.tolist())
               for b, v, zero in zip(self.bounds, self.values, self.zero.tolist())]
        return (z0, (self.z.size - 1) / (float(self.z[-1]) - z0), self.z.size,
                self.speed_range, self.regime_nodes, per)

    def _at_temperature(self, z: float) -> list:
        """Per element None (no drag) or (ω_a, ω_b, the τ_e/ω_I nodes of the regimes blended
        linearly between the two temperature rows around z) at one ln η0, memoised per value
        (a live stream repeats its oil temperature): what :meth:`point` needs of z."""
        memo = self.__dict__.setdefault("_z_memo", {})
        hit = memo.get(z)
        if hit is not None:
            return hit
        z0, rows_per_z, nz, _, _, per = self._scalar_layout
        q = (z - z0) * rows_per_z
        j = int(q) if q > 0.0 else 0
        if j > nz - 2:
            j = nz - 2
        f = q - j
        f = 0.0 if f < 0.0 else 1.0 if f > 1.0 else f
        j0 = j - 1 if j > 0 else 0
        if j0 > nz - 4:
            j0 = nz - 4
        c0, c1, c2, c3 = _cubic_weights(q - j0)
        hit = []
        for element in per:
            if element is None:
                hit.append(None)
                continue
            a, b, values = element
            ba = c0 * a[j0] + c1 * a[j0 + 1] + c2 * a[j0 + 2] + c3 * a[j0 + 3]
            bb = c0 * b[j0] + c1 * b[j0 + 1] + c2 * b[j0 + 2] + c3 * b[j0 + 3]
            hit.append((ba, bb if bb > ba else ba,
                        [x0 + f * (x1 - x0) for x0, x1 in zip(values[j], values[j + 1])]))
        if len(memo) > 4096:
            memo.clear()
        memo[z] = hit
        return hit

    def point(self, speed: float, z: float) -> list[float]:
        """τ_e/ω_I (N·m per rad/s) of every element at one point (floats, no arrays): the
        interpolation of :meth:`evaluate`, blending the two temperature rows first
        (:meth:`_at_temperature`, once per temperature), then linear in the regime position;
        equal to :meth:`evaluate`'s to round-off (bilinear interpolation is separable)."""
        lo_w, hi_w = self.speed_range
        nf, np_, nd = self.regime_nodes
        out = []
        for element in self._at_temperature(z):
            if element is None:
                out.append(0.0)
                continue
            ba, bb, row = element
            if speed < ba:
                lo, hi, n, off = lo_w, ba, nf, 0
            elif speed < bb:
                lo, hi, n, off = ba, bb, np_, nf
            else:
                lo, hi, n, off = bb, hi_w, nd, nf + np_
            u = (speed - lo) / (hi - lo) * (n - 1) if hi > lo else 0.0
            i = int(u) if u > 0.0 else 0
            if i > n - 2:
                i = n - 2
            g = u - i
            g = 0.0 if g < 0.0 else 1.0 if g > 1.0 else g
            i += off
            out.append(row[i] + g * (row[i + 1] - row[i]))
        return out

    def evaluate(self, speed: np.ndarray, z: np.ndarray) -> np.ndarray:
        """τ_e/ω_I (n, m) at n points (arrays (n,)), vectorised over the points and the
        elements: boundaries cubic in z, then bilinear in (u, z) (:meth:`point`: the same
        interpolation, to round-off)."""
        z0, rows_per_z, nz = self._scalar_layout[:3]
        q = (z - z0) * rows_per_z
        j = np.clip(q.astype(int), 0, nz - 2)
        f = np.clip(q - j, 0.0, 1.0)
        lo_w, hi_w = self.speed_range
        nf, np_, nd = self.regime_nodes
        j0 = np.clip(j - 1, 0, nz - 4)
        # boundaries (m, n) of every element at every point, cubic in z (as point: c0 a0 + …)
        c0, c1, c2, c3 = (c[:, None] for c in _cubic_weights(q - j0))
        bnd = self.bounds
        b = c0 * bnd[:, j0] + c1 * bnd[:, j0 + 1] + c2 * bnd[:, j0 + 2] + c3 * bnd[:, j0 + 3]
        ba, bb = b[..., 0], np.maximum(b[..., 1], b[..., 0])
        regime = (speed >= ba).astype(int) + (speed >= bb)
        lo = np.where(regime == 0, lo_w, np.where(regime == 1, ba, bb))
        hi = np.where(regime == 0, ba, np.where(regime == 1, bb, hi_w))
        n = np.array([nf, np_, nd])[regime]
        width = hi - lo
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(width > 0, (speed - lo) / np.where(width > 0, width, 1.0) * (n - 1),
                         0.0)
            i = np.clip(u.astype(int), 0, n - 2)
        g = np.clip(u - i, 0.0, 1.0)
        i = i + np.array([0, nf, nf + np_])[regime]
        k = np.arange(len(self.elements))[:, None]
        v = self.values
        lower = v[k, j, i] + g * (v[k, j, i + 1] - v[k, j, i])
        upper = v[k, j + 1, i] + g * (v[k, j + 1, i + 1] - v[k, j + 1, i])
        out = (lower + f * (upper - lower)).T
        out[:, self.zero] = 0.0
        return np.ascontiguousarray(out)

    @classmethod
    def build(cls, model, gear: int, domain: "TableDomain", grid: "TableGrid"):
        """Tabulate the open elements of ``gear`` with the exact spin-loss model of ``model``
        (a TransmissionModel in scope "total"), evaluated through the solver's own path
        (:meth:`gearloss_core.evaluation.powerflow.GearTrain.spin_losses`). None if the gear has no open
        element with drag data, or if a node is not in the regime of its interval (then the
        table evaluator leaves the gear's load-independent losses to the exact model)."""
        tr = model.transmission
        engaged = set(tr.gears[gear])
        names = tuple(n for n, el in tr.shift_elements.items()
                      if el.drag is not None and n not in engaged)
        if not names:
            return None
        lub = model.spin_loss_model.lubricant
        train = model.exact.train(gear)

        def drag(w, temp):
            """{element: (τ/ω_I, regime index)} at points (ω_I, T) (arrays)."""
            spin = train.spin_losses(model.spin_loss_model, w, 0.0, temp, model.loss_model,
                                     model.unloaded_stage_bearing_loss)
            out = {}
            for n in names:
                part, d = spin.elements[n], tr.shift_elements[n].drag
                r_e = part.wetted_radius
                regime = np.where(r_e >= d.outer_radius, 0, np.where(r_e <= d.inner_radius, 2, 1))
                out[n] = (part.torque / w, regime)
            return out

        z_lo = math.log(float(lub.dynamic_viscosity(domain.max_oil_temperature_c)))
        z_hi = math.log(float(lub.dynamic_viscosity(domain.min_oil_temperature_c)))
        z = np.linspace(z_lo, z_hi, grid.drag_temperature_nodes)
        temps = _temperature_of_ln_viscosity(lub, z, domain)
        lo_w, hi_w = math.log(domain.min_input_speed), math.log(domain.max_input_speed)
        m, nz = len(names), z.size
        bounds = np.empty((m, nz, 2))
        for b, regime in enumerate((1, 2)):
            # the lowest speed at which the element is in `regime` or beyond (bisection in ln ω)
            lo = np.full((m, nz), lo_w)
            hi = np.full((m, nz), hi_w)
            below_lo = np.stack([drag(np.exp(lo[k]), temps)[n][1] < regime
                                 for k, n in enumerate(names)])
            above_hi = np.stack([drag(np.exp(hi[k]), temps)[n][1] >= regime
                                 for k, n in enumerate(names)])
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                for k, n in enumerate(names):
                    reached = drag(np.exp(mid[k]), temps)[n][1] >= regime
                    hi[k] = np.where(reached, mid[k], hi[k])
                    lo[k] = np.where(reached, lo[k], mid[k])
                if np.all(hi - lo <= 4e-16 * np.abs(hi)):
                    break
            edge = np.where(~below_lo, lo_w, np.where(~above_hi, hi_w, hi))
            bounds[:, :, b] = edge
        bounds[:, :, 1] = np.maximum(bounds[:, :, 1], bounds[:, :, 0])
        # the bounds were found to round-off in ln ω; the axes are linear in ω (heating grows
        # with ω², so ω spaces the nodes of a full gap better than ln ω)
        w_min, w_max = domain.min_input_speed, domain.max_input_speed
        speeds = np.clip(np.exp(bounds), w_min, w_max)
        counts = (grid.drag_full_nodes, grid.drag_partial_nodes, grid.drag_dry_nodes)
        if min(counts) < 2 or nz < 4:
            raise ValueError("TableGrid: the drag tabulation needs at least 2 nodes per regime "
                             "and 4 temperature nodes")
        values = np.empty((m, nz, sum(counts)))
        zero = np.zeros(m, dtype=bool)
        for k, n in enumerate(names):
            edges = [np.full(nz, w_min), speeds[k, :, 0], speeds[k, :, 1], np.full(nz, w_max)]
            u = np.concatenate([edges[r][:, None] + (edges[r + 1] - edges[r])[:, None]
                                * np.linspace(0.0, 1.0, c)[None, :]
                                for r, c in enumerate(counts)], axis=1)  # (nz, nodes) ω_I
            tau, regime = drag(u.ravel(), np.repeat(temps, u.shape[1]))[n]
            zero[k] = bool(np.all(tau == 0.0))
            values[k] = tau.reshape(u.shape)
            # every node strictly inside a regime's interval is in that regime (the boundary
            # nodes are shared); else the regimes do not follow each other as assumed and the
            # gear is left to the exact evaluation
            inner = np.concatenate([np.r_[False, np.ones(c - 2, bool), False] for c in counts])
            expected = np.repeat(np.arange(3), counts)
            regime = regime.reshape(u.shape)
            wide = np.concatenate([np.repeat((edges[r + 1] - edges[r] > 0)[:, None], c, axis=1)
                                   for r, c in enumerate(counts)], axis=1)
            if not zero[k] and np.any((regime != expected) & inner & wide):
                return None
        return cls(gear, names, z, (w_min, w_max), speeds, values, counts, zero)


def _cubic_weights(t):
    """Lagrange weights of the nodes 0, 1, 2, 3 at position t (float or array): the cubic
    through four uniformly spaced nodes (the regime boundaries of :class:`ElementDragTable`
    are smooth in ln η0; linear interpolation misplaced them by up to 0.2 rpm at 41 nodes,
    the cubic by < 1e-3 rpm)."""
    t1, t2, t3 = t - 1.0, t - 2.0, t - 3.0
    return (-t1 * t2 * t3 / 6.0, t * t2 * t3 / 2.0, -t * t1 * t3 / 2.0, t * t1 * t2 / 6.0)


def _corners(nodes: np.ndarray, q: np.ndarray):
    """Lower node index and fraction of each query in a sorted node array (clamped)."""
    i = np.clip(np.searchsorted(nodes, q, side="right") - 1, 0, nodes.size - 2)
    f = (q - nodes[i]) / (nodes[i + 1] - nodes[i])
    return i, np.clip(f, 0.0, 1.0)


#: points interpolated per gather in :meth:`LossTable.interpolate` (the corner rows of a chunk,
#: 8 × (C + I) float32 per point, stay in cache)
INTERPOLATION_CHUNK = 512


def _trilinear_flat(flat: np.ndarray, offsets: np.ndarray, lower: np.ndarray, fx, fy, fz
                    ) -> np.ndarray:
    """Trilinear interpolation at n points of the node rows ``flat`` (:attr:`GearTable.flat_nodes`:
    row of node (i, j, k) = i·s_x + j·s_y + k): the 8 corner rows of each point's cell
    (``lower`` its lower corner's row, ``offsets`` the corners' row offsets in the order
    (x, y, z) = 000, 001, 010, 011, 100, …) gathered at once and weighted by the products of
    the fractions (fx, fy, fz) -> (n, C + I) float64."""
    gx, gy, gz = 1.0 - fx, 1.0 - fy, 1.0 - fz
    xy = (gx * gy, gx * fy, fx * gy, fx * fy)
    weights = np.stack([w * z for w in xy for z in (gz, fz)], axis=1)   # (n, 8)
    corners = flat.take(lower[:, None] + offsets, axis=0)               # (n, 8, C + I)
    return np.einsum("nk,nkc->nc", weights, corners.astype(np.float64))


class LossTable:
    """Loss tables of all gears and both torque signs of one transmission and loss model.

    Build with :meth:`build` (or through the cache, :func:`gearloss_core.evaluation.tablecache.get_table`),
    evaluate with :meth:`interpolate`.
    """

    def __init__(self, layout: ComponentLayout, domain: TableDomain, grid: TableGrid,
                 lubricant: Lubricant, tables: dict[tuple[int, int], GearTable],
                 meta: dict | None = None, drag: dict[int, ElementDragTable] | None = None):
        self.layout, self.domain, self.grid = layout, domain, grid
        self.lubricant = lubricant
        self.tables = tables
        self.meta = dict(meta or {})
        #: open-element drag per gear (scope "total"; empty in the load-dependent scope or for a
        #: gear without open elements with drag data)
        self.drag: dict[int, ElementDragTable] = dict(drag or {})

    # ------------------------------------------------------------------ evaluation
    def ln_viscosity(self, oil_temperature_c) -> np.ndarray:
        """z coordinate: ln η0 of the table's lubricant, Pa·s."""
        return np.log(self.lubricant.dynamic_viscosity(oil_temperature_c))

    def covers(self, gear: int, input_speed, input_torque, oil_temperature_c) -> np.ndarray:
        """Bool per point: inside the domain (zero speed or torque counts as covered: the
        load-dependent loss is exactly zero there). Tables are built for ω_I ≥ 0 (the input turns forward; a
        backward-turning input goes to the exact solver)."""
        d = self.domain
        w = np.asarray(input_speed, dtype=float)
        t = np.asarray(input_torque, dtype=float)
        c = np.asarray(oil_temperature_c, dtype=float)
        limit = np.where(t >= 0, d.max_drive_torque, d.max_coast_torque)
        at_zero = ((w == 0.0) | (t == 0.0)) & (w >= 0.0)
        inside = ((w >= d.min_input_speed) & (w <= d.max_input_speed)
                  & (np.abs(t) >= d.min_input_torque) & (np.abs(t) <= limit))
        hot = (c >= d.min_oil_temperature_c) & (c <= d.max_oil_temperature_c)
        has = np.array([(gear, s) in self.tables for s in (1, -1)])
        return (at_zero | inside) & hot & has[np.where(t >= 0, 0, 1)]

    def interpolate(self, gear: int, input_speed, input_torque, oil_temperature_c):
        """Component losses (n, C) W and indicators (n, I) of one gear at points inside the
        domain (see :meth:`covers`; the caller routes the others to the exact solver).

        Zero speed or zero torque gives exactly zero losses and NaN indicators.
        """
        w = np.atleast_1d(np.asarray(input_speed, dtype=float))
        t = np.atleast_1d(np.asarray(input_torque, dtype=float))
        c = np.broadcast_to(np.atleast_1d(np.asarray(oil_temperature_c, dtype=float)), w.shape)
        n_c, n_i = len(self.layout.components), len(self.layout.indicators)
        comps = np.zeros((w.size, n_c))
        inds = np.full((w.size, n_i), np.nan)
        moving = (w != 0.0) & (t != 0.0)
        z = self.ln_viscosity(c)
        for sign in (1, -1):
            sel = np.flatnonzero(moving & ((t > 0) if sign > 0 else (t < 0)))
            if sel.size == 0:
                continue
            tab = self.tables[(gear, sign)]
            aw = w[sel]
            cx, cy, cz = tab.coordinates
            ix, fx = _corners(cx, np.sqrt(aw))
            iy, fy = _corners(cy, np.log(np.abs(t[sel])))
            iz, fz = _corners(cz, z[sel])
            flat, offsets, (sx, sy) = tab.flat_nodes
            lower = ix * sx + iy * sy + iz
            for a in range(0, sel.size, INTERPOLATION_CHUNK):
                part = slice(a, a + INTERPOLATION_CHUNK)
                v = np.exp(_trilinear_flat(flat, offsets, lower[part], fx[part], fy[part],
                                           fz[part]))
                # the identically zero components come out as exactly 0 (flat_nodes)
                comps[sel[part]] = v[:, :tab.zero.size] * aw[part, None]
                inds[sel[part]] = v[:, tab.zero.size:]
        return comps, inds

    def interpolate_point(self, gear: int, input_speed: float, input_torque: float,
                          oil_temperature_c: float):
        """:meth:`interpolate` for one point (Python floats, no per-point array set-up: the
        live path). Returns (components (C,), indicators (I,)), or None if the point is not
        covered (:meth:`covers`)."""
        w, t, c = float(input_speed), float(input_torque), float(oil_temperature_c)
        d = self.domain
        if not (d.min_oil_temperature_c <= c <= d.max_oil_temperature_c) or w < 0.0:
            return None
        sign = 1 if t >= 0 else -1
        tab = self.tables.get((gear, sign))
        if tab is None:
            return None
        if w == 0.0 or t == 0.0:
            return (np.zeros(len(self.layout.components)),
                    np.full(len(self.layout.indicators), np.nan))
        limit = d.max_drive_torque if sign > 0 else d.max_coast_torque
        if not (d.min_input_speed <= w <= d.max_input_speed
                and d.min_input_torque <= abs(t) <= limit):
            return None
        ix, fx = _corner(tab.node_lists[0], math.sqrt(w))
        iy, fy = _corner(tab.node_lists[1], math.log(abs(t)))
        iz, fz = _corner(tab.node_lists[2], self._ln_viscosity_of(c))
        gx, gy, gz = 1.0 - fx, 1.0 - fy, 1.0 - fz
        weights = np.fromiter((gx * gy * gz, gx * gy * fz, gx * fy * gz, gx * fy * fz,
                               fx * gy * gz, fx * gy * fz, fx * fy * gz, fx * fy * fz,
                               math.log(w)), float, 9)
        flat, offsets, strides, ln_speed_row = tab.point_rows
        rows = offsets + (ix * strides[0] + iy * strides[1] + iz)
        rows[8] = ln_speed_row
        # one gather of the 8 corner rows and the ln ω_I row, one dot product: ln P of the
        # components and ln of the indicators; the identically zero components come out as
        # exactly 0 (flat_nodes)
        v = np.exp(np.dot(weights, flat.take(rows, axis=0)))
        n_c = tab.zero.size
        return v[:n_c], v[n_c:]

    def _ln_viscosity_of(self, oil_temperature_c: float) -> float:
        """ln η0 at one temperature, memoised per distinct value (an oil temperature changes
        slowly: a live stream repeats it)."""
        memo = self.__dict__.setdefault("_ln_eta_memo", {})
        z = memo.get(oil_temperature_c)
        if z is None:
            if len(memo) > 4096:
                memo.clear()
            z = memo[oil_temperature_c] = float(self.ln_viscosity(oil_temperature_c))
        return z

    # ------------------------------------------------------------------ building
    @classmethod
    def build(cls, model, domain: TableDomain | None = None, grid: TableGrid | None = None,
              processes: int = 2, progress=None, meta: dict | None = None,
              gears=None) -> "LossTable":
        """Build all tables with the exact solver of ``model`` (a TransmissionModel).

        Tables (gear × sign) are solved in ``processes`` worker processes (one batch solve per
        table, points iterated independently: batching does not change results); ``progress``
        is called with (done, total) after each table. ``gears`` restricts the build to some
        gears (convergence studies); default all.
        """
        domain = domain or TableDomain()
        grid = grid or DEFAULT_GRID
        layout = ComponentLayout.of(model.transmission)  # the load-dependent components
        lub = model.loss_model.lubricant
        z_lo = math.log(float(lub.dynamic_viscosity(domain.max_oil_temperature_c)))
        z_hi = math.log(float(lub.dynamic_viscosity(domain.min_oil_temperature_c)))
        z = np.linspace(z_lo, z_hi, grid.temperature_nodes)
        temps = _temperature_of_ln_viscosity(lub, z, domain)
        x = graded_nodes(domain.min_input_speed, domain.max_input_speed, grid.speed_nodes,
                         grid.grading)
        jobs = []
        for gear in sorted(model.transmission.gears if gears is None else gears):
            for sign, t_max in ((1, domain.max_drive_torque), (-1, domain.max_coast_torque)):
                y = graded_nodes(domain.min_input_torque, t_max, grid.torque_nodes, grid.grading)
                jobs.append((gear, sign, x, y, z, temps))
        tables = {}
        done = 0
        global _BUILD_MODEL
        _BUILD_MODEL = model
        try:
            if processes > 1:
                import multiprocessing as mp

                ctx = mp.get_context("fork")
                # the workers' signals reset (_worker_signals): Ctrl-C is the parent's to handle
                with ctx.Pool(processes, initializer=_worker_signals) as pool:
                    for tab in pool.imap_unordered(_build_one, jobs):
                        tables[(tab.gear, tab.sign)] = tab
                        done += 1
                        if progress:
                            progress(done, len(jobs))
            else:
                for job in jobs:
                    tab = _build_one(job)
                    tables[(tab.gear, tab.sign)] = tab
                    done += 1
                    if progress:
                        progress(done, len(jobs))
        finally:
            _BUILD_MODEL = None
        drag = {}
        if getattr(model, "spin_loss_model", None) is not None:  # scope "total"
            for gear in sorted(model.transmission.gears if gears is None else gears):
                tab = ElementDragTable.build(model, gear, domain, grid)
                if tab is not None:
                    drag[gear] = tab
        return cls(layout, domain, grid, lub, tables, meta, drag)

    # ------------------------------------------------------------------ storage
    def save(self, path) -> None:
        """Write to ``path`` (.npz) atomically: a temporary file in the same directory, then
        rename, so that a failed or interrupted build leaves nothing that looks complete."""
        path = os.fspath(path)
        arrays = {}
        for (g, s), tab in self.tables.items():
            key = f"{g}_{s}"
            arrays[f"x_{key}"], arrays[f"y_{key}"], arrays[f"z_{key}"] = tab.x, tab.y, tab.z
            arrays[f"loss_{key}"] = tab.ln_loss_torque
            arrays[f"ind_{key}"] = tab.ln_indicator
            arrays[f"zero_{key}"] = tab.zero
            arrays[f"nc_{key}"] = np.array(tab.nonconverged)
        for g, d in self.drag.items():
            arrays[f"dragz_{g}"], arrays[f"dragb_{g}"] = d.z, d.bounds
            arrays[f"dragv_{g}"], arrays[f"dragzero_{g}"] = d.values, d.zero
        header = {"format": TABLE_FORMAT, "layout": asdict(self.layout),
                  "domain": asdict(self.domain), "grid": asdict(self.grid),
                  "lubricant": asdict(self.lubricant), "meta": self.meta,
                  "tables": [[g, s] for g, s in self.tables],
                  "drag": [[g, list(d.elements), list(d.speed_range), list(d.regime_nodes)]
                           for g, d in self.drag.items()]}
        arrays["header"] = np.array(json.dumps(header))
        directory = os.path.dirname(path) or "."
        os.makedirs(directory, exist_ok=True)
        tmp = os.path.join(directory, f".{os.path.basename(path)}.{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as fh:
                np.savez(fh, **cast(dict[str, Any], arrays))
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    @classmethod
    def load(cls, path) -> "LossTable":
        """Read a table written by :meth:`save`.

        Raises
        ------
        ValueError
            Not a loss table, or written in another format version.
        """
        try:
            with np.load(os.fspath(path), allow_pickle=False) as f:
                header = json.loads(str(f["header"]))
                if header.get("format") != TABLE_FORMAT:
                    raise ValueError(f"{path}: loss table format {header.get('format')}, "
                                     f"expected {TABLE_FORMAT}")
                tables = {}
                for g, s in header["tables"]:
                    key = f"{g}_{s}"
                    tables[(g, s)] = GearTable(g, s, f[f"x_{key}"], f[f"y_{key}"],
                                               f[f"z_{key}"], f[f"loss_{key}"], f[f"ind_{key}"],
                                               f[f"zero_{key}"], int(f[f"nc_{key}"]))
                drag = {g: ElementDragTable(g, tuple(names), f[f"dragz_{g}"],
                                            (float(speeds[0]), float(speeds[1])),
                                            f[f"dragb_{g}"], f[f"dragv_{g}"],
                                            cast(tuple[int, int, int], tuple(counts)),
                                            f[f"dragzero_{g}"])
                        for g, names, speeds, counts in header["drag"]}
        except (OSError, KeyError, json.JSONDecodeError, ValueError) as exc:
            if isinstance(exc, ValueError) and "format" in str(exc):
                raise
            raise ValueError(f"{path}: not a readable loss table ({exc})") from None
        lay = header["layout"]
        layout = ComponentLayout(tuple(lay["stages"]), tuple(tuple(k) for k in lay["mesh_kinds"]),
                                 tuple(lay["components"]), tuple(lay["indicators"]))
        return cls(layout, TableDomain(**header["domain"]), TableGrid(**header["grid"]),
                   Lubricant(**header["lubricant"]), tables, header.get("meta"), drag)

    def describe(self) -> str:
        """A few lines for ``gearloss table info``."""
        d, g = self.domain, self.grid
        any_tab = next(iter(self.tables.values()))
        nodes = sum(t.ln_loss_torque.shape[0] * t.ln_loss_torque.shape[1]
                    * t.ln_loss_torque.shape[2] for t in self.tables.values())
        nc = sum(t.nonconverged for t in self.tables.values())
        gears = sorted({g_ for g_, _ in self.tables}, key=lambda v: (v < 0, abs(v)))
        lines = [
            f"gears {', '.join(gear_label(v) for v in gears)} × drive/coast: "
            f"{len(self.tables)} tables, {nodes} nodes ({nc} not converged)",
            f"domain: {d.min_input_speed / RPM:g}–{d.max_input_speed / RPM:g} rpm, "
            f"−{d.max_coast_torque:g}…−{d.min_input_torque:g} and "
            f"{d.min_input_torque:g}…{d.max_drive_torque:g} N·m, "
            f"{d.min_oil_temperature_c:g}–{d.max_oil_temperature_c:g} °C oil",
            f"grid per table: {any_tab.x.size} speeds × {any_tab.y.size} torques × "
            f"{any_tab.z.size} viscosities (uniform {g.speed_nodes}/{g.torque_nodes}, "
            f"grading {g.grading:g}); {len(self.layout.components)} components, "
            f"{len(self.layout.indicators)} indicators",
        ]
        if self.drag:
            lines.append(f"open-element drag tabulated in {len(self.drag)} gears: "
                         f"{g.drag_temperature_nodes} temperatures × {g.drag_full_nodes}/"
                         f"{g.drag_partial_nodes}/{g.drag_dry_nodes} speeds (full/partly "
                         f"wetted/dry gap)")
        for k in ("loss_model", "loss_allocation", "scope", "transmission", "built",
                  "build_seconds", "version"):
            if k in self.meta:
                lines.append(f"{k}: {self.meta[k]}")
        return "\n".join(lines)


def _temperature_of_ln_viscosity(lub: Lubricant, z: np.ndarray, domain: TableDomain):
    """Oil temperatures (°C) at which ln η0 takes the values z (bisection; η0 falls with T)."""
    lo = np.full(z.shape, domain.min_oil_temperature_c - 1.0)
    hi = np.full(z.shape, domain.max_oil_temperature_c + 1.0)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        above = np.log(lub.dynamic_viscosity(mid)) > z  # still too viscous: go hotter
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    return 0.5 * (lo + hi)


_BUILD_MODEL: Any = None  # the model a build's worker processes inherit (fork)


def _worker_signals() -> None:
    """Initializer of a build's worker processes (forked, so they inherit the parent's Python
    signal handlers). SIGINT is ignored: Ctrl-C reaches the whole process group, and the
    parent's KeyboardInterrupt leaves the pool, which terminates the workers (a worker would
    only print its own traceback). SIGTERM gets its default action back: the pool terminates
    its workers with it, and a handler inherited from the parent (rclpy installs one for
    SIGTERM in a node process) would keep them alive, the parent waiting for them forever."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _build_one(job) -> GearTable:
    gear, sign, x, y, z, temps = job
    model = _BUILD_MODEL
    layout = ComponentLayout.of(model.transmission)
    X, Y, Z = np.meshgrid(x, y, temps, indexing="ij")
    w = X.ravel() ** 2
    t = sign * Y.ravel() ** 2
    res = model.solve(gear, w, t, oil_temperature_c=Z.ravel(), raise_on_nonconvergence=False)
    comps, inds = layout.columns(res)  # load-dependent only (solved in the model's scope)
    shape = X.shape
    tau = comps / w[:, None]
    zero = np.all(tau == 0.0, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ln_tau = np.where(tau > 0.0, np.log(tau), _LN_FLOOR)
        ln_ind = np.where(inds > 0.0, np.log(inds), np.nan)
    ln_tau[:, zero] = 0.0
    return GearTable(gear, sign, x, y, z,
                     ln_tau.reshape(shape + (-1,)).astype(np.float32),
                     ln_ind.reshape(shape + (-1,)).astype(np.float32), zero,
                     int(np.count_nonzero(~res.converged)))


class ProgressBar:
    """A progress callback (done, total) drawing a one-line bar on a stream (stderr by default);
    :meth:`end` closes the line of a bar that stopped before its total (an interrupted or
    failed build), so that what is printed next starts on a line of its own."""

    WIDTH = 30  #: characters of the bar

    def __init__(self, label: str, stream=None):
        self.label, self.stream = label, stream or sys.stderr
        self.start = time.perf_counter()
        self.open = False   #: a bar line is drawn and not yet ended

    def __call__(self, done: int, total: int) -> None:
        fill = int(self.WIDTH * done / total)
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r{self.label} [{'#' * fill}{'.' * (self.WIDTH - fill)}] "
                          f"{done}/{total} {elapsed:5.0f} s")
        self.open = done != total
        if not self.open:
            self.stream.write("\n")
        self.stream.flush()

    def end(self) -> None:
        """End the bar's line if it is still open."""
        if self.open:
            self.stream.write("\n")
            self.stream.flush()
            self.open = False
