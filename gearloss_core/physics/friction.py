"""Sliding friction coefficient of a lubricated rough line contact.

Three families, each a small pure function over numpy arrays (SI units in, dimensionless out):

1. Mixed lubrication from load sharing (the default of the ``"ehl"`` model): the load splits into
   an asperity part with a boundary friction coefficient μ_b and a film part sheared as an Eyring
   fluid (Johnson, Greenwood & Poon 1972 load-sharing concept). Two published closed forms of the
   asperity load share are offered: Zhou & Hoeprich (1991), φ = exp(−B Λ^C), and Greenwood–Tripp
   with the F_5/2 fit.
2. The empirical formula of Xu, Kahraman, Anderson & Maddock (2007) (``"xu2007"`` model).
3. The regression *forms* of the paper's Eqs. 15a/15b (Li & Kahraman 2011), evaluated with
   coefficients from a file (``"paper"`` model). The constants are unpublished; none are shipped.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .ehl import eyring_shear_stress

# ------------------------------------------------------------------------------------------------
# Asperity load share
# ------------------------------------------------------------------------------------------------

#: Zhou & Hoeprich load-share constants of the example raceway contact tabulated in Lubricants 11
#: (2023) 369, Table 4 (σ = 0.16 µm): B = 2.32, C = 0.97. An assumption for gear flanks (the
#: constants depend on the surfaces); they are parameters of the models.
ZHOU_HOEPRICH_B = 2.32
ZHOU_HOEPRICH_C = 0.97


def asperity_load_share_zhou_hoeprich(film_parameter, b: float = ZHOU_HOEPRICH_B,
                                      c: float = ZHOU_HOEPRICH_C):
    """Fraction of the normal load carried by asperities, φ = exp(−B Λ^C).

    Parameters
    ----------
    film_parameter : array_like
        Λ = h_c / S_co (≥ 0).
    b, c : float
        Surface-dependent constants (defaults: :data:`ZHOU_HOEPRICH_B`, :data:`ZHOU_HOEPRICH_C`).

    Returns
    -------
    numpy.ndarray
        φ in (0, 1]; 1 at Λ = 0 (boundary lubrication).

    References
    ----------
    R. S. Zhou and M. R. Hoeprich, "Torque of tapered roller bearings", ASME J. Tribol. 113 (1991)
    590–597; applied with tabulated B, C in "Lubricants" 11 (2023) 369, eqs. (29)–(30), (36).
    """
    lam = np.maximum(np.asarray(film_parameter, dtype=float), 0.0)
    return np.exp(-b * lam ** c)


def greenwood_tripp_f52(separation):
    """Greenwood–Tripp statistical integral F_5/2(H) for Gaussian asperity heights, fitted form.

    Notes
    -----
    F_5/2(H) = 4.4086e-5 (4 − H)^6.804 for H < 4, 0 otherwise (H = h/σ).

    References
    ----------
    J. A. Greenwood and J. H. Tripp, "The contact of two nominally flat rough surfaces",
    Proc. IMechE 185 (1970) 625–633; fit: Y.-Z. Hu, H. S. Cheng, T. Arai, Y. Kobayashi and
    S. Aoyama, "Numerical simulation of piston ring in mixed lubrication", ASME J. Tribol. 116
    (1994) 470–478; also C. Arcoumanis et al., Proc. IMechE J 211 (1997) 105–118.
    """
    h = np.asarray(separation, dtype=float)
    return 4.4086e-5 * np.maximum(4.0 - h, 0.0) ** 6.804


def asperity_load_share_greenwood_tripp(film_parameter, mean_pressure, e_prime,
                                        sigma_beta_eta: float = 0.04,
                                        sigma_over_beta: float = 1e-3):
    """Fraction of the load carried by asperities from the Greenwood–Tripp asperity pressure.

    Parameters
    ----------
    film_parameter : array_like
        Λ = h/σ (mean-plane separation over composite roughness).
    mean_pressure : array_like
        Nominal mean contact pressure, Pa.
    e_prime : array_like
        E' = 2/[(1 − ν1²)/E1 + (1 − ν2²)/E2], Pa.
    sigma_beta_eta : float, default 0.04
        Roughness parameter σβη (assumption; 0.03–0.05 typical of ground steel).
    sigma_over_beta : float, default 1e-3
        σ/β (assumption; 1e-4–1e-2 typical).

    Returns
    -------
    numpy.ndarray
        φ = min(p_a / p_mean, 1), with p_a = K E* F_5/2(Λ), E* = E'/2,
        K = (16√2 π/15)(σβη)² (σ/β)^½.

    Notes
    -----
    Evaluated at the smooth-surface film, without the coupled film–asperity iteration of
    Johnson, Greenwood & Poon (1972): a documented simplification.

    References
    ----------
    Greenwood & Tripp (1970); K. L. Johnson, J. A. Greenwood and S. Y. Poon, "A simple theory of
    asperity contact in elastohydrodynamic lubrication", Wear 19 (1972) 91–108.
    """
    k = 16.0 * math.sqrt(2.0) * math.pi / 15.0 * sigma_beta_eta ** 2 * math.sqrt(sigma_over_beta)
    pa = k * 0.5 * np.asarray(e_prime, dtype=float) * greenwood_tripp_f52(film_parameter)
    pm = np.asarray(mean_pressure, dtype=float)
    return np.where(pm > 0.0, np.minimum(pa / np.where(pm > 0.0, pm, 1.0), 1.0), 0.0)


# ------------------------------------------------------------------------------------------------
# Viscous (film) friction and the mixed combination
# ------------------------------------------------------------------------------------------------

def viscous_friction_coefficient(sliding_velocity, film_thickness, mean_pressure, pressure_viscosity,
                                 eyring_stress, limiting_shear_coefficient):
    """Friction coefficient of the EHL film, μ_v = τ / p̄ (Eyring shear at the mean pressure).

    Parameters
    ----------
    sliding_velocity : array_like
        |û| = |u1 − u2|, m/s.
    film_thickness : array_like
        Film thickness sheared (central film h_c), m.
    mean_pressure : array_like
        p̄ = w'/(2b) = (π/4) p_h, Pa.
    pressure_viscosity : array_like
        η(p̄), viscosity at the mean pressure (Barus or Roelands), Pa·s.
    eyring_stress : array_like
        τ0, Pa.
    limiting_shear_coefficient : array_like
        γ, τ_L = γ p̄.

    Returns
    -------
    numpy.ndarray
        μ_v = min(τ0 asinh(η û/(τ0 h)), γ p̄) / p̄. Where h = 0 (no film) μ_v = γ (limit);
        where p̄ = 0, μ_v = 0.

    References
    ----------
    Johnson & Tevaarwerk (1977) (Eyring shear of EHL films); Bair & Winer (1979) (limiting shear
    stress); Johnson, Greenwood & Poon (1972) (load sharing between film and asperities).
    """
    h = np.asarray(film_thickness, dtype=float)
    pm = np.asarray(mean_pressure, dtype=float)
    gamma = np.asarray(limiting_shear_coefficient, dtype=float)
    if (pm > 0.0).all() and (h > 0.0).all():
        # every contact loaded and with a film (the solver's case): the guards below select
        # these same values
        with np.errstate(over="ignore"):
            tau = eyring_shear_stress(pressure_viscosity, np.abs(sliding_velocity) / h,
                                      eyring_stress, gamma * pm)
        if np.isfinite(tau).all():
            return tau / pm
    ok_p = pm > 0.0
    safe_p = np.where(ok_p, pm, 1.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        rate = np.where(h > 0.0, np.abs(sliding_velocity) / np.where(h > 0.0, h, 1.0), np.inf)
        tau = eyring_shear_stress(pressure_viscosity, rate, eyring_stress, gamma * safe_p)
        mu = np.where(np.isfinite(tau), tau, gamma * safe_p) / safe_p
    return np.where(ok_p, mu, 0.0)


def mixed_friction_coefficient(asperity_share, boundary_friction, viscous_friction):
    """μ = φ μ_b + (1 − φ) μ_v: load-share weighting of boundary and film friction.

    References
    ----------
    Johnson, Greenwood & Poon (1972) (load sharing); weighting as in Zhou & Hoeprich (1991) and
    "Lubricants" 11 (2023) 369, eq. (36).
    """
    # clip as minimum(maximum()): the same values (NaN stays NaN) at less call overhead
    phi = np.minimum(np.maximum(np.asarray(asperity_share, dtype=float), 0.0), 1.0)
    return phi * boundary_friction + (1.0 - phi) * np.asarray(viscous_friction, dtype=float)


# ------------------------------------------------------------------------------------------------
# Xu, Kahraman, Anderson & Maddock (2007)
# ------------------------------------------------------------------------------------------------

#: b1..b9 of Xu et al. (2007), J. Mech. Des. 129:58-68, eq. (13) (as quoted by two secondary
#: sources that agree).
XU2007_B = (-8.916465, 1.03303, 1.036077, -0.354068, 2.812084, -0.100601, 0.752755,
            -0.390958, 0.620305)


def friction_xu2007(p_h, slide_roll_ratio, entraining_velocity, eta0, radius, roughness,
                    b=XU2007_B):
    """Friction coefficient of Xu, Kahraman, Anderson & Maddock (2007), SI inputs.

    Parameters
    ----------
    p_h : array_like
        Maximum Hertz pressure, Pa (converted to GPa).
    slide_roll_ratio : array_like
        SR = û / u_r (sliding over mean rolling velocity), -.
    entraining_velocity : array_like
        V_e = u1 + u2, m/s (sum of the surface velocities; Xu et al.'s "entraining velocity").
    eta0 : array_like
        Absolute inlet viscosity, Pa·s (converted to mPa·s).
    radius : array_like
        Equivalent radius of curvature, m.
    roughness : array_like
        Surface roughness S, m (converted to µm).
    b : sequence of 9 floats
        Constants b1..b9 (default :data:`XU2007_B`).

    Returns
    -------
    numpy.ndarray
        μ (0 where SR = 0 or p_h = 0).

    Notes
    -----
    μ = e^f P_h^b2 |SR|^b3 V_e^b6 ν0^b7 R^b8,
    f = b1 + b4 |SR| P_h log10 ν0 + b5 exp(−|SR| P_h log10 ν0) + b9 exp(S).

    Units: P_h in GPa. With MPa, at P_h = 1000 and |SR| = 0.3 the term b4 |SR| P_h log10 ν0
    would be of order −100 and μ would vanish (or with P_h^1.03 explode), so GPa is the only
    reading that gives gear-like μ ≈ 0.02–0.06; this module uses GPa. ν0 in mPa·s (cP), V_e in
    m/s, R in m, S in µm. Fitted for a 75W90 gear oil, not an ATF.

    References
    ----------
    H. Xu, A. Kahraman, N. E. Anderson and D. G. Maddock, "Prediction of mechanical efficiency
    of parallel-axis gear pairs", J. Mech. Des. 129 (2007) 58–68, eq. (13).
    """
    b1, b2, b3, b4, b5, b6, b7, b8, b9 = b
    ph = np.asarray(p_h, dtype=float) * 1e-9
    sr = np.abs(np.asarray(slide_roll_ratio, dtype=float))
    ve = np.maximum(np.abs(np.asarray(entraining_velocity, dtype=float)), 1e-12)
    nu0 = np.asarray(eta0, dtype=float) * 1e3
    r = np.asarray(radius, dtype=float)
    s = np.asarray(roughness, dtype=float) * 1e6
    x = sr * ph * np.log10(nu0)
    f = b1 + b4 * x + b5 * np.exp(-x) + b9 * np.exp(s)
    return np.exp(f) * ph ** b2 * sr ** b3 * ve ** b6 * nu0 ** b7 * r ** b8


# ------------------------------------------------------------------------------------------------
# The paper's regression forms (Li & Kahraman 2011), coefficients from a file
# ------------------------------------------------------------------------------------------------

#: Reference scales of Eq. 15b: S_co' = S_co/1 µm, S_eq' = S_eq/1 µm, R_eq' = R_eq/5 mm.
PAPER_ROUGHNESS_REF = 1e-6
PAPER_RADIUS_REF = 5e-3


def paper_groups(u_r, u_s, eta0, alpha, e_eq, radius, p_h, rq1, rq2):
    """Dimensionless groups of the paper's Eq. 15b.

    Parameters
    ----------
    u_r : array_like
        Rolling velocity (mean entraining velocity), m/s.
    u_s : array_like
        Sliding velocity û, m/s.
    eta0, alpha : array_like
        Inlet viscosity (Pa·s), pressure–viscosity coefficient (1/Pa).
    e_eq : array_like
        Equivalent Young's modulus, Pa (the convention of the coefficient set).
    radius : array_like
        Equivalent radius ℜ_eq, m.
    p_h : array_like
        Maximum Hertz pressure, Pa.
    rq1, rq2 : array_like
        RMS roughness of the surfaces, m.

    Returns
    -------
    dict
        ``theta`` ϑ = u_r η0/(E_eq S_co), ``U`` = u_r η0/(E_eq ℜ_eq), ``SR`` = |û|/u_r,
        ``G`` = α E_eq, ``Req`` = ℜ_eq/5 mm, ``P`` = p_h/E_eq, ``Sco`` = S_co/1 µm,
        ``Seq`` = S_eq/1 µm; and ``xi`` ξ = u_r η0/(p_h S_co) of Eq. 20b.

    References
    ----------
    Janakiraman, Kahraman & Talbot (2017), Eqs. 15b and 20b.
    """
    u_r = np.abs(np.asarray(u_r, dtype=float))
    eta0 = np.asarray(eta0, dtype=float)
    rq1, rq2 = np.asarray(rq1, dtype=float), np.asarray(rq2, dtype=float)
    sco = np.hypot(rq1, rq2)
    seq = rq1 * rq2 / (rq1 + rq2)
    e = np.asarray(e_eq, dtype=float)
    ph = np.asarray(p_h, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        sr = np.where(u_r > 0, np.abs(u_s) / np.where(u_r > 0, u_r, 1.0), 0.0)
        xi = np.where(ph > 0, u_r * eta0 / (np.where(ph > 0, ph, 1.0) * sco), 0.0)
    return dict(theta=u_r * eta0 / (e * sco), U=u_r * eta0 / (e * np.asarray(radius)), SR=sr,
                G=np.asarray(alpha) * e, Req=np.asarray(radius) / PAPER_RADIUS_REF, P=ph / e,
                Sco=sco / PAPER_ROUGHNESS_REF, Seq=seq / PAPER_ROUGHNESS_REF, xi=xi)


def _coeffs(a: Mapping[str, float] | list, n: int, prefix: str) -> list[float]:
    if isinstance(a, Mapping):
        missing = [f"{prefix}{i}" for i in range(1, n + 1) if f"{prefix}{i}" not in a]
        if missing:
            raise ValueError(f"missing coefficient(s) {', '.join(missing)}")
        return [float(a[f"{prefix}{i}"]) for i in range(1, n + 1)]
    if len(a) != n:
        raise ValueError(f"expected {n} coefficients {prefix}1..{prefix}{n}, got {len(a)}")
    return [float(v) for v in a]


def paper_asperity_friction(groups, a):
    """Asperity friction coefficient μ_a, the paper's Eq. 15a with coefficients a1..a14.

    Notes
    -----
    Reading of Eq. 15a used here (the available text of the paper is a garbled extraction;
    the token order of its two lines is matched one to one, every a_i used once):

    μ_a = ϑ^(a1 P) · SR^(a2 P) · U^(a3 ϑ + a4 ln S_eq) · P^(a5 + a6 ln R_eq + a7 ln S_eq)
          · S_co^(a8 SR) · S_eq^(a9 ln R_eq) · exp[a10 + a11 ϑ U + SR (a12 S_co + a13 S_eq) + a14 P]

    with the groups of Eq. 15b (:func:`paper_groups`). Verify against the printed paper before
    relying on a coefficient set. μ_a = 0 where SR = 0 or P = 0 (no sliding or no load).

    References
    ----------
    Janakiraman, Kahraman & Talbot (2017), Eq. 15a; S. Li and A. Kahraman, JAMDSM 5(4) (2011)
    252–263.
    """
    a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14 = _coeffs(a, 14, "a")
    g = groups
    th, sr, u, p, req, sco, seq = (g[k] for k in ("theta", "SR", "U", "P", "Req", "Sco", "Seq"))
    ok = (sr > 0) & (p > 0) & (u > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        th_, sr_, u_, p_ = (np.where(ok, x, 1.0) for x in (th, sr, u, p))
        ln_mu = (a1 * p_ * np.log(th_) + a2 * p_ * np.log(sr_)
                 + (a3 * th_ + a4 * np.log(seq)) * np.log(u_)
                 + (a5 + a6 * np.log(req) + a7 * np.log(seq)) * np.log(p_)
                 + a8 * sr_ * np.log(sco) + a9 * np.log(req) * np.log(seq)
                 + a10 + a11 * th_ * u_ + sr_ * (a12 * sco + a13 * seq) + a14 * p_)
        mu = np.exp(ln_mu)
    return np.where(ok, mu, 0.0)


def paper_viscous_friction(groups, a, p_h, eyring_stress):
    """Viscous friction coefficient μ_v, the paper's Eq. 15a (second form), coefficients a1..a13.

    Notes
    -----
    Reading used here (every a_i once):

    sinh(μ_v p_h / τ0) = SR^(a1 ln ϑ + a2 G + a3 ln R_eq) · G^(a4 P) · P^(a5 ln U)
                        · R_eq^(a6 P + a7 ln S_eq) · S_co^(a8 U)
                        · exp[a9 + SR (a10 G + a11 P) + a12 U P + a13 P S_co],

    i.e. μ_v = (τ0/p_h) asinh(RHS). 0 where SR, P or U is 0.

    References
    ----------
    Janakiraman, Kahraman & Talbot (2017), Eq. 15a (μ_v); Li & Kahraman (2011).
    """
    a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13 = _coeffs(a, 13, "a")
    g = groups
    th, sr, u, p, gg, req, sco, seq = (g[k] for k in ("theta", "SR", "U", "P", "G", "Req",
                                                       "Sco", "Seq"))
    ph = np.asarray(p_h, dtype=float)
    ok = (sr > 0) & (p > 0) & (u > 0) & (ph > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        th_, sr_, u_, p_, ph_ = (np.where(ok, x, 1.0) for x in (th, sr, u, p, ph))
        ln_rhs = ((a1 * np.log(th_) + a2 * gg + a3 * np.log(req)) * np.log(sr_)
                  + a4 * p_ * np.log(gg) + a5 * np.log(u_) * np.log(p_)
                  + (a6 * p_ + a7 * np.log(seq)) * np.log(req) + a8 * u_ * np.log(sco)
                  + a9 + sr_ * (a10 * gg + a11 * p_) + a12 * u_ * p_ + a13 * p_ * sco)
        mu = np.asarray(eyring_stress) / ph_ * np.arcsinh(np.exp(ln_rhs))
    return np.where(ok, mu, 0.0)


def paper_mesh_rolling_loss(groups, b):
    """Mesh rolling power loss density Ψ, the paper's Eq. 17, coefficients b1..b13, W/m.

    Notes
    -----
    Reading used here (the text says b1–b10 but the equation shows b11–b13; every b_i once):

    Ψ = exp(b1 + b2 SR) · U^(b11 ln U + b12 R_eq) · P^(b3 U + b4 ln G + b5 ln R_eq + b6 ln S_co)
        · S_co^(b13 P) · ϑ^(b8 SR + b9 G + b10 ln R_eq) · SR^(b7 ϑ U)

    The result is taken to be in W/m (the unit of Ψ in Eq. 16). SR = 0 (pure rolling) gives
    SR^(…) → 1 (its exponent is finite) and is evaluated with SR^0 = 1. 0 where U or P is 0.

    References
    ----------
    Janakiraman, Kahraman & Talbot (2017), Eq. 17; Li & Kahraman (2011).
    """
    b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13 = _coeffs(b, 13, "b")
    g = groups
    th, sr, u, p, gg, req, sco = (g[k] for k in ("theta", "SR", "U", "P", "G", "Req", "Sco"))
    ok = (p > 0) & (u > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        th_, u_, p_ = (np.where(ok, x, 1.0) for x in (th, u, p))
        ln_sr = np.where(sr > 0, np.log(np.where(sr > 0, sr, 1.0)), 0.0)
        ln_psi = (b1 + b2 * sr + (b11 * np.log(u_) + b12 * req) * np.log(u_)
                  + (b3 * u_ + b4 * np.log(gg) + b5 * np.log(req) + b6 * np.log(sco)) * np.log(p_)
                  + b13 * p_ * np.log(sco) + (b8 * sr + b9 * gg + b10 * np.log(req)) * np.log(th_)
                  + b7 * th_ * u_ * ln_sr)
        psi = np.exp(ln_psi)
    return np.where(ok, psi, 0.0)


def paper_bearing_rolling_loss(groups, b):
    """Bearing race rolling power loss density Ψ, the paper's Eq. 20a, coefficients b1..b11, W/m.

    Notes
    -----
    Reading used here (every b_i once), ξ = u_r η0/(p_h S_co) (Eq. 20b):

    Ψ = exp[b1 + G (b2 ξ + b3 S_co)] · ξ^(b4 ξ + b5 ln ξ + b6 ln U + b7 S_co)
        · G^(b8 ln U + b9 P) · P^(b10 ln R_eq + b11 ln S_co)

    0 where ξ, U or P is 0.

    References
    ----------
    Janakiraman, Kahraman & Talbot (2017), Eqs. 19–20; M. Talbot et al. (2013), as cited there.
    """
    b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11 = _coeffs(b, 11, "b")
    g = groups
    xi, u, p, gg, req, sco = (g[k] for k in ("xi", "U", "P", "G", "Req", "Sco"))
    ok = (p > 0) & (u > 0) & (xi > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        xi_, u_, p_ = (np.where(ok, x, 1.0) for x in (xi, u, p))
        ln_psi = (b1 + gg * (b2 * xi_ + b3 * sco)
                  + (b4 * xi_ + b5 * np.log(xi_) + b6 * np.log(u_) + b7 * sco) * np.log(xi_)
                  + (b8 * np.log(u_) + b9 * p_) * np.log(gg)
                  + (b10 * np.log(req) + b11 * np.log(sco)) * np.log(p_))
        psi = np.exp(ln_psi)
    return np.where(ok, psi, 0.0)
