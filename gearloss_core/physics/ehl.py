"""Elastohydrodynamic line contact: Hertz contact, film thickness, film parameter, thermal film
reduction, rolling (pressure) traction and Eyring shear of the film.

One small pure function per phenomenon, vectorised over numpy arrays of any (broadcastable) shape,
SI units. Zero load or zero entraining speed give finite results (zeros or the documented limit),
never NaN, so that a caller may mask contact points by multiplication.

Conventions: E' = 2 / [(1 − ν1²)/E1 + (1 − ν2²)/E2] (Hamrock's "effective elastic modulus"),
R the equivalent radius of curvature, w' the load per unit contact length, ũ = (u1 + u2)/2 the
mean entraining velocity.
"""

from __future__ import annotations

import numpy as np

_TINY = 1e-300


def effective_modulus(e1, nu1, e2, nu2):
    """Effective elastic modulus of two bodies, E' = 2 / [(1 − ν1²)/E1 + (1 − ν2²)/E2].

    Parameters
    ----------
    e1, e2 : array_like
        Young's moduli, Pa.
    nu1, nu2 : array_like
        Poisson's ratios, -.

    Returns
    -------
    numpy.ndarray
        E', Pa.

    References
    ----------
    Hamrock, Schmid & Jacobson, *Fundamentals of Fluid Film Lubrication*, 2nd ed. (2004), ch. 17
    (Hertz line contact), definition of E'.
    """
    return 2.0 / ((1.0 - np.asarray(nu1) ** 2) / np.asarray(e1)
                  + (1.0 - np.asarray(nu2) ** 2) / np.asarray(e2))


def hertz_line_contact(load_per_length, radius, e_prime):
    """Hertz line contact: maximum pressure and half-width.

    Parameters
    ----------
    load_per_length : array_like
        w', N/m (≥ 0).
    radius : array_like
        Equivalent radius of curvature R, m.
    e_prime : array_like
        Effective modulus E', Pa.

    Returns
    -------
    p_h : numpy.ndarray
        Maximum Hertz pressure, Pa.
    b : numpy.ndarray
        Semi-width of the contact band, m.

    Notes
    -----
    With W' = w'/(E' R): b = R (8 W'/π)^½ and p_h = E' (W'/(2π))^½; the mean pressure over
    the band is w'/(2b) = (π/4) p_h.

    References
    ----------
    Hamrock, Schmid & Jacobson (2004), ch. 17 (rectangular conjunctions); K. L. Johnson,
    *Contact Mechanics* (1985) §4.2, eq. (4.45) with E* = E'/2.
    """
    w = np.maximum(np.asarray(load_per_length, dtype=float), 0.0)
    r = np.asarray(radius, dtype=float)
    ep = np.asarray(e_prime, dtype=float)
    wd = w / (ep * r)
    return ep * np.sqrt(wd / (2.0 * np.pi)), r * np.sqrt(8.0 * wd / np.pi)


def dimensionless_groups(u_mean, load_per_length, radius, eta0, alpha, e_prime):
    """Hamrock's line-contact groups U = η0 ũ/(E'R), G = α E', W' = w'/(E'R).

    Returns
    -------
    u, g, w : numpy.ndarray
        Speed, material and load parameters (dimensionless).

    References
    ----------
    Hamrock, Schmid & Jacobson (2004) §18 (eqs. 18.72, 18.74 use these groups).
    """
    er = np.asarray(e_prime, dtype=float) * np.asarray(radius, dtype=float)
    u = np.asarray(eta0, dtype=float) * np.abs(np.asarray(u_mean, dtype=float)) / er
    g = np.asarray(alpha, dtype=float) * np.asarray(e_prime, dtype=float)
    w = np.maximum(np.asarray(load_per_length, dtype=float), 0.0) / er
    return u, g, w


def film_thickness_pan_hamrock(u_mean, load_per_length, radius, eta0, alpha, e_prime):
    """Central and minimum EHL film thickness of a line contact (Pan & Hamrock).

    Parameters
    ----------
    u_mean : array_like
        Mean entraining velocity ũ = (u1 + u2)/2, m/s (its magnitude is used).
    load_per_length : array_like
        w', N/m.
    radius : array_like
        Equivalent radius R, m.
    eta0 : array_like
        Dynamic viscosity at inlet temperature and ambient pressure, Pa·s.
    alpha : array_like
        Pressure–viscosity coefficient, 1/Pa.
    e_prime : array_like
        Effective modulus E', Pa.

    Returns
    -------
    h_c, h_min : numpy.ndarray
        Central and minimum film thickness, m. Zero where ũ = 0; where w' = 0 the formula's
        unloaded limit is unbounded, so w' is floored at a tiny positive value (callers weight
        losses by the load, which is then zero).

    Notes
    -----
    h_c/R = 2.922 W'^−0.166 U^0.692 G^0.470,  h_min/R = 1.714 W'^−0.128 U^0.694 G^0.568.

    References
    ----------
    P. Pan and B. J. Hamrock, "Simple formulas for performance parameters used in
    elastohydrodynamically lubricated line contacts", ASME J. Tribol. 111 (1989) 246–251;
    Hamrock, Schmid & Jacobson (2004), eqs. (18.72) (minimum) and (18.74) (central).
    """
    u, g, w = dimensionless_groups(u_mean, load_per_length, radius, eta0, alpha, e_prime)
    w = np.maximum(w, _TINY)
    r = np.asarray(radius, dtype=float)
    # the power laws through the logarithms of the groups, each taken once (3 log + 2 exp
    # instead of 6 pow; equal to round-off); U = 0 gives ln U = −inf and h = 0
    with np.errstate(divide="ignore"):
        ln_u, ln_g, ln_w = np.log(u), np.log(g), np.log(w)
    (sc, smin), (gc, gmin) = PAN_HAMROCK_SPEED_EXPONENTS, PAN_HAMROCK_MATERIAL_EXPONENTS
    h_c = r * 2.922 * np.exp(PAN_HAMROCK_LOAD_EXPONENTS[0] * ln_w + sc * ln_u + gc * ln_g)
    h_min = r * 1.714 * np.exp(PAN_HAMROCK_LOAD_EXPONENTS[1] * ln_w + smin * ln_u + gmin * ln_g)
    return h_c, h_min


#: Exponents of W' in the Pan–Hamrock central and minimum film thickness (see
#: :func:`film_thickness_pan_hamrock`): at fixed speed, viscosity and geometry h ∝ w'^exponent,
#: which lets a solver evaluate the formula once per operating point and rescale it by the load.
PAN_HAMROCK_LOAD_EXPONENTS = (-0.166, -0.128)
#: Exponents of U (central, minimum film) and of G in the same formulas: at fixed geometry and
#: load, h ∝ (η0 ũ)^U-exponent α^G-exponent, so that a solver may evaluate the formula once per
#: contact segment at unit η0, ũ-per-rad/s and α and rescale it per operating point.
PAN_HAMROCK_SPEED_EXPONENTS = (0.692, 0.694)
PAN_HAMROCK_MATERIAL_EXPONENTS = (0.470, 0.568)


def thermal_reduction_gupta(u_mean, slide_roll_ratio, p_h, e_prime, eta0, temperature_viscosity,
                            thermal_conductivity):
    """Inlet shear-heating reduction factor of the EHL film thickness (Gupta et al.).

    Parameters
    ----------
    u_mean : array_like
        Mean entraining velocity ũ, m/s.
    slide_roll_ratio : array_like
        |u1 − u2| / ũ, -.
    p_h : array_like
        Maximum Hertz pressure, Pa.
    e_prime : array_like
        Effective modulus E', Pa.
    eta0 : array_like
        Inlet viscosity, Pa·s.
    temperature_viscosity : array_like
        β = −(1/η) dη/dT, 1/K.
    thermal_conductivity : array_like
        Lubricant thermal conductivity k, W/(m·K).

    Returns
    -------
    numpy.ndarray
        φ_T in (0, 1]: h_thermal = φ_T h_isothermal. Clipped to [0, 1].

    Notes
    -----
    φ_T = [1 − 13.2 (p_h/E') L^0.42] / [1 + 0.213 (1 + 2.23 SRR^0.83) L^0.64],
    L = β η0 ũ² / k (thermal loading parameter).

    The constants are as recalled from their use in the gear-efficiency literature (Xu et al.
    2007 apply this factor); neither the original paper nor a reprint could be read here, so
    treat the form and constants as UNCONFIRMED (the switch ``thermal_reduction`` of the models
    turns it off).

    References
    ----------
    P. K. Gupta, H. S. Cheng, D. Zhu, N. H. Forster and J. B. Schrand, "Viscoelastic effects in
    MIL-L-7808-type lubricant, Part I: Analytical formulation", Tribol. Trans. 35 (1992) 269–274
    (thermal reduction factor); H. Xu et al., J. Mech. Des. 129 (2007) 58–68.
    """
    slope, den = thermal_reduction_gupta_terms(u_mean, slide_roll_ratio, e_prime, eta0,
                                               temperature_viscosity, thermal_conductivity)
    return np.clip((1.0 - slope * np.asarray(p_h)) / den, 0.0, 1.0)


def thermal_reduction_gupta_terms(u_mean, slide_roll_ratio, e_prime, eta0, temperature_viscosity,
                                  thermal_conductivity):
    """The load-independent parts of :func:`thermal_reduction_gupta`: φ_T = (1 − s p_h)/d.

    Returns
    -------
    slope, den : numpy.ndarray
        s = 13.2 L^0.42 / E' (1/Pa) and d = 1 + 0.213 (1 + 2.23 SRR^0.83) L^0.64, with
        L = β η0 ũ² / k; same source and parameters as :func:`thermal_reduction_gupta`.
    """
    beta = np.asarray(temperature_viscosity, dtype=float)
    lt = beta * np.asarray(eta0, dtype=float) * np.asarray(u_mean, dtype=float) ** 2 \
        / np.asarray(thermal_conductivity, dtype=float)
    lt = np.maximum(lt, 0.0)
    srr = np.abs(np.asarray(slide_roll_ratio, dtype=float))
    slope = 13.2 * lt ** GUPTA_LOADING_EXPONENTS[0] / np.asarray(e_prime, dtype=float)
    den = 1.0 + 0.213 * (1.0 + 2.23 * srr ** 0.83) * lt ** GUPTA_LOADING_EXPONENTS[1]
    return slope, den


#: Exponents of the thermal loading L in the numerator and denominator of the Gupta factor
#: (:func:`thermal_reduction_gupta_terms`): s ∝ L^0.42 and d − 1 ∝ L^0.64, with L = β η0 ũ²/k
#: (the slide-to-roll ratio of a contact does not depend on its speed), so that both may be
#: evaluated once per contact segment at unit L and rescaled per operating point.
GUPTA_LOADING_EXPONENTS = (0.42, 0.64)


def composite_roughness(rq1, rq2):
    """Composite RMS roughness S_co = (Rq1² + Rq2²)^½, m (paper Eq. 15b)."""
    return np.hypot(np.asarray(rq1, dtype=float), np.asarray(rq2, dtype=float))


def equivalent_roughness(rq1, rq2):
    """S_eq = Rq1 Rq2 / (Rq1 + Rq2), m (paper Eq. 15b)."""
    rq1, rq2 = np.asarray(rq1, dtype=float), np.asarray(rq2, dtype=float)
    return rq1 * rq2 / (rq1 + rq2)


def film_parameter(h, rq1, rq2):
    """Film parameter Λ = h / S_co with S_co = (Rq1² + Rq2²)^½.

    References
    ----------
    Hamrock, Schmid & Jacobson (2004), ch. 3 (surface roughness, film parameter); paper Eq. 15b.
    """
    return np.asarray(h, dtype=float) / composite_roughness(rq1, rq2)


def rolling_traction_goksem_hargreaves(u_mean, load_per_length, radius, eta0, alpha, e_prime):
    """Rolling (pressure, Poiseuille) traction per unit length of a line contact.

    Parameters
    ----------
    u_mean : array_like
        Mean entraining velocity ũ, m/s (magnitude used).
    load_per_length : array_like
        w', N/m.
    radius, eta0, alpha, e_prime : array_like
        R (m), η0 (Pa·s), α (1/Pa), E' (Pa).

    Returns
    -------
    numpy.ndarray
        f_l, rolling traction force per unit contact length, N/m (0 at zero load or speed).

    Notes
    -----
    Biboulet & Houpert (2010), eq. (39), Goksem–Hargreaves fit, in their groups
    U_B = 2 η0 ũ/(E'R), W = w'/(E'R), G = αE', F = f_l/(E'R):
    F = 2.74 U_B^0.658 W^0.0126 G^−0.342. With Hamrock's U = η0 ũ/(E'R) this is
    f_l = 2.74 · 2^0.658 (G U)^0.658 W^0.0126 R/α (≈ 4.32 (GU)^0.658 W^0.0126 R/α; the
    4.318 quoted by Xu et al. 2007 is the same fit).

    References
    ----------
    P. J. Goksem and R. A. Hargreaves, "The effect of viscous shear heating on both film thickness
    and rolling traction in an EHL line contact", ASME J. Lubr. Technol. 100 (1978) 346–358;
    N. Biboulet and L. Houpert, "Hydrodynamic force and moment in pure rolling lubricated
    contacts. Part 1: line contacts", Proc. IMechE J 224 (2010) 765–775,
    DOI 10.1243/13506501JET790, eq. (39).
    """
    u, g, w = dimensionless_groups(u_mean, load_per_length, radius, eta0, alpha, e_prime)
    er = np.asarray(e_prime, dtype=float) * np.asarray(radius, dtype=float)
    # as in film_thickness_pan_hamrock: one exp of the logarithms (zero speed or load -> 0)
    with np.errstate(divide="ignore"):
        ln_2u, ln_w, ln_g = np.log(2.0 * u), np.log(w), np.log(g)
    return er * 2.74 * np.exp(GOKSEM_HARGREAVES_SPEED_EXPONENT * ln_2u
                              + GOKSEM_HARGREAVES_LOAD_EXPONENT * ln_w
                              + GOKSEM_HARGREAVES_MATERIAL_EXPONENT * ln_g)


#: Exponent of W in the Goksem–Hargreaves rolling traction (:func:`
#: rolling_traction_goksem_hargreaves`): at fixed speed, viscosity and geometry f_l ∝ w'^0.0126.
GOKSEM_HARGREAVES_LOAD_EXPONENT = 0.0126
#: Exponents of U and G in the same fit: at fixed geometry and load
#: f_l ∝ (η0 ũ)^0.658 α^−0.342 (rescaling per operating point, as for the load).
GOKSEM_HARGREAVES_SPEED_EXPONENT = 0.658
GOKSEM_HARGREAVES_MATERIAL_EXPONENT = -0.342


def rolling_loss_density(rolling_traction, u1, u2):
    """Pure-rolling power loss per unit contact length, Ψ = f_l |u1 + u2|, W/m.

    Notes
    -----
    Energy balance of the pressure traction on both surfaces (Biboulet & Houpert 2010): each
    surface is retarded by f_l, so the dissipated power per unit length is f_l (u1 + u2) = 2 f_l ũ.

    References
    ----------
    Biboulet & Houpert (2010), Proc. IMechE J 224, energy balance of §5 (as summarised by a
    secondary source).
    """
    return np.asarray(rolling_traction, dtype=float) * np.abs(np.asarray(u1) + np.asarray(u2))


def eyring_shear_stress(viscosity, shear_rate, eyring_stress, limiting_stress=np.inf):
    """Eyring (sinh-law) shear stress of the film, capped by a limiting shear stress.

    Parameters
    ----------
    viscosity : array_like
        Newtonian viscosity at the film pressure, Pa·s.
    shear_rate : array_like
        |û| / h, 1/s.
    eyring_stress : array_like
        τ0, Pa.
    limiting_stress : array_like, default inf
        τ_L, Pa.

    Returns
    -------
    numpy.ndarray
        τ = min(τ0 asinh(η γ̇ / τ0), τ_L), Pa.

    References
    ----------
    K. L. Johnson and J. L. Tevaarwerk, "Shear behaviour of elastohydrodynamic oil films",
    Proc. R. Soc. Lond. A 356 (1977) 215–236 (Eyring model); S. Bair and W. O. Winer,
    ASME J. Lubr. Technol. 101 (1979) 258–265 (limiting shear stress).
    """
    tau0 = np.asarray(eyring_stress, dtype=float)
    tau = tau0 * np.arcsinh(np.asarray(viscosity) * np.abs(np.asarray(shear_rate)) / tau0)
    return np.minimum(tau, limiting_stress)
