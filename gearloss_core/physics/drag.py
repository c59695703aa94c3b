"""Load-independent (spin) losses: drag of open wet clutches and brakes, no-load drag of rolling
bearings, seal friction.

The paper (Janakiraman, Kahraman & Talbot 2017) models only the load-dependent losses of gear
meshes and planet bearings; these functions give the load-independent part that a real automatic
transmission adds (DESIGN: "load-independent losses"). All functions are pure, vectorised over
numpy arrays and SI in/out; the bearing no-load drag is Palmgren's M0 in
:mod:`gearloss_core.physics.bearing` (:func:`~gearloss_core.physics.bearing.palmgren_torques`, SI).

Open wet clutch drag (laminar lubrication model with centrifugal inertia)
--------------------------------------------------------------------------
Between two annular plates at a clearance h rotating at ω1 and ω2 (a brake: ω1 = 0) the film is
a Couette flow in the circumferential direction, v_θ = r (ω1 + Δω z/h) with Δω = ω2 − ω1, and a
radial flow driven by the supply pressure and by the centrifugal force ρ v_θ²/r. With the
lubrication approximation (h ≪ r, inertia only through the centrifugal term, laminar) and ambient
pressure at the inner and at the outer edge of the film, the volume flow a film reaching from
r_i to r carries is

    Q_gap(r) = π ρ K h³ (r² − r_i²) / (μ ln(r/r_i)),   K = (3ω1² + 3ω2² + 4ω1ω2)/120.

If the cooling flow Q supplied to the interface is at least Q_gap(r_o) the gap runs full; if not,
the film covers only r_i … r_e with Q_gap(r_e) = Q (flow continuity) and the rest of the gap is
air. The shear torque of a wetted annulus is the Newtonian Couette torque

    T = π μ Δω (r_e⁴ − r_i⁴) / (2 h)    per interface,

which gives the measured shape of open-clutch drag: linear in Δω at low speed (gap full), a peak
where the centrifugal pumping starts to exceed the supply (aeration onset), and a decline beyond.

This is the classical model of the published open-clutch drag literature: Kitabayashi, Li,
Hiraki, Ikeda (2003), SAE 2003-01-1973 (drag of multi-plate wet clutches: film shrinking with
the supplied flow); Yuan, Liu, Hill, Zou (2007), "An improved hydrodynamic model for open wet
transmission clutches", ASME J. Fluids Eng. 129(3), 333–337 (this model plus a surface-tension
term at the oil–air interface, *not* included here); Iqbal, Al-Bender, Pluymers, Desmet (2013),
"Mathematical model and experimental evaluation of drag torque in disengaged wet clutches",
ISRN Tribology 2013, 206539, DOI 10.5402/2013/206539 (the same film model plus the shear of the
oil mist in the unwetted part). The papers' own text and equation numbers could not be checked
here; the equations above are derived in the docstrings below from the stated assumptions (a
reader can check them line by line), and their one-plate-stationary limit (K = ω²/40) is the
form this literature uses.
"""

from __future__ import annotations

import math

import numpy as np


#: Dynamic viscosity of air at about 90 °C, Pa·s (Sutherland's law for air: 2.1e-5 Pa·s at
#: 363 K; e.g. White, *Viscous Fluid Flow*, 3rd ed. (2006), Table 1-2). Shears the unwetted part
#: of an open clutch gap (Iqbal et al. 2013 use an oil-mist viscosity there instead, which was not
#: available here: a named parameter of :func:`open_clutch_drag_torque`).
AIR_VISCOSITY = 2.1e-5

#: Most Newton steps for the wetted radius. Q_gap is increasing and convex in s = ln(r/r_i), so
#: Newton from s = ln(r_o/r_i) (right of the root) converges monotonically; 6 steps reach
#: machine precision for r_o/r_i up to 3 (tests check continuity to 1e-12). The iteration stops
#: earlier once every step is below :data:`_NEWTON_TOLERANCE` (relative to s).
_NEWTON_STEPS = 7
#: Relative step of s below which the Newton iteration has converged (quadratic convergence:
#: the next step would be far below machine precision).
_NEWTON_TOLERANCE = 1e-12


def couette_drag_torque(viscosity, relative_speed, inner_radius, outer_radius, clearance):
    """Viscous torque of a Newtonian film between two parallel annular plates, N·m.

    Parameters
    ----------
    viscosity : array_like
        Dynamic viscosity μ of the film, Pa·s.
    relative_speed : array_like
        Δω = ω2 − ω1 of the two plates, rad/s (signed).
    inner_radius, outer_radius : array_like
        r_i and r_o of the sheared annulus, m (r_o ≥ r_i).
    clearance : array_like
        Film thickness h, m.

    Returns
    -------
    numpy.ndarray
        Torque the film transmits from plate 2 to plate 1, N·m (same sign as Δω): plate 2
        feels −T, plate 1 +T.

    Notes
    -----
    Couette flow v_θ(z) = r (ω1 + Δω z/h): the shear stress τ = μ Δω r/h acts at radius r on the
    area 2πr dr, so T = ∫ τ r 2πr dr = π μ Δω (r_o⁴ − r_i⁴)/(2h). Laminar, no inertia in the
    shear; valid for h ≪ r_i (lubrication approximation).

    References
    ----------
    Any fluid mechanics text, e.g. F. M. White, *Fluid Mechanics*, 7th ed. (2011), Example 1.10
    (torque of a disk on an oil film); Kitabayashi et al. (2003); Iqbal et al. (2013).
    """
    mu = np.asarray(viscosity, dtype=float)
    ro4 = np.asarray(outer_radius, dtype=float) ** 4
    ri4 = np.asarray(inner_radius, dtype=float) ** 4
    return math.pi * mu * np.asarray(relative_speed, dtype=float) * (ro4 - ri4) / (
        2.0 * np.asarray(clearance, dtype=float))


def centrifugal_pumping_factor(omega_1, omega_2):
    """K = (3ω1² + 3ω2² + 4ω1ω2)/120 of the centrifugal radial flow in a plate gap, rad²/s².

    Notes
    -----
    With v_θ = r (ω1 + Δω ζ), ζ = z/h, the radial momentum balance of the lubrication
    approximation is μ ∂²u/∂z² = dp/dr − ρ r (ω1 + Δω ζ)². Its body-force part, with u = 0 at
    both plates, carries per unit circumference ρ r h³/μ ∫₀¹ ½ζ(1 − ζ)(ω1 + Δω ζ)² dζ =
    ρ r h³ K/μ. Limits: one plate at rest, K = ω²/40; rigid rotation ω1 = ω2 = ω, K = ω²/12
    (Poiseuille flow under the pressure gradient ρ r ω²). Symmetric in ω1, ω2.
    """
    w1 = np.asarray(omega_1, dtype=float)
    w2 = np.asarray(omega_2, dtype=float)
    return (3.0 * w1 ** 2 + 3.0 * w2 ** 2 + 4.0 * w1 * w2) / 120.0


def gap_pumping_flow(density, viscosity, omega_1, omega_2, inner_radius, radius, clearance):
    """Flow a full film from r_i to r carries by centrifugal pumping, m³/s (one interface).

    Parameters
    ----------
    density : array_like
        ρ, kg/m³.
    viscosity : array_like
        μ, Pa·s.
    omega_1, omega_2 : array_like
        Absolute speeds of the two plates, rad/s.
    inner_radius, radius : array_like
        r_i and the outer edge r of the film, m (r > r_i).
    clearance : array_like
        h, m.

    Returns
    -------
    numpy.ndarray
        Q_gap(r), m³/s.

    Notes
    -----
    Flow continuity Q = 2πr q(r) with q = −h³/(12μ) dp/dr + ρ r h³ K/μ
    (:func:`centrifugal_pumping_factor`) gives dp/dr = 12ρK r − 6μQ/(π h³ r); ambient pressure at
    r_i and at r then requires Q = π ρ K h³ (r² − r_i²)/(μ ln(r/r_i)). It grows with r from
    2π ρ K h³ r_i²/μ (r → r_i).
    """
    ri = np.asarray(inner_radius, dtype=float)
    r = np.asarray(radius, dtype=float)
    k = centrifugal_pumping_factor(omega_1, omega_2)
    geometry = _pumping_geometry(ri, np.log(r / ri))
    return math.pi * np.asarray(density) * k * np.asarray(clearance) ** 3 * geometry / np.asarray(
        viscosity)


def _pumping_geometry(inner_radius, log_ratio):
    """(r² − r_i²)/ln(r/r_i) with s = ln(r/r_i), continuous at s → 0 (limit 2 r_i²)."""
    s = np.asarray(log_ratio, dtype=float)
    safe = np.where(s > 1e-12, s, 1.0)
    return inner_radius ** 2 * np.where(s > 1e-12, np.expm1(2.0 * s) / safe, 2.0)


def wetted_outer_radius(supply_flow, density, viscosity, omega_1, omega_2, inner_radius,
                        outer_radius, clearance):
    """Outer radius r_e of the oil film in an open clutch gap fed with the flow Q, m.

    Parameters
    ----------
    supply_flow : array_like
        Q, cooling flow through this interface, m³/s (≥ 0).
    density, viscosity, omega_1, omega_2, inner_radius, outer_radius, clearance : array_like
        As :func:`gap_pumping_flow`.

    Returns
    -------
    numpy.ndarray
        r_e ∈ [r_i, r_o]: r_o while Q ≥ Q_gap(r_o) (gap full), else the root of
        Q_gap(r_e) = Q, and r_i when even an infinitesimal film needs more than Q
        (Q < 2π ρ K h³ r_i²/μ: the gap runs dry).

    Notes
    -----
    Flow continuity between the supplied flow and the centrifugal pumping flow of the gap
    (:func:`gap_pumping_flow`); Q_gap(r) is increasing and convex in s = ln(r/r_i), so the root
    is found by Newton's method from s = ln(r_o/r_i) (vectorised, monotone convergence).
    """
    ri = np.asarray(inner_radius, dtype=float)
    ro = np.asarray(outer_radius, dtype=float)
    scale = math.pi * np.asarray(density, dtype=float) * centrifugal_pumping_factor(
        omega_1, omega_2) * np.asarray(clearance, dtype=float) ** 3 / np.asarray(viscosity,
                                                                                   dtype=float)
    q = np.asarray(supply_flow, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        target = np.where(scale > 0, q / np.where(scale > 0, scale, 1.0), np.inf)
    s_max = np.log(ro / ri)
    shape = np.broadcast_shapes(target.shape, ri.shape, ro.shape)
    flat = [np.broadcast_to(a, shape).ravel() for a in (
        target / ri ** 2, ri, ro, s_max, _pumping_geometry(1.0, s_max))]
    return _wetted_radius(*flat).reshape(shape)


def _wetted_radius(goal, inner_radius, outer_radius, log_ratio_max, geometry_max):
    """r_e of :func:`wetted_outer_radius` from the reduced target goal = Q/(scale r_i²), m.

    Solves (e^{2s} − 1)/s = goal for s = ln(r_e/r_i) by Newton's method from
    s_max = ln(r_o/r_i) (``log_ratio_max``; ``geometry_max`` = (e^{2 s_max} − 1)/s_max), at
    most :data:`_NEWTON_STEPS` steps, stopping once every step of the partly wetted gaps is
    below :data:`_NEWTON_TOLERANCE` relative. Arrays of one shape.
    """
    full = goal >= geometry_max
    dry = goal < 2.0
    part = ~(full | dry)
    r_e = np.where(full, outer_radius, inner_radius)
    if not np.any(part):
        return r_e
    g = goal[part]
    s = log_ratio_max[part]
    for _ in range(_NEWTON_STEPS):
        em1 = np.expm1(2.0 * s)
        s_new = np.maximum(s - (em1 - g * s) * s / (2.0 * s * (em1 + 1.0) - em1), 1e-9)
        done = np.all(np.abs(s_new - s) <= _NEWTON_TOLERANCE * s)
        s = s_new
        if done:
            break
    r_e[part] = inner_radius[part] * np.exp(s)
    return r_e


class OpenClutchGaps:
    """Open wet clutch gaps at fixed speeds and geometry: :func:`open_clutch_drag_torque` for
    any oil state, the temperature-independent terms computed once.

    Parameters
    ----------
    omega_1, omega_2, inner_radius, outer_radius, clearance, interfaces, supply_flow, \
groove_factor, air_viscosity : array_like
        As :func:`open_clutch_drag_torque`, broadcast to one shape (one entry per gap and
        operating point).

    Notes
    -----
    The equations of :func:`open_clutch_drag_torque` and :func:`wetted_outer_radius`,
    regrouped: Q/(scale r_i²) = (Q/N) ν/(π K h³ r_i²) with ν = μ/ρ, and
    T = (N π Δω/(2h)) [φ_g μ (r_e⁴ − r_i⁴) + μ_air (r_o⁴ − r_e⁴)]. Used by the film-temperature
    solve (:meth:`gearloss_core.losses.spinloss.SpinLossModel.open_elements_drag`), which evaluates the
    drag at many temperatures for the same gaps.
    """

    def __init__(self, omega_1, omega_2, inner_radius, outer_radius, clearance, interfaces,
                 supply_flow, groove_factor=1.0, air_viscosity=AIR_VISCOSITY):
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (
            omega_1, omega_2, inner_radius, outer_radius, clearance, interfaces, supply_flow,
            groove_factor, air_viscosity)))
        self.shape = arrays[0].shape
        w1, w2, ri, ro, h, n, q, phi, mu_air = (a.ravel() for a in arrays)  # flat copies
        self.inner_radius, self.outer_radius = ri, ro
        self.relative_speed = np.abs(w2 - w1)
        k = centrifugal_pumping_factor(w1, w2)
        den = math.pi * k * h ** 3 * ri ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            # goal per unit kinematic viscosity; K = 0 (both plates at rest): the gap is full
            self._goal_per_nu = np.where(den > 0, (q / n) / np.where(den > 0, den, 1.0), np.inf)
        self._log_ratio_max = np.log(ro / ri)
        self._geometry_max = _pumping_geometry(1.0, self._log_ratio_max)
        self._ri4, self._ro4 = ri ** 4, ro ** 4
        self._scale = n * math.pi * self.relative_speed / (2.0 * h)
        self._groove, self._mu_air = phi, mu_air

    def torque(self, viscosity, density, where=None):
        """(drag torque N·m, wetted radius m) at the oil's μ (Pa·s) and ρ (kg/m³); ``where``
        (an index array) restricts the evaluation to those gaps (μ, ρ then of that size)."""
        sel = slice(None) if where is None else where
        mu = np.asarray(viscosity, dtype=float).ravel()
        nu = mu / np.asarray(density, dtype=float).ravel()
        with np.errstate(invalid="ignore"):
            goal = self._goal_per_nu[sel] * nu
        ri = self.inner_radius[sel]
        r_e = _wetted_radius(np.broadcast_to(goal, ri.shape), ri, self.outer_radius[sel],
                             self._log_ratio_max[sel], self._geometry_max[sel])
        re4 = r_e ** 4
        mu_air = self._mu_air[sel]
        torque = self._scale[sel] * (self._groove[sel] * mu * (re4 - self._ri4[sel])
                                     + mu_air * (self._ro4[sel] - re4))
        if where is None:
            return torque.reshape(self.shape), r_e.reshape(self.shape)
        return torque, r_e


    def torque_slope(self, viscosity, density, dln_viscosity, dln_kinematic, where=None):
        """(torque N·m, wetted radius m, dT/dT_oil N·m/K) as :meth:`torque`, with the torque's
        derivative with respect to the oil temperature given d ln μ/dT and d ln ν/dT (1/K) of
        the oil state.

        Notes
        -----
        Differentiating T = S [φ_g μ (r_e⁴ − r_i⁴) + μ_air (r_o⁴ − r_e⁴)], S = N π Δω/(2h):
        dT/dT_oil = S [φ_g μ (d ln μ/dT) (r_e⁴ − r_i⁴) + 4 r_e³ (φ_g μ − μ_air) dr_e/dT]. In a
        partly wetted gap r_e = r_i e^s with G(s) = (e^{2s} − 1)/s = goal ∝ ν
        (:func:`wetted_outer_radius`), so ds/dT = goal (d ln ν/dT)/G'(s),
        G'(s) = (2s e^{2s} − (e^{2s} − 1))/s², and dr_e/dT = r_e ds/dT; a full or dry gap has
        dr_e/dT = 0 (r_e = r_o or r_i).
        """
        sel = slice(None) if where is None else where
        torque, r_e = self.torque(viscosity, density, where)
        mu = np.asarray(viscosity, dtype=float).ravel()
        ri = self.inner_radius[sel]
        part = (r_e > ri) & (r_e < self.outer_radius[sel])
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.log(r_e / ri)
            e2 = np.exp(2.0 * s)
            g = (e2 - 1.0) / s
            dg_ds = (2.0 * s * e2 - (e2 - 1.0)) / (s * s)
            dre = np.where(part, r_e * g * np.asarray(dln_kinematic, dtype=float) / dg_ds, 0.0)
        phi_mu = self._groove[sel] * mu
        slope = self._scale[sel] * (phi_mu * np.asarray(dln_viscosity, dtype=float)
                                    * (r_e ** 4 - self._ri4[sel])
                                    + 4.0 * r_e ** 3 * (phi_mu - self._mu_air[sel]) * dre)
        return torque, r_e, slope


def open_clutch_drag_torque(viscosity, density, omega_1, omega_2, inner_radius, outer_radius,
                            clearance, interfaces, supply_flow, groove_factor=1.0,
                            air_viscosity=AIR_VISCOSITY):
    """Drag torque of an open (disengaged) wet multi-plate clutch or brake, N·m.

    Parameters
    ----------
    viscosity : array_like
        Dynamic viscosity μ of the oil at the clutch (inlet temperature), Pa·s.
    density : array_like
        Oil density ρ, kg/m³.
    omega_1, omega_2 : array_like
        Absolute speeds of the two members (a brake: one of them 0), rad/s.
    inner_radius, outer_radius : float
        r_i, r_o of the friction faces, m.
    clearance : float
        h, running clearance per friction interface (total pack clearance / interfaces), m.
    interfaces : int
        Number of friction interfaces (faces shearing oil) N.
    supply_flow : float
        Cooling flow through the whole pack, m³/s; split equally over the N interfaces.
    groove_factor : float, default 1
        Multiplier on the film shear torque for grooved friction faces, (0, 1]: 1 = flat faces.
        Grooves lower the shear area and raise the flow capacity; no general published value
        exists (it depends on the groove pattern), so it is a named parameter to be fitted to a
        measured drag curve. Applied to the oil-film torque only.
    air_viscosity : float, default :data:`AIR_VISCOSITY`
        Viscosity of the gas in the unwetted part r_e … r_o, Pa·s.

    Returns
    -------
    torque : numpy.ndarray
        Drag torque magnitude on each member, N·m (≥ 0; member 2 is braked by it when
        ω2 > ω1).
    wetted_radius : numpy.ndarray
        r_e, m.

    Notes
    -----
    T = N [φ_g π μ Δω (r_e⁴ − r_i⁴)/(2h) + π μ_air Δω (r_o⁴ − r_e⁴)/(2h)] with r_e from
    :func:`wetted_outer_radius` for the flow Q/N per interface (module docstring).

    Validity: laminar film and the lubrication approximation, h ≪ r_i and a modified Reynolds
    number ρ ω h²/μ ≲ 1 (ω the larger plate speed; at 0.15 mm clearance and ATF at 90 °C,
    8 cSt, this holds to about 3400 rpm, at 40 °C to about 13000 rpm); uniform clearance (no plate wobble, no contact); no surface
    tension at the oil–air interface (Yuan et al. 2007 add it: it delays aeration somewhat); no
    turbulence, no rise of the drag at very high speed (plate flutter, reported above
    ~3000–5000 rpm in several measurements). Oil at the inlet temperature (no viscous heating
    of the film).

    References
    ----------
    Kitabayashi et al. (2003), SAE 2003-01-1973; Yuan et al. (2007), ASME J. Fluids Eng. 129,
    333–337; Iqbal et al. (2013), ISRN Tribology 2013, 206539 (see the module docstring).
    """
    mu = np.asarray(viscosity, dtype=float)
    rho = np.asarray(density, dtype=float)
    gap_data = (omega_1, omega_2, inner_radius, outer_radius, clearance, interfaces, supply_flow,
                groove_factor, air_viscosity)
    # the gaps are broadcast (once, in OpenClutchGaps) to the shape of all inputs, oil included
    shape = np.broadcast_shapes(mu.shape, rho.shape, *(np.shape(a) for a in gap_data))
    gaps = OpenClutchGaps(np.broadcast_to(np.asarray(omega_1, dtype=float), shape),
                          *gap_data[1:])
    return gaps.torque(np.broadcast_to(mu, gaps.shape), np.broadcast_to(rho, gaps.shape))


def film_temperature_rise(power, density, heat_capacity, flow):
    """Adiabatic temperature rise of the oil flowing through a shear film, K.

    Parameters
    ----------
    power : array_like
        Power dissipated in the film, W.
    density : array_like
        ρ, kg/m³.
    heat_capacity : float
        Specific heat c_p of the oil, J/(kg·K).
    flow : float
        Volume flow carrying the heat away, m³/s (> 0).

    Returns
    -------
    numpy.ndarray
        ΔT = P/(ρ c_p Q), K.

    Notes
    -----
    Energy balance of the film with all heat carried away by the oil (no conduction into the
    plates): an upper bound of the heating. Used with an effective film temperature
    T_in + k ΔT (:data:`EFFECTIVE_TEMPERATURE_FACTOR`), the effective-temperature method of
    hydrodynamic bearing design.

    References
    ----------
    A. A. Raimondi and J. Boyd (1958), ASLE Trans. 1, 159–209 (temperature rise, T_av = T_1 +
    ΔT/2); R. G. Budynas and J. K. Nisbett, *Shigley's Mechanical Engineering Design*, 10th ed.
    (2015), §12-9; Hamrock, Schmid & Jacobson (2004), ch. 10.
    """
    return np.asarray(power, dtype=float) / (np.asarray(density, dtype=float) * heat_capacity
                                             * flow)


#: k in the effective film temperature T_in + k ΔT: ½, the mean of inlet and outlet temperature
#: (Raimondi & Boyd 1958; Shigley §12-9).
EFFECTIVE_TEMPERATURE_FACTOR = 0.5

#: Specific heat of the ATF, J/(kg·K). Not given by the paper; mineral-oil based fluids have
#: 1.9–2.1 kJ/(kg·K) at 40–100 °C (e.g. Hamrock, Schmid & Jacobson 2004, ch. 4 tables): an
#: assumption, a parameter of :class:`gearloss_core.losses.spinloss.SpinLossModel`.
OIL_HEAT_CAPACITY = 2000.0
