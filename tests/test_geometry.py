"""Tests of the involute mesh geometry (gearloss_core.gearbox.geometry)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from gearloss_core.gearbox.geometry import (
    mesh_geometry, mesh_transverse_geometry, transverse_radii_of_curvature,
)
from gearloss_core.gearbox.transmission import Gear, Mesh, TransmissionError, load_transmission

MM = 1e-3


def standard_pair(z1, z2, module=1.0, pressure_angle_deg=20.0, helix_deg=0.0, face_width=10.0,
                  internal=False):
    """An unshifted pair at the reference centre distance, addendum m, dedendum 1.25 m (mm in)."""
    beta = math.radians(helix_deg)
    mt = module / math.cos(beta)
    if internal:
        a = Gear("p1", "planet", z1, outside_diameter=(z1 * mt + 2 * module) * MM,
                 root_diameter=(z1 * mt - 2.5 * module) * MM)
        b = Gear("r1", "ring", z2, outside_diameter=(z2 * mt - 2 * module) * MM,
                 root_diameter=(z2 * mt + 2.5 * module) * MM)
        aw, kind = 0.5 * mt * (z2 - z1), "ring_planet"
    else:
        a = Gear("s1", "sun", z1, outside_diameter=(z1 * mt + 2 * module) * MM,
                 root_diameter=(z1 * mt - 2.5 * module) * MM)
        b = Gear("p1", "planet", z2, outside_diameter=(z2 * mt + 2 * module) * MM,
                 root_diameter=(z2 * mt - 2.5 * module) * MM)
        aw, kind = 0.5 * mt * (z1 + z2), "sun_planet"
    return Mesh("test mesh", kind, "T1", gear_a=a, gear_b=b, count=1,
                normal_module=module * MM, normal_pressure_angle=math.radians(pressure_angle_deg),
                helix_angle=beta, center_distance=aw * MM, face_width=face_width * MM)


def contact_ratio_from_tip_pressure_angles(mesh):
    """ε_α from the tip pressure angles (ISO 21771 form), a route independent of the s-coordinates:
    ε_α = [z1 (tan α_a1 − tan α_wt) ± z2 (tan α_a2 − tan α_wt)] / 2π."""
    tg = mesh_transverse_geometry(mesh)
    ta = math.tan(math.acos(tg.base_radius_a / (0.5 * mesh.gear_a.outside_diameter)))
    tb = math.tan(math.acos(tg.base_radius_b / (0.5 * mesh.gear_b.outside_diameter)))
    tw = math.tan(tg.operating_pressure_angle)
    sign = -1.0 if mesh.internal else 1.0
    return (mesh.gear_a.teeth * (ta - tw) + sign * mesh.gear_b.teeth * (tb - tw)) / (2 * math.pi)


@pytest.fixture(scope="module")
def meshes():
    return load_transmission().meshes


def test_textbook_spur_pair_contact_ratio():
    # Standard 20° full-depth spur gears, 20/20 teeth: ε_α = 1.557 (e.g. KHK, Gear Technical
    # Reference, contact-ratio examples; Niemann & Winter II). Unit module.
    g = mesh_geometry(standard_pair(20, 20))
    assert g.transverse_contact_ratio == pytest.approx(1.557, abs=1e-3)
    assert g.overlap_ratio == 0.0
    assert g.operating_pressure_angle == pytest.approx(math.radians(20.0), abs=1e-12)
    assert g.transverse_base_pitch == pytest.approx(math.pi * math.cos(math.radians(20)) * MM)


@pytest.mark.parametrize("z1, z2, helix, internal", [
    (20, 20, 0.0, False), (25, 48, 15.0, False), (22, 69, 30.0, False),
    (25, 96, 20.0, True), (31, 85, 0.0, True)])
def test_contact_ratio_matches_tip_pressure_angle_form(z1, z2, helix, internal):
    mesh = standard_pair(z1, z2, helix_deg=helix, internal=internal)
    g = mesh_geometry(mesh)
    assert g.transverse_contact_ratio == pytest.approx(
        contact_ratio_from_tip_pressure_angles(mesh), rel=1e-10)
    # Overlap ratio in its reference-circle form b sin β / (π m_n) (ISO 21771, ISO 6336-1).
    assert g.overlap_ratio == pytest.approx(
        mesh.face_width * math.sin(mesh.helix_angle) / (math.pi * mesh.normal_module), abs=1e-12)
    assert g.total_contact_ratio == pytest.approx(g.transverse_contact_ratio + g.overlap_ratio)


def test_bundled_meshes_all_accepted(meshes):
    assert len(meshes) == 8
    for mesh in meshes:
        g = mesh_geometry(mesh)
        assert 1.0 < g.transverse_contact_ratio < 2.5, g.name
        assert g.overlap_ratio > 1.0, g.name
        assert g.path_start > 0.0 and g.path_end > g.path_start, g.name
        assert g.path_start < g.pitch_point < g.path_end, g.name
        assert g.min_radius_of_curvature > 0.0, g.name
        # Centre distance closes over the base circles: a_w cos α_wt = r_b,b ± r_b,a.
        sum_rb = g.base_radius_b - g.base_radius_a if g.internal else \
            g.base_radius_b + g.base_radius_a
        assert g.center_distance * math.cos(g.operating_pressure_angle) == pytest.approx(sum_rb)
        # Base-helix identity: cos β_b cos α_t = cos β cos α_n.
        assert math.cos(g.base_helix_angle) * math.cos(g.transverse_pressure_angle) == \
            pytest.approx(math.cos(g.helix_angle) * math.cos(g.normal_pressure_angle))
        # The fields the power-flow solver uses are unchanged.
        tg = mesh_transverse_geometry(mesh)
        assert g.pitch_radius_a == tg.pitch_radius_a and g.base_radius_b == tg.base_radius_b


def test_stage3_external_mesh_small_pressure_angle_accepted(meshes):
    mesh = next(m for m in meshes if m.name == "RS3 sun-planet")
    g = mesh_geometry(mesh)
    # Centre distance below the reference one -> operating pressure angle below α_t.
    assert g.center_distance < g.reference_center_distance
    assert g.operating_pressure_angle < g.transverse_pressure_angle
    # The sun's tip meets the planet close to the planet's base circle: tiny but positive radius.
    _, rho_b = transverse_radii_of_curvature(g, g.path_end)
    assert 0.0 < rho_b < 1.0 * MM
    assert g.min_radius_of_curvature == pytest.approx(float(rho_b))


def test_radii_of_curvature_external_and_internal(meshes):
    for mesh in meshes:
        g = mesh_geometry(mesh)
        rho_a, rho_b = transverse_radii_of_curvature(g, [g.path_start, g.pitch_point, g.path_end])
        # At the pitch point the radii are r_w sin α_wt of each gear.
        assert rho_a[1] == pytest.approx(g.pitch_radius_a * math.sin(g.operating_pressure_angle))
        assert rho_b[1] == pytest.approx(g.pitch_radius_b * math.sin(g.operating_pressure_angle))
        if g.internal:
            # Concave ring flank: its radius grows with gear a's, by the constant T1T2.
            assert np.allclose(rho_b - rho_a, g.line_of_action_length, rtol=1e-12)
            assert rho_b[2] > rho_b[0]
        else:
            assert np.allclose(rho_a + rho_b, g.line_of_action_length, rtol=1e-12)
            assert rho_b[2] < rho_b[0]
        # The tip points lie on the tip circles.
        assert math.hypot(g.base_radius_a, rho_a[2]) == pytest.approx(g.tip_radius_a)
        assert math.hypot(g.base_radius_b, rho_b[0]) == pytest.approx(g.tip_radius_b)


def test_tip_relief_shortens_path(meshes):
    g0 = mesh_geometry(meshes[0])
    g1 = mesh_geometry(meshes[0], tip_relief_length=0.2 * MM)
    assert g0.tip_relief_length == 0.0
    assert g1.path_of_contact_length == pytest.approx(g0.path_of_contact_length - 0.4 * MM)
    assert g1.path_start == pytest.approx(g0.path_start + 0.2 * MM)


def _rs1(meshes, internal=False):
    return next(m for m in meshes if m.stage == "RS1" and m.internal == internal)


def test_reject_unreachable_center_distance(meshes):
    mesh = replace(_rs1(meshes), center_distance=40.0 * MM)
    with pytest.raises(TransmissionError, match="RS1 sun-planet.*cannot be reached"):
        mesh_geometry(mesh)


def test_reject_center_distance_too_large(meshes):
    mesh = replace(_rs1(meshes), center_distance=56.5 * MM)
    with pytest.raises(TransmissionError, match="RS1 sun-planet.*(contact ratio|do not overlap)"):
        mesh_geometry(mesh)
    mesh = replace(_rs1(meshes), center_distance=58.5 * MM)  # beyond the tip circles' reach
    with pytest.raises(TransmissionError, match="RS1 sun-planet.*do not overlap"):
        mesh_geometry(mesh)


def test_reject_center_distance_too_small(meshes):
    mesh = replace(_rs1(meshes), center_distance=54.2 * MM)
    with pytest.raises(TransmissionError, match="RS1 sun-planet.*tip clearance"):
        mesh_geometry(mesh)


def test_reject_tip_diameter_too_small(meshes):
    mesh = _rs1(meshes)
    small = replace(mesh, gear_a=replace(mesh.gear_a, outside_diameter=72.0 * MM))
    with pytest.raises(TransmissionError, match="RS1 sun-planet.*contact ratio .* < 1"):
        mesh_geometry(small)


def test_reject_tip_inside_base_circle(meshes):
    mesh = _rs1(meshes, internal=True)
    ring = replace(mesh.gear_b, outside_diameter=130.0 * MM)
    with pytest.raises(TransmissionError, match="RS1 ring-planet.*r1.*inside\\s+its base circle"):
        mesh_geometry(replace(mesh, gear_b=ring))


def test_reject_interference_undercut():
    # 10-tooth 20° pinion against a 60-tooth standard gear: below the 17-tooth limit, the gear's
    # tip passes T1 (classical involute interference; the pinion would have to be undercut).
    with pytest.raises(TransmissionError, match="test mesh.*inside the base circle of s1.*undercut"):
        mesh_geometry(standard_pair(10, 60))
    # The same pinion against a small gear is fine.
    assert mesh_geometry(standard_pair(17, 17)).transverse_contact_ratio > 1.0


def test_reject_tip_beyond_tangent_point():
    # A large pinion tip with a tiny partner: gear a's tip passes T2.
    mesh = standard_pair(60, 10)
    with pytest.raises(TransmissionError, match="test mesh.*s1 .*beyond the base-tangent point T2"):
        mesh_geometry(mesh)


def test_reject_missing_data(meshes):
    mesh = _rs1(meshes)
    with pytest.raises(TransmissionError, match="RS1 sun-planet.*face width"):
        mesh_geometry(replace(mesh, face_width=None))
    with pytest.raises(TransmissionError, match="RS1 sun-planet.*p1 outside diameter"):
        mesh_geometry(replace(mesh, gear_b=replace(mesh.gear_b, outside_diameter=None)))


def test_internal_standard_pair():
    g = mesh_geometry(standard_pair(25, 96, helix_deg=20.0, internal=True))
    assert g.internal
    assert g.operating_pressure_angle == pytest.approx(g.transverse_pressure_angle)
    assert g.transverse_contact_ratio > 1.5  # internal meshes have longer paths than external
    ext = mesh_geometry(standard_pair(25, 96, helix_deg=20.0))
    assert g.transverse_contact_ratio > ext.transverse_contact_ratio
