"""Time simulation (pcm.solver.dynamics): checked against the statics, the natural modes, the
order of the time scheme and the energy balance.

Designs: a single clamped-clamped leg under a small platform (a cantilever with a tip
mass, fast) and the prototype with a 0.1 kg platform. Excitation: a smooth platform
load pulse sin^2(pi t / T) that ends at T, after which the motion is free.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.solver import dynamics
from pcm.model.design import Design, Leg
from pcm.solver.modes import modes
from pcm.model.rod import Rod

pytestmark = pytest.mark.xdist_group("dynamics")


def one_leg(viscosity=0.0):
    """A 1 mm steel wire, 250 mm long, clamped to the base and to a 20 g platform."""
    rod = Rod(diameter=1e-3, youngs_modulus=200e9, poisson_ratio=0.3, density=8000.0,
              viscosity=viscosity)
    leg = Leg(base=np.zeros(3), platform=np.zeros(3), rod=rod, base_joint="clamped",
              platform_joint="clamped")
    return Design(name="one leg", legs=(leg,), platform_mass=0.02,
                  platform_inertia=np.diag([2e-6, 2e-6, 4e-6]))


def heavy_prototype(**rod):
    d = pcm.load_design()
    if rod:
        legs = tuple(dataclasses.replace(leg, rod=dataclasses.replace(leg.rod, **rod))
                     for leg in d.legs)
        d = dataclasses.replace(d, legs=legs)
    return dataclasses.replace(d, platform_mass=0.1,
                               platform_inertia=np.diag([1e-4, 1e-4, 2e-4]))


def pulse(amplitude, T):
    a = np.asarray(amplitude, dtype=float)
    return lambda t: a * np.sin(np.pi * t / T) ** 2 if t < T else np.zeros(6)


def test_second_order_in_time():
    """Halving dt divides the error at a fixed time by 4 for a second-order scheme:
    successive differences of the platform position at t = 0.3 s shrink by 2^p with p
    the order. Trapezoidal (alpha = -0.5): p within 0.15 of 2 (measured 1.98); BDF2
    (alpha = 0), whose error constants of different modes mix at these steps: p in
    [1.7, 2.4] (measured 2.37; first order would give 1, third 3)."""
    d = one_leg()
    load = pulse([0.05, 0.02, 0, 0, 0, 0], 0.1)
    for alpha, (lo, hi) in ((-0.5, (1.85, 2.15)), (0.0, (1.7, 2.4))):
        steps = dynamics.grid_steps(d, [0.25], 1 / 800, alpha)  # one grid for all dt
        x = [dynamics.simulate(d, [0.25], dt, 0.3, load=load, alpha=alpha,
                               steps=steps).position[-1] for dt in (1 / 200, 1 / 400, 1 / 800)]
        p = np.log2(np.linalg.norm(x[0] - x[1]) / np.linalg.norm(x[1] - x[2]))
        assert lo <= p <= hi, (alpha, p)


def test_trapezoidal_rule_keeps_energy():
    """With alpha = -0.5 and no damping the total energy of the free motion (1,000 steps
    after the pulse) stays within 1e-4 of itself (the issue's bound), and within 1e-6
    of the vibration's own energy (E - E at rest, here all of it: measured 1.9e-7)."""
    d = one_leg()
    dt, T = 1 / 400, 0.05
    sim = dynamics.simulate(d, [0.25], dt, T + 1000 * dt, load=pulse([0.05, 0.02, 0, 0, 0,
                                                                      0], T), alpha=-0.5)
    assert sim.completed, sim.message
    k = int(np.ceil(T / dt)) + 1
    E = sim.energy[k:]
    assert E.size >= 1000
    drift = E.max() - E.min()
    assert drift <= 1e-4 * abs(E.mean())
    assert drift <= 1e-6 * (E.mean() - sim.energy[0])


def test_damping_makes_energy_decrease():
    """Kelvin-Voigt damping: after the pulse the energy decreases at every step (to
    round-off) and by a large factor over a second."""
    d = one_leg(viscosity=5e9)
    dt, T = 1 / 400, 0.05
    sim = dynamics.simulate(d, [0.25], dt, 1.0, load=pulse([0.05, 0.02, 0, 0, 0, 0], T),
                            alpha=-0.5)
    assert sim.completed, sim.message
    k = int(np.ceil(T / dt)) + 1
    E = sim.energy[k:] - sim.energy[0]
    assert np.all(np.diff(E) <= 1e-12 * sim.energy[0])
    assert E[-1] < 0.05 * E[0]


def test_damped_motion_settles_to_forward_kinematics():
    """Static limit: the prototype released from a 0.2 N side load, lengths held, with
    damping, comes to rest at pcm fk's equilibrium without load: within 1e-6 mm of the
    statics solved on the same grid (RK4, same steps: a different kernel), and within
    1e-3 mm of the default statics (RK6, 20 steps)."""
    d = heavy_prototype(viscosity=5e8)
    L = d.nominal_lengths
    release = lambda t: np.array([0.2, 0.1, 0, 0, 0, 0]) * (0.0 if t > 0 else 1.0)
    sim = dynamics.simulate(d, L, 1 / 240, 1.5, load=release, alpha=0.0, steps=24)
    assert sim.completed, sim.message
    assert np.linalg.norm(sim.position[0] - sim.position[-1]) > 1e-4  # it moved
    same_grid = d.forward(L, steps=24, scheme="rk4")
    default = d.forward(L)
    assert np.abs(sim.position[-1] - same_grid.position).max() * 1e3 < 1e-6
    assert np.abs(np.degrees(sim.rotvec[-1] - same_grid.rotvec)).max() < 1e-6
    assert np.abs(sim.position[-1] - default.position).max() * 1e3 < 1e-3
    assert np.abs(sim.tensions[-1] - same_grid.tensions).max() < 1e-6


def _peak(signal, dt, near):
    """Frequency (Hz) of the largest spectral peak within 10% of ``near`` (Hann window,
    zero padding to 64x)."""
    x = signal - signal.mean()
    nfft = 64 * x.size
    A = np.abs(np.fft.rfft(x * np.hanning(x.size), nfft))
    f = np.fft.rfftfreq(nfft, dt)
    band = np.abs(f - near) <= 0.1 * near
    return float(f[band][np.argmax(A[band])])


def test_simulated_vibration_has_the_modes_frequencies():
    """Free vibration of the prototype with a 0.1 kg platform after a pulse: the spectral
    peaks of the platform's x and rz are pcm.solver.modes' two lowest frequencies (sway 15.96
    Hz, twist 32.74 Hz), within 1% for the sway (the trapezoidal rule shifts it by
    0.36% at dt = 1/480 s), and within 0.2% of the shift the trapezoidal rule makes,
    omega -> (2 / dt) atan(omega dt / 2), for both."""
    d = heavy_prototype()
    f = modes(d.forward(d.nominal_lengths), count=3).frequencies_Hz
    sway, twist = f[0], f[2]
    dt, T = 1 / 480, 0.03
    sim = dynamics.simulate(d, d.nominal_lengths, dt, 1.0, alpha=-0.5,
                            load=pulse([0.1, 0.05, 0.1, 0.001, 0.002, 0.005], T))
    assert sim.completed, sim.message
    k = int(np.ceil(T / dt)) + 1
    warped = lambda fr: 2 / dt * np.arctan(np.pi * fr * dt) / (2 * np.pi)
    got_sway = _peak(sim.position[k:, 0], dt, sway)
    got_twist = _peak(sim.rotvec[k:, 2], dt, twist)
    assert abs(got_sway / sway - 1) < 0.01
    assert abs(got_sway / warped(sway) - 1) < 0.002
    assert abs(got_twist / warped(twist) - 1) < 0.002


def test_rest_stays_at_rest():
    """An equilibrium with held inputs does not move: the stage values are the history
    (at every stage of the rod integration), so nothing is created from round-off."""
    d = heavy_prototype()
    sim = dynamics.simulate(d, d.nominal_lengths, 1 / 120, 0.1)
    assert np.abs(sim.position - sim.position[0]).max() < 1e-12
    assert np.abs(sim.velocity).max() < 1e-9


def test_table_and_input_errors():
    t = dynamics.Table([0.0, 1.0], [[1.0, 2.0], [3.0, 6.0]])
    assert np.allclose(t(0.5), [2.0, 4.0]) and np.allclose(t(2.0), [3.0, 6.0])
    times = np.array([-0.5, 0.0, 0.25, 1.0, 1.7])
    assert np.array_equal(t.sample(times), np.array([t(x) for x in times]))
    with pytest.raises(ValueError, match=r"lengths at t = 0.02 s: expected 1 finite"):
        dynamics.simulate(one_leg(), lambda t: [np.nan if t > 0.015 else 0.25], 0.01, 0.1)
    with pytest.raises(ValueError, match="increasing"):
        dynamics.Table([0.0, 0.0], [[1.0], [2.0]])
    d = one_leg()
    with pytest.raises(ValueError, match="alpha"):
        dynamics.simulate(d, [0.25], 0.01, 0.1, alpha=0.3)
    with pytest.raises(ValueError, match="dt"):
        dynamics.simulate(d, [0.25], 0.0, 0.1)
    with pytest.raises(ValueError, match="steps"):
        dynamics.simulate(d, [0.25], 0.01, 0.1, steps=15)
    with pytest.raises(ValueError, match="duration"):
        dynamics.simulate(d, lambda t: [0.25], 0.01)
    no_density = dataclasses.replace(d, legs=(dataclasses.replace(
        d.legs[0], rod=dataclasses.replace(d.legs[0].rod, density=0.0)),))
    with pytest.raises(ValueError, match="density"):
        dynamics.simulate(no_density, [0.25], 0.01, 0.1)


def test_the_extrapolation_restarts_only_at_corners_of_the_inputs():
    """A ramp that stops (piecewise linear, sampled every 0.1 s) turns its one corner at
    t = 1 s, so the step to t = 1.1 s is flagged, and no other; a sine sampled 100 times
    a period, smooth, has none."""
    dt = 0.1
    times = np.arange(21) * dt
    ramp = dynamics.Table([0.0, 1.0, 2.0], [[0.0], [1.0], [1.0]]).sample(times)
    assert np.flatnonzero(dynamics._corners(ramp)).tolist() == [11]
    sine = np.sin(2 * np.pi * np.arange(300) / 100.0)[:, None]
    assert not dynamics._corners(sine).any()
    assert not dynamics._corners(np.ones((5, 2))).any()  # held inputs: no rate at all


def test_lengths_for_poses_are_inverse_kinematics():
    """pcm.analysis.motion.lengths_for_poses: at every time step the lengths that hold the pose
    the table gives there; checked against a fresh inverse solve at one step (within
    the tracker's tolerance, 1e-6 mm)."""
    from pcm.analysis.motion import lengths_for_poses
    d = pcm.load_design()
    poses = dynamics.Table([0.0, 1.0], [[0, 0, 0.4, 0, 0, 0], [0.02, 0, 0.41, 0, 0.05, 0]])
    tab = lengths_for_poses(d, poses, 0.1)
    assert np.allclose(tab.times, np.arange(11) * 0.1)
    p = poses(0.7)
    ref = d.inverse(p[:3], p[3:]).check()
    assert np.abs(tab(0.7) - ref.lengths).max() * 1e3 < 1e-6


TILL = Path(__file__).resolve().parents[1] / "examples" / "dynamics" / "till_dynamics.toml"


def test_cli_simulate_writes_json_csv_and_figure(tmp_path, capsys):
    """pcm simulate: lengths against time and a platform push from files; the JSON has
    one entry per frame in mm, degrees and N, starts at the static equilibrium (pcm fk
    of the first lengths, within the grids' difference 1e-4 mm), and the CSV and PNG are
    written."""
    import json

    from pcm.app.cli import main
    from pcm.io import read_csv
    d = pcm.load_design(TILL)
    L0 = d.inverse([0, 0, 0.5]).check().lengths * 1e3
    (tmp_path / "L.csv").write_text("time_s," + ",".join(f"L{i + 1}_mm" for i in range(6))
                                    + "\n0," + ",".join(f"{v:.6f}" for v in L0) + "\n")
    (tmp_path / "F.csv").write_text("time_s,fx_N,fy_N,fz_N,mx_Nmm,my_Nmm,mz_Nmm\n"
                                    "0,0,0,0,0,0,0\n0.05,0.5,0,0,0,0,0\n0.1,0,0,0,0,0,0\n")
    code = main(["simulate", "--design", str(TILL), "--lengths-file", str(tmp_path / "L.csv"),
                 "--force-file", str(tmp_path / "F.csv"), "--dt", "0.01", "--duration", "0.2",
                 "--json", "--csv", str(tmp_path / "s.csv"), "--out", str(tmp_path / "s.png")])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["completed"] is True
    assert len(out["times_s"]) == 21 and out["times_s"][-1] == pytest.approx(0.2)
    fk = d.forward(L0 * 1e-3)
    assert np.abs(np.array(out["position_mm"][0]) - fk.position * 1e3).max() < 1e-4
    assert np.array(out["position_mm"])[:, 0].max() > 0.01  # the push moved it along +x
    assert len(out["tensions_N"][0]) == 6 and len(out["flags"]) == 21
    rows = read_csv(tmp_path / "s.csv", ["time_s", "x_mm", "T1_N"])
    assert rows.shape == (21, 3) and (tmp_path / "s.png").stat().st_size > 10_000


def test_cli_simulate_bad_inputs(tmp_path, capsys):
    from pcm.app.cli import main
    (tmp_path / "L.csv").write_text("time_s,L1_mm\n0,400\n")
    args = ["simulate", "--design", str(TILL), "--dt", "0.01"]
    assert main(args + ["--lengths-file", str(tmp_path / "L.csv")]) == 2
    assert "missing column" in capsys.readouterr().err
    assert main(args + ["--lengths-file", str(tmp_path / "none.csv")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main(args + ["--poses-file", str(tmp_path / "L.csv"), "--steps", "7"]) == 2
    assert "--steps" in capsys.readouterr().err


def test_cli_modes_json(capsys):
    """pcm modes: the frequencies of pcm.solver.modes at the FK equilibrium, ascending, with a
    platform motion per mode, and the equilibrium's verdicts."""
    import json

    from pcm.app.cli import main
    d = pcm.load_design(TILL)
    L = d.inverse([0, 0, 0.5]).check().lengths
    code = main(["modes", "--design", str(TILL), "--lengths", *[f"{v * 1e3:.6f}" for v in L],
                 "--count", "3", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    ref = modes(d.forward(L), count=3).frequencies_Hz
    # lengths passed with 1e-6 mm and the JSON rounded to 10 digits: 1e-8 relative
    assert out["frequencies_Hz"] == pytest.approx(ref.tolist(), rel=1e-8)
    assert np.all(np.diff(out["frequencies_Hz"]) >= 0)
    assert len(out["platform_mode_mm_deg"]) == 3 and out["equilibrium"]["stable"] is True


def test_frame_flags_find_contact_on_the_full_polylines():
    """verdicts.frame_flags (each frame's verdicts): the coarse gap check never hides a
    contact the full polylines show. The prototype's rods at the nominal FK: no flag;
    leg 2's centreline moved to 0.9 diameters beside leg 1's: rod_contact; moved to 1.1
    diameters: none (the coarse check is within its margin there, so the full polylines
    decide)."""
    from pcm.solver.verdicts import Flag, frame_flags
    d = pcm.load_design()
    sol = d.forward(d.nominal_lengths).check()
    c = np.array([st["p"] for st in sol.rod_states()])
    assert frame_flags(d, c, sol.position, sol.R) == ()
    dia = d.legs[0].rod.diameter
    side = np.cross(c[0, -1] - c[0, 0], [0, 0, 1.0])
    side /= np.linalg.norm(side)
    for gap, flagged in ((0.9, True), (1.1, False)):
        moved = c.copy()
        moved[1] = c[0] + gap * dia * side
        got = frame_flags(d, moved, sol.position, sol.R)
        assert (Flag.ROD_CONTACT in got) == flagged, (gap, got)


@pytest.mark.parametrize("base, tip", [("clamped", "spherical"), ("spherical", "clamped")])
def test_every_joint_type_settles_to_forward_kinematics(base, tip):
    """The static limit with the other joints (the prototype test above has torsion-free
    bases and clamped tips): examples/designs/spherical.toml's pattern with a 50 g
    platform, damped, released from a side load, settles to pcm fk on the same grid
    within 1e-6 mm (measured 7e-11 mm after 1.5 s)."""
    d = pcm.load_design(Path(__file__).resolve().parents[1] / "examples" / "designs"
                        / "spherical.toml")
    legs = tuple(dataclasses.replace(leg, base_joint=base, platform_joint=tip,
                                     rod=dataclasses.replace(leg.rod, viscosity=5e8))
                 for leg in d.legs)
    d = dataclasses.replace(d, legs=legs, platform_mass=0.05,
                            platform_inertia=np.diag([2e-5, 2e-5, 4e-5]))
    L = d.nominal_lengths
    release = lambda t: np.array([0.05, 0.03, 0, 0, 0, 0]) * (0.0 if t > 0 else 1.0)
    sim = dynamics.simulate(d, L, 1 / 240, 1.5, load=release, alpha=0.0, steps=24)
    assert sim.completed, sim.message
    assert np.linalg.norm(sim.position[0] - sim.position[-1]) > 1e-4
    fk = d.forward(L, steps=24, scheme="rk4")
    assert np.abs(sim.position[-1] - fk.position).max() * 1e3 < 1e-6
    assert np.abs(np.degrees(sim.rotvec[-1] - fk.rotvec)).max() < 1e-6


def test_a_step_that_fails_stops_the_run_and_keeps_the_frames(tmp_path, capsys):
    """A time step far below what single shooting can take on this wire (k L = 28): the
    run stops at the first step with the time, the residual and the reason in its
    message, keeps the frame before it, and the CLI still writes it and exits 1."""
    import json

    from pcm.app.cli import main
    d = one_leg()
    sim = dynamics.simulate(d, [0.25], 1e-4, 0.01, load=pulse([0.05, 0, 0, 0, 0, 0], 0.005))
    assert not sim.completed and len(sim.times) >= 1
    assert "did not converge" in sim.message and "k L = 28" in sim.message, sim.message
    (tmp_path / "one.toml").write_text(
        'name = "one"\n[rod]\ndiameter_mm = 1.0\nyoungs_modulus_GPa = 200\n'
        'poisson_ratio = 0.3\ndensity_kg_m3 = 8000\n[platform]\nmass_kg = 0.02\n'
        'inertia_kg_m2 = [2e-6, 2e-6, 4e-6]\n[[leg]]\nbase_mm = [0, 0, 0]\n'
        'platform_mm = [0, 0, 0]\nbase_joint = "clamped"\nplatform_joint = "clamped"\n')
    (tmp_path / "L.csv").write_text("time_s,L1_mm\n0,250\n")
    (tmp_path / "F.csv").write_text("time_s,fx_N,fy_N,fz_N,mx_Nmm,my_Nmm,mz_Nmm\n"
                                    "0,0,0,0,0,0,0\n0.0025,0.05,0,0,0,0,0\n0.005,0,0,0,0,0,0\n")
    code = main(["simulate", "--design", str(tmp_path / "one.toml"), "--lengths-file",
                 str(tmp_path / "L.csv"), "--force-file", str(tmp_path / "F.csv"), "--dt",
                 "1e-4", "--duration", "0.01", "--json", "--csv", str(tmp_path / "s.csv")])
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert code == 1 and out["completed"] is False and len(out["times_s"]) >= 1
    assert "did not converge" in cap.err and (tmp_path / "s.csv").exists()


def test_air_drag_takes_the_energy_its_force_does_work_on():
    """Air drag ([rod] drag_coefficient): with the trapezoidal rule (which keeps energy
    otherwise) the energy lost in each step of the free motion equals the drag's work
    over it, dt (P_k + P_k-1) / 2 with P = int c |v_n|^3 ds from the rods' velocities
    (an independent quadrature), within 1e-3 (measured 1.3e-4); and it never rises."""
    from pcm.engine.kernels import dynamics as kd
    from pcm.engine import packing
    d = one_leg()
    leg = d.legs[0]
    d = dataclasses.replace(d, legs=(dataclasses.replace(
        leg, rod=dataclasses.replace(leg.rod, drag_coefficient=2000.0)),))
    dt, T = 1 / 400, 0.05
    load = pulse([0.05, 0.02, 0, 0, 0, 0], T)
    steps = dynamics.grid_steps(d, [0.25], dt, -0.5)
    st = dynamics._Stepper(d, np.array([0.25]), load(0.0), steps, -0.5, dt)
    c = packing.leg_damping(d)[0, -1]
    assert c == pytest.approx(0.5 * 1.204 * 2000.0 * 1e-3)
    weights = np.tile(kd.STAGE_B, steps) * 0.25 / steps
    E, P = [st.energy()], [0.0]
    for i in range(1, 300):
        assert st.step(np.array([0.25]), load(i * dt))[3]
        E.append(st.energy())
        q = st.Z[0][:, 6:9]
        P.append(float(weights @ (c * np.hypot(q[:, 0], q[:, 1]) ** 3)))
    E, P = np.array(E), np.array(P)
    k = int(np.ceil(T / dt)) + 2
    lost = np.diff(E)[k:]
    work = -dt * (P[k:-1] + P[k + 1:]) / 2
    assert np.abs(lost - work).max() <= 1e-3 * np.abs(work).max()
    assert np.all(lost < 0.0)
