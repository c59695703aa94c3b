"""Load-independent (spin) losses of a transmission in one gear: open-clutch and brake drag, bearing
no-load drag, seals — evaluated from the member speeds the kinematics gives.

The physics is in :mod:`gearloss_core.physics.drag`; this module decides *which* parts lose *what* in a
gear and returns, per part, the drag torque and the pair of members it acts between. The power-flow
solver turns them into loss torques (equal and opposite on the two members, or against the
housing), so that the torque and the energy balance stay exact. Spin losses do not depend on the
transmitted torque: they are evaluated once per solve.

Scope (``TransmissionModel(scope=...)``): ``"total"`` adds these losses to the load-dependent
mesh and bearing losses of the paper; ``"load-dependent"`` is the paper's scope (Janakiraman,
Kahraman & Talbot 2017 model only the load-dependent losses of meshes and planet bearings).

Planet bearings and double counting
-----------------------------------
Palmgren splits a bearing's friction into a load-independent M0 (viscous: hydrodynamic rolling
of the rollers in the oil film and drag of the oil) and a load-dependent M1. The loss models of
this package already give the planet bearings of a *loaded* stage a viscous rolling loss (the EHL
race rolling loss of the paper's Eq. 19, Goksem–Hargreaves rolling traction: the physical part of
M0 that depends on the contact) plus Palmgren's M1 term. Adding M0 there would count the rolling
part twice, so by default (``planet_bearing_no_load="unmodelled"``) M0 is added only to planet
bearings the load-dependent model gives no loss — the spinning planets of stages that carry no
torque in that gear (the paper counts nothing there) — and to all planet bearings when the
load-dependent model is lossless. The churning part of M0 in loaded stages is therefore not
counted (small at the planet bearings' d_m ≈ 14–30 mm). ``"all"`` adds M0 everywhere (an upper
bound), ``"none"`` nowhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..physics import bearing as brg
from ..physics import drag as dg
from ..gearbox.lubricant import PAPER_ATF, Lubricant

#: Scopes of the loss accounting (``TransmissionModel(scope=...)``, CLI ``--scope``).
SCOPES = ("total", "load-dependent")
DEFAULT_SCOPE = "total"

#: Palmgren f0 of the planet bearings (cylindrical roller bearings with cage, oil-jet/splash
#: lubrication: 2–3; oil bath 3 (Harris & Kotzalas 2007, vol. 2, ch. 4; Palmgren 1959)).
#: The paper gives no value: an assumption, the upper end of the range.
PLANET_BEARING_F0 = 3.0

_PLANET_MODES = ("unmodelled", "all", "none")
#: Residual at which the film-temperature solve stops, K: |T_in + k ΔT(T_f) − T_f| ≤ this.
#: The residual f(T) = T_in + k ΔT(T) − T falls with slope ≤ −1 (ΔT falls with T), so it
#: bounds the error of T_f itself: |T_f − T_f*| ≤ |f(T_f)| ≤ 1e-9 K.
HEATING_TOLERANCE_K = 1e-9
#: Most steps of the film-temperature solve: a backstop (every step either halves |f| or is
#: followed by a bisection of the bracket; the tests check convergence on dense grids, where
#: 300 random points of the bundled elements took 1–16 drag evaluations, 2.7 on average).
_HEATING_MAX_STEPS = 150


@dataclass
class PartDrag:
    """Drag of one part over n operating points (arrays of shape (n,))."""

    name: str
    kind: str  #: "clutch" | "brake" | "support_bearing" | "seal" | "planet_bearings"
    members: tuple[str, ...]  #: the members it acts between (one: against the housing)
    relative_speed: np.ndarray  #: rad/s, ω(member 0) − ω(member 1 or housing)
    torque: np.ndarray  #: N·m, magnitude, on each member
    power_w: np.ndarray  #: W (all planets of a stage for "planet_bearings")
    wetted_radius: np.ndarray | None = None  #: m, open clutches/brakes: outer edge of the film
    branches: int = 1  #: planet bearings: planets per stage (torque is per planet)
    film_temperature_c: np.ndarray | None = None  #: open clutches/brakes: effective film, °C


@dataclass
class SpinLosses:
    """Load-independent losses of one gear (arrays over operating points), W."""

    elements: dict[str, PartDrag] = field(default_factory=dict)  #: open shift elements
    planet_bearings: dict[str, PartDrag] = field(default_factory=dict)  #: by stage name
    support_bearings: dict[str, PartDrag] = field(default_factory=dict)
    seals: dict[str, PartDrag] = field(default_factory=dict)

    def parts(self):
        for group in (self.elements, self.planet_bearings, self.support_bearings, self.seals):
            yield from group.values()

    @staticmethod
    def _sum(group, n):
        return sum((p.power_w for p in group.values()), np.zeros(n))

    def clutch_drag_w(self, n: int) -> np.ndarray:
        """Drag of all open clutches and brakes, W."""
        return self._sum(self.elements, n)

    def bearing_no_load_w(self, n: int) -> np.ndarray:
        """Palmgren M0 of planet and support bearings, W."""
        return self._sum(self.planet_bearings, n) + self._sum(self.support_bearings, n)

    def seal_w(self, n: int) -> np.ndarray:
        return self._sum(self.seals, n)

    def total_w(self, n: int) -> np.ndarray:
        return self.clutch_drag_w(n) + self.bearing_no_load_w(n) + self.seal_w(n)


class SpinLossModel:
    """Load-independent losses from the transmission file's drag data.

    Parameters
    ----------
    lubricant : Lubricant, optional
        Oil properties (viscosity, density at the oil temperature); default the paper's ATF. The
        :class:`~gearloss_core.chain.TransmissionModel` passes the loss model's lubricant.
    planet_bearing_f0 : float, default :data:`PLANET_BEARING_F0`
        Palmgren f0 of the planet bearings.
    planet_bearing_no_load : {"unmodelled", "all", "none"}, default "unmodelled"
        Where Palmgren M0 is added to planet bearings (module docstring: double counting).
    air_viscosity : float, default :data:`gearloss_core.physics.drag.AIR_VISCOSITY`
        Viscosity of the gas in the unwetted part of an open clutch gap, Pa·s.
    film_heating : bool, default True
        Evaluate the oil of an open clutch at its effective film temperature
        T_f = T_in + k ΔT(T_f), ΔT = P/(ρ c_p Q) (:func:`gearloss_core.physics.drag.film_temperature_rise`)
        instead of at the inlet temperature. Without it a flooded gap at high slip (cold oil,
        small clearance) dissipates more than its cooling flow can carry away (ΔT of hundreds
        of K): outside the isothermal model. P(T_f) falls with T_f, so the root is unique
        (solved to :data:`HEATING_TOLERANCE_K`, see :meth:`open_elements_drag`). The plates'
        heat conduction is neglected: the heating is an upper bound.
    heat_capacity : float, default :data:`gearloss_core.physics.drag.OIL_HEAT_CAPACITY`
        c_p of the oil, J/(kg·K).
    effective_temperature_factor : float, default 0.5
        k (:data:`gearloss_core.physics.drag.EFFECTIVE_TEMPERATURE_FACTOR`).
    """

    def __init__(self, lubricant: Lubricant | None = None, *,
                 planet_bearing_f0: float = PLANET_BEARING_F0,
                 planet_bearing_no_load: str = "unmodelled",
                 air_viscosity: float = dg.AIR_VISCOSITY, film_heating: bool = True,
                 heat_capacity: float = dg.OIL_HEAT_CAPACITY,
                 effective_temperature_factor: float = dg.EFFECTIVE_TEMPERATURE_FACTOR):
        if planet_bearing_no_load not in _PLANET_MODES:
            raise ValueError(f"planet_bearing_no_load must be one of {_PLANET_MODES}, "
                             f"got {planet_bearing_no_load!r}")
        if not planet_bearing_f0 >= 0:
            raise ValueError(f"planet_bearing_f0 must be >= 0, got {planet_bearing_f0}")
        if not air_viscosity >= 0:
            raise ValueError(f"air_viscosity must be >= 0, got {air_viscosity}")
        self.lubricant = lubricant if lubricant is not None else PAPER_ATF
        self.planet_bearing_f0 = float(planet_bearing_f0)
        self.planet_bearing_no_load = planet_bearing_no_load
        self.air_viscosity = float(air_viscosity)
        if not (heat_capacity > 0 and 0 <= effective_temperature_factor <= 1):
            raise ValueError("heat_capacity must be > 0 and effective_temperature_factor in "
                             "[0, 1]")
        self.film_heating = bool(film_heating)
        self.heat_capacity = float(heat_capacity)
        self.effective_temperature_factor = float(effective_temperature_factor)

    def clutch_drag(self, drag, omega_1, omega_2, temperature_c):
        """Drag torque (N·m), wetted radius (m) and effective film temperature (°C) of an open
        element with :class:`~gearloss_core.gearbox.transmission.ClutchDrag` data."""
        t_in = np.asarray(temperature_c, dtype=float)
        shape = np.broadcast_shapes(np.shape(omega_1), np.shape(omega_2), t_in.shape)
        w1, w2, t = (np.broadcast_to(np.asarray(a, dtype=float), shape).ravel()
                     for a in (omega_1, omega_2, t_in))
        torque, r_e, t_f = self.open_elements_drag([drag], w1[None], w2[None], t[None])
        return torque[0].reshape(shape), r_e[0].reshape(shape), t_f[0].reshape(shape)

    _DRAG_FIELDS = ("inner_radius", "outer_radius", "clearance", "interfaces", "cooling_flow",
                    "groove_factor")

    def _drag_geometry(self, drags: tuple) -> dict[str, np.ndarray]:
        """The ClutchDrag fields of several elements as arrays (m,), cached per tuple of drag
        data (keyed by identity, the cached value holds them: a solve of one point costs less
        than hashing them)."""
        cache = self.__dict__.setdefault("_drag_geometry_cache", {})
        key = tuple(map(id, drags))
        hit = cache.get(key)
        if hit is None:
            if len(cache) > 256:
                cache.clear()
            hit = cache[key] = (drags, {a: np.array([getattr(d, a) for d in drags], dtype=float)
                                        for a in self._DRAG_FIELDS})
        return hit[1]

    def gear_parts(self, transmission, engaged) -> tuple[list, list]:
        """(open elements with drag data [(name, element)], planet bearings
        [(stage, planet member, part name)]) of a gear, cached per transmission and engaged
        set (keyed by identity, as :meth:`_drag_geometry`)."""
        cache = self.__dict__.setdefault("_gear_parts_cache", {})
        key = (id(transmission), tuple(engaged))
        hit = cache.get(key)
        if hit is None:
            if len(cache) > 256:
                cache.clear()
            open_elements = [(name, el) for name, el in transmission.shift_elements.items()
                             if name not in engaged and el.drag is not None]
            bearings = [(st, pm, st.name if len(st.pin_members) == 1 else f"{st.name}.{pm}")
                        for st in transmission.stages if st.bearing is not None
                        for pm in st.pin_members]
            hit = cache[key] = (transmission, (open_elements, bearings))
        return hit[1]

    def open_elements_drag(self, drags, omega_1, omega_2, temperature_c):
        """:meth:`clutch_drag` of several open elements at once, evaluated as one array.

        Parameters
        ----------
        drags : sequence of ClutchDrag
            m elements.
        omega_1, omega_2 : array_like
            Plate speeds, rad/s, shape (m, n).
        temperature_c : array_like
            Inlet oil temperature, °C, shape (m, n) or (n,).

        Returns
        -------
        torque, wetted_radius, film_temperature_c : numpy.ndarray
            Each (m, n): N·m, m, °C.

        Notes
        -----
        T_f solves T_f = T_in + k ΔT(T_f), ΔT = P(T_f)/(ρ c_p Q)
        (:func:`gearloss_core.physics.drag.film_temperature_rise`, Raimondi & Boyd 1958), P the drag
        power of :func:`gearloss_core.physics.drag.open_clutch_drag_torque` at T_f, converged to
        |T_in + k ΔT(T_f) − T_f| ≤ :data:`HEATING_TOLERANCE_K` (wetted gaps: safeguarded
        Newton; dry gaps: closed form).
        """
        lub = self.lubricant
        w1 = np.asarray(omega_1, dtype=float)
        w2 = np.asarray(omega_2, dtype=float)
        shape = np.broadcast_shapes(w1.shape, w2.shape, np.shape(temperature_c))
        w1, w2, t_in = (np.broadcast_to(a, shape).ravel() for a in (
            w1, w2, np.asarray(temperature_c, dtype=float)))
        n = shape[1]
        geometry = self._drag_geometry(tuple(drags))

        def column(attr):
            return np.repeat(geometry[attr], n)

        gaps = dg.OpenClutchGaps(w1, w2, column("inner_radius"), column("outer_radius"),
                                 column("clearance"), column("interfaces"),
                                 column("cooling_flow"), column("groove_factor"),
                                 self.air_viscosity)
        flow, dw = column("cooling_flow"), gaps.relative_speed
        rho_in = lub.density(t_in)
        torque, r_e = gaps.torque(lub.dynamic_viscosity(t_in), rho_in)
        heated = flow > 0
        if not self.film_heating or not np.any(heated):
            return torque.reshape(shape), r_e.reshape(shape), t_in.reshape(shape)
        t_f, torque, r_e = self._film_temperature(gaps, t_in, flow, torque, r_e, rho_in)
        return torque.reshape(shape), r_e.reshape(shape), t_f.reshape(shape)

    def _film_temperature(self, gaps, t_in, flow, torque, r_e, rho_in):
        """(T_f °C, torque N·m, r_e m) of the gaps (flat arrays) at their effective film
        temperature: the root of f(T) = T_in + k ΔT(T) − T, ΔT = P(T)/(ρ(T) c_p Q), converged
        to |f| ≤ :data:`HEATING_TOLERANCE_K`.

        Notes
        -----
        ΔT(T) = P(T)/(ρ(T) c_p Q) with P the drag power at the oil state (μ, ρ) of T
        (:func:`gearloss_core.physics.drag.film_temperature_rise`, Raimondi & Boyd 1958). P falls
        with T wherever the film wets the gap (μ falls, the pumping flow grows and r_e
        shrinks) and is constant in a dry gap (air shear; it stays dry when warmer); 1/ρ rises
        slowly with T (thermal expansion a), so f falls (slope ≤ −(1 − k ΔT a/(1 − a (T −
        15 °C))) < 0) and its root is unique. The bracket starts at [T_in, T_in + k ΔT(T_in)]
        and is widened upwards while f > 0 at its upper end (a dry or nearly dry gap, where
        only ρ changes). Newton's method on f with the analytic f'(T) = k ΔT (d ln P/dT −
        d ln ρ/dT) − 1 (d ln P/dT from :meth:`gearloss_core.physics.drag.OpenClutchGaps.torque_slope`,
        d ln μ/dT = −β of :meth:`gearloss_core.gearbox.lubricant.Lubricant.temperature_viscosity`),
        started at the upper end and kept inside the bracket: a bisection where the Newton
        step leaves the bracket or the previous step did not halve |f| (the safeguard of
        W. H. Press et al., *Numerical Recipes*, 3rd ed. (2007), §9.4, ``rtsafe``; P(T) has
        kinks where the gap stops being full and where it runs dry). Each point iterates on
        its own (its result does not
        depend on the batch) and leaves once converged.
        """
        lub = self.lubricant
        dw = gaps.relative_speed
        k = self.effective_temperature_factor
        rise = np.zeros_like(t_in)
        heated = flow > 0
        rise[heated] = k * dg.film_temperature_rise(torque[heated] * dw[heated], rho_in[heated],
                                                    self.heat_capacity, flow[heated])
        dry = np.flatnonzero((rise > 0) & (r_e <= gaps.inner_radius))
        if dry.size:
            rise[dry] = self._dry_gap_rise(torque[dry] * dw[dry], t_in[dry], flow[dry])
        t_f = t_in + rise
        # the wetted gaps: f(T_in) = k ΔT(T_in) = rise
        todo = np.flatnonzero((rise > HEATING_TOLERANCE_K) & (r_e > gaps.inner_radius))
        if todo.size == 0:
            return t_f, torque, r_e
        t0, w, q = t_in[todo], dw[todo], flow[todo]
        a = lub.thermal_expansion

        def excess(t, sel):
            """f(T) (decreasing), f'(T) (< 0), and the torque and wetted radius at T."""
            rho = lub.density(t)
            dln_rho = -a / (1.0 - a * (t - 15.0))
            dln_mu = -lub.temperature_viscosity(t)
            tq, re, slope = gaps.torque_slope(rho * lub.kinematic_viscosity(t), rho, dln_mu,
                                              dln_mu - dln_rho, todo[sel])
            p = tq * w[sel]
            heat = k * dg.film_temperature_rise(p, rho, self.heat_capacity, q[sel])
            with np.errstate(divide="ignore", invalid="ignore"):
                dln_p = np.where(tq > 0, slope / np.where(tq > 0, tq, 1.0), 0.0)
            return t0[sel] + heat - t, heat * (dln_p - dln_rho) - 1.0, tq, re

        everything = np.arange(todo.size)
        lo, hi = t0.copy(), t_f[todo].copy()
        f_lo = rise[todo].copy()
        f_hi, d_hi, tq_hi, re_hi = excess(hi, everything)
        # widen upwards where ΔT(T) still rises (a nearly dry gap: ρ falls faster than P)
        # until f_hi ≤ 0; |f'| ≈ 1, so a step of 2 f (doubled each round) overshoots the root
        step = 2.0 * f_hi
        for _ in range(60):
            short = np.flatnonzero(f_hi > 0.0)
            if short.size == 0:
                break
            lo[short], f_lo[short] = hi[short], f_hi[short]
            hi[short] += step[short]
            step[short] *= 2.0
            f_hi[short], d_hi[short], tq_hi[short], re_hi[short] = excess(hi[short], short)
        # now f_lo > 0 ≥ f_hi; Newton from the upper end (the better one: f_lo = k ΔT(T_in))
        best_t, best_f, best_tq, best_re = hi.copy(), f_hi.copy(), tq_hi, re_hi
        slope = d_hi
        slow = np.zeros(todo.size, dtype=bool)
        live = np.flatnonzero(np.abs(f_hi) > HEATING_TOLERANCE_K)
        for _ in range(_HEATING_MAX_STEPS):
            if live.size == 0:
                break
            a_, b_, x, fx, dx = lo[live], hi[live], best_t[live], best_f[live], slope[live]
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = x - fx / dx
            # bisect where Newton leaves the bracket or the last step did not halve |f|
            bisect_now = ~((newton > a_) & (newton < b_)) | slow[live]
            mid = np.where(bisect_now, 0.5 * (a_ + b_), newton)
            f_mid, d_mid, tq_mid, re_mid = excess(mid, live)
            up = f_mid > 0  # the root lies above mid: mid becomes the lower end
            new_lo, new_hi = np.where(up, mid, a_), np.where(up, b_, mid)
            lo[live], hi[live] = new_lo, new_hi
            better = np.abs(f_mid) <= np.abs(fx)
            slow[live] = np.abs(f_mid) > 0.5 * np.abs(fx)
            upd = live[better]
            best_t[upd], best_f[upd], slope[upd] = mid[better], f_mid[better], d_mid[better]
            best_tq[upd], best_re[upd] = tq_mid[better], re_mid[better]
            open_ = ((np.abs(best_f[live]) > HEATING_TOLERANCE_K)
                     & (new_hi - new_lo > 1e-13 * (np.abs(new_hi) + 1.0)))
            live = live[open_]
        t_f[todo], torque[todo], r_e[todo] = best_t, best_tq, best_re
        return t_f, torque, r_e

    def _dry_gap_rise(self, power, temperature_c, flow):
        """k ΔT(T_f) = T_f − T_in of dry gaps (air shear: P independent of the oil), K, in closed
        form.

        Notes
        -----
        With ρ(T) = ρ15 [1 − a (T − 15 °C)] (:meth:`gearloss_core.gearbox.lubricant.Lubricant.density`)
        the film-temperature equation x = k P/(ρ(T_in + x) c_p Q), x = T_f − T_in, is the
        quadratic a x² − b x + C = 0 with b = 1 − a (T_in − 15 °C) and C = k P/(ρ15 c_p Q);
        its smaller root x = 2C/(b + √(b² − 4aC)) (the form without cancellation; x = C/b for
        a = 0) is the one that tends to C/b as a → 0.
        """
        lub = self.lubricant
        a = lub.thermal_expansion
        c = self.effective_temperature_factor * power / (lub.density_15c * self.heat_capacity
                                                          * flow)
        b = 1.0 - a * (temperature_c - 15.0)
        return 2.0 * c / (b + np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0)))

    def evaluate(self, transmission, engaged, member_speeds: dict, planet_speeds: dict,
                 temperature_c, bearing_modelled: dict) -> SpinLosses:
        """Spin losses of one gear.

        Parameters
        ----------
        transmission : Transmission
        engaged : sequence of str
            Shift elements engaged in this gear (the others are open).
        member_speeds : dict
            Absolute speed of every member, rad/s (arrays (n,)).
        planet_speeds : dict
            Planet speed relative to its carrier, rad/s, by planet member.
        temperature_c : array_like
            Oil temperature, °C, shape (n,).
        bearing_modelled : dict
            Stage name -> bool array (n,): the load-dependent model gives its planet bearings
            a loss at that point (then M0 is not added in the default mode).
        """
        temp = np.asarray(temperature_c, dtype=float)
        n = temp.size
        nu = self.lubricant.kinematic_viscosity(temp)
        zero = np.zeros(n)
        out = SpinLosses()

        def speeds(members):
            w0 = member_speeds[members[0]]
            w1 = member_speeds[members[1]] if len(members) > 1 else zero
            return w0, w1

        open_elements, bearings = self.gear_parts(transmission, engaged)
        if open_elements:  # all open elements as one array: one film-temperature solve
            pairs = [speeds(el.members) for _, el in open_elements]
            w0s = _rows([p[0] for p in pairs], n)
            w1s = _rows([p[1] for p in pairs], n)
            torques, radii, films = self.open_elements_drag(
                [el.drag for _, el in open_elements], w0s, w1s, temp.reshape(1, n))
            for i, (name, el) in enumerate(open_elements):
                dw = w0s[i] - w1s[i]
                out.elements[name] = PartDrag(name, el.type, el.members, dw, torques[i],
                                              torques[i] * np.abs(dw), wetted_radius=radii[i],
                                              film_temperature_c=films[i])
        # Palmgren M0 of every planet pin and support bearing in one array evaluation
        planet = bearings if self.planet_bearing_no_load != "none" else []
        support = transmission.support_bearings
        if planet or support:
            rel = _rows(  # (parts, n), writable rows
                [planet_speeds[pm] for _, pm, _ in planet]
                + [np.subtract(*speeds(b.members)) for b in support], n)
            d_m = [st.bearing.pitch_diameter for st, _, _ in planet]
            f0 = [self.planet_bearing_f0] * len(planet) + [b.f0 for b in support]
            m0_all, _ = brg.palmgren_torques(0.0, rel, nu,
                                             np.array(d_m + [b.pitch_diameter
                                                             for b in support])[:, None],
                                             f0=np.array(f0)[:, None])
            for i, (st, pm, key) in enumerate(planet):
                add = (np.ones(n, dtype=bool) if self.planet_bearing_no_load == "all"
                       else ~np.asarray(bearing_modelled[st.name], dtype=bool))
                m0 = np.where(add, m0_all[i], 0.0)
                out.planet_bearings[key] = PartDrag(
                    key, "planet_bearings", (pm, st.carrier), rel[i], m0,
                    st.planets * m0 * np.abs(rel[i]), branches=st.planets)
            for i, b in enumerate(support, start=len(planet)):
                out.support_bearings[b.name] = PartDrag(b.name, "support_bearing", b.members,
                                                        rel[i], m0_all[i],
                                                        m0_all[i] * np.abs(rel[i]))
        for s in transmission.seals:
            w0, w1 = speeds(s.members)
            dw = w0 - w1
            torque = np.where(dw != 0.0, s.friction_torque, 0.0)
            out.seals[s.name] = PartDrag(s.name, "seal", s.members, dw, torque,
                                         torque * np.abs(dw))
        return out


def _rows(arrays, n: int) -> np.ndarray:
    """(len(arrays), n) float array of per-point arrays (n,) or scalars (broadcast)."""
    if all(np.shape(a) == (n,) for a in arrays):
        return np.array(arrays, dtype=float)
    return np.array([np.broadcast_to(a, (n,)) for a in arrays], dtype=float)
