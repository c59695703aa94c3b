"""Contact loss models that plug into the power-flow solver (by name: :mod:`gearloss_core.losses.registry`).

- ``"ehl"`` — :class:`EHLLossModel` with the calibrated global parameters stored in
  ``data/ehl_calibration.toml`` (fitted only to the paper's G2 and G7 totals, see
  :mod:`gearloss_core.analysis.calibration`); ``"ehl-uncalibrated"`` is the same model with the literature
  defaults. Published mixed-EHL physics per contact segment
  (Pan–Hamrock film, optional Gupta thermal reduction, Zhou–Hoeprich or Greenwood–Tripp asperity
  load share, boundary + Eyring film friction, Goksem–Hargreaves rolling traction) and planet
  bearings (Stribeck/Harris roller loads, EHL race rolling loss, Eq. 19, plus a load-dependent
  published term: SKF sliding friction by default, or Palmgren's M1).
- ``"paper"`` — :class:`PaperRegressionModel`: the paper's regression forms (Eqs. 15, 17, 20)
  with coefficients from a TOML file (format: ``data/paper_coefficients_template.toml``).
  No coefficients ship with the package (they are unpublished).
- ``"xu2007"`` — :class:`Xu2007Model`: Xu et al. (2007) friction formula instead of the
  load-share friction; rolling and bearings as ``"ehl"``.

Mesh losses (paper Eqs. 14, 16) are evaluated over the :class:`~gearloss_core.physics.contact.ContactGrid`
of each mesh, arrays (n operating points, L positions, M segments), without Python loops over
contact points:  P_sl = (1/L) Σ_λ Σ_κ μ Q w |û|,  P_ro = (1/L) Σ_λ Σ_κ Ψ w.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..physics import bearing as brg
from ..physics import ehl
from ..physics import friction as fr
from ..physics.contact import contact_grid
from ..gearbox.geometry import mesh_geometry
from .lossmodel import (BearingLoss, BearingOperatingState, LossModel, MeshLoss,
                        MeshOperatingState)
from ..gearbox.lubricant import PAPER_ATF, Lubricant
from ..gearbox.transmission_data import Material, Mesh, PlanetBearing, Stage, TransmissionError

#: Fallback elastic properties when a transmission file gives no [material] (steel; assumption).
DEFAULT_MATERIAL = Material(youngs_modulus=206e9, poisson_ratio=0.3, density=7850.0)


@lru_cache(maxsize=256)
def _grid(mesh: Mesh, segments: int, positions: int, load_distribution: str):
    """Cached contact grid of a mesh (Mesh is frozen and hashable)."""
    try:
        geom = mesh_geometry(mesh)
    except TransmissionError:
        raise
    return contact_grid(geom, segments, positions, load_distribution)


_STATE_FIELDS = ("omega_a", "omega_b", "torque_a", "tangential_force", "oil_temperature_c")

#: Contact discretisation of the loss models (K segments per contact-line half, L positions per
#: mesh cycle). The totals are converged here: doubling both changes the totals of every gear at
#: 150 N·m / 2250 rpm by < 0.15 % and at 450 N·m / 4500 rpm by < 0.25 %
#: (tests/test_validation.py::test_discretisation_converged asserts < 0.5 %), at an eighth of the
#: cost of the contact grid's own defaults (K = 8, L = 24).
MODEL_SEGMENTS = 3
MODEL_POSITIONS = 8


def _e_prime(m1: Material | None, m2: Material | None, default: Material) -> float:
    m1, m2 = m1 or default, m2 or default
    return float(ehl.effective_modulus(m1.youngs_modulus, m1.poisson_ratio,
                                       m2.youngs_modulus, m2.poisson_ratio))


def _arr(x, n=None):
    a = np.atleast_1d(np.asarray(x, dtype=float))
    return a if n is None else np.broadcast_to(a, (n,))


class _ContactModel(LossModel):
    """Shared machinery: contact state per segment and the sums of Eqs. 14/16 and 19."""

    def __init__(self, lubricant: Lubricant | None = None, *, thermal_reduction: bool = True,
                 thermal_rolling: bool = True, segments: int = MODEL_SEGMENTS,
                 positions: int = MODEL_POSITIONS, load_distribution: str = "uniform",
                 bearing_clearance: float = 0.0, cage_positions: int = 4,
                 material: Material = DEFAULT_MATERIAL, rolling_traction_factor: float = 1.0):
        self.lubricant = lubricant if lubricant is not None else PAPER_ATF
        self.thermal_reduction = bool(thermal_reduction)
        self.thermal_rolling = bool(thermal_rolling)
        if not 0.0 < rolling_traction_factor <= 1.0:
            raise ValueError(f"rolling_traction_factor must be in (0, 1], got "
                             f"{rolling_traction_factor}")
        self.rolling_traction_factor = float(rolling_traction_factor)
        self.segments, self.positions = int(segments), int(positions)
        self.load_distribution = load_distribution
        if bearing_clearance < 0:
            raise ValueError(f"bearing_clearance must be >= 0, got {bearing_clearance}")
        self.bearing_clearance = float(bearing_clearance)
        if cage_positions < 1:
            raise ValueError("cage_positions must be >= 1")
        self.cage_positions = int(cage_positions)
        self.material = material

    @property
    def needs_geometry(self) -> bool:
        return True

    # --------------------------------------------------------------------------- meshes
    def _mesh_static(self, mesh: Mesh) -> dict:
        """Per-mesh constants, computed once per mesh: the loaded segments of its contact grid
        flattened to 1-D (index pairs, w, q per newton, velocities per unit ω, R) and the
        material/roughness constants."""
        key = (mesh, self.segments, self.positions, self.load_distribution, self.material)
        cache = self.__dict__.setdefault("_static_cache", {})
        if key not in cache:
            grid = _grid(mesh, self.segments, self.positions, self.load_distribution)
            rq_a, rq_b = mesh.gear_a.roughness_rq, mesh.gear_b.roughness_rq
            if rq_a is None or rq_b is None:
                raise TransmissionError(f"{mesh.name}: loss model needs the flank roughness Rq")
            i_pos, i_seg = np.nonzero((grid.length > 0.0) & (grid.q_per_newton > 0.0))
            cache[key] = dict(
                grid=grid, i_pos=i_pos, i_seg=i_seg, w=grid.length[i_pos, i_seg],
                qn=grid.normal_force_per_tangential * grid.q_per_newton[i_pos, i_seg],
                ua=grid.u_a_per_omega[i_pos, i_seg], ub=grid.u_b_per_omega[i_pos, i_seg],
                radius=grid.radius_eq[i_pos, i_seg],
                e_prime=_e_prime(mesh.gear_a.material, mesh.gear_b.material, self.material),
                rq_a=float(rq_a), rq_b=float(rq_b),
                sco=float(ehl.composite_roughness(rq_a, rq_b)))
        return cache[key]

    def _meshes_static(self, meshes: tuple) -> dict:
        """Concatenation of :meth:`_mesh_static` over several meshes (cached per mesh tuple):
        entry arrays of all meshes one after the other and ``mesh_of`` (entry -> mesh index)."""
        cache = self.__dict__.setdefault("_multi_cache", {})
        # keyed by identity: hashing the nested frozen dataclasses costs more than the physics
        # of a single operating point; the cached value holds the meshes, so ids stay unique
        key = tuple(map(id, meshes))
        hit = cache.get(key)
        if hit is None:
            parts = [self._mesh_static(m) for m in meshes]
            sizes = [p["w"].size for p in parts]
            cat: dict[str, Any] = {k: np.concatenate([p[k] for p in parts])
                   for k in ("w", "qn", "ua", "ub", "radius")}
            mesh_of = np.repeat(np.arange(len(parts)), sizes)
            for k in ("e_prime", "rq_a", "rq_b", "sco"):
                cat[k] = np.array([p[k] for p in parts])[mesh_of]
            cat["mesh_of"] = mesh_of
            cat["parts"] = parts
            cat["meshes"] = meshes
            cache[key] = cat
        return cache[key]

    def _meshes_unit_factors(self, meshes: tuple) -> dict:
        """The load-, speed- and oil-state-independent factors of the contact laws at every
        static entry of :meth:`_meshes_static` (cached with it): the formulas at F_t = 1 N,
        |ω_a| = 1 rad/s, η0 = 1 Pa·s, α = 1/Pa, β = 1/K (:class:`_PreparedContactMeshes`
        rescales them)."""
        stat = self._meshes_static(meshes)
        unit = stat.get("unit")
        if unit is None or unit[0] is not self.lubricant:
            qn, radius, ep = stat["qn"], stat["radius"], stat["e_prime"]
            ua, ub = stat["ua"], stat["ub"]
            u_r, u_s = 0.5 * (ua + ub), np.abs(ua - ub)
            with np.errstate(divide="ignore", invalid="ignore"):
                srr = np.where(u_r > 0, u_s / np.where(u_r > 0, u_r, 1.0), 0.0)
            one = np.ones_like(qn)
            p_h, half_width = ehl.hertz_line_contact(qn, radius, ep)
            h_c, h_min = ehl.film_thickness_pan_hamrock(u_r, qn, radius, one, one, ep)
            slope, den = ehl.thermal_reduction_gupta_terms(
                u_r, srr, ep, one, one, self.lubricant.thermal_conductivity)
            f_l = ehl.rolling_traction_goksem_hargreaves(u_r, qn, radius, one, one, ep)
            qn_w = qn * stat["w"]
            factors = dict(qn_w=qn_w, qn_w_us=qn_w * u_s, u_r=u_r, u_s=u_s, srr=srr, p_h=p_h,
                           half_width=half_width, h_c=h_c,
                           h_min=h_min, gupta_slope=slope, gupta_den_minus_1=den - 1.0,
                           psi=ehl.rolling_loss_density(f_l, ua, ub))
            unit = stat["unit"] = (self.lubricant, factors)
        return unit[1]

    def _lubricant_properties(self, temperature_c: np.ndarray):
        """:meth:`Lubricant.properties` of a few temperatures, memoised (the meshes and
        bearings of a solve, and the next solve at the same oil temperature, share them)."""
        t = np.asarray(temperature_c, dtype=float)
        if t.size > 16:
            return self.lubricant.properties(t)
        cache = self.__dict__.setdefault("_properties_cache", {})
        key = (t.shape, t.tobytes())
        hit = cache.get(key)
        if hit is None or hit[0] is not self.lubricant:
            if len(cache) > 256:
                cache.clear()
            hit = cache[key] = (self.lubricant, self.lubricant.properties(t.copy()))
        return hit[1]

    def _mesh_context(self, mesh: Mesh, state: MeshOperatingState) -> dict:
        """Per-segment contact state of one mesh (see :meth:`_meshes_context`), with
        ``scatter(x)`` expanding an entry array back to the (n, L, M) grid (0 elsewhere)."""
        c = self._meshes_context((mesh,), [state])
        grid = self._mesh_static(mesh)["grid"]
        st = self._mesh_static(mesh)
        point, entry = c["point"], c["entry"]

        def scatter(x, fill=0.0):
            full = np.full((c["n"],) + grid.shape, fill, dtype=float)
            full[point, st["i_pos"][entry], st["i_seg"][entry]] = x
            return full

        c.update(grid=grid, scatter=scatter)
        return c

    def _meshes_context(self, meshes: tuple, states: list) -> dict:
        """Per-segment contact state of several meshes at n operating points, compressed to
        the loaded entries (1-D arrays): ``point`` and ``group`` (= mesh index · n + point) map
        each entry to its operating point and to its (mesh, point) pair.

        Only segments with length > 0 and load > 0 at points with a tangential force are
        evaluated: padding and unloaded operating points cost nothing.
        """
        ft, wa, temp = _stack_states(states)
        return _PreparedContactMeshes(self, meshes, wa, temp, ft > 0.0).context(ft)

    def prepare_meshes(self, meshes, omega_a, omega_b, oil_temperature_c, active):
        """The load-independent per-segment factors once per operating point; each iteration
        then only rescales them by the mesh force and evaluates the friction laws
        (:class:`_PreparedContactMeshes`)."""
        meshes = tuple(meshes)
        wa = np.where(np.isfinite(omega_a), np.abs(omega_a), 0.0)
        return _PreparedContactMeshes(self, meshes, wa, np.asarray(oil_temperature_c, float),
                                      np.asarray(active, dtype=bool))

    def _friction(self, c: dict) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _rolling_density(self, c: dict) -> np.ndarray:
        """Ψ (W/m): Goksem–Hargreaves rolling traction × (u_a + u_b), thermal factor optional."""
        f_l = ehl.rolling_traction_goksem_hargreaves(c["u_r"], c["q"], c["radius"], c["eta0"],
                                                     c["alpha"], c["e_prime"])
        if self.thermal_rolling:
            f_l = f_l * c["phi_t"]
        f_l = f_l * self.rolling_traction_factor
        return ehl.rolling_loss_density(f_l, c["u_a"], c["u_b"])

    #: Segment entries evaluated per block of operating points (keeps temporaries in cache).
    _BLOCK_ENTRIES = 1 << 15

    def mesh_loss(self, mesh: Mesh, state: MeshOperatingState) -> MeshLoss:
        return self.mesh_losses([mesh], [state])[0]

    def mesh_losses(self, meshes, states) -> list[MeshLoss]:
        """Losses of several meshes in one vectorised evaluation (what the solver calls once
        per iteration): all loaded contact segments of all meshes and points at once."""
        meshes = tuple(meshes)
        if not meshes:
            return []
        n = max(np.size(s.tangential_force) for s in states)
        states = [s if all(np.shape(getattr(s, f)) == (n,) for f in _STATE_FIELDS)
                  else MeshOperatingState(*(_arr(getattr(s, f), n) for f in _STATE_FIELDS))
                  for s in states]
        per_point = max(int(self._meshes_static(meshes)["w"].size), 1)
        block = max(self._BLOCK_ENTRIES // per_point, 1)
        if n <= block:
            return self._mesh_losses_block(meshes, states)
        parts = [self._mesh_losses_block(meshes, [MeshOperatingState(
            *(getattr(s, f)[i:i + block] for f in _STATE_FIELDS))
            for s in states]) for i in range(0, n, block)]
        return [MeshLoss(*(np.concatenate([p[j].__dict__[f] for p in parts])
                           for f in ("sliding", "rolling", "min_film_parameter",
                                     "mean_friction_coefficient")))
                for j in range(len(meshes))]

    def _mesh_losses_block(self, meshes: tuple, states: list) -> list[MeshLoss]:
        ft, wa, temp = _stack_states(states)
        prep = _PreparedContactMeshes(self, meshes, wa, temp, ft > 0.0)
        return [MeshLoss(*row) for row in zip(*prep.evaluate(ft))]

    # --------------------------------------------------------------------------- bearings
    def _roller_load_shape(self, bearing: PlanetBearing) -> np.ndarray | None:
        """(k, Z) roller loads per newton of radial load at zero clearance (Stribeck: the shape
        does not depend on the load), cached per bearing; None with clearance."""
        if self.bearing_clearance > 0.0:
            return None
        cache = self.__dict__.setdefault("_roller_shape_cache", {})
        key = id(bearing)
        hit = cache.get(key)
        if hit is None or hit[0] is not bearing:
            cage = 2.0 * np.pi / bearing.rollers * (np.arange(self.cage_positions)
                                                    / self.cage_positions)
            shape = brg.roller_load_distribution(np.ones(1), bearing.rollers,
                                                 bearing.roller_length, 0.0, cage)[0][0]
            hit = cache[key] = (bearing, shape)
        return hit[1]

    def _roller_load_sums(self, bearing: PlanetBearing) -> tuple[float, float]:
        """(Q_max, mean over cage positions of Σ_j (Q_j/Q_max)^0.0126 over the loaded
        rollers) per newton of radial load at zero clearance (:meth:`_roller_load_shape`;
        the exponent is Goksem–Hargreaves' load exponent,
        :data:`~gearloss_core.physics.ehl.GOKSEM_HARGREAVES_LOAD_EXPONENT`)."""
        cache = self.__dict__.setdefault("_roller_sums_cache", {})
        hit = cache.get(id(bearing))
        if hit is None or hit[0] is not bearing:
            shape = self._roller_load_shape(bearing)
            assert shape is not None   # zero clearance: the callers checked
            q_max = float(shape.max())
            ratio = shape[shape > 0.0] / q_max
            hit = cache[id(bearing)] = (bearing, (q_max, float(
                np.sum(ratio ** ehl.GOKSEM_HARGREAVES_LOAD_EXPONENT) / shape.shape[0])))
        return hit[1]

    def _bearing_geometry(self, bearings: tuple, n: int):
        """(bearing data per flattened point, E', inner and outer race contact radii), cached
        per bearing tuple and point count (keyed by identity, as :meth:`_meshes_static`)."""
        cache = self.__dict__.setdefault("_bearing_geometry_cache", {})
        key = (tuple(map(id, bearings)), n)
        hit = cache.get(key)
        if hit is None:
            bset = _BearingSet.of(list(bearings), n)
            ep = np.repeat([_e_prime(b.material, b.material, self.material) for b in bearings], n)
            r_i, r_o = brg.race_contact_radii(bset.inner_race_diameter, bset.outer_race_diameter,
                                              bset.roller_diameter)
            if len(cache) > 64:
                cache.clear()
            hit = cache[key] = (bearings, (bset, ep, r_i, r_o))
        return hit[1]

    def _bearing_context(self, bearings: list, states: list) -> tuple["_BearingSet", dict]:
        """Contact state of several planet bearings at n points, flattened to N = B·n "points"
        (bearing-major) so that every bearing of a gear is evaluated in one vectorised pass;
        rollers are padded with zero-load rollers to the largest roller count."""
        n = max(np.size(s.radial_load) for s in states)
        z_max = max(b.rollers for b in bearings)
        k = self.cage_positions
        loads = np.zeros((len(bearings), n, k, z_max))
        fr_all, om_all, temp_all = (np.empty((len(bearings), n)) for _ in range(3))
        for i, (b, st) in enumerate(zip(bearings, states)):
            f, om, t = np.broadcast_arrays(_arr(st.radial_load), _arr(st.omega_planet),
                                           _arr(st.oil_temperature_c))
            f = np.where(np.isfinite(f), np.abs(f), 0.0)
            fr_all[i], om_all[i], temp_all[i] = f, om, t
            shape = self._roller_load_shape(b)
            if shape is not None:
                loads[i, :, :, :b.rollers] = f[:, None, None] * shape[None]
            else:
                cage = 2.0 * np.pi / b.rollers * (np.arange(k) / k)
                loads[i, :, :, :b.rollers] = brg.roller_load_distribution(
                    f, b.rollers, b.roller_length, self.bearing_clearance, cage)[0]
        bset, ep, r_i, r_o = self._bearing_geometry(tuple(bearings), n)
        om = om_all.ravel()
        temp = temp_all.ravel()
        props = self.lubricant.properties(temp)
        c = dict(n=om.size, radial_load=fr_all.ravel(), omega=om, temperature_c=temp,
                 loads=loads.reshape(-1, k, z_max),
                 u=brg.planet_bearing_rolling_speed(om, bset.inner_race_diameter,
                                                    bset.outer_race_diameter),
                 r_i=r_i, r_o=r_o, e_prime=ep, eta0=props.dynamic_viscosity,
                 alpha=props.pressure_viscosity, nu=props.kinematic_viscosity,
                 beta_t=props.temperature_viscosity)
        return bset, c

    def _bearing_unit_factors(self, bearings: tuple) -> dict:
        """Per bearing (arrays (B,)), cached: Q_max per newton of radial load, its Hertz
        pressure at the inner race, and at F = 1 N, |ω_p| = 1 rad/s, η0 = 1 Pa·s, α = 1/Pa
        the EHL race rolling loss of all rollers and the smallest film parameter.

        Σ_j f_l(Q_j) over the rollers is f_l(Q_max) Σ_j (Q_j/Q_max)^0.0126 (a power law of
        the load), and the smallest film is at the most loaded roller (h_min falls with the
        load): one contact per race at Q_max, times the bearing's static roller sum
        (:meth:`_roller_load_sums`)."""
        cache = self.__dict__.setdefault("_bearing_unit_cache", {})
        key = tuple(map(id, bearings))
        hit = cache.get(key)
        if hit is None:
            bset, ep, r_i, r_o = self._bearing_geometry(bearings, 1)
            q_max, roller_sum = np.array([self._roller_load_sums(b) for b in bearings]).T
            u = brg.planet_bearing_rolling_speed(1.0, bset.inner_race_diameter,
                                                 bset.outer_race_diameter)
            one = np.ones(len(bearings))
            rolling_max, film = brg.ehl_race_rolling_loss(
                q_max[:, None, None], bset.roller_length, u, r_i, r_o, one, one, ep,
                bset.roughness_rq, bset.roughness_rq, 1.0)
            p_h = ehl.hertz_line_contact(q_max / bset.roller_length, r_i, ep)[0]
            hit = cache[key] = (bearings, dict(rolling=rolling_max * roller_sum, film=film,
                                               p_h=p_h))
        return hit[1]

    def _bearing_unit_load_context(self, bearings: list, omega_planet: np.ndarray,
                                   temp: np.ndarray) -> tuple["_BearingSet", dict]:
        """The fields of :meth:`_bearing_context` at a radial load of 1 N that do not need the
        roller loads (what :class:`_PreparedContactBearings` reads): speeds, oil state, radii,
        flattened bearing-major to N = B·n as there."""
        n_bear, n = omega_planet.shape
        bset, ep, r_i, r_o = self._bearing_geometry(tuple(bearings), n)
        om = np.ravel(omega_planet)
        props = self._lubricant_properties(temp)

        def per_bearing(x):  # (n,) -> (B·n,), bearing-major
            return np.concatenate([x] * n_bear)

        eta0, alpha, nu, beta_t = (per_bearing(x) for x in (
            props.dynamic_viscosity, props.pressure_viscosity, props.kinematic_viscosity,
            props.temperature_viscosity))
        c = dict(n=om.size, radial_load=np.ones(om.size), omega=om,
                 temperature_c=per_bearing(temp),
                 u=brg.planet_bearing_rolling_speed(om, bset.inner_race_diameter,
                                                    bset.outer_race_diameter),
                 r_i=r_i, r_o=r_o, e_prime=ep, eta0=eta0, alpha=alpha, nu=nu, beta_t=beta_t)
        return bset, c

    def _bearing_thermal_factor(self, b: PlanetBearing | _BearingSet, c: dict):
        if not self.thermal_rolling:
            return 1.0
        q_max = c["loads"].max(axis=(1, 2))
        p_h = ehl.hertz_line_contact(q_max / b.roller_length, c["r_i"], c["e_prime"])[0]
        return ehl.thermal_reduction_gupta(c["u"], 0.0, p_h, c["e_prime"], c["eta0"],
                                           c["beta_t"], self.lubricant.thermal_conductivity)

    def _bearing_rolling(self, b: PlanetBearing | _BearingSet, c: dict):
        factor = self._bearing_thermal_factor(b, c) * self.rolling_traction_factor
        return brg.ehl_race_rolling_loss(c["loads"], b.roller_length, c["u"], c["r_i"], c["r_o"],
                                         c["eta0"], c["alpha"], c["e_prime"], b.roughness_rq,
                                         b.roughness_rq, factor)

    def _bearing_load_term(self, b: PlanetBearing | _BearingSet, c: dict) -> np.ndarray:
        return np.zeros(c["n"])

    def prepare_bearings(self, stages, bearings, omega_planet, omega_carrier, oil_temperature_c):
        """Load-independent bearing factors once per operating point where the loss is a known
        function of the radial load F (zero clearance, EHL race rolling): rolling ∝ F^0.0126
        times the thermal factor, load term ∝ F (:class:`_PreparedContactBearings`); otherwise
        the generic evaluation."""
        scalable = (self.bearing_clearance == 0.0 and all(b is not None for b in bearings)
                    and getattr(self, "bearing_rolling", "ehl") == "ehl"
                    and type(self)._bearing_rolling in _SCALABLE_BEARING_ROLLING)
        if not scalable:
            return super().prepare_bearings(stages, bearings, omega_planet, omega_carrier,
                                            oil_temperature_c)
        return _PreparedContactBearings(self, stages, bearings, omega_planet, omega_carrier,
                                        oil_temperature_c)

    def bearing_loss(self, stage: Stage, bearing: PlanetBearing | None,
                     state: BearingOperatingState) -> BearingLoss:
        return self.bearing_losses([stage], [bearing], [state])[0]

    def bearing_losses(self, stages, bearings, states) -> list[BearingLoss]:
        """Losses of several planet bearings (one per stage/planet type) in one evaluation."""
        out: list[BearingLoss | None] = [None] * len(stages)
        todo = [i for i, b in enumerate(bearings) if b is not None]
        for i, (st, b, s) in enumerate(zip(stages, bearings, states)):
            if b is None:
                out[i] = super().bearing_loss(st, b, s)
        if todo:
            bset, c = self._bearing_context([bearings[i] for i in todo], [states[i] for i in todo])
            rolling, lam = self._bearing_rolling(bset, c)
            total = rolling + self._bearing_load_term(bset, c)
            total = np.where(np.isfinite(total), total, 0.0)
            n = c["n"] // len(todo)
            for j, i in enumerate(todo):
                sl = slice(j * n, (j + 1) * n)
                out[i] = BearingLoss(total=total[sl], min_film_parameter=lam[sl])
        assert all(o is not None for o in out)   # every bearing got its loss above
        return cast(list[BearingLoss], out)


@dataclass(frozen=True)
class _BearingSet:
    """Bearing data repeated per flattened point (arrays of shape (N,)), duck-typing the
    :class:`~gearloss_core.gearbox.transmission.PlanetBearing` fields the contact models read."""

    rollers: int  #: largest roller count (padding rollers carry no load)
    inner_race_diameter: np.ndarray
    outer_race_diameter: np.ndarray
    roller_diameter: np.ndarray
    roller_length: np.ndarray
    roughness_rq: np.ndarray
    pitch_diameter: np.ndarray

    @classmethod
    def of(cls, bearings: list, n: int) -> "_BearingSet":
        def rep(attr):
            return np.repeat([float(getattr(b, attr)) for b in bearings], n)

        return cls(max(b.rollers for b in bearings), rep("inner_race_diameter"),
                   rep("outer_race_diameter"), rep("roller_diameter"), rep("roller_length"),
                   rep("roughness_rq"), rep("pitch_diameter"))


def _stack_states(states: list):
    """(tangential force, |ω_a|, oil temperature), each (k, n), from k mesh states (NaN force
    or speed -> 0)."""
    n = max(np.size(st.tangential_force) for st in states)
    ft, wa, temp = (np.empty((len(states), n)) for _ in range(3))
    for i, st in enumerate(states):
        f, w, t = np.broadcast_arrays(_arr(st.tangential_force), _arr(st.omega_a),
                                      _arr(st.oil_temperature_c))
        ft[i] = np.where(np.isfinite(f), np.abs(f), 0.0)
        wa[i] = np.where(np.isfinite(w), np.abs(w), 0.0)
        temp[i] = t
    return ft, wa, temp


class _LazyFields(dict):
    """A dict of per-segment fields, some computed on first access from a factory (and kept).

    :meth:`child` is a dict of further fields that reads the missing ones from this one (the
    per-iteration contact state on top of the per-solve fields)."""

    def __init__(self, **factories):
        super().__init__()
        self._factories = factories
        self._parent: _LazyFields | None = None

    def __missing__(self, key):
        if key in self._factories:
            value = self._factories[key]()
        elif self._parent is not None:
            value = self._parent[key]
        else:
            raise KeyError(key)
        self[key] = value
        return value

    def get(self, key, default=None):
        try:
            return self[key]
        except KeyError:
            return default

    def child(self, factories=None, **values) -> "_LazyFields":
        out = _LazyFields(**(factories or {}))
        out._parent = self
        out.update(values)
        return out


class _GroupSums:
    """Sums and minima of per-segment values over their (mesh, point) groups, for segments
    sorted by group: one ``reduceat`` over the slices of the groups that have segments (the
    others get 0, or inf for a minimum)."""

    def __init__(self, group: np.ndarray, size: int):
        self.size = size
        first = (np.flatnonzero(np.concatenate(([True], group[1:] != group[:-1])))
                 if group.size else np.zeros(0, dtype=np.intp))
        self.starts, self.present = first, group[first]
        self.every_group = self.present.size == size  # then present == arange(size)

    def _scatter(self, values: np.ndarray, fill: float) -> np.ndarray:
        if self.every_group:
            return values
        out = np.full(self.size, fill)
        out[self.present] = values
        return out

    def add(self, x: np.ndarray) -> np.ndarray:
        if not self.starts.size:
            return np.zeros(self.size)
        return self._scatter(np.add.reduceat(x, self.starts), 0.0)

    def minimum(self, x: np.ndarray) -> np.ndarray:
        if not self.starts.size:
            return np.full(self.size, np.inf)
        return self._scatter(np.minimum.reduceat(x, self.starts), np.inf)


def _per_segment_terms(terms, group):
    """The pressure-viscosity terms (:meth:`Lubricant.pressure_viscosity_terms`) of each
    (mesh, point) at each evaluated segment (None stays None)."""
    if terms is None:
        return None
    return tuple(np.ravel(t)[group] for t in terms)


class _PreparedContactMeshes:
    """Contact segments of k meshes at n points with fixed speeds and oil temperatures.

    At fixed speed, viscosity and geometry the load enters the published laws as powers of the
    line load q = F_t · q_n (q_n: load per newton of tangential force of the segment):
    Hertz p_h ∝ q^½ (:func:`~gearloss_core.physics.ehl.hertz_line_contact`), Pan–Hamrock
    h_c ∝ q^−0.166, h_min ∝ q^−0.128 (:data:`~gearloss_core.physics.ehl.PAN_HAMROCK_LOAD_EXPONENTS`),
    Goksem–Hargreaves f_l ∝ q^0.0126
    (:data:`~gearloss_core.physics.ehl.GOKSEM_HARGREAVES_LOAD_EXPONENT`), and the Gupta factor is
    (1 − s p_h)/d with s, d load independent
    (:func:`~gearloss_core.physics.ehl.thermal_reduction_gupta_terms`). Likewise the speed ω = |ω_a| of
    a mesh and the oil state (η0, α, β) enter them as powers of η0 ω and α
    (:data:`~gearloss_core.physics.ehl.PAN_HAMROCK_SPEED_EXPONENTS`,
    :data:`~gearloss_core.physics.ehl.PAN_HAMROCK_MATERIAL_EXPONENTS`,
    :data:`~gearloss_core.physics.ehl.GOKSEM_HARGREAVES_SPEED_EXPONENT`,
    :data:`~gearloss_core.physics.ehl.GOKSEM_HARGREAVES_MATERIAL_EXPONENT`; Gupta's thermal loading
    L = β η0 ũ²/k, :data:`~gearloss_core.physics.ehl.GUPTA_LOADING_EXPONENTS`, with a slide-to-roll
    ratio that does not depend on the speed). The formulas are therefore evaluated once per
    contact segment at F_t = 1 N, ω = 1 rad/s, η0 = 1 Pa·s, α = 1/Pa, β = 1/K
    (:meth:`_ContactModel._meshes_unit_factors`, cached with the meshes), rescaled per operating
    point here, and by the load per iteration; only the friction laws (piezoviscosity, Eyring
    shear, asperity load share) are evaluated anew. Mathematically identical to evaluating the
    formulas at the load (round-off ~1e-15).
    """

    def __init__(self, model: "_ContactModel", meshes: tuple, wa, temp, mask):
        self.model = model
        stat = model._meshes_static(meshes)
        unit = model._meshes_unit_factors(meshes)
        self.k, self.n = mask.shape
        n = self.n
        mesh_of = stat["mesh_of"]
        lub = model.lubricant
        if temp.ndim == 2 and temp.strides[0] == 0:  # one temperature per point for all meshes
            props = model._lubricant_properties(temp[0])
            eta0_mp, alpha_mp, beta_mp = (x[None, :].repeat(self.k, axis=0) for x in (
                props.dynamic_viscosity, props.pressure_viscosity,
                props.temperature_viscosity))
        else:  # (k, n): once per mesh and point, not per segment
            props = model._lubricant_properties(temp)
            eta0_mp, alpha_mp, beta_mp = (props.dynamic_viscosity, props.pressure_viscosity,
                                          props.temperature_viscosity)
        if n == 1 and mask.all():  # one point, every mesh loaded: the static order as it is
            entry = np.arange(mesh_of.size)
            point = np.zeros(mesh_of.size, dtype=np.intp)

            def pick(x):
                return x
        else:
            point, entry = np.nonzero(mask[mesh_of].T)  # (n, E) -> evaluated (point, entry)
            # the entries of one (mesh, point) pair next to each other (stable: in the order of
            # the pair's segments), so that its sums are over one slice (_GroupSums)
            order = np.argsort(mesh_of[entry] * n + point, kind="stable")
            point, entry = point[order], entry[order]

            def pick(x):
                return x[entry]
        m_e = pick(mesh_of)
        group = m_e * n + point
        self.sums = _GroupSums(group, self.k * n)
        # Per (mesh, point) scale factors of the unit-state formulas (class docstring), then
        # one gather per segment field.
        speed_mp = wa
        eta_speed = eta0_mp * speed_mp
        (sc, smin), (gc, gmin) = ehl.PAN_HAMROCK_SPEED_EXPONENTS, ehl.PAN_HAMROCK_MATERIAL_EXPONENTS

        def per_segment(x_mp):  # (k, n) -> each evaluated segment
            return np.ravel(x_mp)[group]

        self.point, self.entry, self.group = point, entry, group
        self.qn = pick(stat["qn"])
        self.p_h1, self.half_width1 = pick(unit["p_h"]), pick(unit["half_width"])
        self.h_c1 = pick(unit["h_c"]) * per_segment(eta_speed ** sc * alpha_mp ** gc)
        self.h_min1 = pick(unit["h_min"]) * per_segment(eta_speed ** smin * alpha_mp ** gmin)
        self.thermal = model.thermal_reduction or model.thermal_rolling
        if self.thermal:
            loading = beta_mp * eta_speed * speed_mp  # β η0 ω²: L per unit (ũ/ω)²/k
            e_slope, e_den = ehl.GUPTA_LOADING_EXPONENTS
            gupta_slope = pick(unit["gupta_slope"]) * per_segment(loading ** e_slope)
            gupta_den = 1.0 + pick(unit["gupta_den_minus_1"]) * per_segment(loading ** e_den)
            # φ_T = (1 − s p_h)/d = 1/d − (s p_h1/d) √F_t
            self.gupta_inverse_den = 1.0 / gupta_den
            self.gupta_root_slope = gupta_slope * self.p_h1 / gupta_den
        speed = per_segment(speed_mp)
        w, qn_w = pick(stat["w"]), pick(unit["qn_w"])
        # Σ μ Q w û of a (mesh, point) = F_t Σ μ (q_n w û): the load-independent weight once
        self.sliding_weight = pick(unit["qn_w_us"]) * speed
        self.qn_w = qn_w
        self.scaled_rolling = type(model)._rolling_density is _ContactModel._rolling_density
        if self.scaled_rolling:
            # Ψ w of a segment per F_t^0.0126 (times the thermal factor where it applies)
            self.psi1_w = pick(unit["psi"]) * per_segment(
                eta_speed ** ehl.GOKSEM_HARGREAVES_SPEED_EXPONENT
                * alpha_mp ** ehl.GOKSEM_HARGREAVES_MATERIAL_EXPONENT * speed_mp) * w * \
                model.rolling_traction_factor
            if not model.thermal_rolling:
                self.rolling1 = self.sums.add(self.psi1_w)
        eta0, alpha = per_segment(eta0_mp), per_segment(alpha_mp)
        # The per-segment fields of the friction and rolling laws, each computed on first use
        # (the EHL friction reads a few of them; the other models others).
        fields = _LazyFields(
            u_a=lambda: pick(stat["ua"]) * speed, u_b=lambda: pick(stat["ub"]) * speed,
            u_r=lambda: pick(unit["u_r"]) * speed, u_s=lambda: pick(unit["u_s"]) * speed,
            srr=lambda: pick(unit["srr"]), w=lambda: w,
            radius=lambda: pick(stat["radius"]), e_prime=lambda: pick(stat["e_prime"]),
            rq_a=lambda: pick(stat["rq_a"]), rq_b=lambda: pick(stat["rq_b"]),
            sco=lambda: pick(stat["sco"]), piezoviscous_terms=lambda: _per_segment_terms(
                lub.pressure_viscosity_terms(eta0_mp, alpha_mp), group))
        fields.update(n=n, k=self.k, point=point, entry=entry, group=group, eta0=eta0,
                      alpha=alpha, temperature_c=temp)
        self.static = fields
        self._init = (meshes, wa, temp, mask)

    def take(self, idx) -> "_PreparedContactMeshes":
        meshes, wa, temp, mask = self._init
        return type(self)(self.model, meshes, wa[:, idx], temp[:, idx], mask[:, idx])

    def context(self, tangential_force) -> dict:
        """Per-segment contact state at the tangential forces (k, n), N (the dict the friction
        and rolling laws of the model read; fields the EHL friction does not read are computed
        on first use)."""
        ft = np.asarray(tangential_force, dtype=float)
        group = self.group
        # the load factors once per (mesh, point), then gathered to the segments
        root = np.sqrt(ft).ravel()[group]
        with np.errstate(divide="ignore"):  # pairs without a loaded segment may have F_t = 0
            film_c = (ft ** ehl.PAN_HAMROCK_LOAD_EXPONENTS[0]).ravel()[group]
        p_h = self.p_h1 * root
        if self.thermal:
            # clip to [0, 1] (as minimum(maximum()), the same values at less call overhead)
            phi_t = np.minimum(np.maximum(self.gupta_inverse_den - self.gupta_root_slope * root,
                                          0.0), 1.0)
        else:
            phi_t = np.ones_like(p_h)
        h_c = self.h_c1 * film_c
        if self.model.thermal_reduction:
            h_c = h_c * phi_t

        def h_min():
            with np.errstate(divide="ignore"):
                h = self.h_min1 * (ft ** ehl.PAN_HAMROCK_LOAD_EXPONENTS[1]).ravel()[group]
            return h * phi_t if self.model.thermal_reduction else h

        c = self.static.child(dict(q=lambda: ft.ravel()[group] * self.qn,
                                   half_width=lambda: self.half_width1 * root, h_min=h_min),
                              p_h=p_h, h_c=h_c, phi_t=phi_t)
        c["_ft"] = ft
        return c

    def evaluate(self, tangential_force, torque_a=None):
        """(sliding, rolling, min_film_parameter, mean_friction_coefficient) of ONE mesh of
        each kind, each (k, n): the sums of Eqs. 14/16 over the contact grid."""
        sliding, rolling, outputs = self.evaluate_losses(tangential_force, torque_a)
        return (sliding, rolling) + outputs()

    def evaluate_losses(self, tangential_force, torque_a=None):
        """(sliding, rolling, outputs): the losses of :meth:`evaluate`, and a function that
        returns its (min_film_parameter, mean_friction_coefficient) from the same contact
        state (the solver's iteration needs them only at a point's last step)."""
        model = self.model
        c = self.context(tangential_force)
        ft = c["_ft"].ravel()
        mu = model._friction(c)
        if self.scaled_rolling:  # Ψ w per F_t^0.0126 (:attr:`psi1_w`)
            psi_w = self.psi1_w * c["phi_t"] if model.thermal_rolling else self.psi1_w
        else:
            psi_w = model._rolling_density(c) * c["w"]
        if not (np.isfinite(mu).all() and np.isfinite(psi_w).all()):
            ok = np.isfinite(mu) & np.isfinite(psi_w)
            mu, psi_w = np.where(ok, mu, 0.0), np.where(ok, psi_w, 0.0)
            rolling_sum = self.sums.add(psi_w)
        elif self.scaled_rolling and not model.thermal_rolling:
            rolling_sum = self.rolling1
        else:
            rolling_sum = self.sums.add(psi_w)
        n_pos = model.positions
        sums = self.sums
        shape = (self.k, self.n)
        # Eq. 14: (1/L) Σ μ Q w û = F_t (1/L) Σ μ (q_n w û); Eq. 16: (1/L) Σ Ψ w
        sliding = ft * sums.add(mu * self.sliding_weight) / n_pos
        if self.scaled_rolling:
            with np.errstate(divide="ignore"):
                rolling = rolling_sum * ft ** ehl.GOKSEM_HARGREAVES_LOAD_EXPONENT / n_pos
        else:
            rolling = rolling_sum / n_pos

        def outputs():
            total_qw = ft * sums.add(self.qn_w)
            with np.errstate(divide="ignore", invalid="ignore"):
                mean_mu = np.where(total_qw > 0, ft * sums.add(mu * self.qn_w)
                                   / np.where(total_qw > 0, total_qw, 1.0), np.nan)
            lam = sums.minimum(c["h_min"] / c["sco"])
            lam = np.where(np.isfinite(lam), lam, np.nan)
            return lam.reshape(shape), mean_mu.reshape(shape)

        return sliding.reshape(shape), rolling.reshape(shape), outputs


class _PreparedContactBearings:
    """Planet bearings at fixed speeds and temperatures whose loss scales with the radial load F
    (zero clearance: Stribeck's roller-load shape does not depend on F).

    EHL race rolling (paper Eq. 19 with Goksem–Hargreaves, ∝ F^0.0126 per roller) and its film
    parameter (Pan–Hamrock h_min ∝ F^−0.128) are evaluated once per bearing at F = 1 N and unit
    speed and oil state (:meth:`_ContactModel._bearing_unit_factors`) and rescaled per point and
    per iteration; the Gupta factor of the most loaded roller is (1 − s p_h)/d with p_h ∝ F^½;
    the load term (SKF sliding or Palmgren M1) is linear in F. Same laws as
    :meth:`_ContactModel.bearing_losses`, rescaled (round-off ~1e-15).
    """

    def __init__(self, model: "_ContactModel", stages, bearings, omega_planet, omega_carrier,
                 temp):
        self.model = model
        self._init = (list(stages), list(bearings), np.asarray(omega_planet),
                      np.asarray(omega_carrier), np.asarray(temp))
        stages, bearings, omega_planet, omega_carrier, temp = self._init
        self.shape = omega_planet.shape
        bset, c = model._bearing_unit_load_context(bearings, omega_planet, temp)
        unit = model._bearing_unit_factors(tuple(bearings))
        n = self.shape[1]
        # The rolling speed u ∝ |ω_p|: the race rolling loss of the unit state rescales as the
        # mesh contacts' (:class:`_PreparedContactMeshes`): Ψ ∝ f_l u with
        # f_l ∝ (η0 u)^0.658 α^−0.342, h_min ∝ (η0 u)^0.694 α^0.568.
        wp = np.abs(omega_planet)
        eta0, alpha = (np.reshape(c[k], self.shape) for k in ("eta0", "alpha"))
        eta_speed = eta0 * wp
        self.rolling1 = (unit["rolling"][:, None] * (
            eta_speed ** ehl.GOKSEM_HARGREAVES_SPEED_EXPONENT
            * alpha ** ehl.GOKSEM_HARGREAVES_MATERIAL_EXPONENT * wp)).ravel()
        self.lam1 = (unit["film"][:, None] * (eta_speed ** ehl.PAN_HAMROCK_SPEED_EXPONENTS[1]
                     * alpha ** ehl.PAN_HAMROCK_MATERIAL_EXPONENTS[1])).ravel()
        self.load1 = model._bearing_load_term(bset, c)
        if model.thermal_rolling:
            slope, self.gupta_den = ehl.thermal_reduction_gupta_terms(
                c["u"], 0.0, c["e_prime"], c["eta0"], c["beta_t"],
                model.lubricant.thermal_conductivity)
            self.gupta_slope = slope * np.repeat(unit["p_h"], n)  # per √F

    def take(self, idx) -> "_PreparedContactBearings":
        stages, bearings, wp, wc, temp = self._init
        return type(self)(self.model, stages, bearings, wp[:, idx], wc[:, idx], temp[idx])

    def evaluate(self, radial_load):
        f = np.asarray(radial_load, dtype=float).ravel()
        f = np.where(np.isfinite(f), np.abs(f), 0.0)
        factor = self.model.rolling_traction_factor
        if self.model.thermal_rolling:
            # clip to [0, 1] (as minimum(maximum()), the same values at less call overhead)
            factor = np.minimum(np.maximum((1.0 - self.gupta_slope * np.sqrt(f))
                                           / self.gupta_den, 0.0), 1.0) * factor
        total = self.rolling1 * f ** ehl.GOKSEM_HARGREAVES_LOAD_EXPONENT * factor + self.load1 * f
        total = np.where(np.isfinite(total), total, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):   # f = 0: masked below
            lam = np.where(f > 0.0, self.lam1 * f ** ehl.PAN_HAMROCK_LOAD_EXPONENTS[1], np.nan)
        return total.reshape(self.shape), lam.reshape(self.shape)


class EHLLossModel(_ContactModel):
    """Default published mixed-EHL loss model (registered ``"ehl"``).

    Parameters
    ----------
    boundary_friction : float, default 0.10
        **Calibration parameter 1.** μ_b of asperity contacts at the gear flanks (typical boundary
        friction of steel with additive-containing oils is 0.08–0.13; an assumption).
    pressure_viscosity : float, optional
        **Calibration parameter 2.** α_ref (1/Pa) at the lubricant's reference temperature;
        default the lubricant's (1.2e-8 1/Pa at 90 °C, an assumption, see
        :class:`~gearloss_core.gearbox.lubricant.Lubricant`). It is the one published-physics lever on the
        rolling losses (Goksem–Hargreaves f_l ∝ α^−0.342 at fixed U, W) and on the film
        thickness (h_c ∝ α^0.47), hence on friction.
    bearing_boundary_friction : float, default 0.15
        **Calibration parameter 3.** SKF μ_bl of the bearing sliding term (SKF's typical 0.15);
        with ``bearing_load_term="palmgren_m1"`` it is ignored and ``palmgren_f1`` is used.
    lubricant : Lubricant, optional
        Default: the paper's ATF (:data:`~gearloss_core.gearbox.lubricant.PAPER_ATF`).
    eyring_stress : float, optional
        τ0 (Pa) of the film shear; default the lubricant's (5 MPa).
    load_share : {"zhou_hoeprich", "greenwood_tripp"}, default "zhou_hoeprich"
        Asperity load-share law (:mod:`gearloss_core.physics.friction`).
    load_share_b, load_share_c : float
        Zhou–Hoeprich constants B, C (default 2.32, 0.97; see
        :data:`~gearloss_core.physics.friction.ZHOU_HOEPRICH_B`).
    sigma_beta_eta, sigma_over_beta : float
        Greenwood–Tripp roughness parameters (defaults 0.04, 1e-3; assumptions).
    thermal_reduction : bool, default True
        Gupta et al. inlet shear-heating reduction of the film thickness.
    thermal_rolling : bool, default True
        Apply the same factor to the rolling traction (assumption: the Goksem–Hargreaves rolling
        traction is an inlet (Poiseuille) force and scales with the inlet film; Goksem &
        Hargreaves 1978 report its thermal reduction together with the film's).
    bearing_load_term : {"skf_sliding", "palmgren_m1", "none"}, default "skf_sliding"
        Load-dependent bearing term added to the EHL race rolling loss (docs/model.rst).
    palmgren_f1 : float, default 0.0003
        Palmgren f1 (cage-guided cylindrical roller bearing).
    bearing_rolling : {"ehl", "skf"}, default "ehl"
        Race rolling loss: ``"ehl"`` = paper Eq. 19 with the Goksem–Hargreaves rolling traction
        at every loaded roller–race contact (isothermal, fully flooded unless
        ``thermal_rolling``); ``"skf"`` = SKF rolling moment M_rr = φ_ish G_rr (ν n)^0.6 with
        G_rr = R1 d_m^2.41 F_r^0.31 (catalogue fit of measured bearings; R1 unconfirmed, see
        :data:`~gearloss_core.physics.bearing.SKF_R1`). At the paper's operating points the isothermal
        EHL law gives 2.5–6 times the SKF and Palmgren totals.
    bearing_clearance : float, default 0
        Diametral clearance, m.
    rolling_traction_factor : float, default 1
        Global reduction φ_R ∈ (0, 1] of the Goksem–Hargreaves rolling traction at every mesh and
        bearing contact, on top of the thermal factor: the isothermal, fully flooded law
        overstates rolling traction where inlet shear heating and inlet starvation act
        (Goksem & Hargreaves 1978, J. Lubr. Technol. 100, thermal rolling traction; Biboulet &
        Houpert 2010, Proc. IMechE J 224, starvation correction); their closed forms were not
        available here, so φ_R is one global parameter — a calibration parameter of ``"ehl"``
        (docs/model.rst: every feasible fit needs rolling traction below the isothermal value).
    segments, positions, load_distribution :
        Passed to :func:`~gearloss_core.physics.contact.contact_grid`.
    """

    name = "ehl"
    #: the fitted parameters when built by the registry's calibrated factory (else None)
    calibration: dict[str, float] | None = None
    #: The (at most three) global parameters fitted to the paper's G2 and G7 totals
    #: (:mod:`gearloss_core.analysis.calibration`; with ``bearing_load_term="palmgren_m1"``).
    CALIBRATION_PARAMETERS = ("boundary_friction", "rolling_traction_factor", "palmgren_f1")
    #: Every parameter ``gearloss calibrate --params`` may fit, with its physical bounds (the
    #: ranges of the docstring above: boundary μ of steel in additive oils, φ_R ∈ (0, 1], Palmgren
    #: f1 of cage-guided roller bearings, α of mineral/synthetic ATFs at 90 °C, SKF μ_bl).
    CALIBRATABLE_PARAMETERS = {"boundary_friction": (0.02, 0.20),
                               "rolling_traction_factor": (0.05, 1.0),
                               "palmgren_f1": (5e-5, 1.5e-3),
                               "pressure_viscosity": (0.5e-8, 3.0e-8),
                               "bearing_boundary_friction": (0.02, 0.40)}

    def __init__(self, boundary_friction: float = 0.10, pressure_viscosity: float | None = None,
                 bearing_boundary_friction: float = brg.SKF_MU_BL,
                 lubricant: Lubricant | None = None, *, eyring_stress: float | None = None,
                 load_share: str = "zhou_hoeprich",
                 load_share_b: float = fr.ZHOU_HOEPRICH_B,
                 load_share_c: float = fr.ZHOU_HOEPRICH_C,
                 sigma_beta_eta: float = 0.04, sigma_over_beta: float = 1e-3,
                 bearing_load_term: str = "skf_sliding",
                 palmgren_f1: float = brg.PALMGREN_F1, bearing_rolling: str = "ehl", **kw):
        lub = lubricant if lubricant is not None else PAPER_ATF
        if eyring_stress is not None:
            lub = replace(lub, eyring_stress=float(eyring_stress))
        if pressure_viscosity is not None:
            lub = replace(lub, alpha_ref=float(pressure_viscosity))
        super().__init__(lub, **kw)
        if not 0.0 <= boundary_friction < 1.0:
            raise ValueError(f"boundary_friction must be in [0, 1), got {boundary_friction}")
        if load_share not in ("zhou_hoeprich", "greenwood_tripp"):
            raise ValueError(f"load_share must be 'zhou_hoeprich' or 'greenwood_tripp', "
                             f"got {load_share!r}")
        if bearing_load_term not in ("skf_sliding", "palmgren_m1", "none"):
            raise ValueError(f"bearing_load_term must be 'skf_sliding', 'palmgren_m1' or "
                             f"'none', got {bearing_load_term!r}")
        self.boundary_friction = float(boundary_friction)
        self.bearing_boundary_friction = float(bearing_boundary_friction)
        self.load_share = load_share
        self.load_share_b, self.load_share_c = float(load_share_b), float(load_share_c)
        self.sigma_beta_eta, self.sigma_over_beta = float(sigma_beta_eta), float(sigma_over_beta)
        if bearing_rolling not in ("ehl", "skf"):
            raise ValueError(f"bearing_rolling must be 'ehl' or 'skf', got {bearing_rolling!r}")
        self.bearing_rolling = bearing_rolling
        self.bearing_load_term = bearing_load_term
        self.palmgren_f1 = float(palmgren_f1)

    @property
    def eyring_stress(self) -> float:
        return self.lubricant.eyring_stress

    @property
    def pressure_viscosity(self) -> float:
        """α_ref of the lubricant, 1/Pa (calibration parameter 2)."""
        return self.lubricant.alpha_ref

    def asperity_share(self, c: dict) -> np.ndarray:
        lam_c = c["h_c"] / c["sco"]
        if self.load_share == "zhou_hoeprich":
            return fr.asperity_load_share_zhou_hoeprich(lam_c, self.load_share_b,
                                                        self.load_share_c)
        p_mean = 0.25 * np.pi * c["p_h"]
        return fr.asperity_load_share_greenwood_tripp(lam_c, p_mean, c["e_prime"],
                                                      self.sigma_beta_eta, self.sigma_over_beta)

    def _friction(self, c: dict) -> np.ndarray:
        lub = self.lubricant
        p_mean = 0.25 * np.pi * c["p_h"]
        eta_p = lub.viscosity_at_pressure(c["eta0"], c["alpha"], p_mean,
                                          c.get("piezoviscous_terms"))
        mu_v = fr.viscous_friction_coefficient(c["u_s"], c["h_c"], p_mean, eta_p,
                                               lub.eyring_stress, lub.limiting_shear_coefficient)
        return fr.mixed_friction_coefficient(self.asperity_share(c), self.boundary_friction, mu_v)

    def _bearing_rolling(self, b: PlanetBearing | _BearingSet, c: dict):
        power, lam = super()._bearing_rolling(b, c)
        if self.bearing_rolling == "skf":
            m = brg.skf_rolling_moment(c["radial_load"], np.abs(c["omega"]) / brg.RPM,
                                       c["nu"] * 1e6, b.pitch_diameter * 1e3)
            power = brg.moment_to_power(m, c["omega"])
        return power, lam

    def _bearing_load_term(self, b: PlanetBearing | _BearingSet, c: dict) -> np.ndarray:
        n_rpm = np.abs(c["omega"]) / brg.RPM
        dm_mm = b.pitch_diameter * 1e3
        if self.bearing_load_term == "skf_sliding":
            m = brg.skf_sliding_moment(c["radial_load"], n_rpm, c["nu"] * 1e6, dm_mm,
                                       mu_bl=self.bearing_boundary_friction)
        elif self.bearing_load_term == "palmgren_m1":
            m = brg.palmgren_moments(c["radial_load"], n_rpm, c["nu"] * 1e6, dm_mm,
                                     f1=self.palmgren_f1)[1]
        else:
            return np.zeros(c["n"])
        return brg.moment_to_power(m, c["omega"])


class Xu2007Model(EHLLossModel):
    """Xu et al. (2007) friction at the meshes (registered ``"xu2007"``); rolling and bearings as
    :class:`EHLLossModel`.

    Parameters
    ----------
    roughness_measure : {"mean", "composite"}, default "mean"
        S of the formula from the two flanks' Rq: their mean (Rq1 + Rq2)/2, or the composite
        (Rq1² + Rq2²)^½. Which one Xu et al. meant could not be confirmed here.
    **kw
        As :class:`EHLLossModel` (``boundary_friction``/``eyring_stress`` are not used by the
        mesh friction of this model).

    Notes
    -----
    Inputs per segment: P_h (Hertz, GPa), SR = |û|/u_r, V_e = u_a + u_b, ν0 = η0 (mPa·s), R (m).
    See :func:`gearloss_core.physics.friction.friction_xu2007` for the unit conclusion (P_h in GPa).
    """

    name = "xu2007"

    def __init__(self, roughness_measure: str = "mean", **kw):
        super().__init__(**kw)
        if roughness_measure not in ("mean", "composite"):
            raise ValueError("roughness_measure must be 'mean' or 'composite'")
        self.roughness_measure = roughness_measure

    def _friction(self, c: dict) -> np.ndarray:
        s = 0.5 * (c["rq_a"] + c["rq_b"]) if self.roughness_measure == "mean" else c["sco"]
        return fr.friction_xu2007(c["p_h"], c["srr"], c["u_a"] + c["u_b"], c["eta0"],
                                  c["radius"], s)


# ------------------------------------------------------------------------------------------------
# The paper's regression forms
# ------------------------------------------------------------------------------------------------

def load_paper_coefficients(path: str | Path) -> dict:
    """Read and check a coefficient file for :class:`PaperRegressionModel`.

    Format: ``data/paper_coefficients_template.toml`` (tables ``mesh_asperity`` a1..a14,
    ``mesh_viscous`` a1..a13, ``mesh_rolling`` b1..b13, ``bearing_rolling`` b1..b11, optional
    ``conventions``).

    Raises
    ------
    ValueError
        Missing file, not TOML, missing table/coefficient or a non-finite value.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"paper coefficient file not found: {p}")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not valid TOML: {exc}") from None
    spec = {"mesh_asperity": ("a", 14), "mesh_viscous": ("a", 13), "mesh_rolling": ("b", 13),
            "bearing_rolling": ("b", 11)}
    out: dict[str, Any] = {}
    for table, (prefix, count) in spec.items():
        tab = doc.get(table)
        if not isinstance(tab, dict):
            raise ValueError(f"{p}: missing table [{table}]")
        try:
            vals = fr._coeffs(tab, count, prefix)
        except ValueError as exc:
            raise ValueError(f"{p}: [{table}]: {exc}") from None
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"{p}: [{table}]: coefficients must be finite numbers")
        out[table] = vals
    conv = doc.get("conventions", {})
    modulus = conv.get("modulus", "e_prime")
    if modulus not in ("e_prime", "e_star"):
        raise ValueError(f"{p}: conventions.modulus must be 'e_prime' or 'e_star'")
    scale = float(conv.get("psi_scale", 1.0))
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"{p}: conventions.psi_scale must be positive")
    out["modulus"] = modulus
    out["psi_scale"] = scale
    return out


class PaperRegressionModel(_ContactModel):
    """The paper's regression forms (Eqs. 15, 17, 20) with coefficients from a file (``"paper"``).

    Parameters
    ----------
    coefficients_path : str or Path
        TOML file in the format of ``gearloss_core/data/paper_coefficients_template.toml``.
        Required: the constants of Li & Kahraman (2011) and Talbot et al. (2013) are not
        published and none ship with this package.
    lubricant : Lubricant, optional
        Supplies η0(T), α(T) and τ0 (Eq. 15 uses τ0).
    **kw
        ``segments``, ``positions``, ``load_distribution``, ``bearing_clearance``,
        ``cage_positions`` as for :class:`EHLLossModel`. The thermal switches are off (the
        regressions contain their own physics).

    Notes
    -----
    Mesh: μ = μ_a + μ_v (Eq. 15a, :func:`~gearloss_core.physics.friction.paper_asperity_friction`,
    :func:`~gearloss_core.physics.friction.paper_viscous_friction`), Ψ from Eq. 17
    (:func:`~gearloss_core.physics.friction.paper_mesh_rolling_loss`), sums Eqs. 14, 16. Bearing:
    Ψ from Eq. 20 at the inner and outer race of every loaded roller, summed by Eq. 19.
    The equation readings are documented at each function (the paper's text is garbled).
    """

    name = "paper"

    def __init__(self, coefficients_path: str | Path | None = None,
                 lubricant: Lubricant | None = None, **kw):
        if coefficients_path is None:
            raise ValueError(
                "the 'paper' loss model needs coefficients_path: a TOML file with the regression "
                "constants of the paper's Eqs. 15, 17 and 20 (unpublished; none ship with "
                "gearloss). See gearloss_core/data/paper_coefficients_template.toml")
        kw.setdefault("thermal_reduction", False)
        kw.setdefault("thermal_rolling", False)
        super().__init__(lubricant, **kw)
        self.coefficients_path = str(coefficients_path)
        self.coefficients = load_paper_coefficients(coefficients_path)

    def _e_eq(self, e_prime):
        return e_prime if self.coefficients["modulus"] == "e_prime" else 0.5 * e_prime

    def _groups(self, c: dict) -> dict:
        return fr.paper_groups(c["u_r"], c["u_s"], c["eta0"], c["alpha"],
                               self._e_eq(c["e_prime"]), c["radius"], c["p_h"], c["rq_a"],
                               c["rq_b"])

    def _friction(self, c: dict) -> np.ndarray:
        g = self._groups(c)
        co = self.coefficients
        return (fr.paper_asperity_friction(g, co["mesh_asperity"])
                + fr.paper_viscous_friction(g, co["mesh_viscous"], c["p_h"],
                                            self.lubricant.eyring_stress))

    def _rolling_density(self, c: dict) -> np.ndarray:
        g = self._groups(c)
        return self.coefficients["psi_scale"] * fr.paper_mesh_rolling_loss(
            g, self.coefficients["mesh_rolling"])

    def _bearing_rolling(self, b, c: dict):
        # b: a _BearingSet (per-point arrays of shape (N,)), made (N, 1, 1) to meet (N, k, Z)
        loads = c["loads"]
        n = c["n"]
        col = lambda x: np.asarray(x, dtype=float).reshape(-1, 1, 1)  # noqa: E731
        length, rq = col(b.roller_length), col(b.roughness_rq)
        wl = loads / length
        u, eta0, alpha, ep = col(c["u"]), col(c["eta0"]), col(c["alpha"]), col(c["e_prime"])
        total = np.zeros(n)
        lam_min = np.full(n, np.inf)
        sco = np.hypot(rq, rq)
        loaded = wl > 0
        for radius in (col(c["r_i"]), col(c["r_o"])):
            p_h = ehl.hertz_line_contact(wl, radius, ep)[0]
            g = fr.paper_groups(u, 0.0, eta0, alpha, self._e_eq(ep), radius, p_h, rq, rq)
            psi = self.coefficients["psi_scale"] * fr.paper_bearing_rolling_loss(
                g, self.coefficients["bearing_rolling"])
            total += np.where(loaded, psi * length, 0.0).sum(axis=-1).mean(axis=-1)
            _, h_min = ehl.film_thickness_pan_hamrock(u, wl, radius, eta0, alpha, ep)
            lam_min = np.minimum(lam_min, np.where(loaded, h_min / sco, np.inf).min(axis=(1, 2)))
        return total, np.where(np.isfinite(lam_min), lam_min, np.nan)


#: The stored calibration of the ``ehl`` model (package data; written by ``gearloss calibrate
#: --write``, :func:`gearloss_core.analysis.calibration.write_calibration`).
CALIBRATION_FILE = "ehl_calibration.toml"


def load_calibration() -> dict:
    """The stored calibration (parameters of the ``ehl`` model) or {} if none is stored."""
    ref = resources.files("gearloss_core").joinpath("data", CALIBRATION_FILE)
    if not ref.is_file():
        return {}
    return tomllib.loads(ref.read_text(encoding="utf-8"))


def calibrated_ehl(**overrides) -> EHLLossModel:
    """The default model: :class:`EHLLossModel` with the stored calibration
    (``data/ehl_calibration.toml``: fitted parameters and the options they were fitted with);
    keyword arguments override single values."""
    cal = load_calibration()
    params = {**cal.get("fixed", {}), **cal.get("parameters", {}), **overrides}
    model = EHLLossModel(**params)
    model.calibration = cal.get("parameters", {})
    return model


class UncalibratedEHLLossModel(EHLLossModel):
    """:class:`EHLLossModel` with its literature defaults (registered ``"ehl-uncalibrated"``)."""

    name = "ehl-uncalibrated"


#: Bearing rolling laws that :class:`_PreparedContactBearings` rescales by the load.
_SCALABLE_BEARING_ROLLING = (_ContactModel._bearing_rolling, EHLLossModel._bearing_rolling)
