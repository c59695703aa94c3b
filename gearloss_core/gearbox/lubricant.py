"""Lubricant properties: viscosity–temperature (Walther / ASTM D341), density, pressure–viscosity
(Barus, Roelands), and the rheological parameters used by the contact models.

The paper (Janakiraman, Kahraman & Talbot 2017, §3) gives only two kinematic
viscosities of its automatic transmission fluid: 30.6 cSt at 40 °C and 8.0 cSt at 90 °C. Every
other property here (density, thermal expansion, pressure–viscosity coefficient α and its
temperature dependence, Eyring stress τ0, limiting shear stress coefficient, thermal conductivity)
is **not given by the paper** and is an assumption: a named field of :class:`Lubricant` with a
documented default, overridable by the user.

Units are SI throughout: m²/s, Pa·s, kg/m³, 1/Pa, Pa, °C for temperatures at the interface.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..units import KELVIN

CST = 1e-6  #: 1 cSt = 1 mm²/s = 1e-6 m²/s
#: ASTM D341: the Walther form with the constant 0.7 holds for kinematic viscosities above about
#: 2 cSt (lower viscosities need further terms).
WALTHER_MIN_CST = 2.0

#: Roelands' constants: reference pressure p0 = 1.96e8 Pa and ln(η_∞) = −9.67 (η_∞ = 6.31e-5 Pa·s),
#: Roelands (1966); Hamrock, Schmid & Jacobson, *Fundamentals of Fluid Film Lubrication*, 2nd ed.
#: (2004), ch. 4.
ROELANDS_P0 = 1.96e8
ROELANDS_LN_ETA_INF = -9.67


# ------------------------------------------------------------------------------------------------
# Viscosity–temperature: Walther / ASTM D341
# ------------------------------------------------------------------------------------------------

def walther_fit(t1_c: float, nu1: float, t2_c: float, nu2: float) -> tuple[float, float]:
    """Constants A, B of the Walther (ASTM D341) equation through two viscosity points.

    Parameters
    ----------
    t1_c, t2_c : float
        Temperatures, °C (different).
    nu1, nu2 : float
        Kinematic viscosities at those temperatures, m²/s.

    Returns
    -------
    A, B : float
        Constants of log10 log10(ν + 0.7) = A − B log10 T, with ν in cSt and T in K.

    Notes
    -----
    ASTM D341 (Walther's equation) with the constant 0.7 valid above about 2 cSt:
    ``log10(log10(ν_cSt + 0.7)) = A − B log10(T_K)``; two points fix A and B.

    References
    ----------
    ASTM D341, *Standard Practice for Viscosity–Temperature Equations and Charts for Liquid
    Petroleum or Hydrocarbon Products*; C. Walther, Erdöl und Teer 7 (1931) 382–384.
    """
    if t1_c == t2_c:
        raise ValueError("Walther fit needs two different temperatures")
    y1 = np.log10(np.log10(nu1 / CST + 0.7))
    y2 = np.log10(np.log10(nu2 / CST + 0.7))
    x1, x2 = np.log10(t1_c + KELVIN), np.log10(t2_c + KELVIN)
    b = (y1 - y2) / (x2 - x1)
    a = y1 + b * x1
    return float(a), float(b)


def walther_viscosity(temperature_c, a: float, b: float):
    """Kinematic viscosity from the Walther (ASTM D341) equation.

    Parameters
    ----------
    temperature_c : array_like
        Temperature, °C.
    a, b : float
        Walther constants from :func:`walther_fit` (ν in cSt, T in K).

    Returns
    -------
    numpy.ndarray
        Kinematic viscosity ν, m²/s.

    Notes
    -----
    ν_cSt = 10^(10^(A − B log10 T)) − 0.7 (ASTM D341).
    """
    t = np.asarray(temperature_c, dtype=float) + KELVIN
    return (10.0 ** (10.0 ** (a - b * np.log10(t))) - 0.7) * CST


def walther_temperature_viscosity_coefficient(temperature_c, a: float, b: float):
    """Temperature–viscosity coefficient −(1/ν) dν/dT of the Walther equation, 1/K.

    Notes
    -----
    With Z = ν_cSt + 0.7 and log10 log10 Z = A − B log10 T:
    dZ/dT = −B Z ln Z / T, hence −(1/ν) dν/dT = B Z ln Z / (T ν_cSt). Derived from ASTM D341.
    """
    t = np.asarray(temperature_c, dtype=float) + KELVIN
    nu = walther_viscosity(temperature_c, a, b) / CST
    z = nu + 0.7
    return b * z * np.log(z) / (t * nu)


# ------------------------------------------------------------------------------------------------
# Pressure–viscosity
# ------------------------------------------------------------------------------------------------

def barus_viscosity(eta0, alpha, pressure):
    """Barus pressure–viscosity law η = η0 exp(α p).

    Parameters
    ----------
    eta0 : array_like
        Viscosity at ambient pressure, Pa·s.
    alpha : array_like
        Pressure–viscosity coefficient, 1/Pa.
    pressure : array_like
        Pressure, Pa.

    Returns
    -------
    numpy.ndarray
        Viscosity, Pa·s.

    References
    ----------
    C. Barus, Am. J. Sci. 45 (1893) 87–96; Hamrock, Schmid & Jacobson (2004), ch. 4 (viscosity–pressure effects).
    """
    return np.asarray(eta0, dtype=float) * np.exp(np.asarray(alpha) * np.asarray(pressure))


def roelands_terms(eta0, alpha, p0: float = ROELANDS_P0,
                   ln_eta_inf: float = ROELANDS_LN_ETA_INF):
    """The pressure-independent parts of :func:`roelands_viscosity`, (ln η0 − ln η_∞, Z)
    with Z = α p0 / (ln η0 − ln η_∞); a caller that evaluates the law at many pressures for
    the same oil state computes them once."""
    c = np.log(np.asarray(eta0, dtype=float)) - ln_eta_inf
    return c, np.asarray(alpha) * p0 / c


def roelands_viscosity(eta0, alpha, pressure, p0: float = ROELANDS_P0,
                       ln_eta_inf: float = ROELANDS_LN_ETA_INF, terms=None):
    """Roelands pressure–viscosity law with the pressure index matched to α.

    Parameters
    ----------
    eta0 : array_like
        Viscosity at ambient pressure, Pa·s.
    alpha : array_like
        Pressure–viscosity coefficient (initial slope d ln η/dp at p = 0), 1/Pa.
    pressure : array_like
        Pressure (≥ 0), Pa.
    p0 : float, default 1.96e8
        Roelands' reference pressure, Pa.
    ln_eta_inf : float, default −9.67
        ln of Roelands' limiting viscosity η_∞ in Pa·s.
    terms : tuple, optional
        :func:`roelands_terms` of these η0, α, p0 and ln η_∞ (computed here if not given).

    Returns
    -------
    numpy.ndarray
        Viscosity, Pa·s.

    Notes
    -----
    η = η0 exp{(ln η0 + 9.67) [(1 + p/p0)^Z − 1]},  Z = α p0 / (ln η0 + 9.67),
    so that d ln η/dp = α at p = 0 (Roelands 1966, the form as used in EHL texts).

    References
    ----------
    C. J. A. Roelands, *Correlational aspects of the viscosity–temperature–pressure relationship of
    lubricating oils*, PhD thesis, TH Delft (1966); Hamrock, Schmid & Jacobson (2004), ch. 4.
    """
    eta0 = np.asarray(eta0, dtype=float)
    c, z = terms if terms is not None else roelands_terms(eta0, alpha, p0, ln_eta_inf)
    p = np.maximum(np.asarray(pressure, dtype=float), 0.0)
    return eta0 * np.exp(c * ((1.0 + p / p0) ** z - 1.0))


# ------------------------------------------------------------------------------------------------
# The lubricant
# ------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LubricantProperties:
    """Lubricant properties at an array of temperatures (all arrays share one shape), SI."""

    temperature_c: np.ndarray  #: °C
    kinematic_viscosity: np.ndarray  #: ν, m²/s
    density: np.ndarray  #: ρ, kg/m³
    dynamic_viscosity: np.ndarray  #: η0 = ρ ν, Pa·s
    pressure_viscosity: np.ndarray  #: α, 1/Pa
    temperature_viscosity: np.ndarray  #: β = −(1/η0) dη0/dT, 1/K
    eyring_stress: np.ndarray  #: τ0, Pa
    limiting_shear_coefficient: np.ndarray  #: γ in τ_L = γ p, -
    thermal_conductivity: np.ndarray  #: k, W/(m·K)


@dataclass(frozen=True)
class Lubricant:
    """A lubricant: two viscosity points (Walther) plus documented assumptions.

    Defaults: the paper's ATF viscosities (Janakiraman et al. 2017, §3). All other fields are
    assumptions (not in the paper); their defaults are typical of mineral-based fluids as listed
    in the EHL literature (e.g. Hamrock, Schmid & Jacobson, *Fundamentals of Fluid Film
    Lubrication*), chosen within those ranges:

    - ``density_15c`` 850 kg/m³ (range 840–860 kg/m³ at 15 °C);
    - ``thermal_expansion`` 6.5e-4 1/K: ρ(T) = ρ15 [1 − a (T − 15 °C)], the linear law of the
      petroleum measurement tables (ASTM D1250 / ISO 91) whose expansion coefficients for this
      density class are about 6–7e-4 1/K;
    - ``alpha_ref`` 1.2e-8 1/Pa at ``alpha_ref_temperature_c`` 90 °C (range 10–16 GPa⁻¹), with
      α(T) = α_ref exp[−k_α (T − T_ref)]. ``alpha_temperature_coefficient`` k_α defaults to 0
      (constant α); a positive k_α (α falling with temperature, as is typical) is an assumption
      to be chosen by the user — no ATF-specific law was found;
    - ``eyring_stress`` τ0 5 MPa ("a few MPa");
    - ``limiting_shear_coefficient`` γ 0.08: limiting shear stress τ_L = γ p (values 0.05–0.1 are
      typical of mineral oils, Bair & Winer 1979, ASME J. Lubr. Technol. 101, 258–265);
    - ``thermal_conductivity`` 0.13 W/(m·K) (mineral oils 0.12–0.14), used only by the thermal
      film-thickness reduction;
    - ``piezoviscosity`` "roelands" (or "barus") for the viscosity at contact pressure;
    - ``min_temperature_c`` / ``max_temperature_c`` −40 / 150 °C: the **valid temperature
      domain** of the viscosity law; :meth:`properties` refuses a temperature outside it and
      :class:`~gearloss_core.gearbox.validity.OperatingLimits` takes its oil-temperature limits from it.

    Where the Walther fit is valid: ASTM D341 (Walther's equation with the constant 0.7) holds for
    petroleum liquids in their Newtonian liquid range and for ν above about 2 cSt; fitted through
    two points (here 40 and 90 °C) it interpolates between them and extrapolates outside. The
    default domain is an assumption: −40 °C is the usual low-temperature test point of ATF
    specifications (below it wax and non-Newtonian behaviour make the two-point extrapolation
    unreliable), 150 °C lies below the ν = 2 cSt edge of the 0.7 form (about 190 °C for the
    paper's ATF). A domain whose upper edge has ν < 2 cSt is rejected.
    """

    nu_1: float = 30.6 * CST  #: m²/s at t_1_c
    t_1_c: float = 40.0
    nu_2: float = 8.0 * CST  #: m²/s at t_2_c
    t_2_c: float = 90.0
    density_15c: float = 850.0
    thermal_expansion: float = 6.5e-4
    alpha_ref: float = 1.2e-8
    alpha_ref_temperature_c: float = 90.0
    alpha_temperature_coefficient: float = 0.0
    eyring_stress: float = 5.0e6
    limiting_shear_coefficient: float = 0.08
    thermal_conductivity: float = 0.13
    piezoviscosity: str = "roelands"
    min_temperature_c: float = -40.0  #: valid domain of the viscosity law, °C
    max_temperature_c: float = 150.0  #: valid domain of the viscosity law, °C

    def __post_init__(self):
        for name in ("nu_1", "nu_2", "density_15c", "alpha_ref", "eyring_stress",
                     "limiting_shear_coefficient", "thermal_conductivity"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"Lubricant.{name} must be positive and finite, got {v}")
        if self.thermal_expansion < 0 or self.alpha_temperature_coefficient < 0:
            raise ValueError("thermal_expansion and alpha_temperature_coefficient must be >= 0")
        if self.piezoviscosity not in ("roelands", "barus"):
            raise ValueError(f"piezoviscosity must be 'roelands' or 'barus', "
                             f"got {self.piezoviscosity!r}")
        walther_fit(self.t_1_c, self.nu_1, self.t_2_c, self.nu_2)
        lo, hi = self.min_temperature_c, self.max_temperature_c
        if not (np.isfinite(lo) and np.isfinite(hi) and -KELVIN < lo < hi):
            raise ValueError(f"Lubricant temperature domain [{lo}, {hi}] degC must be finite, "
                             f"above absolute zero and increasing")
        nu_hi = float(self.kinematic_viscosity_unchecked(hi)) / CST
        if not nu_hi >= WALTHER_MIN_CST:
            raise ValueError(f"Lubricant.max_temperature_c {hi:g} degC: viscosity {nu_hi:.3g} cSt "
                             f"is below the {WALTHER_MIN_CST:g} cSt validity edge of ASTM D341's "
                             f"Walther form")

    def check_temperature(self, temperature_c) -> None:
        """Raise ValueError if a finite temperature (°C) lies outside the valid domain."""
        t = np.asarray(temperature_c, dtype=float)
        with np.errstate(invalid="ignore"):
            bad = np.isfinite(t) & ((t < self.min_temperature_c) | (t > self.max_temperature_c))
        if bad.any():
            v = float(t[bad].flat[0])
            raise ValueError(f"oil temperature {v:g} degC outside the lubricant's valid domain "
                             f"[{self.min_temperature_c:g}, {self.max_temperature_c:g}] degC")

    def kinematic_viscosity_unchecked(self, temperature_c):
        """ν(T) by the Walther fit without the domain check, m²/s."""
        return walther_viscosity(temperature_c, *self.walther_constants)

    @cached_property
    def walther_constants(self) -> tuple[float, float]:
        """(A, B) of the Walther equation through the two viscosity points."""
        return walther_fit(self.t_1_c, self.nu_1, self.t_2_c, self.nu_2)

    def kinematic_viscosity(self, temperature_c):
        """ν(T), m²/s (ASTM D341 through the two points)."""
        return walther_viscosity(temperature_c, *self.walther_constants)

    def density(self, temperature_c):
        """ρ(T) = ρ15 [1 − a (T − 15 °C)], kg/m³ (assumption; see class docstring)."""
        t = np.asarray(temperature_c, dtype=float)
        return self.density_15c * (1.0 - self.thermal_expansion * (t - 15.0))

    def dynamic_viscosity(self, temperature_c):
        """η0(T) = ρ(T) ν(T), Pa·s."""
        return self.density(temperature_c) * self.kinematic_viscosity(temperature_c)

    def pressure_viscosity(self, temperature_c):
        """α(T) = α_ref exp[−k_α (T − T_ref)], 1/Pa (assumption; see class docstring)."""
        t = np.asarray(temperature_c, dtype=float)
        return self.alpha_ref * np.exp(-self.alpha_temperature_coefficient
                                       * (t - self.alpha_ref_temperature_c))

    def temperature_viscosity(self, temperature_c):
        """β = −(1/η0) dη0/dT, 1/K: Walther's slope plus the density term a/(1 − a ΔT)."""
        t = np.asarray(temperature_c, dtype=float)
        beta_nu = walther_temperature_viscosity_coefficient(t, *self.walther_constants)
        return beta_nu + self.thermal_expansion / (1.0 - self.thermal_expansion * (t - 15.0))

    def viscosity_at_pressure(self, eta0, alpha, pressure, terms=None):
        """η(p) by the chosen piezoviscous law (Roelands or Barus), Pa·s; ``terms`` from
        :meth:`pressure_viscosity_terms` of the same η0 and α (optional)."""
        if self.piezoviscosity == "barus":
            return barus_viscosity(eta0, alpha, pressure)
        return roelands_viscosity(eta0, alpha, pressure, terms=terms)

    def pressure_viscosity_terms(self, eta0, alpha):
        """The pressure-independent parts of :meth:`viscosity_at_pressure` (Roelands:
        :func:`roelands_terms`; Barus: None)."""
        if self.piezoviscosity == "barus":
            return None
        return roelands_terms(eta0, alpha)

    def properties(self, temperature_c) -> LubricantProperties:
        """All properties at an array of temperatures (°C); ValueError outside the valid
        domain (NaN passes through as NaN)."""
        t = np.asarray(temperature_c, dtype=float)
        self.check_temperature(t)
        full = np.ones_like(t)
        nu, rho = self.kinematic_viscosity(t), self.density(t)
        return LubricantProperties(
            temperature_c=t,
            kinematic_viscosity=nu,
            density=rho,
            dynamic_viscosity=rho * nu,  # = dynamic_viscosity(t), without evaluating ν twice
            pressure_viscosity=self.pressure_viscosity(t),
            temperature_viscosity=self.temperature_viscosity(t),
            eyring_stress=self.eyring_stress * full,
            limiting_shear_coefficient=self.limiting_shear_coefficient * full,
            thermal_conductivity=self.thermal_conductivity * full,
        )


#: The paper's automatic transmission fluid with the documented default assumptions.
PAPER_ATF = Lubricant()
