"""Force sensing (pcm.sense): a wrench applied with forward kinematics is recovered from
the lengths and tensions it produced, and the reported covariance is the spread that
Gaussian measurement noise really gives.

Tolerances and their sources: recovery to 1e-6 relative is the issue's requirement; the
floor below it is the forward solves' tolerance (1e-10 of the force scale EI / l^2,
2e-11 N on the prototype) times the conditioning of dT/dW (singular values 0.39 to 3.6:
about 1e-10). Noise: over N = 200 samples the mean error must lie within three standard
errors (sd / sqrt(N)) of zero, and the empirical standard deviation within 20% of the
reported one (its own sampling error is 1 / sqrt(2 N) = 5%, so 20% is four of those).
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.analysis.sensing import sense, sense_rows, wrench_maps
from pcm.app.cli import main
from pcm.model.design import design_from_dict
from pcm.model.limits import ParameterError

ROOT = Path(__file__).resolve().parents[1]
TRIPOD = ROOT / "examples" / "designs" / "tripod.toml"
L_BENT = np.array([406.0, 406.0, 426.0, 406.0, 406.0, 426.0]) * 1e-3
W_TRUE = np.array([0.3, -0.2, -1.0, 5e-3, -3e-3, 2e-3])       # N, N m
RP = 0.087                                                     # prototype r_p (m)


def _scaled_error(w, w_true, rp):
    """max |w - w_true| over |w_true|, moments per r_p (so N and N m compare)."""
    s = np.r_[1.0, 1.0, 1.0, 1 / rp, 1 / rp, 1 / rp]
    return np.abs((w - w_true) * s).max() / np.linalg.norm(w_true * s)


@pytest.fixture(scope="module")
def robot():
    return pcm.load_design()


@pytest.fixture(scope="module")
def tripod():
    """tripod.toml's geometry with clamped bases and spherical (ball) platform joints: the
    tips carry no moment, a clamped base fixes each rod's spin (as examples/designs/
    spherical.toml does for six legs); its [nominal] is the clamped-tip one, so dropped."""
    text = TRIPOD.read_text().replace('base_joint = "torsion-free"', 'base_joint = "clamped"')
    text = text.replace('platform_joint = "clamped"', 'platform_joint = "spherical"')
    text = re.sub(r"\[nominal\].*?\n\n", "", text, flags=re.S)
    return design_from_dict(tomllib.loads(text), source="test")


@pytest.fixture(scope="module")
def loaded(robot):
    """The prototype under W_TRUE at L_BENT: an independent forward solve."""
    return pcm.forward(robot, L_BENT, force=W_TRUE[:3], moment=W_TRUE[3:]).check()


@pytest.mark.parametrize("lengths_mm, w", [
    ((406.0, 406.0, 426.0, 406.0, 406.0, 426.0), W_TRUE),
    ((396.0, 416.0, 406.0, 386.0, 420.0, 406.0), np.array([-0.5, 0.4, 0.8, -20e-3, 10e-3, 15e-3])),
])
def test_the_prototype_recovers_a_known_wrench(robot, lengths_mm, w):
    L = np.array(lengths_mm) * 1e-3
    ref = pcm.forward(robot, L, force=w[:3], moment=w[3:]).check()
    s = sense(robot, L, ref.tensions)
    assert s.converged and not s.unobservable, s.message
    assert _scaled_error(s.wrench, w, RP) < 1e-6
    assert np.abs(s.solution.position - ref.position).max() < 1e-9    # m
    assert np.abs(s.solution.rotvec - ref.rotvec).max() < 1e-9        # rad
    assert s.solution.stable and s.solution.on_branch and not s.flags
    assert np.abs(s.residual).max() < 1e-8                            # N
    assert s.singular_values.shape == (6,) and s.singular_values.min() > 0.1


def _wrench_differences(design, L, w, guess, h=1e-4):
    """dT/dW (n, 6) by central differences of forward solves at lengths L (m), each
    wrench component of w moved by +-h (N or N m), warm-started from ``guess``."""
    out = np.zeros((len(L), 6))
    for k in range(6):
        t = []
        for step in (h, -h):
            wk = np.array(w, dtype=float)
            wk[k] += step
            t.append(pcm.forward(design, L, force=wk[:3], moment=wk[3:], guess=guess).tensions)
        out[:, k] = (t[0] - t[1]) / (2 * h)
    return out


def test_exact_sensitivities_match_finite_differences(robot, loaded):
    """A = dT/dW and B = dT/dL (wrench held) against central differences of forward solves
    (step 1e-4 N or N m, 1e-6 m: truncation 1e-8 relative, the solves' noise below)."""
    A, B, PW, PL = wrench_maps(loaded)
    w = np.r_[loaded.force, loaded.moment]
    Afd = _wrench_differences(robot, L_BENT, w, loaded)
    Bfd = np.zeros_like(B)
    for k in range(6):
        t = []
        for h in (1e-6, -1e-6):
            Lk = L_BENT.copy()
            Lk[k] += h
            t.append(pcm.forward(robot, Lk, force=w[:3], moment=w[3:], guess=loaded).tensions)
        Bfd[:, k] = (t[0] - t[1]) / 2e-6
    assert np.abs(A - Afd).max() < 1e-6 * np.abs(A).max()
    assert np.abs(B - Bfd).max() < 1e-6 * np.abs(B).max()


def test_spherical_bases_tension_gradient(robot):
    """A spherical base tilts its tangent, so the tension n(0) . t depends on the tilt
    unknowns: dT/dW of the prototype pattern with spherical bases and clamped tips
    against central differences."""
    text = (ROOT / "examples" / "designs" / "spherical.toml").read_text()
    text = text.replace('base_joint = "clamped"', 'base_joint = "spherical"')
    text = text.replace('platform_joint = "spherical"', 'platform_joint = "clamped"')
    text = re.sub(r"\[nominal\].*?\n\n", "", text, flags=re.S)
    d = design_from_dict(tomllib.loads(text), source="test")
    L = np.array([405.0, 405.0, 415.0, 400.0, 405.0, 410.0]) * 1e-3
    w = np.array([0.1, -0.1, -0.5, 2e-3, 0.0, 1e-3])
    sol = pcm.forward(d, L, force=w[:3], moment=w[3:]).check()
    A = wrench_maps(sol)[0]
    Afd = _wrench_differences(d, L, w, sol)
    assert np.abs(A - Afd).max() < 1e-6 * np.abs(A).max()
    s = sense(d, L, sol.tensions)
    assert s.converged and _scaled_error(s.wrench, w, 0.087) < 1e-6


def test_a_spherical_tripod_recovers_the_force_with_the_moments_held(tripod):
    L = np.array([250.958, 252.0, 249.0]) * 1e-3
    rp = 0.040
    f = np.array([0.05, -0.03, -0.4])
    ref = pcm.forward(tripod, L, force=f).check()
    s = sense(tripod, L, ref.tensions, held={"MX": 0.0, "MY": 0.0, "MZ": 0.0})
    assert s.converged and s.held == (3, 4, 5) and not s.unobservable
    assert _scaled_error(s.wrench, np.r_[f, 0, 0, 0], rp) < 1e-6
    # a moment too, with FX FY MZ stated: FZ MX MY sensed
    w = np.array([0.05, -0.03, -0.4, 3e-3, -2e-3, 1e-3])
    ref = pcm.forward(tripod, L, force=w[:3], moment=w[3:]).check()
    s = sense(tripod, L, ref.tensions, held={"fx": w[0], "fy": w[1], "mz": w[5]})
    assert s.converged and _scaled_error(s.wrench, w, rp) < 1e-6
    assert np.abs(s.solution.position - ref.position).max() < 1e-9


def test_three_legs_report_what_they_cannot_see(tripod):
    """Without held components three tensions fix only a 3-D subspace of wrenches: the
    components that touch the null space are NaN and named, never zero; FZ (the sum of
    the tensions) is still found."""
    L = np.array([250.958, 252.0, 249.0]) * 1e-3
    f = np.array([0.05, -0.03, -0.4])
    ref = pcm.forward(tripod, L, force=f).check()
    s = sense(tripod, L, ref.tensions, sigma_force=0.01)
    assert s.converged
    assert s.unobservable == ("FX", "FY", "MX", "MY", "MZ")
    assert abs(s.wrench[2] - f[2]) < 1e-6 * np.linalg.norm(f)
    assert np.isnan(s.wrench[[0, 1, 3, 4, 5]]).all() and np.isnan(s.std[[0, 1, 3, 4, 5]]).all()
    assert s.null.shape == (6, 3) and s.singular_values.shape == (3,)
    # FZ alone: the three tensions sum to it, so its std is sqrt(3) sigma
    assert s.std[2] == pytest.approx(np.sqrt(3) * 0.01, rel=1e-3)
    d = s.to_dict()
    assert d["force_N"][0] is None and d["unobservable"] == list(s.unobservable)
    assert d["position_mm"] == [None] * 3     # the unobservable components move the pose


def test_eight_legs_least_squares(robot):
    """More legs than wrench components: Gauss-Newton on consistent measurements finds the
    applied wrench (the floor: the redundant design's self-stress, which a solve fixes to
    about tol * EA, gives a 5e-9 N residual here)."""
    d = pcm.load_design(ROOT / "examples" / "designs" / "octo.toml")
    w = np.array([0.1, -0.1, -0.5, 3e-3, -2e-3, 1e-3])
    ref = pcm.forward(d, d.nominal_lengths, force=w[:3], moment=w[3:]).check()
    s = sense(d, d.nominal_lengths, ref.tensions, sigma_force=0.01)
    assert s.converged and not s.unobservable and s.singular_values.shape == (6,)
    rp = float(np.linalg.norm(d.platform_points - d.platform_points.mean(0), axis=1).max())
    assert _scaled_error(s.wrench, w, rp) < 1e-6


@pytest.fixture(scope="module")
def samples(robot, loaded):
    """200 samples of the prototype under W_TRUE, force noise per leg (N)."""
    sigma = np.array([0.01, 0.02, 0.01, 0.015, 0.01, 0.02])
    rng = np.random.default_rng(35)
    T = loaded.tensions + rng.normal(size=(200, 6)) * sigma
    rows = sense_rows(robot, np.tile(L_BENT, (200, 1)), T, sigma_force=sigma)
    return sigma, rows


def _statistics(rows, w_true, reference):
    W = np.array([s.wrench for s in rows.samples])
    err = W - w_true
    sd = err.std(axis=0, ddof=1)
    return err.mean(axis=0), sd, sd / reference.std


def test_force_noise_gives_the_reported_spread(robot, samples):
    sigma, rows = samples
    assert rows.converged.all()
    ref = sense(robot, L_BENT, pcm.forward(robot, L_BENT, force=W_TRUE[:3],
                                           moment=W_TRUE[3:]).tensions, sigma_force=sigma)
    mean, sd, ratio = _statistics(rows, W_TRUE, ref)
    assert (np.abs(mean) <= 3 * sd / np.sqrt(200)).all(), mean / (sd / np.sqrt(200))
    assert (np.abs(ratio - 1) <= 0.2).all(), ratio
    # the covariance is symmetric, its diagonal the std squared
    C = ref.covariance
    assert np.allclose(C, C.T, rtol=0, atol=1e-12 * np.abs(C).max())
    assert np.allclose(np.sqrt(np.diag(C)), ref.std)


def test_length_noise_gives_the_reported_spread(robot, loaded):
    """Lengths measured with 0.01 mm noise, forces exact: the spread comes through
    B = dT/dL; every sample continues from the last (rows with different lengths)."""
    rng = np.random.default_rng(36)
    L = L_BENT + rng.normal(size=(200, 6)) * 1e-5
    rows = sense_rows(robot, L, np.tile(loaded.tensions, (200, 1)), sigma_length=1e-5)
    assert rows.converged.all()
    ref = sense(robot, L_BENT, loaded.tensions, sigma_length=1e-5)
    mean, sd, ratio = _statistics(rows, W_TRUE, ref)
    # FZ is the sum of the tensions along the vertical hole axes whatever the lengths:
    # reported and found exact (to rounding)
    assert ref.std[2] < 1e-12 and sd[2] < 1e-12
    k = [0, 1, 3, 4, 5]
    assert (np.abs(mean[k]) <= 3 * sd[k] / np.sqrt(200)).all(), mean / (sd / np.sqrt(200))
    assert (np.abs(ratio[k] - 1) <= 0.2).all(), ratio


def test_bad_parameters_name_themselves(robot, loaded):
    T = loaded.tensions
    for kw, param in ((dict(lengths=L_BENT[:5]), "lengths"),
                      (dict(forces=np.r_[T[:5], np.nan]), "forces"),
                      (dict(sigma_force=-1.0), "sigma_force"),
                      (dict(sigma_length=[1e-5, 1e-5]), "sigma_length"),
                      (dict(held={"QX": 0.0}), "held")):
        args = dict(lengths=L_BENT, forces=T) | kw
        with pytest.raises(ParameterError) as e:
            sense(robot, args.pop("lengths"), args.pop("forces"), **args)
        assert e.value.param == param


def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_the_cli_recovers_what_pcm_fk_applied(tmp_path):
    """pcm fk --force --moment, then pcm sense on its lengths and tensions (JSON, 10
    significant digits: the floor is then about 1e-9 relative)."""
    L = ["396", "416", "406", "386", "420", "406"]
    code, out, _ = _cli(["fk", "--lengths", *L, "--force", "-0.5", "0.4", "0.8", "--moment",
                         "-20", "10", "15", "--json"])
    assert code == 0
    T = [str(t) for t in json.loads(out)["tensions_N"]]
    code, out, err = _cli(["sense", "--lengths", *L, "--forces", *T, "--sigma-force", "0.01",
                           "--json"])
    assert code == 0, err
    d = json.loads(out)
    assert d["schema"] == "pcm.sense/1"
    w = np.r_[d["force_N"], np.array(d["moment_Nmm"]) * 1e-3]
    assert _scaled_error(w, np.array([-0.5, 0.4, 0.8, -20e-3, 10e-3, 15e-3]), RP) < 1e-6
    assert np.shape(d["covariance"]) == (6, 6) and len(d["singular_values"]) == 6
    assert d["weakest_direction"] and d["stable"] and d["on_branch"]
    assert set(d["std"]) == {"force_N", "moment_Nmm", "position_mm", "rotation_deg"}
    # the same sample twice from a file, and its table
    f = tmp_path / "s.csv"
    f.write_text(",".join([f"L{i}_mm" for i in range(1, 7)] + [f"T{i}_N" for i in range(1, 7)])
                 + "\n" + (",".join(L + T) + "\n") * 2)
    code, out, err = _cli(["sense", "--file", str(f), "--csv", str(tmp_path / "o.csv"),
                           "--json"])
    assert code == 0, err
    d = json.loads(out)
    assert d["schema"] == "pcm.sense.file/1" and len(d["samples"]) == 2
    head = (tmp_path / "o.csv").read_text().splitlines()[0].split(",")
    assert head[1:13] == ["FX_N", "FY_N", "FZ_N", "MX_Nmm", "MY_Nmm", "MZ_Nmm", "sd_FX_N",
                          "sd_FY_N", "sd_FZ_N", "sd_MX_Nmm", "sd_MY_Nmm", "sd_MZ_Nmm"]
    assert len((tmp_path / "o.csv").read_text().splitlines()) == 3


def test_the_cli_refuses_bad_input(tmp_path):
    six = ["406"] * 6
    head = ",".join([f"L{i}_mm" for i in range(1, 7)] + [f"T{i}_N" for i in range(1, 7)])
    short = tmp_path / "short.csv"
    short.write_text(head.rsplit(",", 1)[0] + "\n" + ",".join(six + ["-0.1"] * 5) + "\n")
    nan = tmp_path / "nan.csv"
    nan.write_text(head + "\n" + ",".join(six + ["-0.1"] * 5 + ["nan"]) + "\n")
    cases = {
        "--forces: the design 'prototype' has 6 legs, got 5": ["--lengths", *six, "--forces",
                                                              *["-0.1"] * 5],
        "--forces: values must be finite": ["--lengths", *six, "--forces", *["-0.1"] * 5,
                                            "nan"],
        "--lengths needs --forces": ["--lengths", *six],
        "missing column(s) T6_N": ["--file", str(short)],
        "column T6_N: expected a finite number": ["--file", str(nan)],
        "--hold: wrench components are FX FY FZ MX MY MZ": ["--lengths", *six, "--forces",
                                                           *["-0.1"] * 6, "--hold", "QX", "0"],
        "--sigma-force: must be finite and >= 0": ["--lengths", *six, "--forces",
                                                  *["-0.1"] * 6, "--sigma-force", "-1"],
    }
    for said, argv in cases.items():
        code, _, err = _cli(["sense", *argv])
        assert code == 2 and said in err, (argv, err)


def test_the_cli_says_what_three_legs_cannot_see():
    argv = ["sense", "--design", str(TRIPOD), "--lengths", "250.958", "250.958", "250.958",
            "--forces", "-0.1364", "-0.0818", "-0.0818"]
    code, out, err = _cli(argv)
    assert code == 3 and "unobservable with 3 legs" in err and "unobservable" in out
    code, out, err = _cli(argv + ["--hold", "MX", "0", "--hold", "MY", "0", "--hold", "MZ", "0",
                                  "--json"])
    assert code == 0, err
    d = json.loads(out)
    assert d["held"] == ["MX", "MY", "MZ"] and d["force_N"][2] == pytest.approx(-0.3, abs=1e-4)


def test_rows_continue_from_the_last_and_report_progress(robot):
    """A load path sensed row by row: every row converges on the branch of the first,
    and the progress callback sees every row."""
    loads = np.linspace(0.0, 1.0, 5)[:, None] * W_TRUE
    T, sol = [], None
    for w in loads:
        sol = pcm.forward(robot, L_BENT, force=w[:3], moment=w[3:], guess=sol).check()
        T.append(sol.tensions)
    seen = []
    rows = sense_rows(robot, np.tile(L_BENT, (5, 1)), np.array(T),
                      progress=lambda i, k: seen.append((i, k)))
    assert rows.converged.all() and seen[-1] == (5, 5) and len(seen) == 5
    for s, w in zip(rows.samples[1:], loads[1:]):
        assert s.solution.on_branch and _scaled_error(s.wrench, w, RP) < 1e-6
