"""Tests of the contact discretization (gearloss_core.physics.contact)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from gearloss_core.physics.contact import (
    DEFAULT_POSITIONS, DEFAULT_SEGMENTS, contact_grid, equivalent_radius,
    surface_velocities_per_omega,
)
from gearloss_core.gearbox.geometry import mesh_geometry
from gearloss_core.gearbox.transmission import load_transmission

sys.path.insert(0, str(Path(__file__).parent))
from test_geometry import standard_pair  # noqa: E402


@pytest.fixture(scope="module")
def geometries():
    return [mesh_geometry(m) for m in load_transmission().meshes]


def test_shapes_and_padding(geometries):
    for g in geometries:
        c = contact_grid(g)
        L, M = c.shape
        assert L == DEFAULT_POSITIONS and c.mesh_position.shape == (L,)
        for name in ("line_of_action_position", "face_position", "length", "q_per_newton",
                     "rho_a", "rho_b", "radius_eq", "u_a_per_omega", "u_b_per_omega"):
            arr = getattr(c, name)
            assert arr.shape == (L, M), name
            assert np.all(np.isfinite(arr)), name
            assert not arr.flags.writeable, name
        pad = c.length == 0.0
        assert pad.any() and np.all(c.q_per_newton[pad] == 0.0)
        assert np.all(c.radius_eq > 0.0)
        active = ~pad
        s = c.line_of_action_position[active]
        assert s.min() >= g.path_start - 1e-15 and s.max() <= g.path_end + 1e-15
        assert c.face_position.min() >= 0.0 and c.face_position.max() <= g.face_width


@pytest.mark.parametrize("distribution", ["uniform", "parabolic_stiffness"])
def test_load_intensity_sums_to_one_newton(geometries, distribution):
    for g in geometries:
        c = contact_grid(g, load_distribution=distribution)
        assert np.allclose((c.q_per_newton * c.length).sum(axis=1), 1.0, rtol=1e-12)


def test_uniform_load_is_one_over_contact_length(geometries):
    c = contact_grid(geometries[0])
    active = c.length > 0
    expected = np.broadcast_to(1.0 / c.total_contact_length[:, None], c.shape)
    assert np.allclose(c.q_per_newton[active], expected[active])


def test_parabolic_stiffness_loads_middle_of_path_more(geometries):
    g = geometries[0]
    c = contact_grid(g, load_distribution="parabolic_stiffness", end_stiffness_ratio=0.5)
    u = contact_grid(g)
    active = c.length > 0
    s = c.line_of_action_position
    middle = 0.5 * (g.path_start + g.path_end)
    near_mid = active & (np.abs(s - middle) < 0.1 * g.path_of_contact_length)
    near_end = active & (np.abs(s - middle) > 0.45 * g.path_of_contact_length)
    ratio = c.q_per_newton / np.where(active, u.q_per_newton, 1.0)
    assert ratio[near_mid].min() > 1.0 > ratio[near_end].max()
    # Ratio 1 is the uniform distribution.
    same = contact_grid(g, load_distribution="parabolic_stiffness", end_stiffness_ratio=1.0)
    assert np.allclose(same.q_per_newton, u.q_per_newton)
    with pytest.raises(ValueError):
        contact_grid(g, load_distribution="magic")


def test_mean_total_contact_length_is_exact(geometries):
    # Contact lines of density 1/p_bt (along s) cross the plane of action g_α × b at β_b; the
    # mean of their total length over a cycle is the zone area / (p_bt cos β_b) = b ε_α / cos β_b
    # for any ε_β (Niemann & Winter II §21). The L-point average converges to it.
    for g in geometries:
        exact = g.face_width * g.transverse_contact_ratio / math.cos(g.base_helix_angle)
        for positions, tol in ((DEFAULT_POSITIONS, 1e-3), (400, 1e-5)):
            mean = contact_grid(g, positions=positions).total_contact_length.mean()
            assert mean == pytest.approx(exact, rel=tol), (g.name, positions)


def test_mean_number_of_lines_is_total_contact_ratio(geometries):
    # A line is in the zone while its s at y = 0 runs over g_α + b tan β_b, so the mean number
    # of lines touching the zone is ε_α + ε_β = ε_γ (ISO 21771 §5).
    for g in geometries:
        c = contact_grid(g, segments=2, positions=2000)
        per_line = c.length.reshape(c.positions, -1, 2 * c.segments).sum(axis=2)
        mean_count = (per_line > 0).sum(axis=1).mean()
        assert mean_count == pytest.approx(g.total_contact_ratio, abs=2e-3), g.name


def test_spur_pair_tooth_pairs_in_contact():
    # Spur: the fraction of the cycle with two pairs in contact is ε_α − 1, so the mean number of
    # pairs is ε_α, and the total length is b or 2b.
    g = mesh_geometry(standard_pair(20, 20))
    c = contact_grid(g, segments=4, positions=1000)
    pairs = c.total_contact_length / g.face_width
    assert set(np.round(pairs, 12)) == {1.0, 2.0}
    assert pairs.mean() == pytest.approx(1.557, abs=2e-3)
    assert pairs.mean() == pytest.approx(g.transverse_contact_ratio, abs=1.5e-3)


def test_kinematics(geometries):
    for g in geometries:
        c = contact_grid(g)
        active = c.length > 0
        s = c.line_of_action_position[active]
        # u_a/ρ_a = ω_a and u_b/ρ_b = ω_b = ω_a z_a/z_b (per unit ω_a).
        assert np.allclose(c.u_a_per_omega[active] / c.rho_a[active], 1.0)
        assert np.allclose(c.u_b_per_omega[active] / c.rho_b[active], g.teeth_a / g.teeth_b)
        assert np.all(c.u_a_per_omega[active] > 0) and np.all(c.u_b_per_omega[active] > 0)
        # Sliding ∝ distance from the pitch point, with factor (1 ± z_a/z_b).
        factor = 1.0 - g.teeth_a / g.teeth_b if g.internal else 1.0 + g.teeth_a / g.teeth_b
        assert np.allclose(c.sliding_velocity_per_omega[active], factor * (s - g.pitch_point),
                           atol=1e-15)
        # Pure rolling at the pitch point; rolling speed there is r_w,a sin α_wt.
        ua, ub = surface_velocities_per_omega(g, g.pitch_point)
        assert float(ua) == pytest.approx(float(ub), rel=1e-12)
        assert float(ua) == pytest.approx(g.pitch_radius_a * math.sin(g.operating_pressure_angle))


def test_equivalent_radius_signs(geometries):
    for g in geometries:
        c = contact_grid(g)
        a = c.length > 0
        cos_bb = math.cos(g.base_helix_angle)
        ra, rb, R = c.rho_a[a], c.rho_b[a], c.radius_eq[a]
        # Curvature sum in the normal plane: 1/R = cos β_b (1/ρ_a ± 1/ρ_b) (ISO 6336-2, Z_H).
        sign = -1.0 if g.internal else 1.0
        assert np.allclose(1.0 / R, cos_bb * (1.0 / ra + sign / rb))
        if g.internal:
            assert np.all(R > ra / cos_bb)  # concave partner flattens the contact
        else:
            assert np.all(R < np.minimum(ra, rb) / cos_bb)
    assert float(equivalent_radius(1.0, 3.0, 0.0, False)) == pytest.approx(0.75)
    assert float(equivalent_radius(1.0, 3.0, 0.0, True)) == pytest.approx(1.5)


def test_normal_force_ratio_independent_route(geometries):
    # ISO 6336-1: F_t(reference circle) = F_n cos α_n cos β. With torque T: F_t,w = T/r_w and
    # F_t,ref = T/r_ref, so F_n/F_t,w = r_w / (r_ref cos α_n cos β).
    for g in geometries:
        c = contact_grid(g)
        r_ref = 0.5 * g.teeth_a * g.transverse_module
        expected = g.pitch_radius_a / (r_ref * math.cos(g.normal_pressure_angle)
                                       * math.cos(g.helix_angle))
        assert c.normal_force_per_tangential == pytest.approx(expected, rel=1e-12)


def test_cached_and_fast(geometries):
    import time
    g = geometries[0]
    assert contact_grid(g) is contact_grid(g)
    t0 = time.perf_counter()
    contact_grid(g, segments=DEFAULT_SEGMENTS + 1)
    assert time.perf_counter() - t0 < 0.5  # ~1 ms typical; generous for loaded CI


def _loss_proxies(c):
    """Sliding-power proxy Σ q w |û| and two nonlinear ones with Hertz-pressure and
    rolling-speed dependence (p_h ∝ √(q/R)), per unit force and speed."""
    q, R = c.q_per_newton, c.radius_eq
    slide = np.abs(c.sliding_velocity_per_omega)
    roll = c.rolling_velocity_per_omega
    return np.array([
        c.cycle_average(q * slide),
        c.cycle_average(q * slide * np.sqrt(q / R)),
        c.cycle_average(roll ** 0.7 * R ** 0.4 * q ** 0.3),
    ])


@pytest.mark.parametrize("distribution", ["uniform", "parabolic_stiffness"])
def test_convergence_study(geometries, distribution):
    """Doubling K and L changes the loss proxies of every bundled mesh by < 0.5 %."""
    for g in geometries:
        base = _loss_proxies(contact_grid(g, load_distribution=distribution))
        fine = _loss_proxies(contact_grid(g, 2 * DEFAULT_SEGMENTS, 2 * DEFAULT_POSITIONS,
                                          load_distribution=distribution))
        change = np.abs(base / fine - 1.0)
        assert change.max() < 5e-3, (g.name, change)
        # and it is a real convergence: much finer grids agree with the doubled one even better.
        finest = _loss_proxies(contact_grid(g, 8 * DEFAULT_SEGMENTS, 8 * DEFAULT_POSITIONS,
                                            load_distribution=distribution))
        assert np.abs(fine / finest - 1.0).max() <= change.max() + 1e-4, g.name


def test_spur_grid_works():
    g = mesh_geometry(standard_pair(20, 40))
    c = contact_grid(g)
    assert np.allclose((c.q_per_newton * c.length).sum(axis=1), 1.0)
    assert c.normal_force_per_tangential == pytest.approx(1.0 / math.cos(math.radians(20.0)))
