"""SerialArm against independent references: the paper's torque, the textbook two-link arm,
an autograd Euler–Lagrange derivation, autograd kinematics, energy conservation."""

import math

import pytest
import torch

from cerebtorch.physics import ArmParams, LinkParams, SerialArm, paper_torque, paper_trajectory, swing_times

G = 9.81
TWO_LINK = ArmParams(links=(LinkParams(0.5, 1.0), LinkParams(0.4, 0.7, com_m=0.15, inertia_kgm2=0.02)))
THREE_LINK = ArmParams(
    links=(LinkParams(0.5, 1.0), LinkParams(0.3, 0.6, theta_offset_rad=0.3), LinkParams(0.2, 0.4, com_m=0.05))
)


def _random_state(n, batch, gen, dtype=torch.float64):
    q = (torch.rand(batch + (n,), generator=gen, dtype=dtype) - 0.5) * 2 * math.pi
    qd = torch.randn(batch + (n,), generator=gen, dtype=dtype) * 3
    qdd = torch.randn(batch + (n,), generator=gen, dtype=dtype) * 30
    return q, qd, qdd


def test_single_link_geometry_convention():
    arm = SerialArm()
    q = torch.tensor([[0.0], [math.pi / 2], [math.pi / 3]], dtype=torch.float64)
    tip = arm.forward_kinematics(q)
    expected = torch.tensor([[-0.5, 0.0], [0.0, 0.5], [-0.25, 0.5 * math.sin(math.pi / 3)]], dtype=torch.float64)
    torch.testing.assert_close(tip, expected, rtol=0, atol=1e-15)
    qd = torch.full_like(q, 2.0)
    vel = arm.tip_velocity(q, qd)  # L θ̇ (sin θ, cos θ)
    torch.testing.assert_close(vel, 0.5 * 2.0 * torch.cat((torch.sin(q), torch.cos(q)), -1))
    assert arm.dh_table().tolist() == [[0.5, 0.0, 0.0, 0.0]]


def test_inverse_dynamics_equals_paper_torque():
    arm = SerialArm()
    t = swing_times(1e-3)
    alpha = torch.tensor([[30.0], [17.96], [5.0]], dtype=torch.float64)
    theta, theta_dot, theta_ddot = paper_trajectory(t, alpha)  # (3, T)
    tau = arm.inverse_dynamics(theta[..., None], theta_dot[..., None], theta_ddot[..., None])[..., 0]
    expected = paper_torque(theta, theta_ddot)
    rel = (tau - expected).abs() / expected.abs().clamp(min=1e-300)
    assert rel.max() <= 1e-9


def _two_link_closed_form(q, qd, qdd, p: ArmParams):
    """Textbook two-link planar arm (Spong, Hutchinson & Vidyasagar §7.4), written out by hand.

    Mirrored convention: c1 = r1(-cos q1, sin q1), c2 = L1(-cos q1, sin q1) + r2(-cos(q1+q2), sin(q1+q2)).
    Kinetic and potential energies equal those of the un-mirrored arm, hence the textbook M, C, G.
    """
    l1, l2 = p.links
    m1, m2, L1, r1, r2, I1, I2 = l1.mass_kg, l2.mass_kg, l1.length_m, l1.com, l2.com, l1.inertia, l2.inertia
    q1, q2 = q[..., 0], q[..., 1]
    qd1, qd2 = qd[..., 0], qd[..., 1]
    c2, s2 = torch.cos(q2), torch.sin(q2)
    m11 = I1 + I2 + m1 * r1**2 + m2 * (L1**2 + r2**2 + 2 * L1 * r2 * c2)
    m12 = I2 + m2 * (r2**2 + L1 * r2 * c2)
    m22 = torch.full_like(m11, I2 + m2 * r2**2)
    h = -m2 * L1 * r2 * s2
    cqd1 = h * qd2 * qd1 + h * (qd1 + qd2) * qd2  # C11 = h q̇2, C12 = h (q̇1 + q̇2)
    cqd2 = -h * qd1 * qd1  # C21 = -h q̇1, C22 = 0
    g1 = (m1 * r1 + m2 * L1) * G * torch.cos(q1) + m2 * r2 * G * torch.cos(q1 + q2)
    g2 = m2 * r2 * G * torch.cos(q1 + q2)
    tau1 = m11 * qdd[..., 0] + m12 * qdd[..., 1] + cqd1 + g1
    tau2 = m12 * qdd[..., 0] + m22 * qdd[..., 1] + cqd2 + g2
    mass = torch.stack((torch.stack((m11, m12), -1), torch.stack((m12, m22), -1)), -2)
    return torch.stack((tau1, tau2), -1), mass


def test_two_link_inverse_dynamics_matches_textbook():
    gen = torch.Generator().manual_seed(0)
    arm = SerialArm(TWO_LINK)
    q, qd, qdd = _random_state(2, (64,), gen)
    tau_ref, mass_ref = _two_link_closed_form(q, qd, qdd, TWO_LINK)
    torch.testing.assert_close(arm.inverse_dynamics(q, qd, qdd), tau_ref, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(arm.mass_matrix(q), mass_ref, rtol=1e-12, atol=1e-12)


def _euler_lagrange_torque(params: ArmParams, q, qd, qdd):
    """τ from L = T - V built from mirrored joint positions only, derivatives by autograd."""

    def com_positions(q):
        phi = torch.cumsum(q + torch.tensor([l.theta_offset_rad for l in params.links], dtype=q.dtype), -1)
        base = torch.zeros(2, dtype=q.dtype)
        out = []
        for i, link in enumerate(params.links):
            u = torch.stack((-torch.cos(phi[i]), torch.sin(phi[i])))
            out.append(base + link.com * u)
            base = base + link.length_m * u
        return torch.stack(out), phi

    def lagrangian(q, qd):
        (c, phi), (cdot, phidot) = torch.func.jvp(com_positions, (q,), (qd,))
        kinetic = sum(0.5 * l.mass_kg * (cdot[i] ** 2).sum() + 0.5 * l.inertia * phidot[i] ** 2
                      for i, l in enumerate(params.links))
        potential = sum(l.mass_kg * params.gravity_m_s2 * c[i, 1] for i, l in enumerate(params.links))
        return kinetic - potential

    dl_dqd = lambda q, qd: torch.func.grad(lagrangian, argnums=1)(q, qd)
    # d/dt ∂L/∂q̇ = (∂²L/∂q̇∂q) q̇ + (∂²L/∂q̇²) q̈
    _, ddt = torch.func.jvp(dl_dqd, (q, qd), (qd, qdd))
    return ddt - torch.func.grad(lagrangian, argnums=0)(q, qd)


@pytest.mark.parametrize("params", [ArmParams(), TWO_LINK, THREE_LINK], ids=["1link", "2link", "3link"])
def test_inverse_dynamics_matches_autograd_euler_lagrange(params):
    gen = torch.Generator().manual_seed(1)
    arm = SerialArm(params)
    q, qd, qdd = _random_state(arm.n_joints, (8,), gen)
    ref = torch.stack([_euler_lagrange_torque(params, q[b], qd[b], qdd[b]) for b in range(8)])
    torch.testing.assert_close(arm.inverse_dynamics(q, qd, qdd), ref, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("params", [ArmParams(), TWO_LINK, THREE_LINK], ids=["1link", "2link", "3link"])
def test_forward_dynamics_inverts_inverse_dynamics(params):
    gen = torch.Generator().manual_seed(2)
    arm = SerialArm(params)
    q, qd, qdd = _random_state(arm.n_joints, (5, 7), gen)
    tau = arm.inverse_dynamics(q, qd, qdd)
    torch.testing.assert_close(arm.forward_dynamics(q, qd, tau), qdd, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("params", [ArmParams(), TWO_LINK, THREE_LINK], ids=["1link", "2link", "3link"])
def test_jacobian_and_tip_velocity_match_autograd(params):
    gen = torch.Generator().manual_seed(3)
    arm = SerialArm(params)
    q, qd, _ = _random_state(arm.n_joints, (6,), gen)
    jac_ref = torch.vmap(torch.func.jacrev(arm.forward_kinematics))(q)  # (6, 2, n)
    torch.testing.assert_close(arm.jacobian(q), jac_ref, rtol=1e-13, atol=1e-13)
    _, vel_ref = torch.func.jvp(arm.forward_kinematics, (q,), (qd,))
    torch.testing.assert_close(arm.tip_velocity(q, qd), vel_ref, rtol=1e-13, atol=1e-13)


def test_tip_velocity_along_paper_trajectory_matches_autograd_in_time():
    arm = SerialArm()
    t = swing_times(1e-3)
    theta_of_t = lambda t: paper_trajectory(t, 30.0)[0][..., None]
    _, theta_dot = torch.func.jvp(theta_of_t, (t,), (torch.ones_like(t),))
    _, vel_ref = torch.func.jvp(lambda t: arm.forward_kinematics(theta_of_t(t)), (t,), (torch.ones_like(t),))
    torch.testing.assert_close(theta_dot[..., 0], paper_trajectory(t, 30.0)[1], rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(arm.tip_velocity(theta_of_t(t), theta_dot), vel_ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("gravity", [0.0, G])
def test_energy_conserved_in_unforced_rollout(gravity):
    params = ArmParams(links=TWO_LINK.links, gravity_m_s2=gravity)
    arm = SerialArm(params)
    q0 = torch.tensor([0.4, -0.9], dtype=torch.float64)
    qd0 = torch.tensor([2.0, -1.0], dtype=torch.float64)
    q, qd = arm.rollout(q0, qd0, torch.zeros(400, 2, dtype=torch.float64), 2.5e-3)  # 1 s
    energy = arm.energy(q, qd)  # (T+1,)
    scale = energy.abs().max() + (arm.mass_matrix(q0) @ qd0 @ qd0)
    assert ((energy - energy[0]).abs().max() / scale) < 1e-7


def test_batch_equals_loop_exactly():
    gen = torch.Generator().manual_seed(4)
    arm = SerialArm(TWO_LINK)
    q, qd, qdd = _random_state(2, (5,), gen)
    tau = torch.randn(5, 20, 2, generator=gen, dtype=torch.float64)
    batched = (arm.inverse_dynamics(q, qd, qdd), arm.forward_dynamics(q, qd, qdd), arm.mass_matrix(q),
               arm.jacobian(q), *arm.rollout(q, qd, tau, 1e-3))
    for b in range(5):
        single = (arm.inverse_dynamics(q[b], qd[b], qdd[b]), arm.forward_dynamics(q[b], qd[b], qdd[b]),
                  arm.mass_matrix(q[b]), arm.jacobian(q[b]), *arm.rollout(q[b], qd[b], tau[b], 1e-3))
        for got, want in zip(batched, single):
            assert torch.equal(got[b], want)


def test_float32_agrees_with_float64():
    gen = torch.Generator().manual_seed(5)
    arm = SerialArm(THREE_LINK)
    q, qd, qdd = _random_state(3, (16,), gen)
    for fn in (lambda *a: arm.inverse_dynamics(*a), lambda *a: arm.forward_dynamics(*a),
               lambda q, qd, _: arm.tip_velocity(q, qd)):
        out64 = fn(q, qd, qdd)
        out32 = fn(q.float(), qd.float(), qdd.float())
        assert out32.dtype == torch.float32
        torch.testing.assert_close(out32.double(), out64, rtol=1e-4, atol=1e-4 * out64.abs().max().item())


def test_link_params_validation():
    with pytest.raises(ValueError, match="length_m"):
        LinkParams(length_m=0.0)
    with pytest.raises(ValueError, match="mass_kg"):
        LinkParams(mass_kg=float("nan"))
    with pytest.raises(ValueError, match="com_m"):
        LinkParams(com_m=0.6)
    with pytest.raises(ValueError, match="inertia_kgm2"):
        LinkParams(inertia_kgm2=-1.0)
    with pytest.raises(ValueError, match="links"):
        ArmParams(links=())
    # bounded above, so that the swing's torque (m L^2 theta'' / 3) cannot overflow a float
    with pytest.raises(ValueError, match=r"length_m must be a finite number in \(0, 1000\]"):
        LinkParams(length_m=1e308)
    with pytest.raises(ValueError, match="mass_kg"):
        LinkParams(mass_kg=1e300)
    with pytest.raises(ValueError, match="gravity_m_s2"):
        ArmParams(gravity_m_s2=1e308)
    assert LinkParams(length_m=1e3, mass_kg=1e6).length_m == 1e3
    link = LinkParams()
    assert link.com == 0.25 and link.inertia == pytest.approx(0.25 / 12)


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu():
    gen = torch.Generator().manual_seed(6)
    arm = SerialArm(TWO_LINK)
    q, qd, qdd = _random_state(2, (32,), gen)
    tau = torch.randn(32, 50, 2, generator=gen, dtype=torch.float64)
    cpu = (arm.inverse_dynamics(q, qd, qdd), arm.forward_dynamics(q, qd, qdd), *arm.rollout(q, qd, tau, 1e-3))
    dev = [x.cuda() for x in (q, qd, qdd, tau)]
    gpu = (arm.inverse_dynamics(*dev[:3]), arm.forward_dynamics(*dev[:3]), *arm.rollout(dev[0], dev[1], dev[3], 1e-3))
    for c, g in zip(cpu, gpu):
        assert g.device.type == "cuda"
        torch.testing.assert_close(g.cpu(), c, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("params", [ArmParams(), TWO_LINK, THREE_LINK], ids=["1link", "2link", "3link"])
def test_tip_state_is_forward_kinematics_and_tip_velocity_bit_for_bit(params, dtype):
    """The throw's one-pass tip state equals the two methods it stands in for, bit for bit."""
    gen = torch.Generator().manual_seed(5)
    arm = SerialArm(params)
    for batch in ((1,), (37,), (3, 4)):
        q, qd, _ = _random_state(arm.n_joints, batch, gen, dtype)
        position, velocity = arm.tip_state(q, qd)
        assert torch.equal(position, arm.forward_kinematics(q)) and torch.equal(velocity, arm.tip_velocity(q, qd))
        assert position.dtype == velocity.dtype == dtype
