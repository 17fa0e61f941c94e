"""The generated flexible beam (ffplanner.model.flexible) against the Euler–Bernoulli beam: the
natural frequencies of the linearized model (Pinocchio's mass matrix and the springs at
the straight configuration, generalized eigenproblem) against the continuous cantilever
and pinned–free frequencies, their convergence order, two-plane bending and the
modal damping ratio (docs/flexible.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from ffplanner.errors import ConfigError
from ffplanner.model.flexible import FlexibleLink, beam_joints, natural_frequencies, write_flexible_link
from ffplanner.model.system import System

L, MASS, EI = 1.0, 1.0, 10.0


def _roots(f, guesses):
    """The roots of ``f`` near ``guesses`` (each isolated within ±0.6)."""
    return np.array([brentq(f, g - 0.6, g + 0.6) for g in guesses])


def _omega(beta_l):
    return beta_l**2 * math.sqrt(EI / (MASS * L**3))


# Euler–Bernoulli: cantilever cos βL cosh βL = −1 (roots near (k − ½)π), pinned–free
# tan βL = tanh βL (near (k + ¼)π; written without the poles of tan)
CANTILEVER = _omega(
    _roots(lambda x: math.cos(x) * math.cosh(x) + 1.0, [(k - 0.5) * math.pi for k in (1, 2, 3)])
)
PINNED_FREE = _omega(
    _roots(
        lambda x: math.sin(x) * math.cosh(x) - math.cos(x) * math.sinh(x),
        [(k + 0.25) * math.pi for k in (1, 2, 3)],
    )
)


def test_reference_roots():
    assert np.allclose(CANTILEVER, [11.119, 69.679, 195.104], atol=2e-3)
    assert np.allclose(np.sqrt(PINNED_FREE / math.sqrt(EI)), [3.9266, 7.0686, 10.2102], atol=1e-4)


def _frequencies(tmp_path, n, lock_base, **params):
    """Flexible natural frequencies [rad/s] of the generated files, loaded as a System."""
    folder = tmp_path / f"b{n}_{len(list(tmp_path.iterdir()))}"
    write_flexible_link(folder, n, **params)
    system = System.from_file(folder / "system.yaml")
    zero = np.zeros(system.nv)
    K, _, M = system.dynamics_derivatives(system.q_rest, zero, zero)
    keep = np.arange(system.nv)
    if lock_base:
        keep = np.delete(keep, system.actuated_v)
    w2 = sla.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(w2[w2 > 1e-6])


def _errors(tmp_path, n, **params):
    return _frequencies(tmp_path, n, True, **params)[:3] / CANTILEVER - 1.0


def test_cantilever_within_half_a_percent_at_16_segments(tmp_path):
    err = _errors(tmp_path, 16)
    assert np.all(np.abs(err) < 5e-3), err


@pytest.mark.parametrize("correction", [True, False])
def test_cantilever_converges_at_second_order(tmp_path, correction):
    e8 = _errors(tmp_path, 8, end_correction=correction)
    e32 = _errors(tmp_path, 32, end_correction=correction)
    order = np.log(np.abs(e8) / np.abs(e32)) / np.log(4.0)
    assert np.all(order >= 1.8), order
    assert np.all(np.abs(e32) < np.abs(e8))


def test_pinned_free(tmp_path):
    """A hub without inertia and without spring: a pinned–free beam (one rigid mode)."""
    w16 = _frequencies(tmp_path, 16, False, base="hub", hub_inertia=0.0)[:3]
    assert np.all(np.abs(w16 / PINNED_FREE - 1) < 5e-3), w16
    e8 = _frequencies(tmp_path, 8, False, base="hub", hub_inertia=0.0)[:3] / PINNED_FREE - 1
    e32 = _frequencies(tmp_path, 32, False, base="hub", hub_inertia=0.0)[:3] / PINNED_FREE - 1
    assert np.all(np.log(np.abs(e8) / np.abs(e32)) / np.log(4.0) >= 1.8)


def test_spatial_bending_has_both_planes(tmp_path):
    planar = _frequencies(tmp_path, 8, True)
    spatial = _frequencies(tmp_path, 8, True, bending="spatial")
    assert len(spatial) == 2 * len(planar)
    assert np.allclose(spatial[0::2], planar, rtol=1e-9)
    assert np.allclose(spatial[1::2], planar, rtol=1e-9)


def test_mass_and_springs_of_the_generated_files(tmp_path):
    p = FlexibleLink(8, bending="spatial")
    write_flexible_link(tmp_path, 8, bending="spatial")
    system = System.from_file(tmp_path / "system.yaml")
    assert system.nv == 17 and beam_joints(system) == p.joint_names
    assert np.allclose(system.K[1:], EI / (L / 8))
    data = system.model.createData()
    import pinocchio as pin

    pin.framesForwardKinematics(system.model, data, system.q_rest)
    assert np.allclose(data.oMf[system.model.getFrameId("tip")].translation, [0, -L, 0])
    assert sum(i.mass for i in system.model.inertias) == pytest.approx(p.cart_mass + MASS)


def test_damping_ratio_sets_the_first_mode(tmp_path):
    zeta = 0.02
    write_flexible_link(tmp_path, 8, damping_ratio=zeta)
    system = System.from_file(tmp_path / "system.yaml")
    zero = np.zeros(system.nv)
    K, D, M = system.dynamics_derivatives(system.q_rest, zero, zero)
    n = system.nv
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    ev = np.linalg.eigvals(A)
    osc = ev[ev.imag > 1e-6]
    first = osc[np.argmin(np.abs(osc))]
    assert -first.real / abs(first) == pytest.approx(zeta, rel=1e-6)
    # stiffness-proportional: the higher modes are damped more
    second = sorted(osc, key=abs)[1]
    assert -second.real / abs(second) > 2 * zeta
    assert natural_frequencies(FlexibleLink(8))[0] == pytest.approx(abs(first), rel=1e-3)


@pytest.mark.parametrize(
    "bad",
    [{"base": "wall"}, {"bending": "3d"}, {"damping_ratio": 1.5}, {"hub_inertia": -1.0}, {"no_such": 1}],
)
def test_bad_parameters(tmp_path, bad):
    with pytest.raises(ConfigError):
        write_flexible_link(tmp_path, 4, **bad)


# ---------------------------------------------------------------- any link made flexible
ROD_URDF = """<?xml version="1.0"?>
<robot name="rod">
  <link name="world"/>
  <link name="beam">
    <inertial><origin xyz="0 -0.5 0"/><mass value="1"/>
      <inertia ixx="0.0833333333333" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="0.0833333333333"/>
    </inertial>
  </link>
  <link name="tip"/>
  <joint name="hub" type="revolute"><parent link="world"/><child link="beam"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="beam"/><child link="tip"/>
    <origin xyz="0 -1 0"/></joint>
</robot>
"""


def test_a_urdf_link_made_flexible_is_the_cantilever(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    (tmp_path / "rod.urdf").write_text(ROD_URDF)
    (tmp_path / "system.yaml").write_text(
        "urdf: rod.urdf\ngravity: [0, 0, 0]\nplane: xy\nactuated: [hub]\n"
        "flexible: {beam: {segments: 16, EI: 10.0, damping_ratio: 0.02}}\n"
        "outputs: {tip: {frame: tip, components: [x]}}\n"
    )
    system = System.from_file(tmp_path / "system.yaml")
    assert system.nv == 17 and system.actuated == ["hub"]
    assert [p.name for p in system.passive] == [f"beam_flex{i + 1}" for i in range(16)]
    zero = np.zeros(system.nv)
    K, D, M = system.dynamics_derivatives(system.q_rest, zero, zero)
    w = np.sqrt(sla.eigh(K[1:, 1:], M[1:, 1:], eigvals_only=True))[:3]
    assert np.all(np.abs(w / CANTILEVER - 1) < 5e-3), w
    assert np.allclose(np.diag(D)[1:], np.diag(K)[1:] * 2 * 0.02 / CANTILEVER[0], rtol=1e-6)
    assert system.urdf.startswith(str(tmp_path / "cache"))
    with pytest.raises(ConfigError):
        (tmp_path / "bad.yaml").write_text(
            "urdf: rod.urdf\nplane: xy\nflexible: {nope: {segments: 4, EI: 1}}\n"
            "outputs: {tip: {frame: tip, components: [x]}}\n"
        )
        System.from_file(tmp_path / "bad.yaml")


def test_ur5_forearm_made_flexible_keeps_mass_and_kinematics(tmp_path, monkeypatch):
    import pinocchio as pin

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    base = "robot: ur5\ngravity: [0, 0, -9.81]\noutputs: {tool: {frame: tool0, components: [x, y, z]}}\n"
    rigid = System.from_dict(__import__("yaml").safe_load(base), tmp_path / "rigid.yaml")
    flex = System.from_dict(
        __import__("yaml").safe_load(base + "flexible: {forearm_link: {segments: 8, EI: 2000.0}}\n"),
        tmp_path / "flex.yaml",
    )
    assert flex.nv == rigid.nv + 16 and flex.nu == rigid.nu == 6
    assert len(flex.passive) == 16 and all(
        p.stiffness == pytest.approx(2000 / (0.39225 / 8)) for p in flex.passive
    )
    mr, mf = rigid.model, flex.model
    assert sum(i.mass for i in mf.inertias) == pytest.approx(sum(i.mass for i in mr.inertias))
    dr, df = mr.createData(), mf.createData()
    qr, qf = pin.neutral(mr), pin.neutral(mf)
    pin.framesForwardKinematics(mr, dr, qr)
    pin.framesForwardKinematics(mf, df, qf)
    assert np.allclose(
        df.oMf[mf.getFrameId("tool0")].homogeneous, dr.oMf[mr.getFrameId("tool0")].homogeneous, atol=1e-12
    )
    assert np.allclose(pin.centerOfMass(mf, df, qf), pin.centerOfMass(mr, dr, qr), atol=1e-9)
    # the straight beam moves as the rigid link did: same mass matrix on the robot's joints
    idx = [mf.joints[mf.getJointId(j)].idx_v for j in rigid.joint_names]
    Mr = pin.crba(mr, dr, qr)
    Mf = pin.crba(mf, df, qf)
    Mr, Mf = np.triu(Mr) + np.triu(Mr, 1).T, np.triu(Mf) + np.triu(Mf, 1).T
    assert np.allclose(Mf[np.ix_(idx, idx)], Mr, atol=1e-9)
    # the zero-dynamics helper knows the generated joints as a beam
    assert beam_joints(flex)[:3] == ["forearm_link_flex1a", "forearm_link_flex1b", "forearm_link_flex2a"]
    with pytest.raises(ConfigError):  # the beam figure needs the generator's frames
        from ffplanner.viz.beam_plot import beam_deflection

        beam_deflection(type("R", (), {"q": np.zeros((1, flex.nq)), "t": np.zeros(1)})(), flex)
