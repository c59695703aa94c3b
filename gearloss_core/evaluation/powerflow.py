"""Generalized power flow of a multi-stage planetary gear train with power losses.

Implements Janakiraman, Kahraman & Talbot (2017), §2.1–2.3: kinematics (Eqs. 1–4), torque balance
(Eqs. 5–9), conversion of power losses to loss torques (Eqs. 10–11) and the iterative power-flow
computation (§2.3), generalised to double-planet stages and to a known input *or* output torque,
and vectorised over operating points.

Formulation
-----------
Members joined by permanent connections or engaged clutches form *shafts* (one speed each). Each
mesh kind j of a stage gives one kinematic constraint g_j · ω = 0 in the carrier frame (Eq. 1):

- external mesh a–b:  z_a ω_a + z_b ω_b − (z_a + z_b) ω_c = 0
- internal mesh a–r: −z_a ω_a − (z_r − z_a) ω_c + z_r ω_r = 0

Brakes give ω = 0, the input gives ω = ω_I (Eq. 4). The torque balance (Eqs. 5–9) is the dual of
these constraints (virtual work): a mesh with multiplier λ_j exerts the torque λ_j g_jm on member
m of one branch, so that Σ_m T_m ω_m = 0 for a lossless mesh. Per shaft:

    T_ext + Σ_j λ_j Σ_{m ∈ shaft} n_m g_jm = −T̂_shaft

with n_m the number of planet branches for central members and carriers (all N meshes act on
them) and 1 for a planet (one representative planet of the N). Unknowns are the λ_j, the brake
reactions and the unknown one of input/output torque: a square system (Eq. 9), inverted once per
gear (it is small) and applied to all operating points at once.

Loss torques (Eqs. 10–11): a planet-bearing loss is a couple on the planet, T̂_p = −P̂_b/ω_pc
(Eq. 10), whose reaction acts on the carrier; a mesh loss acts on the driving gear in the carrier
frame, on the driven one if the driving gear is fixed; on a central member T̂ = −P̂/ω (Eq. 11a,
loss of all N meshes), on a planet T̂ = −P̂/ω_pc with the loss of one mesh (Eq. 11b), again with
its reaction on the carrier. Applying the reaction on the carrier is what makes the couple on a
planet do the work −P̂ in the ground frame; with it, P_in − P_out equals the sum of the component
losses exactly (the paper's Eq. 13).

Loss-torque allocation in the carrier frame (``loss_allocation="carrier"``)
---------------------------------------------------------------------------
In the frame of its stage's carrier a mesh is a fixed-axis gear pair: its gears turn at
ω'_m = ω_m − ω_c and the carrier is its housing. Tooth friction is internal to that pair: the
gears act on each other with equal and opposite forces and the planet pins take the rest, so the
loss torques on gear a, gear b and the carrier sum to zero, ΔT_a + ΔT_b + ΔT_c = 0. Their power
in the ground frame is then (virtual work)

    ΔT_a ω_a + ΔT_b ω_b + ΔT_c ω_c = ΔT_a ω'_a + ΔT_b ω'_b = −P̂,

the carrier-frame power, whatever the carrier's speed. Of the two unknowns, one combination is
free: (ΔT_a, ΔT_b, ΔT_c) ∝ (g_a, g_b, g_c) does no work (g · ω = 0) and is a change of the tooth
force λ, which the torque balance absorbs, so the external torques do not depend on how the
couple is split between the two gears. It is put on the driving gear d of the carrier frame
(where the mesh's power enters the pair), the friction couple times the relative speed being the
loss: ΔT_d = −P̂/(ω_d − ω_c) per mesh (× N on a central member), reaction +P̂/(ω_d − ω_c) on the
carrier; the tooth force λ is then the one that reaches the driven gear. This is the classical
treatment of an epicyclic stage: its efficiency in the carrier frame is the fixed-axis
("basic") efficiency η0, applied as η0 or 1/η0 by the direction of the carrier-frame power
(Müller 1982; Pennestri & Freudenstein 1993, who obtain a train's efficiency from the basic
efficiencies of its stages and the direction of the power flow in each carrier frame). On a planet it
is Eq. 11b; on a central member it replaces Eq. 11a, T̂ = −N P̂/ω (absolute speed, no carrier
reaction). Both give Σ T̂ ω = −Σ P̂ (an exact energy balance) and efficiencies that differ by
O(loss²/power), but Eq. 11a's torque has no reaction inside the train: the input, output and
brake torques then sum to N P̂/ω instead of zero, as if tooth friction pushed on the housing;
and it grows without bound as a central driving member's absolute speed ω → 0 while its
carrier spins (P̂ depends on ω', not ω), whereas ω' ≠ 0 wherever a mesh has a loss (a mesh
without relative motion is not loaded).

Compound stages, free members, redundant constraints, one-way clutches
-----------------------------------------------------------------------
A compound stage (stepped planets, Ravigneaux sets) gives one constraint per listed mesh, as
above; the gears of one planet pin are one shaft (they turn together) and count once (n_m = 1).
Free members are shafts of their own. An engaged brake is the row e_s (ω_s = 0), an engaged
one-way clutch the row e_a (housing) or e_a − e_b; clutches join members into shafts.

Redundant constraints. When consistent redundant elements are engaged (two brakes on one shaft,
a clutch inside one shaft or closing a loop already closed), the speeds are still the unique
null space of the constraints, but the torque balance has more unknowns than independent
equations: the reactions of the parallel elements are statically indeterminate. The solver takes
the minimum-norm solution (Moore–Penrose pseudo-inverse; Penrose 1955) of Eq. 9: parallel
brakes on one shaft share equally, a clutch inside one shaft carries nothing. The indeterminate
part is a self-equilibrated set of internal loads that does no virtual work; the solver accepts
it only where it loads no mesh with relative motion (GearTrain._check_indeterminate), so that
the mesh loads, and hence the losses, do not depend on the split (tests compare with the minimal
element set). Two sets in parallel (sun, carrier and ring joined) are refused: their load split
passes through moving meshes.

One-way clutches: see :func:`_solve_one_way`.

References
----------
Penrose, R. (1955). A generalized inverse for matrices. Proc. Cambridge Philos. Soc. 51(3),
406–413.
Janakiraman, V., Kahraman, A., Talbot, D. (2017). A power flow model for the analysis of
multi-stage planetary gear trains with mechanical power losses. J. Adv. Mech. Des. Syst. Manuf.
11(6), DOI 10.1299/jamdsm.2017jamdsm0080 (Eqs. 1–13).
Müller, H. W. (1982). Epicyclic Drive Trains: Analysis, Synthesis and Applications. Wayne State
University Press (basic ratio and basic efficiency of a planetary stage).
Pennestri, E., Freudenstein, F. (1993). The mechanical efficiency of epicyclic gear trains.
ASME J. Mech. Des. 115(3), 645–651.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass
from functools import cached_property
from typing import Any, cast

import numpy as np
import scipy.linalg

from ..gearbox.geometry import mesh_transverse_geometry, planet_centres
from ..losses.lossmodel import (BearingLoss, BearingOperatingState, LossModel, MeshLoss,
                        MeshOperatingState)
from ..losses.spinloss import SpinLosses, SpinLossModel
from ..gearbox.transmission_data import (Mesh, Stage, Transmission, TransmissionError, gear_label,
                                mesh_key)
from ..gearbox.validity import DEFAULT_MIN_POWER_FOR_EFFICIENCY, efficiency

#: Default convergence threshold ε_T of the power-flow iteration on the torques (paper §2.3), N·m.
#: The torque change falls ~250× per iteration; at 1e-5 N·m the losses agree with a 1e-7 N·m
#: solve to ~1e-9 relative. The energy balance is exact at any ε_T (losses and torques agree).
DEFAULT_TORQUE_TOLERANCE = 1e-5
DEFAULT_MAX_ITERATIONS = 50
#: A point not converged after this many plain fixed-point iterations continues under-relaxed:
#: the losses applied are (1 − β) × the previous ones + β × the new evaluation. Where a mesh of a
#: lightly loaded stage carries almost no torque, the loss torques can swing its torque through
#: zero, where the losses have a kink (∝ |F|, and steeper: the EHL rolling loss grows like a
#: power < 1 of the load): plain iteration then oscillates around the fixed point (seen in a few
#: samples per drive cycle); relaxation contracts it. The loss torques are linear in the losses
#: for the fixed driving gears, so the energy balance stays exact. See :class:`_Iterate` for the
#: convergence measure of a relaxed step and the adaptive β.
RELAXATION_AFTER = 8
RELAXATION = 0.5
#: Smallest β of the adaptive relaxation (:class:`_Iterate`): β is halved, down to this, each
#: time the fixed-point residual of a relaxed point fails to fall.
MIN_RELAXATION = 2.0 ** -10
#: Where a mesh loss becomes a loss torque (module docstring): "paper" (Eqs. 11a/11b) or
#: "carrier" (the couple in the carrier frame of the stage).
LOSS_ALLOCATIONS = ("paper", "carrier")
#: "carrier" by default: it is the classical, frame-consistent treatment (exact basic-ratio
#: efficiencies with a constant-efficiency mesh model), it has no singularity at a slowly turning
#: central member, and on the paper's 8-speed it changes the totals at the paper's point by
#: 0.15–0.35 % (G2 464.5 -> 463.4 W, G7 129.2 -> 129.0 W with the stored calibration, which was
#: fitted with "paper"); every validation item passes or misses as with "paper".
DEFAULT_LOSS_ALLOCATION = "carrier"


class ConvergenceError(RuntimeError):
    """The power-flow iteration did not converge within the allowed iterations."""


@dataclass(frozen=True)
class _MeshRow:
    mesh: Mesh
    stage: Stage
    coeff: dict[str, float]  # member -> g_jm (kinematic constraint coefficients)


def _mesh_rows(stage: Stage) -> list[_MeshRow]:
    c = stage.carrier
    rows = []
    for mesh in stage.meshes:
        za, zb = mesh.gear_a.teeth, mesh.gear_b.teeth
        a, b = mesh.gear_a.member, mesh.gear_b.member
        if mesh.internal:  # a = planet, b = ring   (Eq. 1, second row)
            coeff = {a: -float(za), c: -float(zb - za), b: float(zb)}
        else:  # external: a = sun or inner planet, b = planet (Eq. 1, first row)
            coeff = {a: float(za), b: float(zb), c: -float(za + zb)}
        rows.append(_MeshRow(mesh, stage, coeff))
    return rows


class GearTrain:
    """One transmission in one gear state: kinematics and the inverted torque balance.

    Parameters
    ----------
    transmission : Transmission
    gear : int
        Gear number: 1..N forward, negative reverse (as in the file's [gears] table).

    Raises
    ------
    TransmissionError
        Unknown gear, or a gear state that leaves the kinematics under- or over-constrained
        (the message names the members or shift elements involved).
    """

    def __init__(self, transmission: Transmission, gear: int | str,
                 released: frozenset[str] | None = None):
        if isinstance(gear, str):  # named ranges are matched regardless of case
            gear = next((g for g in transmission.gears
                         if isinstance(g, str) and g.upper() == gear.upper()), gear)
        if gear not in transmission.gears:
            known = ", ".join(gear_label(g) for g in transmission.gear_order)
            raise TransmissionError(f"unknown gear {gear_label(gear)} (known: {known})")
        self.transmission = transmission
        self.gear = gear
        #: every one-way clutch listed for this gear (engaged or overrunning)
        self.one_way_all = tuple(e for e in transmission.gears[gear]
                                 if transmission.shift_elements[e].one_way)
        self._released_trains: dict[frozenset[str], "GearTrain | TransmissionError"] = {}
        if released is not None or not self.one_way_all:
            self._init_state(frozenset(released or ()))
            return
        # A gear with one-way clutches: this object is its first state that can exist (all
        # engaged, else fewer, overrunning ones turning in their free direction); the state
        # per operating point is decided in solve() (_solve_one_way).
        first_error = None
        for rel in _release_candidates(self.one_way_all):
            try:
                self._init_state(rel)
            except TransmissionError as exc:
                first_error = first_error or exc
                continue
            if all(self.overrun_direction_ok(e) for e in rel):
                self._released_trains[rel] = self
                return
        raise first_error or TransmissionError(
            f"gear {gear_label(gear)}: no state of its one-way clutches "
            f"{', '.join(self.one_way_all)} lets them overrun in their free direction")

    def _init_state(self, released: frozenset[str]) -> None:
        tr = self.transmission
        #: one-way clutches of this gear taken as overrunning (open); the others engaged
        self.released = released
        self.engaged = tuple(e for e in tr.gears[self.gear] if e not in released)
        self.one_way = tuple(e for e in self.engaged if tr.shift_elements[e].one_way)
        for cached in ("_idle_members", "_gear_carrier_shafts"):  # from the shafts of a state
            self.__dict__.pop(cached, None)
        self._build_shafts()
        self._build_kinematics()
        self._build_torque_system()

    def overrun_direction_ok(self, name: str, sign: float = 1.0) -> bool:
        """A released one-way clutch turns in its free direction (or not at all) at input
        speeds of sign ``sign``: (ω_a − ω_b) · locks ≤ 0."""
        el = self.transmission.shift_elements[name]
        v = self.unit_member_speeds()
        rel = v[el.members[0]] - (v[el.members[1]] if len(el.members) > 1 else 0.0)
        if not math.isfinite(rel):
            return False
        return sign * rel * el.locks <= 1e-12

    # ---------------------------------------------------------------- topology
    def _build_shafts(self) -> None:
        tr = self.transmission
        parent = {m: m for m in tr.members}

        def find(m: str) -> str:
            while parent[m] != m:
                parent[m] = parent[parent[m]]
                m = parent[m]
            return m

        def union(a: str, b: str) -> None:
            parent[find(a)] = find(b)

        for group in tr.connections:
            for m in group[1:]:
                union(group[0], m)
        for st in tr.stages:  # the gears of a stepped planet turn as one body
            for pin in st.planet_pins:
                for m in pin[1:]:
                    union(pin[0], m)
        # Clutches join members into one shaft; a clutch between members that are one shaft
        # already (redundant, consistent) carries an indeterminate share of the torque and is
        # left out of the balance. Brakes and engaged one-way clutches are reaction rows.
        brakes = []
        self.redundant_clutches: list[str] = []
        for name in self.engaged:
            el = tr.shift_elements[name]
            if el.type == "clutch":
                a, b = el.members
                if find(a) == find(b):
                    self.redundant_clutches.append(name)
                union(a, b)
            else:
                brakes.append(el)
        roots: dict[str, int] = {}
        self.member_shaft: dict[str, int] = {}
        for m in tr.members:
            r = find(m)
            self.member_shaft[m] = roots.setdefault(r, len(roots))
        self.n_shafts = len(roots)
        self.shaft_members: list[list[str]] = [[] for _ in range(self.n_shafts)]
        for m, s in self.member_shaft.items():
            self.shaft_members[s].append(m)
        self.brakes = brakes
        # reaction row of each brake / one-way clutch over the shafts: e_a (housing) or e_a − e_b
        self.reaction_rows: list[np.ndarray] = []
        for el in brakes:
            reaction = np.zeros(self.n_shafts)
            reaction[self.member_shaft[el.members[0]]] += 1.0
            if len(el.members) > 1:
                reaction[self.member_shaft[el.members[1]]] -= 1.0
            self.reaction_rows.append(reaction)
        braked = [self.member_shaft[b.members[0]] for b in brakes if len(b.members) == 1]
        self.input_shaft = self.member_shaft[tr.input]
        self.output_shaft = self.member_shaft[tr.output]
        held = [b.name for b in brakes if b.type == "brake"
                and self.member_shaft[b.members[0]] == self.input_shaft]
        if held:
            raise TransmissionError(f"gear {gear_label(self.gear)}: over-constrained: the input "
                                    f"{tr.input} is held by a brake ({held[0]})")
        self.braked_shafts = braked
        self.mesh_rows = [row for st in tr.stages for row in _mesh_rows(st)]
        self.planet_members = {m for st in tr.stages for m in st.planet_members}

    def _describe(self, vec: np.ndarray, tol: float = 1e-9) -> str:
        scale = np.max(np.abs(vec)) or 1.0
        return ", ".join(sorted(m for m, s in self.member_shaft.items()
                                if abs(vec[s]) > tol * scale))

    def _build_kinematics(self) -> None:
        n = self.n_shafts
        rows = []
        for row in self.mesh_rows:
            r = np.zeros(n)
            for m, g in row.coeff.items():
                r[self.member_shaft[m]] += g
            rows.append(r)
        rows.extend(self.reaction_rows)
        constraints = np.array(rows) if rows else np.zeros((0, n))
        label = f"gear {gear_label(self.gear)} ({'+'.join(self.engaged) or 'no elements'})"
        # Shafts in no constraint that are neither input nor output (a free member no engaged
        # element joins to the train) turn at a speed nothing fixes and carry no torque: idle.
        used = np.any(constraints != 0.0, axis=0)
        used[self.input_shaft] = used[self.output_shaft] = True
        self.idle_shafts = [s for s in range(n) if not used[s]]
        active = np.flatnonzero(used)
        sub = constraints[:, active]
        # Redundant constraints (rank < rows) are accepted when consistent: the speeds are
        # still those of the null space; the reactions they make indeterminate are split in
        # _build_torque_system.
        null = scipy.linalg.null_space(sub) if sub.shape[0] else np.eye(active.size)
        self._label = label
        if null.shape[1] == 0:
            raise TransmissionError(f"{label}: over-constrained: the engaged elements lock the "
                                    f"whole gear train (the input cannot rotate)")
        if null.shape[1] > 1:
            # Members that can move while the input is held are the free ones.
            e_in = np.zeros(active.size)
            e_in[np.flatnonzero(active == self.input_shaft)[0]] = 1.0
            held = np.vstack([sub, e_in]) if sub.shape[0] else e_in[None, :]
            free = np.zeros(n)
            free[active] = np.abs(scipy.linalg.null_space(held)).sum(axis=1)
            members = self._describe(free)
            idle = "".join(f"; clutch {c} joins members that are already one shaft"
                           for c in self.redundant_clutches)
            raise TransmissionError(
                f"{label}: under-constrained: {null.shape[1]} degrees of freedom remain; "
                f"free members: {members}{idle}")
        v = np.full(n, np.nan)
        v[active] = null[:, 0]
        vmax = np.nanmax(np.abs(v))
        if abs(v[self.input_shaft]) < 1e-12 * vmax:
            moving = np.where(np.isnan(v), 0.0, v)
            raise TransmissionError(f"{label}: over-constrained: the input {self.transmission.input}"
                                    f" cannot rotate in this gear (only {self._describe(moving)} "
                                    f"move)")
        v = v / v[self.input_shaft]
        v[np.abs(v) < 1e-13] = 0.0
        if abs(v[self.output_shaft]) < 1e-12:
            raise TransmissionError(f"{label}: the output {self.transmission.output} does not "
                                    f"rotate (infinite ratio)")
        self.unit_shaft_speed = v  # shaft speed per unit input speed (NaN: idle shaft)

    def _build_torque_system(self) -> None:
        n = self.n_shafts
        n_mesh = len(self.mesh_rows)
        # contribution of mesh multiplier j to shaft s: Σ_{m∈s} n_m g_jm
        mesh_cols = np.zeros((n, n_mesh))
        # torque one mesh exerts on each member per unit λ: g_jm (a planet counts once)
        self.mesh_member_torque: list[dict[str, float]] = []
        for j, row in enumerate(self.mesh_rows):
            nplan = row.stage.planets
            per_member = {}
            for m, g in row.coeff.items():
                mult = 1.0 if m in self.planet_members else float(nplan)
                mesh_cols[self.member_shaft[m], j] += mult * g
                per_member[m] = g
            self.mesh_member_torque.append(per_member)
        brake_cols = (np.array(self.reaction_rows).T if self.reaction_rows
                      else np.zeros((n, 0)))
        e_in = np.zeros((n, 1))
        e_in[self.input_shaft, 0] = 1.0
        e_out = np.zeros((n, 1))
        e_out[self.output_shaft, 0] = -1.0  # unknown = delivered output torque (−T_ext)
        self._e_in = e_in[:, 0]
        self._e_out = e_out[:, 0]
        # The inverse of the small (shafts × shafts) balance, once per gear: every solve is then
        # an einsum (numpy's own loop, no BLAS call: a multi-right-hand-side LAPACK solve wakes
        # the BLAS thread pool and stalled for milliseconds on a loaded machine). With redundant
        # elements the balance is not square: its pseudo-inverse gives the minimum-norm
        # reactions (module docstring, "Redundant constraints").
        self._inverse = {}
        live = [s for s in range(n) if s not in self.idle_shafts]
        # Known output torque -> unknown input torque (column e_in), and vice versa.
        for key, A in (("output", np.hstack([mesh_cols, brake_cols, e_in])),
                       ("input", np.hstack([mesh_cols, brake_cols, e_out]))):
            if np.linalg.matrix_rank(A[live]) < len(live):
                raise TransmissionError(f"gear {gear_label(self.gear)}: torque balance is singular "
                                        f"with the {key} torque known")
            if A.shape[0] == A.shape[1] and not self.idle_shafts:
                self._inverse[key] = np.linalg.inv(A)
            else:
                self._check_indeterminate(A)
                self._inverse[key] = scipy.linalg.pinv(A)

        # shaft of each member as a 0/1 matrix (shafts × members), members in member_shaft order
        self._member_names = list(self.member_shaft)
        self._shaft_of_member = np.zeros((n, len(self._member_names)))
        for i, m in enumerate(self._member_names):
            self._shaft_of_member[self.member_shaft[m], i] = 1.0

    def _check_indeterminate(self, A: np.ndarray) -> None:
        """Refuse a redundancy whose indeterminate internal load would pass through a mesh
        with relative motion (its losses would then depend on the split); allow it where the
        indeterminate part lies in elements and meshes that do not slide (parallel brakes, a
        clutch inside one shaft, a locked stage's meshes)."""
        null = scipy.linalg.null_space(A)
        if null.shape[1] == 0:
            return
        n_mesh = len(self.mesh_rows)
        moving = []
        for j, row in enumerate(self.mesh_rows):
            if np.max(np.abs(null[j])) < 1e-9:
                continue
            a = row.mesh.gear_a.member
            rel = (self.unit_shaft_speed[self.member_shaft[a]]
                   - self.unit_shaft_speed[self.member_shaft[row.stage.carrier]])
            if abs(rel) > 1e-12:
                moving.append(row.mesh.name)
        if moving:
            elems = [self.brakes[k].name for k in range(len(self.brakes))
                     if np.max(np.abs(null[n_mesh + k])) > 1e-9]
            raise TransmissionError(
                f"{self._label}: statically indeterminate: the load shared by "
                f"{', '.join(elems) or 'the engaged elements'} passes through the moving "
                f"mesh(es) {', '.join(moving)}; their losses would depend on the split")

    def _released_train(self, released: frozenset[str]):
        """This gear with the one-way clutches ``released`` overrunning (cached); the
        TransmissionError if the gear is then not determinate (it freewheels)."""
        if released not in self._released_trains:
            try:
                self._released_trains[released] = GearTrain(self.transmission, self.gear,
                                                            released)
            except TransmissionError as exc:
                self._released_trains[released] = exc
        return self._released_trains[released]

    # ---------------------------------------------------------------- kinematics
    @property
    def ratio(self) -> float:
        """Speed ratio input/output (negative in reverse)."""
        return 1.0 / self.unit_shaft_speed[self.output_shaft]

    def unit_member_speeds(self) -> dict[str, float]:
        """Absolute speed of every member per unit input speed."""
        return {m: float(self.unit_shaft_speed[s]) for m, s in self.member_shaft.items()}

    def member_speeds(self, input_speed=None, *, output_speed=None) -> dict[str, np.ndarray]:
        """Absolute member speeds (rad/s) for input speed(s) ω_I, or for output speed(s) ω_O
        (Eq. 4 with the output row instead of the input row: ω_I = ratio · ω_O)."""
        if (input_speed is None) == (output_speed is None):
            raise ValueError("give exactly one of input_speed and output_speed")
        w = (np.asarray(input_speed, dtype=float) if input_speed is not None
             else self.ratio * np.asarray(output_speed, dtype=float))
        return {m: self.unit_shaft_speed[s] * w for m, s in self.member_shaft.items()}

    @cached_property
    def _mesh_geometry(self):
        out = []
        for row in self.mesh_rows:
            try:
                out.append(mesh_transverse_geometry(row.mesh))
            except TransmissionError:
                out.append(None)
        return out

    # ---------------------------------------------------------------- torque solve
    def _lossless_state(self, known: str, known_torque: np.ndarray) -> np.ndarray:
        """Eq. (9) without losses: (n_state, n) = [λ; brake reactions; unknown torque]."""
        e = self._e_out if known == "output" else self._e_in
        return np.einsum("s,n->sn", -self._inverse[known] @ e, known_torque)

    @staticmethod
    def _split_state(state: np.ndarray, n_mesh: int, n_brake: int):
        return state[:n_mesh], state[n_mesh:n_mesh + n_brake], state[-1]

    def solve(self, input_speed, input_torque=None, *, output_torque=None,
              oil_temperature_c=90.0, loss_model: LossModel | None = None,
              torque_tolerance: float = DEFAULT_TORQUE_TOLERANCE,
              max_iterations: int = DEFAULT_MAX_ITERATIONS,
              raise_on_nonconvergence: bool = True,
              unloaded_stage_bearing_loss: bool = False,
              loss_allocation: str = DEFAULT_LOSS_ALLOCATION,
              spin_loss_model: SpinLossModel | None = None,
              _one_way_decided: bool = False) -> "PowerFlowResult":
        """Iterative power flow with losses (paper §2.3), vectorised over operating points.

        A gear with one-way clutches is solved by :func:`_solve_one_way` (engaged or
        overrunning per point, from the lossless torque flow), which calls this again for each
        state.

        Parameters
        ----------
        input_speed : float or array
            Input member speed ω_I, rad/s.
        input_torque : float or array, optional
            Torque applied to the input member by the outside (engine side), N·m. Exactly one of
            ``input_torque`` and ``output_torque`` is given.
        output_torque : float or array, optional
            Torque delivered by the output member to the load, N·m (the paper prescribes this).
        oil_temperature_c : float or array
            Oil inlet temperature, °C.
        loss_model : LossModel, optional
            Contact loss model; ``None`` is lossless.
        torque_tolerance : float
            ε_T: stop when max |T_G(n) − T_G(n−1)| ≤ ε_T (N·m) at every point.
        max_iterations : int
        raise_on_nonconvergence : bool
            Raise :class:`ConvergenceError` if not converged; otherwise flag it in the result.
        unloaded_stage_bearing_loss : bool
            Planets of a stage whose meshes carry no torque still load their bearings by
            centrifugal force. The paper counts no loss there (its losses are load dependent
            mechanical losses of loaded contacts); ``False`` (default) follows it, ``True``
            counts the bearing loss of such stages too.
        loss_allocation : {"paper", "carrier"}
            How a mesh loss becomes loss torques (module docstring): ``"paper"`` Eq. 11a on a
            central driving member (−N P̂/ω, absolute speed), ``"carrier"`` a couple in the
            carrier frame (−N P̂/(ω − ω_c) on the driving gear, reaction on the carrier). Planet
            couples (Eq. 11b) and bearing couples (Eq. 10) are the same in both.
        spin_loss_model : SpinLossModel, optional
            Load-independent losses (open-clutch and brake drag, bearing no-load drag, seals;
            :mod:`gearloss_core.losses.spinloss`), added as loss torques between the members they act
            between. ``None`` (default) is the paper's scope: load-dependent losses only.

        Returns
        -------
        PowerFlowResult
        """
        if self.one_way_all and not _one_way_decided:
            return _solve_one_way(self, input_speed, input_torque, output_torque, dict(
                oil_temperature_c=oil_temperature_c, loss_model=loss_model,
                torque_tolerance=torque_tolerance, max_iterations=max_iterations,
                raise_on_nonconvergence=raise_on_nonconvergence,
                unloaded_stage_bearing_loss=unloaded_stage_bearing_loss,
                loss_allocation=loss_allocation, spin_loss_model=spin_loss_model))
        if (input_torque is None) == (output_torque is None):
            raise ValueError("give exactly one of input_torque and output_torque")
        if loss_allocation not in LOSS_ALLOCATIONS:
            raise ValueError(f"unknown loss allocation {loss_allocation!r}; known: "
                             f"{', '.join(LOSS_ALLOCATIONS)}")
        known = "input" if input_torque is not None else "output"
        known_val = input_torque if input_torque is not None else output_torque
        w_in, t_known, temp = np.broadcast_arrays(
            np.atleast_1d(np.asarray(input_speed, dtype=float)),
            np.atleast_1d(np.asarray(known_val, dtype=float)),
            np.atleast_1d(np.asarray(oil_temperature_c, dtype=float)))
        w_in, t_known, temp = (np.array(a, dtype=float) for a in (w_in, t_known, temp))
        for name, arr in (("input speed", w_in), ("torque", t_known), ("oil temperature", temp)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite")
        model = loss_model or LossModel()
        npts = w_in.size
        n_mesh, n_brake = len(self.mesh_rows), len(self.brakes)
        shaft_speed = self.unit_shaft_speed[:, None] * w_in[None, :]
        state = self._lossless_state(known, t_known)
        lam = state[:n_mesh]
        rel = self._relative_speeds(shaft_speed)
        active = self._active_meshes(lam, rel, t_known)
        # Driving gear of each mesh (carrier frame) from the LOSSLESS flow, kept fixed during the
        # iteration: the paper's assumption (i) that losses do not change the direction of power
        # flow. Re-deciding it each iteration lets a near-zero-torque point (losses comparable to
        # the input power) flip the loss torques between members and never converge.
        drive_a = self._driving_a(lam, rel)
        lossless = type(model) is LossModel
        # Load-independent losses: fixed for the solve (speeds only); their loss torques and
        # the state change they cause are part of the iteration's constant term.
        spin, drag_torque = self._drag_torques(spin_loss_model, shaft_speed, rel, temp, active,
                                               lossless, unloaded_stage_bearing_loss)
        if spin is not None:
            drag_member = np.array([drag_torque[m] for m in self._member_names])
            state = state - self._inverse[known] @ (self._shaft_of_member @ drag_member)
        it = _Iterate(self, model, known, t_known, w_in, shaft_speed, rel, temp, active,
                      drive_a, state, unloaded_stage_bearing_loss, loss_allocation)
        if lossless:
            it.evaluate(np.arange(npts))  # zero losses; mesh forces of the (drag-loaded) flow
            it.converged[:] = True
            it.residual[:] = 0.0
        else:
            # Fixed-point iteration of §2.3. A point leaves the iteration once its torques have
            # converged; only the points still moving are evaluated again. Each point therefore
            # gets exactly the iterations it would get if solved alone: batch size does not
            # change results (a live node and an offline batch agree). Points are iterated in
            # blocks that keep the per-segment arrays of the loss model small.
            for block in it.blocks():
                it.run(block, torque_tolerance, max_iterations)
        converged, residual = it.converged, it.residual
        lam, brake, unknown = self._split_state(it.state, n_mesh, n_brake)
        iterations = int(it.point_iterations.max(initial=0))
        if not np.all(converged) and raise_on_nonconvergence:
            bad = int(np.argmax(residual))
            raise ConvergenceError(
                f"gear {gear_label(self.gear)}: power flow did not converge in "
                f"{max_iterations} iterations (residual {residual[bad]:.3g} N·m at point {bad}: "
                f"{w_in[bad]:.4g} rad/s, {t_known[bad]:.4g} N·m)")
        loss_torque = it.member_loss_torques()
        if spin is not None:
            loss_torque = {m: t + drag_torque[m] for m, t in loss_torque.items()}
        point_iterations = it.point_iterations
        if known == "input":
            t_in, t_out = t_known, unknown
        else:
            t_in, t_out = unknown, t_known
        res = PowerFlowResult._build(self, model, w_in, t_in, t_out, temp, lam, brake,
                                     shaft_speed, it, loss_torque, iterations, converged,
                                     residual, active)
        res.point_iterations = point_iterations
        res.loss_allocation = loss_allocation
        res.spin = spin
        return res

    def spin_losses(self, spin_model: SpinLossModel, input_speed, input_torque,
                    oil_temperature_c, loss_model: LossModel | None = None,
                    unloaded_stage_bearing_loss: bool = False) -> SpinLosses:
        """The load-independent losses :meth:`solve` adds at these points (input speed rad/s,
        input torque N·m, oil °C; arrays), without the power flow: they depend on the speeds,
        the oil temperature and on which stages the lossless flow loads (planet-bearing M0,
        :mod:`gearloss_core.losses.spinloss`), all known before the iteration. Same code as the solve,
        so the same values; the table evaluator adds them to its interpolated load-dependent
        losses."""
        w_in, t_in, temp = (np.array(a, dtype=float) for a in np.broadcast_arrays(
            np.atleast_1d(np.asarray(input_speed, dtype=float)),
            np.atleast_1d(np.asarray(input_torque, dtype=float)),
            np.atleast_1d(np.asarray(oil_temperature_c, dtype=float))))
        model = loss_model or LossModel()
        shaft_speed = self.unit_shaft_speed[:, None] * w_in[None, :]
        lam = self._lossless_state("input", t_in)[:len(self.mesh_rows)]
        rel = self._relative_speeds(shaft_speed)
        active = self._active_meshes(lam, rel, t_in)
        spin, _ = self._drag_torques(spin_model, shaft_speed, rel, temp, active,
                                     type(model) is LossModel, unloaded_stage_bearing_loss,
                                     loss_torques=False)
        return spin

    def _drag_torques(self, spin_model, shaft_speed, rel, temp, active, lossless: bool,
                      unloaded_stage_bearing_loss: bool, loss_torques: bool = True):
        """Load-independent losses (:mod:`gearloss_core.losses.spinloss`) and their loss torques per
        member: each part's drag torque acts on its two members, equal and opposite, opposing
        their relative motion (a part with one member: against the housing, whose reaction
        is outside the balance); the planet-bearing no-load torque is a couple on the planet
        with its reaction on the carrier, as the load-dependent bearing loss (Eq. 10). Their
        work, −T |Δω| per part, is then exactly the part's loss in the energy balance.
        Returns (None, None) without a spin-loss model; (spin, None) without
        ``loss_torques``."""
        if spin_model is None:
            return None, None
        npts = shaft_speed.shape[1]
        member_speeds = {m: shaft_speed[s] for m, s in self.member_shaft.items()}
        # Where the load-dependent model gives the planet bearings a loss (as in
        # _evaluate_losses): stages carrying torque; every stage with
        # unloaded_stage_bearing_loss; none with the lossless model.
        carries = self.stage_carries(active) | unloaded_stage_bearing_loss
        modelled = {st.name: carries[i] & (not lossless)
                    for i, st in enumerate(self.transmission.stages)}
        spin = spin_model.evaluate(self.transmission, self.engaged, member_speeds, rel, temp,
                                   modelled)
        # A part touching an idle free shaft (speed not fixed by the gear: NaN) drags it along at
        # its partner's speed: no slip, no drag (an assumption; a shaft between two open
        # elements would float at the speed where their drags balance).
        idle = self._idle_members
        if idle:
            for part in spin.parts():
                if idle.intersection(part.members):
                    part.relative_speed = np.zeros(npts)
                    part.torque = np.zeros(npts)
                    part.power_w = np.zeros(npts)
        if not loss_torques:
            return spin, None
        lt = {m: np.zeros(npts) for m in self.member_shaft}
        for part in spin.parts():
            t = -part.torque * np.sign(part.relative_speed)  # on member 0
            if part.kind == "planet_bearings":
                planet, carrier = part.members
                lt[planet] += t
                lt[carrier] -= part.branches * t
                continue
            lt[part.members[0]] += t
            if len(part.members) > 1:
                lt[part.members[1]] -= t
        return spin, lt

    @cached_property
    def _idle_members(self) -> frozenset[str]:
        """Members on idle free shafts (speed not fixed by the gear)."""
        return frozenset(m for s in self.idle_shafts for m in self.shaft_members[s])

    def stage_carries(self, active: np.ndarray) -> np.ndarray:
        """(n_stage, n) bool: the stage has a mesh that carries torque (``active``, from
        :meth:`_active_meshes`), in the order of ``transmission.stages``."""
        rows = self._stage_mesh_rows
        return np.array([active[r].any(axis=0) if r.size else np.zeros(active.shape[1], bool)
                         for r in rows]).reshape(len(rows), active.shape[1])

    @cached_property
    def _mesh_keys(self) -> list[str]:
        """Per mesh row, its key in the stage's results (:func:`mesh_key`)."""
        return [mesh_key(row.stage, row.mesh) for row in self.mesh_rows]

    @cached_property
    def _planets(self) -> list[tuple[Stage, str]]:
        """(stage, pin member) of every planet type, stages in order; and below, the index of
        each one's stage."""
        return [(st, pm) for st in self.transmission.stages for pm in st.pin_members]

    @cached_property
    def _planet_stage_index(self) -> list[int]:
        stages = self.transmission.stages
        return [stages.index(st) for st, _ in self._planets]

    @cached_property
    def _mesh_branches(self) -> np.ndarray:
        """Per mesh row, the planet branches of its stage (meshes of that kind)."""
        return np.array([row.stage.planets for row in self.mesh_rows], dtype=float)

    @cached_property
    def _stage_mesh_rows(self) -> list[np.ndarray]:
        """Per stage (``transmission.stages`` order), the indices of its mesh rows."""
        return [np.array([j for j, row in enumerate(self.mesh_rows) if row.stage is st],
                         dtype=int) for st in self.transmission.stages]

    def _active_meshes(self, lam, rel, known_torque) -> np.ndarray:
        """(n_mesh, n) bool: the mesh carries torque and has relative motion in the LOSSLESS
        power flow. This is the paper's 'loaded' (its assumption (i): losses do not change the
        kinematics or the direction of power flow); only such meshes, and the bearings of stages
        that have one, are given losses. A stage that carries only the small torque needed to
        react losses elsewhere would otherwise be evaluated at a near-zero load, where the EHL
        rolling-loss laws (almost load independent) are outside their validity."""
        tol = 1e-9 * np.abs(known_torque)
        tau = lam * self._torque_on_a[:, None]
        return (np.abs(tau) > tol) & (self._gear_a_speeds(rel, lam.shape[1]) != 0.0)

    def _gear_a_speeds(self, rel: dict[str, np.ndarray], npts: int) -> np.ndarray:
        """(n_mesh, n): speed of each mesh's gear a relative to its carrier."""
        return np.array([rel[row.mesh.gear_a.member] for row in self.mesh_rows]).reshape(
            len(self.mesh_rows), npts)

    # ---------------------------------------------------------------- losses
    def _relative_speeds(self, shaft_speed: np.ndarray) -> dict[str, np.ndarray]:
        """ω_member − ω_carrier of every gear, with round-off of a locked stage (e.g. 1e-14
        rad/s) set to 0. Speeds do not change during the iteration: computed once per solve."""
        members, gear_shaft, carrier_shaft = self._gear_carrier_shafts
        scale = np.max(np.abs(shaft_speed), axis=0)
        rel = shaft_speed[gear_shaft] - shaft_speed[carrier_shaft]
        rel = np.where(np.abs(rel) <= 1e-12 * scale, 0.0, rel)
        return dict(zip(members, rel))

    @cached_property
    def _gear_carrier_shafts(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        """Every gear member of every stage, with its shaft and its carrier's shaft."""
        pairs = [(g.member, self.member_shaft[g.member], self.member_shaft[st.carrier])
                 for st in self.transmission.stages for g in st.gears]
        return ([m for m, _, _ in pairs], np.array([s for _, s, _ in pairs], dtype=int),
                np.array([c for _, _, c in pairs], dtype=int))

    @cached_property
    def _pitch_radius(self) -> np.ndarray:
        """Per mesh, the radius of gear a at which the tangential force is taken (operating
        pitch circle; the reference circle if the file gives no centre distance; NaN if
        neither is known)."""
        out = np.full(len(self.mesh_rows), np.nan)
        for j, row in enumerate(self.mesh_rows):
            mesh, geo = row.mesh, self._mesh_geometry[j]
            if geo is not None:
                out[j] = geo.pitch_radius_a
            elif mesh.normal_module is not None and mesh.helix_angle is not None:
                out[j] = 0.5 * mesh.gear_a.teeth * mesh.normal_module / math.cos(mesh.helix_angle)
        return out

    @cached_property
    def _member_mesh_torque(self) -> np.ndarray:
        """(members in ``member_shaft`` order, n_mesh): torque all meshes of a row exert on a
        member per unit λ (a planet: one mesh, it is one planet's balance; a central member or
        carrier: the stage's ``planets`` branches)."""
        out = np.zeros((len(self.member_shaft), len(self.mesh_rows)))
        index = {m: i for i, m in enumerate(self.member_shaft)}
        for j, per in enumerate(self.mesh_member_torque):
            nplan = self.mesh_rows[j].stage.planets
            for m, g in per.items():
                out[index[m], j] += (1.0 if m in self.planet_members else float(nplan)) * g
        return out

    @cached_property
    def _torque_on_a(self) -> np.ndarray:
        """Per mesh, the torque one mesh exerts on gear a per unit multiplier λ (g_ja)."""
        return np.array([self.mesh_member_torque[j][row.mesh.gear_a.member]
                         for j, row in enumerate(self.mesh_rows)], dtype=float)

    def mesh_forces(self, lam: np.ndarray):
        """(torque on gear a of one mesh, N·m; |tangential force|, N), each (n_mesh, n)."""
        torque_a = lam * self._torque_on_a[:, None]
        return torque_a, np.abs(torque_a) / self._pitch_radius[:, None]

    def _planet_loads(self, lam: np.ndarray, carrier_speed_squared: np.ndarray) -> np.ndarray:
        """Bearing load of each planet (N, magnitude, per planet; planets in stage order, n)
        from the mesh multipliers λ (n_mesh, n) and ω_c² of each planet's carrier (planets, n):
        the mesh forces on the planet (tangential + separating, in the carrier frame) plus its
        centrifugal force.

        Notes
        -----
        A mesh exerting the couple τ on the planet acts at the contact side u (unit vector from
        the planet centre toward the partner for an external mesh, away from the centre of an
        internal gear) with the transverse tangential force (τ/r_w)(ẑ × u) and the separating
        force −(|τ|/r_w) tan α_wt u. The centrifugal force m_p r_c ω_c² acts radially outward;
        m_p is the planet's mass as a ring between its bearing bore and the mean of its tip and
        root diameters. Axial forces and tilting moments of helical meshes are not included.
        NaN where the file gives no centre distance.
        """
        tx, ty, sx, sy, cf, _, known = self._planet_force_matrices
        alam = np.abs(lam)
        fx = (np.einsum("pj,jn->pn", tx, lam) + np.einsum("pj,jn->pn", sx, alam)
              + cf[0][:, None] * carrier_speed_squared)
        fy = (np.einsum("pj,jn->pn", ty, lam) + np.einsum("pj,jn->pn", sy, alam)
              + cf[1][:, None] * carrier_speed_squared)
        load = np.hypot(fx, fy)
        return load if self._planet_geometry_known else np.where(known[:, None], load, np.nan)

    @cached_property
    def _planet_geometry_known(self) -> bool:
        """Every planet's force terms are known (:attr:`_planet_force_matrices`)."""
        return bool(self._planet_force_matrices[-1].all())

    @cached_property
    def _planet_force_matrices(self):
        """:attr:`_planet_force_terms` as matrices (planets × meshes): tangential x/y per unit
        λ, separating x/y per unit |λ|, centrifugal x/y per unit ω_c², carrier shafts, and
        whether the geometry is known."""
        terms_all = self._planet_force_terms
        shape = (len(terms_all), len(self.mesh_rows))
        tx, ty, sx, sy = (np.zeros(shape) for _ in range(4))
        cf = np.zeros((2, shape[0]))
        known = np.ones(shape[0], dtype=bool)
        for i, (pm, _, terms, c) in enumerate(terms_all):
            if terms is None:
                known[i] = False
                continue
            for j, g, ax, ay, bx, by in terms:
                tx[i, j] += g * ax
                ty[i, j] += g * ay
                sx[i, j] += abs(g) * bx
                sy[i, j] += abs(g) * by
            cf[:, i] = c
        carrier_shaft = np.array([t[1] for t in terms_all], dtype=int)
        return tx, ty, sx, sy, cf, carrier_shaft, known

    @cached_property
    def _planet_force_terms(self) -> list:
        """Per planet pin (keyed by its first gear), the constant coefficients of
        :meth:`_planet_loads` (geometry only): for each mesh j on a gear of the pin,
        (j, g_jp, tangential x/y per unit τ, separating x/y per unit |τ|), and the centrifugal
        force vector per unit ω_c². A stepped planet's bearing takes the vector sum of the
        meshes on all its gears (their axial offset, a tilting moment, is not modelled)."""
        out: list[tuple[str, int, list | None, np.ndarray | None]] = []
        for st in self.transmission.stages:
            positions = self._planet_positions(st)
            carrier_shaft = self.member_shaft[st.carrier]
            for pin in st.planet_pins:
                pos = positions.get(pin[0])
                if pos is None:
                    out.append((pin[0], carrier_shaft, None, None))
                    continue
                terms: list | None = []
                for j, row in enumerate(self.mesh_rows):
                    gears_on_pin = [m for m in pin if m in row.coeff] if row.stage is st else []
                    if not gears_on_pin:
                        continue
                    pm = gears_on_pin[0]
                    geo = self._mesh_geometry[j]
                    if geo is None:
                        terms = None
                        break
                    mesh = row.mesh
                    partner = mesh.gear_b if mesh.gear_a.member == pm else mesh.gear_a
                    r_w = geo.pitch_radius_a if mesh.gear_a.member == pm else geo.pitch_radius_b
                    if partner.internal:
                        u = pos / np.linalg.norm(pos)
                    else:
                        d = positions.get(partner.member, np.zeros(2)) - pos
                        u = d / np.linalg.norm(d)
                    tan_a = math.tan(geo.operating_pressure_angle)
                    g = self.mesh_member_torque[j][pm]
                    assert terms is not None
                    terms.append((j, g, -u[1] / r_w, u[0] / r_w, -tan_a * u[0] / r_w,
                                  -tan_a * u[1] / r_w))
                mass = sum(self._planet_mass(st, m) for m in pin)
                cf = mass * pos  # m r_c ω_c² along the radius
                out.append((pin[0], carrier_shaft, terms, cf))
        return out

    @staticmethod
    def _planet_positions(st: Stage) -> dict[str, np.ndarray]:
        """Planet centres in the carrier frame (m), :func:`~gearloss_core.gearbox.geometry.
        planet_centres`; called once per gear by :attr:`_planet_force_terms`."""
        return {m: np.array(xy) for m, xy in planet_centres(st).items()}

    @staticmethod
    def _planet_mass(st: Stage, member: str) -> float:
        gear = next(g for g in st.gears if g.member == member)
        b = next((m.face_width for m in st.meshes if m.face_width is not None), None)
        if (gear.material is None or gear.outside_diameter is None or gear.root_diameter is None
                or b is None):
            return 0.0
        d_mean = 0.5 * (gear.outside_diameter + gear.root_diameter)
        bore = st.bearing.outer_race_diameter if st.bearing is not None else 0.0
        return gear.material.density * math.pi / 4 * (d_mean ** 2 - bore ** 2) * b

    def _loss_jacobian(self, known: str, drive_a: np.ndarray,
                       allocation: str = DEFAULT_LOSS_ALLOCATION):
        """Member loss torques and state change per watt of each component loss at unit input
        speed, for one pattern of driving gears ``drive_a`` (n_mesh,) bool and one loss-torque
        ``allocation`` ("paper" | "carrier"; both are linear in the losses).

        With the driving gears fixed (assumption (i)) the loss torques of Eqs. 10–11 are linear
        in the component losses and inversely proportional to the input speed, so
        :meth:`_loss_torques` is evaluated once per gear and pattern with a unit loss in each
        component (one mesh of each kind: sliding + rolling; one bearing of each planet type)
        and the torque balance is solved for it. Returns (member loss torques (members, comp),
        state change (n_state, comp)), cached.
        """
        key = (known, allocation, drive_a.tobytes())
        cache = self.__dict__.setdefault("_jacobians", {})
        if key in cache:
            return cache[key]
        n_mesh = len(self.mesh_rows)
        planets = [(st, pm) for st in self.transmission.stages for pm in st.pin_members]
        ncomp = n_mesh + len(planets)
        shaft_speed = np.repeat(self.unit_shaft_speed[:, None], ncomp, axis=1)
        rel = self._relative_speeds(shaft_speed)
        unit = np.eye(ncomp)
        zero, nan = np.zeros(ncomp), np.full(ncomp, np.nan)
        losses = _Losses(
            [MeshOperatingState(rel[r.mesh.gear_a.member], rel[r.mesh.gear_b.member], zero, zero,
                                zero) for r in self.mesh_rows],
            [MeshLoss(unit[j], zero, nan, nan) for j in range(n_mesh)],
            {pm: BearingOperatingState(rel[pm], shaft_speed[self.member_shaft[st.carrier]], zero,
                                       zero) for st, pm in planets},
            {pm: BearingLoss(unit[n_mesh + i], nan) for i, (st, pm) in enumerate(planets)})
        lt = self._loss_torques(losses, shaft_speed, np.repeat(drive_a[:, None], ncomp, axis=1),
                                allocation)
        member = np.array([lt[m] for m in self._member_names])
        state = -self._inverse[known] @ (self._shaft_of_member @ member)
        cache[key] = (member, state)
        return cache[key]

    def _driving_a(self, lam, rel) -> np.ndarray:
        """(n_mesh, n) bool: gear a drives the mesh in the carrier frame (the power the mesh
        delivers to it, τ_a (ω_a − ω_c), is negative)."""
        return lam * self._torque_on_a[:, None] * self._gear_a_speeds(rel, lam.shape[1]) < 0

    def _loss_torques(self, losses: "_Losses", shaft_speed, drive_a,
                      allocation: str = DEFAULT_LOSS_ALLOCATION) -> dict[str, np.ndarray]:
        """Loss torques T̂ per member from component losses (Eqs. 10–11, or the carrier-frame
        couple of the module docstring for ``allocation="carrier"``)."""
        npts = shaft_speed.shape[1]
        lt = {m: np.zeros(npts) for m in self.member_shaft}
        speed_scale = np.max(np.abs(shaft_speed), axis=0)
        fixed_tol = 1e-9 * np.where(speed_scale > 0, speed_scale, 1.0)

        def carrier_frame_couple(gear: str, carrier: str, power: np.ndarray, wrel: np.ndarray,
                                 branches: int):
            # Couple −P/(ω − ω_c) on the gear, reaction on the carrier from all branches
            # (Eq. 10/11b on a planet; the carrier allocation on a central member, branches 1)
            t = np.divide(-power, wrel, out=np.zeros(npts), where=np.abs(wrel) > fixed_tol)
            lt[gear] += t
            lt[carrier] -= branches * t

        for j, row in enumerate(self.mesh_rows):
            mesh, st = row.mesh, row.stage
            ml = losses.mesh_losses[j]
            p_one = np.asarray(ml.sliding) + np.asarray(ml.rolling)
            if not np.any(p_one):
                continue
            s = losses.mesh_states[j]
            a, b = mesh.gear_a.member, mesh.gear_b.member
            drive_member = np.where(drive_a[j], 0, 1)  # 0 -> a, 1 -> b
            wabs_a = shaft_speed[self.member_shaft[a]]
            wabs_b = shaft_speed[self.member_shaft[b]]
            fixed_a = np.abs(wabs_a) <= fixed_tol
            fixed_b = np.abs(wabs_b) <= fixed_tol
            if allocation == "carrier":  # always the driving gear: ω − ω_c ≠ 0 when loaded
                apply_a = drive_a[j]
            else:  # the driving gear fixed in the ground frame -> apply to the driven one
                apply_a = np.where(drive_member == 0, ~fixed_a, fixed_b)
            for member, mask, wrel in ((a, apply_a, s.omega_a), (b, ~apply_a, s.omega_b)):
                if not np.any(mask):
                    continue
                power = np.where(mask, p_one, 0.0)
                if member in self.planet_members:
                    carrier_frame_couple(member, st.carrier, power, wrel, st.planets)
                elif allocation == "carrier":  # all N meshes act on a central member
                    carrier_frame_couple(member, st.carrier, power * st.planets, wrel, 1)
                else:
                    wabs = shaft_speed[self.member_shaft[member]]
                    total = power * st.planets  # all N meshes act on a central member (Eq. 11a)
                    lt[member] += np.divide(
                        -total, wabs, out=np.zeros(npts), where=np.abs(wabs) > fixed_tol)
        for st in self.transmission.stages:
            for pm in st.pin_members:
                bl = losses.bearing_losses[pm]
                bs = losses.bearing_states[pm]
                carrier_frame_couple(pm, st.carrier, np.asarray(bl.total), bs.omega_planet,
                                     st.planets)
        return lt


# ------------------------------------------------------------------ one-way clutches
def _release_candidates(one_way: tuple[str, ...]) -> list[frozenset[str]]:
    """Sets of one-way clutches to take as overrunning, fewest first (all engaged first)."""
    from itertools import combinations

    return [frozenset(c) for k in range(len(one_way) + 1) for c in combinations(one_way, k)]


def _solve_one_way(train: GearTrain, input_speed, input_torque, output_torque, kw: dict):
    """Solve a gear with one-way clutches (freewheels, sprags).

    Notes
    -----
    A one-way clutch is a reaction that can only push one way: engaged it holds its members
    together (a brake row, or ω_a − ω_b = 0), and its reaction torque μ on member a must oppose
    the locked direction, μ · locks ≤ 0; overrunning it is open and its members turn in its free
    direction, (ω_a − ω_b) · locks ≤ 0. Per point the state is the first of the candidate
    states (all engaged, then fewer engaged) in which every engaged one carries torque in its
    locking direction in the LOSSLESS torque flow (the paper's assumption (i): losses do not
    reverse the power flow) and every overrunning one turns freely. Where no state qualifies,
    the gear is held only by one-way clutches that would have to pull (coast in a gear held by a
    sprag): it freewheels and transmits no torque. That result has zero torques and losses,
    ``freewheeling`` True and the member speeds of the engaged state (the sprag at zero slip;
    the real speeds then depend on the engine and vehicle, which are not modelled). The loss
    solve of each state is :meth:`GearTrain.solve`.
    """
    if (input_torque is None) == (output_torque is None):
        raise ValueError("give exactly one of input_torque and output_torque")
    known = "input" if input_torque is not None else "output"
    w, t, temp = (np.array(a, dtype=float) for a in np.broadcast_arrays(
        np.atleast_1d(np.asarray(input_speed, dtype=float)),
        np.atleast_1d(np.asarray(input_torque if known == "input" else output_torque,
                                 dtype=float)),
        np.atleast_1d(np.asarray(kw["oil_temperature_c"], dtype=float))))
    n = w.size
    todo = np.arange(n)
    groups: list[tuple[GearTrain | None, np.ndarray]] = []  # None: freewheeling
    for rel in _release_candidates(train.one_way_all):
        if todo.size == 0:
            break
        tr = train._released_train(rel)
        if isinstance(tr, TransmissionError):
            continue
        ok = np.ones(todo.size, dtype=bool)
        for e in rel:
            ok &= np.where(w[todo] >= 0, tr.overrun_direction_ok(e, 1.0),
                           tr.overrun_direction_ok(e, -1.0))
        if tr.one_way and ok.any():
            idx = todo[ok]
            probe = tr.solve(w[idx], **{f"{known}_torque": t[idx]},
                             oil_temperature_c=temp[idx], _one_way_decided=True)
            tol = 1e-12 * np.abs(t[idx])
            pulls = np.zeros(idx.size, dtype=bool)
            for e in tr.one_way:
                pulls |= probe.brake_torques[e] * tr.transmission.shift_elements[e].locks > tol
            ok[np.flatnonzero(ok)[pulls]] = False
        if ok.any():
            groups.append((tr, todo[ok]))
            todo = todo[~ok]
    if todo.size:
        groups.append((None, todo))
    parts = []
    for tr, idx in groups:
        if tr is None:
            torque_kw: dict[str, Any] = {f"{known}_torque": np.zeros(idx.size)}
            res = train.solve(w[idx], **torque_kw,
                              oil_temperature_c=temp[idx], _one_way_decided=True,
                              loss_allocation=kw["loss_allocation"])
            res.loss_model = getattr(kw["loss_model"] or LossModel(), "name", "?")
            res.freewheeling = np.ones(idx.size, dtype=bool)
            res.one_way_engaged = {e: np.zeros(idx.size, dtype=bool) for e in train.one_way_all}
        else:
            given: dict[str, Any] = {f"{known}_torque": t[idx], **kw,
                                     "oil_temperature_c": temp[idx]}
            res = tr.solve(w[idx], **given, _one_way_decided=True)
            res.freewheeling = np.zeros(idx.size, dtype=bool)
            res.one_way_engaged = {e: np.full(idx.size, e not in tr.released, dtype=bool)
                                   for e in train.one_way_all}
        parts.append((idx, res))
    if len(parts) == 1:
        return parts[0][1]
    merged = _merge([r for _, r in parts], [i for i, _ in parts], n)
    merged.iterations = max(r.iterations for _, r in parts)
    return merged


def _merge(values: list, idxs: list[np.ndarray], n: int):
    """One result over n points from results over the point subsets ``idxs`` (arrays over
    points, or dataclasses/lists/dicts of them; scalars from the first; a part without an
    entry contributes zeros there)."""
    present = [(v, i) for v, i in zip(values, idxs) if v is not None]
    if not present:
        return None
    first = present[0][0]
    if is_dataclass(first):
        dataclass_type: Any = type(first)
        return dataclass_type(**{f.name: _merge([getattr(v, f.name) if v is not None else None
                                               for v in values], idxs, n)
                              for f in fields(first)})
    if isinstance(first, dict):
        keys = list(dict.fromkeys(k for v, _ in present for k in v))
        return {k: _merge([v.get(k) if v is not None else None for v in values], idxs, n)
                for k in keys}
    if isinstance(first, list):
        return [_merge([v[j] if v is not None else None for v in values], idxs, n)
                for j in range(len(first))]
    per_point = [(np.asarray(v), i) for v, i in present
                 if np.ndim(v) == 1 and np.size(v) == i.size]
    if not per_point:
        return first
    out = np.zeros(n, dtype=np.result_type(*[a.dtype for a, _ in per_point]))
    for v, i in present:
        if np.ndim(v) == 1 and np.size(v) == i.size or np.size(v) == 1:
            out[i] = np.broadcast_to(np.ravel(np.asarray(v)), i.shape)
    return out


#: Operating points iterated together (bounds the loss model's per-segment arrays: ~150 contact
#: segments per mesh and point). Points iterate independently, so the block size does not change
#: results (checked: identical losses and iteration counts at 32 and 128). 32 points keep a
#: block's arrays in the CPU caches: the 8 × 32 × 32 map of benchmarks/bench_core.py took
#: 2.0–2.1 s with blocks of 16–48 points against 2.3–2.4 s with 128 (one run, 2 cores).
SOLVE_BLOCK_POINTS = 32


def _deferred_mesh_losses(prepared, tangential_force, torque_a):
    """(sliding, rolling, outputs) of a prepared mesh-loss evaluator, with ``outputs()`` giving
    (min_film_parameter, mean_friction_coefficient) (:meth:`~gearloss_core.losses.lossmodel.
    PreparedMeshLosses.evaluate_losses`; an evaluator with ``evaluate`` only gets them
    computed at once)."""
    deferred = getattr(prepared, "evaluate_losses", None)
    if deferred is not None:
        return deferred(tangential_force, torque_a)
    sliding, rolling, film, mu = prepared.evaluate(tangential_force, torque_a)
    return sliding, rolling, lambda: (film, mu)


def _rows_at(rows, at):
    """Index of rows ``rows`` (a slice or indices) at the points ``at`` (a slice or indices)
    of a (rows, points) array."""
    if isinstance(rows, slice) or isinstance(at, slice):
        return rows, at
    return np.ix_(rows, at)


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` (sorted point indices) as a slice where it is one contiguous run (indexing with
    it then gives views, and assigning through it needs no fancy indexing), else itself."""
    if idx.size and idx[-1] - idx[0] + 1 == idx.size:
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


class _Iterate:
    """The fixed-point iteration of one :meth:`GearTrain.solve` (paper §2.3) over n points.

    Holds the torque state [λ; brake reactions; unknown torque] (n_state, n), and, per mesh and
    planet, the forces at which the losses were last evaluated and those losses. A state update
    is state = state₀ + K p: the lossless state (plus the constant state change of the
    load-independent drag torques) plus the per-point matrix K (from
    :meth:`GearTrain._loss_jacobian`, ∝ 1/ω_I) times the component losses p.

    Convergence and relaxation. The fixed-point map is x ↦ G(x) = state₀ + K p(x). A plain
    step sets x ← G(x) and its torque change |G(x) − x| is the fixed-point residual. After
    :data:`RELAXATION_AFTER` plain steps a point still moving is under-relaxed on its losses,
    p ← p + β (p(x) − p); since the state is linear in p for fixed driving gears, the state
    moves by β (G(x) − x) exactly, so the measured change is divided by β: the convergence test
    is always on the true residual |G(x) − x|_∞ ≤ ε_T, never on a step shortened by relaxation
    (which would stop a slowly relaxed point early, up to 1/β × ε_T from its fixed point).
    β starts at :data:`RELAXATION` and is halved (down to :data:`MIN_RELAXATION`) whenever the
    true residual of a relaxed step is not below that of the step before. This breaks the limit
    cycles of a mesh whose torque crosses zero, where the loss is steeper in the torque than any
    fixed β contracts (e.g. urban bag, 4th gear, 3.3 N·m at 150 rad/s and 20 °C oil with the
    clutch drag larger than a third of the input power: β = 0.5 cycled with a true residual of
    1.6e-3 N·m). A point that converges in plain steps is unaffected; a relaxed point stops at
    the same fixed point, within ε_T.
    """

    def __init__(self, train: GearTrain, model: LossModel, known, t_known, w_in, shaft_speed,
                 rel, temp, active, drive_a, state, unloaded_stage_bearing_loss,
                 allocation: str = DEFAULT_LOSS_ALLOCATION):
        self.train, self.model = train, model
        self.temp, self.active = temp, active
        self.unloaded_stage_bearing_loss = unloaded_stage_bearing_loss
        n = w_in.size
        rows = train.mesh_rows
        n_mesh = len(rows)
        self.planets = train._planets
        self.state0, self.state = state, state.copy()
        self.converged = np.zeros(n, dtype=bool)
        self.residual = np.full(n, np.inf)
        self.point_iterations = np.zeros(n, dtype=int)
        self.omega_a = np.array([rel[r.mesh.gear_a.member] for r in rows]).reshape(n_mesh, n)
        self.omega_b = np.array([rel[r.mesh.gear_b.member] for r in rows]).reshape(n_mesh, n)
        self.omega_planet = np.array([rel[pm] for _, pm in self.planets]).reshape(-1, n)
        self.omega_carrier = np.array([shaft_speed[train.member_shaft[st.carrier]]
                                       for st, _ in self.planets]).reshape(-1, n)
        self.carries = train.stage_carries(active)[train._planet_stage_index].reshape(-1, n)
        z_mesh, z_planet = np.zeros((n_mesh, n)), np.zeros((len(self.planets), n))
        self.torque_a, self.tangential_force = z_mesh.copy(), z_mesh.copy()
        self.sliding, self.rolling = z_mesh.copy(), z_mesh.copy()
        self.film, self.mu = np.full_like(z_mesh, np.nan), np.full_like(z_mesh, np.nan)
        self.radial_load, self.bearing = z_planet.copy(), z_planet.copy()
        self.bearing_film = np.full_like(z_planet, np.nan)
        self.beta = np.ones(n)  # relaxation factor per point (1: plain step)
        self._pending_outputs = None  # deferred film/μ outputs of the last evaluation
        self.last_residual = np.zeros_like(state)  # G(x) − x of the previous step
        # loss Jacobians per pattern of driving gears, scaled by 1/ω_I (0 at standstill)
        if n == 1:  # np.unique(axis=0) costs more than a whole iteration of one point
            patterns, which = drive_a.T, np.zeros(1, dtype=int)
        else:
            patterns, which = np.unique(drive_a.T, axis=0, return_inverse=True)
        jac = [train._loss_jacobian(known, np.ascontiguousarray(p), allocation)
               for p in patterns]
        which = np.asarray(which).ravel()
        moving = w_in != 0.0
        w_safe = np.where(moving, w_in, 1.0)[:, None, None]
        with np.errstate(over="ignore"):
            member_jac = np.array([m for m, _ in jac])[which] / w_safe
            state_jac = np.array([k for _, k in jac])[which] / w_safe
        # A speed so close to zero that 1/ω overflows (a denormal, e.g. 5e-324 rad/s) is
        # standstill to machine precision, as its losses (which underflow to 0): without this,
        # inf × 0 gives a NaN state that never converges.
        moving &= (np.isfinite(member_jac).all(axis=(1, 2))
                   & np.isfinite(state_jac).all(axis=(1, 2)))
        self.member_jac = np.where(moving[:, None, None], member_jac, 0.0)
        self.state_jac = np.where(moving[:, None, None], state_jac, 0.0)
        self.carrier_speed_squared = self.omega_carrier ** 2

    def blocks(self):
        n = self.state.shape[1]
        return [np.arange(a, min(a + SOLVE_BLOCK_POINTS, n))
                for a in range(0, n, SOLVE_BLOCK_POINTS)]

    def _prepare(self, idx):
        """Loss evaluators of the meshes and bearings that lose anything at the points idx."""
        model, rows = self.model, self.train.mesh_rows
        used = np.flatnonzero(self.active[:, idx].any(axis=1))
        prep_m = prep_b = None
        if used.size:
            temp = np.broadcast_to(self.temp[idx], (used.size, idx.size))
            prep_m = model.prepare_meshes([rows[j].mesh for j in used],
                                          self.omega_a[used][:, idx], self.omega_b[used][:, idx],
                                          temp, self.active[used][:, idx])
        if self.unloaded_stage_bearing_loss:
            ev = np.arange(len(self.planets))
        else:
            ev = np.flatnonzero(self.carries[:, idx].any(axis=1))
        if ev.size:
            prep_b = model.prepare_bearings([self.planets[i][0] for i in ev],
                                            [self.planets[i][0].bearing for i in ev],
                                            self.omega_planet[ev][:, idx],
                                            self.omega_carrier[ev][:, idx], self.temp[idx])
        # evaluating every mesh / bearing: the results need no scatter
        all_m = used.size == len(rows)
        all_b = ev.size == len(self.planets)
        return (used, prep_m, all_m), (ev, prep_b, all_b)

    #: per-point arrays that :meth:`evaluate` stores (the losses and their outputs)
    _LOSS_FIELDS = ("sliding", "rolling", "film", "mu", "bearing", "bearing_film")

    def evaluate(self, idx, prepared=None):
        """Losses at the current state of the points idx (stored), relaxed with each point's β
        (:attr:`beta`, 1 = plain); returns the component losses (n_comp, len(idx))."""
        train = self.train
        at = _as_slice(idx)  # a run of points: views instead of copies
        lam = self.state[:len(train.mesh_rows), at]
        torque_a, ft = train.mesh_forces(lam)
        loads = train._planet_loads(lam, self.carrier_speed_squared[:, at])
        self.torque_a[:, at], self.tangential_force[:, at] = torque_a, ft
        self.radial_load[:, at] = loads
        if prepared is None:
            return None
        (used, prep_m, all_m), (ev, prep_b, all_b) = prepared
        # Only the rows of the meshes and bearings evaluated are written: the others keep their
        # initial no-loss values (0 W, NaN film) for the whole block.
        new = {}
        mesh_outputs = None
        mesh_at = _rows_at(slice(None) if all_m else used, at)
        if prep_m is not None:
            new["sliding"], new["rolling"], mesh_outputs = _deferred_mesh_losses(
                prep_m, ft if all_m else ft[used], torque_a if all_m else torque_a[used])
        bearing_at = _rows_at(slice(None) if all_b else ev, at)
        if prep_b is not None:
            bt, bfilm = prep_b.evaluate(loads if all_b else loads[ev])
            if not all_b and not self.unloaded_stage_bearing_loss:
                carries = self.carries[bearing_at]
                bt, bfilm = np.where(carries, bt, 0.0), np.where(carries, bfilm, np.nan)
            new["bearing"], new["bearing_film"] = bt, bfilm
        beta = self.beta[at]
        relaxed = beta < 1.0
        if relaxed.any():  # the film and friction outputs are current from the step before
            if mesh_outputs is not None:
                new["film"], new["mu"] = mesh_outputs()
            new = {k: np.where(relaxed, (1.0 - beta) * getattr(self, k)[
                bearing_at if k.startswith("bearing") else mesh_at] + beta * v, v)
                for k, v in new.items()}
            self._pending_outputs = None
        else:
            self._pending_outputs = (mesh_outputs, used, all_m)
        for k, v in new.items():
            getattr(self, k)[bearing_at if k.startswith("bearing") else mesh_at] = v
        return np.concatenate([self.sliding[:, at] + self.rolling[:, at], self.bearing[:, at]])

    def _store_outputs(self, todo, at, finishing):
        """Store the film and friction outputs of the last evaluation (deferred in
        :meth:`evaluate`: the iteration does not use them) for the points of ``todo`` whose
        last evaluation it may be (``finishing``, bool)."""
        if self._pending_outputs is None or not finishing.any():
            return
        mesh_outputs, used, all_m = self._pending_outputs
        self._pending_outputs = None
        if mesh_outputs is None:
            return
        film, mu = mesh_outputs()
        rows = slice(None) if all_m else used
        if finishing.all():
            self.film[_rows_at(rows, at)], self.mu[_rows_at(rows, at)] = film, mu
        else:
            cols = todo[finishing]
            self.film[_rows_at(rows, cols)] = film[:, finishing]
            self.mu[_rows_at(rows, cols)] = mu[:, finishing]

    def run(self, block, torque_tolerance, max_iterations):
        todo = block
        prepared = self._prepare(todo)
        for iteration in range(1, max_iterations + 1):
            p = self.evaluate(todo, prepared)
            at = _as_slice(todo)
            new_state = self.state0[:, at] + np.einsum("nsc,cn->sn", self.state_jac[at], p)
            beta = self.beta[at]
            # the true fixed-point residual G(x) − x: a relaxed step moved β of it
            step = (new_state - self.state[:, at]) / beta
            res = np.max(np.abs(step), axis=0)
            self.state[:, at] = new_state
            self.residual[at] = res
            self.point_iterations[at] = iteration
            done = res <= torque_tolerance
            if iteration >= RELAXATION_AFTER:
                # overshoot: the residual turned against the previous one
                overshoot = (beta < 1.0) & (np.einsum("sn,sn->n", step,
                                                      self.last_residual[:, at]) < 0.0)
                self.beta[at] = np.where(beta == 1.0, RELAXATION,
                                         np.where(overshoot, np.maximum(0.5 * beta,
                                                                        MIN_RELAXATION), beta))
            self.last_residual[:, at] = step
            # Outputs of this step for the points that leave the loop now, and for every point
            # from the step before relaxation may start on (a relaxed step blends them with
            # the previous step's).
            if iteration >= RELAXATION_AFTER or iteration == max_iterations:
                self._store_outputs(todo, at, np.ones(done.shape, dtype=bool))
            else:
                self._store_outputs(todo, at, done)
            if done.all():
                self.converged[at] = True
                break
            if done.any():
                self.converged[todo[done]] = True
                keep = np.flatnonzero(~done)
                todo = todo[keep]
                (used, prep_m, all_m), (ev, prep_b, all_b) = prepared
                prepared = ((used, prep_m.take(keep) if prep_m is not None else None, all_m),
                            (ev, prep_b.take(keep) if prep_b is not None else None, all_b))

    def member_loss_torques(self) -> dict[str, np.ndarray]:
        p = np.vstack([self.sliding + self.rolling, self.bearing])
        lt = np.einsum("nmc,cn->mn", self.member_jac, p)
        return {m: lt[i] for i, m in enumerate(self.train._member_names)}


@dataclass
class _Losses:
    mesh_states: list[MeshOperatingState]
    mesh_losses: list[MeshLoss]
    bearing_states: dict
    bearing_losses: dict


@dataclass
class MeshResult:
    """Results of one mesh kind of a stage (arrays over operating points)."""

    name: str
    kind: str  #: sun_planet | planet_planet | ring_planet
    count: int  #: meshes of this kind (planet branches)
    torque_a: np.ndarray  #: N·m on gear a from one mesh
    tangential_force: np.ndarray  #: N per mesh (transverse, operating pitch circle)
    relative_speed_a: np.ndarray  #: rad/s, gear a in the carrier frame
    sliding_w: np.ndarray  #: W, all meshes of this kind
    rolling_w: np.ndarray  #: W, all meshes of this kind
    min_film_parameter: np.ndarray
    mean_friction_coefficient: np.ndarray

    @property
    def total_w(self) -> np.ndarray:
        return self.sliding_w + self.rolling_w


@dataclass
class StageResult:
    """Per-stage results (arrays over operating points)."""

    name: str
    meshes: dict[str, MeshResult]  #: by kind
    bearings_w: np.ndarray  #: W, all planet bearings of the stage
    bearing_radial_load_n: np.ndarray  #: N per bearing (largest over planet types)
    bearing_min_film_parameter: np.ndarray
    carrier_speed: np.ndarray  #: rad/s
    planet_speed: np.ndarray  #: rad/s, (inner) planet relative to the carrier
    loaded: np.ndarray  #: bool: meshes carry torque and move relatively (lossless power flow)

    @property
    def mesh_w(self) -> np.ndarray:
        return cast(np.ndarray, sum(m.total_w for m in self.meshes.values()))

    @property
    def total_w(self) -> np.ndarray:
        return self.mesh_w + self.bearings_w


@dataclass
class PowerFlowResult:
    """Converged power flow of one gear over n operating points (SI, arrays of shape (n,)).

    Sign convention: ``input_torque`` is the torque the outside applies to the input member;
    ``output_torque`` the torque the output member delivers to the load, so that in drive both
    powers are positive and ``input_power − output_power = total_loss``.
    """

    gear: int | str  #: gear number, or the name of a named range
    ratio: float
    loss_model: str
    input_speed: np.ndarray
    input_torque: np.ndarray
    output_speed: np.ndarray
    output_torque: np.ndarray
    oil_temperature_c: np.ndarray
    member_speeds: dict[str, np.ndarray]  #: absolute, rad/s
    member_torques: dict[str, np.ndarray]  #: external torque on each member, N·m
    brake_torques: dict[str, np.ndarray]  #: reaction torque of each engaged brake, N·m
    stages: list[StageResult]
    iterations: int  #: iterations of the slowest point
    converged: np.ndarray
    residual: np.ndarray  #: N·m, last torque change
    point_iterations: np.ndarray | None = None  #: iterations of each point
    loss_allocation: str = DEFAULT_LOSS_ALLOCATION  #: "paper" | "carrier" (GearTrain.solve)
    #: load-independent losses (open-clutch/brake drag, bearing no-load, seals); None: the
    #: paper's scope (load-dependent losses only)
    spin: SpinLosses | None = None
    #: one-way clutches of the gear: True where engaged (carrying torque in their locking
    #: direction), False where overrunning (:func:`_solve_one_way`)
    one_way_engaged: dict[str, np.ndarray] = field(default_factory=dict)
    #: True where the gear is held only by one-way clutches that overrun (coast in a gear held
    #: by a sprag): the train transmits no torque, there is no engine braking
    freewheeling: np.ndarray | None = None
    #: validity Status per point (uint8) and its text; set by TransmissionModel (None here)
    status: np.ndarray | None = None
    reason: np.ndarray | None = None
    #: efficiency is NaN below this |P_in|, W (gearloss_core.gearbox.validity.efficiency)
    min_power_for_efficiency: float = DEFAULT_MIN_POWER_FOR_EFFICIENCY

    @property
    def input_power(self) -> np.ndarray:
        with np.errstate(over="ignore", invalid="ignore"):  # inputs of refused points: inf/NaN
            return self.input_torque * self.input_speed

    @property
    def output_power(self) -> np.ndarray:
        with np.errstate(over="ignore", invalid="ignore"):
            return self.output_torque * self.output_speed

    @property
    def total_loss(self) -> np.ndarray:
        """Sum of component losses (W): load-dependent plus load-independent."""
        return self.load_dependent_loss + self.load_independent_loss

    @property
    def load_dependent_loss(self) -> np.ndarray:
        """Mesh and planet-bearing losses of the paper's model (W)."""
        return cast(np.ndarray, sum(st.total_w for st in self.stages))

    @property
    def load_independent_loss(self) -> np.ndarray:
        """Open-clutch/brake drag, bearing no-load drag and seals (W); 0 in the paper's scope."""
        if self.spin is None:
            return np.zeros(self.input_speed.shape)
        return self.spin.total_w(self.input_speed.size)

    @property
    def clutch_drag_loss(self) -> np.ndarray:
        """Drag of the open clutches and brakes (W)."""
        n = self.input_speed.size
        return self.spin.clutch_drag_w(n) if self.spin is not None else np.zeros(n)

    @property
    def bearing_no_load_loss(self) -> np.ndarray:
        """Palmgren M0 of planet and support bearings (W)."""
        n = self.input_speed.size
        return self.spin.bearing_no_load_w(n) if self.spin is not None else np.zeros(n)

    @property
    def seal_loss(self) -> np.ndarray:
        n = self.input_speed.size
        return self.spin.seal_w(n) if self.spin is not None else np.zeros(n)

    @property
    def mesh_loss(self) -> np.ndarray:
        return cast(np.ndarray, sum(st.mesh_w for st in self.stages))

    @property
    def bearing_loss(self) -> np.ndarray:
        return cast(np.ndarray, sum(st.bearings_w for st in self.stages))

    @property
    def external_mesh_loss(self) -> np.ndarray:
        """Loss of all external meshes (sun–planet, planet–planet), W."""
        return sum((m.total_w for st in self.stages for m in st.meshes.values()
                    if m.kind != "ring_planet"), np.zeros(self.input_speed.shape))

    @property
    def internal_mesh_loss(self) -> np.ndarray:
        """Loss of all internal (ring–planet) meshes, W."""
        return sum((m.total_w for st in self.stages for m in st.meshes.values()
                    if m.kind == "ring_planet"), np.zeros(self.input_speed.shape))

    @property
    def efficiency(self) -> np.ndarray:
        """P_out/P_in in drive, P_in/P_out in coast; NaN where undefined (the rule of
        :func:`gearloss_core.gearbox.validity.efficiency`: |P_in| below ``min_power_for_efficiency``, or
        a loss exceeding the transmitted power)."""
        return efficiency(self.input_power, self.output_power, self.min_power_for_efficiency)

    @property
    def efficiency_reason(self) -> np.ndarray:
        """Why the efficiency is NaN per point ('' where defined)."""
        return efficiency(self.input_power, self.output_power, self.min_power_for_efficiency,
                          with_reason=True)[1]

    @property
    def valid(self) -> np.ndarray:
        """Bool per point: a loss was computed and converged (status OK)."""
        if self.status is None:
            return np.asarray(self.converged, dtype=bool).copy()
        return self.status <= 1  # Status.OK, Status.OK_DEFAULT_OIL_TEMPERATURE

    def __len__(self) -> int:
        return self.input_speed.size

    @classmethod
    def _build(cls, train: GearTrain, model, w_in, t_in, t_out, temp, lam, brake, shaft_speed,
               it: "_Iterate", loss_torque, iterations, converged, residual, active):
        npts = w_in.size
        member_speeds = {m: shaft_speed[s] for m, s in train.member_shaft.items()}
        # External torque on each member closes that member's balance: T = −(mesh + loss torques).
        # For a planet (unconnected, Eq. 8a) this is zero to round-off: a check, not an input.
        # (einsum, not a BLAS matrix product: no thread pool wake-up for a tiny product)
        member_mesh = np.einsum("mj,jn->mn", train._member_mesh_torque, lam)
        loss_rows = np.array([loss_torque[m] for m in train.member_shaft]).reshape(
            member_mesh.shape)
        member_torques = dict(zip(train.member_shaft, -(member_mesh + loss_rows)))
        brake_torques = {b.name: brake[k] for k, b in enumerate(train.brakes)}
        # losses of all meshes of a kind: the stage's planet branches times one mesh's
        branches = train._mesh_branches[:, None]
        sliding_w, rolling_w = branches * it.sliding, branches * it.rolling
        stages = []
        first_pin = 0
        for st, rows in zip(train.transmission.stages, train._stage_mesh_rows):
            meshes = {}
            loaded = np.zeros(npts, dtype=bool)
            for j in rows:
                mesh = train.mesh_rows[j].mesh
                meshes[train._mesh_keys[j]] = MeshResult(
                    name=mesh.name, kind=mesh.kind, count=st.planets, torque_a=it.torque_a[j],
                    tangential_force=it.tangential_force[j], relative_speed_a=it.omega_a[j],
                    sliding_w=sliding_w[j], rolling_w=rolling_w[j],
                    min_film_parameter=it.film[j], mean_friction_coefficient=it.mu[j])
                loaded |= active[j]
            bw = np.zeros(npts)
            load = np.zeros(npts)
            film = np.full(npts, np.nan)
            for i in range(first_pin, first_pin + len(st.pin_members)):
                bw = bw + st.planets * it.bearing[i]
                load = np.fmax(load, it.radial_load[i])
                film = np.fmin(film, it.bearing_film[i])
            first_pin += len(st.pin_members)
            wc = member_speeds[st.carrier]
            wp = member_speeds[st.planet_members[0]] - wc
            stages.append(StageResult(name=st.name, meshes=meshes, bearings_w=bw,
                                      bearing_radial_load_n=load, bearing_min_film_parameter=film,
                                      carrier_speed=wc, planet_speed=wp, loaded=loaded))
        return cls(gear=train.gear, ratio=train.ratio, loss_model=getattr(model, "name", "?"),
                   input_speed=w_in, input_torque=t_in,
                   output_speed=member_speeds[train.transmission.output], output_torque=t_out,
                   oil_temperature_c=temp, member_speeds=member_speeds,
                   member_torques=member_torques, brake_torques=brake_torques, stages=stages,
                   iterations=iterations, converged=converged, residual=residual)

    def point(self, i: int = 0) -> dict:
        """One operating point as a JSON-ready dict (the CLI's ``--json`` schema)."""
        def f(a):
            v = float(np.asarray(a)[i])
            return v if math.isfinite(v) else None

        stages = []
        for st in self.stages:
            d = {"name": st.name, "loaded": bool(st.loaded[i])}
            for key, m in st.meshes.items():
                d[key] = {"sliding_w": f(m.sliding_w), "rolling_w": f(m.rolling_w),
                          "total_w": f(m.total_w),
                          "tangential_force_n": f(m.tangential_force),
                          "min_film_parameter": f(m.min_film_parameter),
                          "mean_friction_coefficient": f(m.mean_friction_coefficient)}
            d["bearings_w"] = f(st.bearings_w)
            d["bearing_radial_load_n"] = f(st.bearing_radial_load_n)
            d["carrier_speed_rad_s"] = f(st.carrier_speed)
            d["planet_speed_rad_s"] = f(st.planet_speed)
            d["total_w"] = f(st.total_w)
            stages.append(d)
        return {
            "gear": gear_label(self.gear),
            "gear_number": self.gear,
            "ratio": self.ratio,
            "loss_model": self.loss_model,
            "loss_allocation": self.loss_allocation,
            "oil_temperature_c": f(self.oil_temperature_c),
            "input": {"speed_rad_s": f(self.input_speed), "torque_nm": f(self.input_torque),
                      "power_w": f(self.input_power)},
            "output": {"speed_rad_s": f(self.output_speed), "torque_nm": f(self.output_torque),
                       "power_w": f(self.output_power)},
            "total_loss_w": f(self.total_loss),
            "mesh_loss_w": f(self.mesh_loss),
            "bearing_loss_w": f(self.bearing_loss),
            "scope": "total" if self.spin is not None else "load-dependent",
            "load_dependent_loss_w": f(self.load_dependent_loss),
            "load_independent_loss_w": f(self.load_independent_loss),
            "clutch_drag_loss_w": f(self.clutch_drag_loss),
            "bearing_no_load_loss_w": f(self.bearing_no_load_loss),
            "seal_loss_w": f(self.seal_loss),
            "load_independent": self._spin_point(i),
            "efficiency": f(self.efficiency),
            "efficiency_note": str(self.efficiency_reason[i]),
            "status": int(self.status[i]) if self.status is not None else 0,
            "reason": str(self.reason[i]) if self.reason is not None else "ok",
            "iterations": int(self.point_iterations[i]) if self.point_iterations is not None
            else self.iterations,
            "converged": bool(self.converged[i]),
            "residual_nm": f(self.residual),
            "one_way": {name: ("engaged" if bool(e[i]) else "overrunning")
                        for name, e in self.one_way_engaged.items()},
            "freewheeling": bool(self.freewheeling[i]) if self.freewheeling is not None
            else False,
            "stages": stages,
        }

    def _spin_point(self, i: int) -> dict | None:
        """The load-independent parts at point i (JSON-ready), None in the paper's scope."""
        if self.spin is None:
            return None

        def part(p):
            d = {"kind": p.kind, "members": list(p.members),
                 "relative_speed_rad_s": float(p.relative_speed[i]),
                 "torque_nm": float(p.torque[i]), "power_w": float(p.power_w[i])}
            if p.wetted_radius is not None:
                d["wetted_radius_mm"] = float(p.wetted_radius[i]) * 1e3
            return d

        return {key: {name: part(p) for name, p in getattr(self.spin, key).items()}
                for key in ("elements", "planet_bearings", "support_bearings", "seals")}
