"""The adaptive observer (docs/design.md §11) against independent references: the exact invariance of the
motion under a common scaling of the model, a second implementation of the sensitivities (the
fixed observer run on a perturbed model), the exact model as start, and the twin's oracle."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from syncobs import LateStampWarning, ParameterRangeError, ShapeError
from syncobs.adaptive import AdaptiveSyncObserver, PARAMETERS, identify, parameters_of
from syncobs.metrics import paper_errors
from syncobs.model import load_system, paper_2dof
from syncobs.observer import SyncObserver, lyapunov
from syncobs.plant import RigidPlant
from syncobs.sensors import SensorModel
from syncobs.twin import Mismatch, TwinExperiment, Unmodelled, _excitation

H = 5e-5


@pytest.fixture(scope="module")
def rigid_record():
    """20 s of the exact rigid plant (the observer's own model) with exact collision time stamps."""
    model = paper_2dof()
    F = _excitation(20.0, 0, int(round(20.0 / H)) + 1, H)
    real = RigidPlant(model, H).simulate(F)
    return model, real, SensorModel().measure(real)


def _late(a, lag):
    """The column as it arrives lag samples late (the first value held before)."""
    out = np.empty_like(a)
    out[lag:] = a[:a.shape[0] - lag]
    out[:lag] = a[0]
    return out


def _detected_g_pre(run):
    """g_pre of each logged collision as the slave had it after the sample that detected it (the causal record)."""
    rows = run.trajectory.collisions
    return run.trajectory.g_pre[rows["k"], rows["contact"]]


def _timing(model, run):
    """h γ / 2 of each logged collision, γ = Wᵀ u at the start of the sample that detected it (m)."""
    rows = run.trajectory.collisions
    return 0.5 * H * model.contact_velocity(run.trajectory.u[rows["k"]])[np.arange(rows.size), rows["contact"]]


def _placed_by_stamp(t_collision, rows):
    """Whether each collision came with its stamp: a new stamp of its contact arrives in the sample that
    detected it (else the level edge or the counter came first)."""
    k, i = rows["k"], rows["contact"]
    before = np.vstack([np.full((1, t_collision.shape[1]), -1.0), t_collision[:-1]])
    return (t_collision[k, i] >= 0.0) & (t_collision[k, i] != before[k, i])


def test_parameters_of_gives_the_real_motion_per_unit_mass():
    model = paper_2dof()
    mis = Mismatch(mass=1.03, damping=1.1, stiffness=0.97, coupling_stiffness=1.05, friction=0.8, restitution=1.2,
                   stop_offset=1e-5)
    real = mis.apply(model)
    theta = parameters_of(model, **dataclasses.asdict(mis), force_gain_error=0.02)
    assert theta.pop("force_highpass") == 1.0  # no DAQ high-pass
    adapted = model.scaled(**theta)
    # the real equation under the measured force F_m = 1.02 F, divided by the mass factor
    a = mis.mass
    np.testing.assert_allclose(adapted.M, real.M / a, rtol=1e-15)
    np.testing.assert_allclose(adapted.C, real.C / a, rtol=1e-15)
    np.testing.assert_allclose(adapted.K, real.K / a, rtol=1e-15)
    np.testing.assert_allclose(adapted.B, real.B / (1.02 * a), rtol=1e-15)
    np.testing.assert_allclose(adapted.mu * adapted.lambda_N, real.mu * real.lambda_N / a, rtol=1e-15)
    np.testing.assert_allclose(adapted.w, real.w, rtol=0, atol=0)
    np.testing.assert_allclose(adapted.restitution, real.restitution, rtol=1e-15)


def test_sensitivities_equal_the_fixed_observer_on_perturbed_models(rigid_record):
    """Row k of the sensitivities = (g_pre of SyncObserver on the perturbed model − nominal) / δ (no onset gate:
    the adaptive slaves have none)."""
    model, _, meas = rigid_record
    obs = AdaptiveSyncObserver(model, H, parameters=("stiffness", "stop_offset"), adapt=False)
    run = obs.run(meas.F, meas.chi)
    nominal = SyncObserver(model, H, jump_tolerance=0.0, onset_gate=None).run(meas.F, meas.chi)
    assert run.g_pre.size == nominal.collisions.size > 20
    steps = obs.fd_fraction * np.array([0.03, 2e-5])
    for j, (name, step) in enumerate(zip(obs.parameters, steps)):
        other = SyncObserver(model.scaled(**{name: (1.0 if name != "stop_offset" else 0.0) + step}), H,
                             jump_tolerance=0.0, onset_gate=None).run(meas.F, meas.chi)
        J = (other.collisions["g_pre"] - nominal.collisions["g_pre"]) / step
        np.testing.assert_allclose(run.sensitivity[:, j], J, rtol=1e-9, atol=1e-9 * np.max(np.abs(J)))
    # the segment-by-segment run of the adapted slave is the whole-record observer's run
    np.testing.assert_array_equal(run.trajectory.q, nominal.q)


def test_identify_finds_the_common_scaling_unobservable(rigid_record):
    """Scaling M, C, K, the friction forces and B together changes no motion: with the mass among θ,
    (mass, stiffness, damping, force_gain) all up by the same factor is a null direction of J."""
    model, _, meas = rigid_record
    names = ("stiffness", "damping", "force_gain", "mass", "stop_offset")
    ident = identify(model, H, meas.F, meas.chi, parameters=names, gap_noise=2e-6)
    null = np.array([1.0, 1.0, 1.0, 1.0, 0.0]) / ident.prior_std   # in whitened coordinates
    null /= np.linalg.norm(null)
    lam_null = null @ ident.information @ null
    assert lam_null <= 1e-3 * ident.eigenvalues[0]
    assert ident.eigenvalues[-1] <= 1e-3 * ident.eigenvalues[0]
    assert not ident.identifiable[-1] and ident.identifiable[0]
    assert "mass" not in ident.determined
    assert "not determined" in ident.table()


def test_exact_model_start_stays_in_its_band_and_V_decays(rigid_record):
    model, real, meas = rigid_record
    q0 = np.array([1e-3, -5e-4])
    run = AdaptiveSyncObserver(model, H, forgetting=1.0).run(meas.F, meas.chi, q0=q0, collisions=meas.collisions,
                                                             t_collision=meas.t_collision)
    drift = (run.theta[-1] - run.theta[0]) / run.theta_std[-1]
    assert np.all(np.abs(drift) <= 2.0), dict(zip(run.parameters, drift))
    assert np.all(run.theta_std[-1] < run.theta_std[0])        # it learnt something
    assert np.all(np.diff(run.theta_std, axis=0) <= 0.0)       # constant θ (λ = 1): no σ ever grows
    V = lyapunov(model, real, run.trajectory)
    ks = run.trajectory.collisions["k"]
    # θ̂ moves inside its band, so V settles at a floor instead of round-off: five orders below V0
    # (before the collisions of the last quarter: next to one, the impact's peaking dominates V)
    late = ks[ks > 3 * len(V) // 4]
    assert late.size > 5 and np.max(V[late - 2]) <= 1e-5 * V[0]


def test_forgetting_is_the_information_filter_with_the_prior_restored(rigid_record):
    """σ of every collision against a second implementation in information form, from the logged J and σ_g:
    Ω ← Ω + Jzᵀ Jz / σ_g² at an update, then Ω ← λ Ω + (1 − λ) I, σ = σ_prior √diag(Ω⁻¹) (z = (θ − θ_0) / σ_prior);
    σ never exceeds the prior."""
    model, _, meas = rigid_record
    lam = 0.98
    obs = AdaptiveSyncObserver(model, H, forgetting=lam)
    run = obs.run(meas.F, meas.chi, collisions=meas.collisions, t_collision=meas.t_collision)
    prior = run.theta_std[0]
    updated = run.accepted & (run.t[1:] >= obs.warmup)
    assert updated.sum() > 20
    omega = np.eye(prior.size)
    for k in range(run.g_pre.size):
        if updated[k]:
            Jz = run.sensitivity[k] * prior
            omega = lam * (omega + np.outer(Jz, Jz) / run.gap_noise[k] ** 2) + (1.0 - lam) * np.eye(prior.size)
        np.testing.assert_allclose(run.theta_std[k + 1], prior * np.sqrt(np.diag(np.linalg.inv(omega))), rtol=1e-9)
    assert np.all(run.theta_std <= prior * (1 + 1e-12))
    # the same record without forgetting: every collision counts, σ smaller
    kept = AdaptiveSyncObserver(model, H, forgetting=1.0).run(meas.F, meas.chi, collisions=meas.collisions,
                                                              t_collision=meas.t_collision)
    assert np.all(kept.theta_std[-1] < run.theta_std[-1])


@pytest.mark.slow
def test_adaptive_reaches_the_oracle_on_the_default_twin():
    """A drawn real system (compliant stop, noisy sensors, the DAQ's 0.5 Hz force high-pass inverted with
    0.34 Hz): the adaptive observer, told the inversion's corner, has an e_q over the second half within
    25 % of the oracle's (the true parameters, the measured force) and at most 60 % of the fixed nominal
    observer's; the stiffness within 1 %, the real high-pass corner within 5 %."""
    exp = TwinExperiment(duration=60.0, draw=1, adaptive=True, jumps=("K",))
    res = exp.run()
    meas = res.measurement
    half = len(meas) // 2

    def e_q(label):
        est = res.estimates[label]
        return paper_errors(est.q[half:], est.u[half:], meas.q[half:], meas.u[half:])[0]

    adaptive, oracle, nominal = e_q("observer (adaptive)"), e_q("observer (oracle)"), e_q("observer (K)")
    assert adaptive <= 1.25 * oracle and adaptive <= 0.6 * nominal, (adaptive, oracle, nominal)
    truth = exp.true_parameters()
    est = res.adaptation.estimate
    assert truth["force_highpass"] == pytest.approx(0.5 / 0.34)
    assert abs(est["stiffness"] / truth["stiffness"] - 1) <= 0.01
    assert abs(est["force_highpass"] / truth["force_highpass"] - 1) <= 0.05
    assert "adaptive observer" in res.table()


@pytest.mark.parametrize("kwargs, match", [
    ({"parameters": ("stiffnes",)}, "not one of"),
    ({"parameters": ("stiffness", "stiffness")}, "twice"),
    ({"parameters": ()}, "at least one"),
    ({"prior_std": {"stiffness": -1.0}}, "positive"),
    ({"prior_std": {"spring": 1.0}}, "not one of"),
    ({"forgetting": 1.5}, "forgetting"),
    ({"fd_fraction": 0.0}, "fd_fraction"),
    ({"warmup": -1.0}, "warmup"),
    ({"noise_floor": float("nan")}, "noise_floor"),
    ({"force_highpass_inverse": -0.3}, "force_highpass_inverse"),
    ({"misfit_window": 0}, "misfit_window"),
    ({"misfit_window": 2.5}, "misfit_window"),
    ({"misfit_z": float("nan")}, "misfit_z"),
])
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(ParameterRangeError, match=match):
        AdaptiveSyncObserver(paper_2dof(), H, **kwargs)


def test_a_refused_model_at_the_adapted_theta_is_reported_with_the_cores_reason():
    """θ̂ driven to a coupling that makes K indefinite: so_adaptive_run_record's SO_MODEL_REFUSED comes out
    with the message so_integrator_new wrote (so_adaptive_error), not only the θ̂ refused."""
    model = paper_2dof()
    N = 4000
    F = 20.0 * np.sin(2.0 * np.pi * 30.0 * H * np.arange(N))[:, None] * np.ones((1, model.r))
    chi = np.zeros((N, model.m))
    chi[::200] = 1.0
    obs = AdaptiveSyncObserver(model, H, parameters=("coupling_stiffness",), prior_std={"coupling_stiffness": 3.0},
                               gate=np.inf, warmup=0.0, gap_noise=1e-9, noise_floor=1e-12)
    with pytest.raises(ParameterRangeError, match=r"paper_2dof: the model at θ̂ = \[[0-9.]+\] was refused: "
                                                  r"K must be positive semidefinite; its smallest eigenvalue is -"):
        obs.run(F, chi)


def test_absent_parameter_and_bad_directions_are_refused():
    with pytest.raises(ParameterRangeError, match="no friction"):
        AdaptiveSyncObserver(paper_2dof(mu1=0.0, mu2=0.0), H, parameters=("friction",))
    with pytest.raises(ShapeError, match="directions"):
        AdaptiveSyncObserver(paper_2dof(), H, parameters=("stiffness", "damping"), directions=np.ones((3, 1)))
    assert set(PARAMETERS) >= {"stiffness", "stop_offset", "force_gain"}


@pytest.mark.slow
def test_adapt_and_identify_commands(tmp_path, capsys):
    from syncobs.cli import main

    csv = tmp_path / "m.csv"
    assert main(["twin", "--duration", "12", "--csv", str(csv), "--quiet", "--jump", "K"]) == 0
    out = tmp_path / "adapt"
    assert main(["adapt", str(csv), "--params", "stiffness,stop_offset", "--out", str(out), "--quiet"]) == 0
    adapted = load_system(out / "adapted.toml")
    theta = np.genfromtxt(out / "theta.csv", delimiter=",", names=True)
    assert theta.dtype.names == ("t", "stiffness", "stop_offset", "std_stiffness", "std_stop_offset")
    np.testing.assert_allclose(adapted.K, paper_2dof().scaled(stiffness=theta["stiffness"][-1]).K, rtol=1e-12)
    for name in ("report.md", "theta.png", "g_pre.png", "error.png"):
        assert (out / name).stat().st_size > 0
    assert main(["adapt", str(csv), "--params", "stiffness", "--out", str(out), "--quiet"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["identify", str(csv), "--params", "stiffness,damping,mass", "--quiet"]) == 0
    assert "directions of the whitened" in capsys.readouterr().out
    assert main(["adapt", str(csv), "--params", "mass,spring", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "not one of" in capsys.readouterr().err
    assert main(["adapt", str(csv), "--forgetting", "1.5", "--out", str(tmp_path / "y"), "--quiet"]) == 2
    assert "forgetting = 1.5 must lie in (0, 1]" in capsys.readouterr().err
    # λ = 1 keeps every collision: σ never grows
    assert main(["adapt", str(csv), "--params", "stiffness,stop_offset", "--forgetting", "1", "--out",
                 str(tmp_path / "kept"), "--quiet"]) == 0
    kept = np.genfromtxt(tmp_path / "kept" / "theta.csv", delimiter=",", names=True)
    assert np.all(np.diff(kept["std_stiffness"]) <= 0.0) and kept["std_stiffness"][-1] < theta["std_stiffness"][-1]


def test_a_sweep_runs_the_adaptive_and_the_oracle_observer(tmp_path):
    from syncobs.sweep import parse_sweep, run_sweep, SweepError

    doc = {"name": "adaptive", "samples": 2, "seed": 3,
           "base": {"duration": 8.0, "rate": 20000.0, "jumps": ["K"], "adaptive": True},
           "parameters": {"mismatch.stiffness": {"uniform": [0.97, 1.03]}}}
    rows = run_sweep(parse_sweep(doc), tmp_path / "r.csv", workers=1)
    assert len(rows) == 2
    for row in rows:
        assert np.isfinite(row["observer_adaptive.e_q"]) and np.isfinite(row["observer_oracle.e_q"])
    with pytest.raises(SweepError, match="base.adaptive"):
        parse_sweep(dict(doc, base=dict(doc["base"], adaptive="yes")))


def test_the_force_chain_correction_is_the_inverse_filter_of_the_daq(rigid_record):
    """force_highpass: each slave takes F through (1 − a'/z)/(1 − b/z), a' and b the poles of its corner and
    of the inversion's. At θ = 1 that is F itself; the perturbed slave's g_pre equals the fixed observer's on F
    filtered here by its own recursion (zoh: the slaves keep the measured F's slope, which foh would use)."""
    import math

    model, _, meas = rigid_record
    corner = 0.34
    obs = AdaptiveSyncObserver(model, H, parameters=("force_highpass",), adapt=False, force_highpass_inverse=corner,
                               input_hold="zoh")
    run = obs.run(meas.F, meas.chi)
    plain = SyncObserver(model, H, jump_tolerance=0.0, input_hold="zoh", onset_gate=None).run(meas.F, meas.chi)
    np.testing.assert_allclose(run.trajectory.q, plain.q, rtol=0, atol=1e-12)
    step = obs.fd_fraction * 0.5
    pole = lambda f: math.exp(-2.0 * math.pi * f * H)  # noqa: E731
    a, b = pole((1 + step) * corner), pole(corner)
    x = meas.F[:, 0]
    y = np.empty_like(x)
    prev_x = prev_y = 0.0
    for k in range(x.size):
        prev_y = x[k] - a * prev_x + b * prev_y
        prev_x = x[k]
        y[k] = prev_y
    perturbed = SyncObserver(model, H, jump_tolerance=0.0, input_hold="zoh", onset_gate=None).run(y, meas.chi)
    J = (perturbed.collisions["g_pre"] - plain.collisions["g_pre"]) / step
    np.testing.assert_allclose(run.sensitivity[:, 0], J, rtol=1e-6, atol=1e-9 * np.max(np.abs(J)))
    with pytest.raises(ParameterRangeError, match="force_highpass_inverse"):
        AdaptiveSyncObserver(model, H, parameters=("force_highpass",))


@pytest.mark.slow
def test_the_adaptive_fmu_in_a_scenario_and_its_report(tmp_path, monkeypatch):
    """The shipped adaptive_twin scenario runs the AdaptiveSyncObserver FMU through the master; the report of
    its log shows θ̂ with its band (the parameters it adapted, with a σ that never exceeds the prior)."""
    from syncobs.cli import main
    from syncobs.mcaplog import read_run

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "adaptive_twin.toml"
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(scenario), "--stop-time", "12", "--out", "run.mcap", "--quiet"]) == 0
    log = read_run("run.mcap")
    std = {name: log["adaptive"][f"theta_std_{name}"] for name in PARAMETERS}  # θ by name, as the FMU names it
    assert all(np.all(s <= s[0] * (1 + 1e-12)) for s in std.values())
    assert all(s[-1] < s[0] for s in std.values() if s[0] > 0.0) and np.all(std["mass"] == 0.0)  # held: 0
    assert main(["report", "run.mcap", "--out", "rep"]) == 0
    assert (tmp_path / "rep" / "theta.png").stat().st_size > 0
    assert "theta.png" in (tmp_path / "rep" / "report.md").read_text(encoding="utf-8")
    # the run's misfit verdict: the logged model_misfit output, whose window the offline run reproduces
    import json
    assert json.loads((tmp_path / "rep" / "metrics.json").read_text())["model_misfit"] == {
        "adaptive": bool(np.any(log["adaptive"]["model_misfit"] > 0.5))}
    assert "Model misfit: no" in (tmp_path / "rep" / "report.md").read_text(encoding="utf-8")


def test_theta_is_the_cores_table():
    # θ is declared once (SO_THETA_TABLE of syncobs.h): read the header itself and compare what Python derives
    import re

    import syncobs.native
    from syncobs.adaptive import PRIOR_STD, THETA
    from syncobs.fmi.interface import adaptive_interface
    from syncobs.fmi.units import SI_UNITS

    header = (Path(syncobs.native.__file__).parent / "syncobs.h").read_text()
    table = re.search(r"#define SO_THETA_TABLE\(X\)(.*?)\n#define", header, re.S).group(1)
    rows = re.findall(r"X\((\w+), ([^,]+), \"([^\"]*)\", ([^,]+), \"[^\"]*\", ([^,/]+)(?:/\*[^*]*\*/)?, ([01]),",
                      table)
    assert [row[0] for row in rows] == list(PARAMETERS) == list(THETA)
    for name, nominal, unit, scale, prior, additive in rows:
        p = THETA[name]
        assert (p.nominal, p.unit, p.display_scale, p.prior_std, p.additive) == (
            float(nominal), unit, float(scale), float(prior), additive == "1") and PRIOR_STD[name] == float(prior)
        assert unit in SI_UNITS
        np.testing.assert_array_equal(paper_2dof().scaled(**{name: p.nominal}).K, paper_2dof().K)  # nominal: unchanged
    specs = {spec.name: spec for spec in adaptive_interface(paper_2dof())}
    for name, p in THETA.items():  # the FMU names θ, the position only in its field's index
        assert specs[f"theta_{name}"].field == "theta" and specs[f"theta_{name}"].index == p.index
        assert specs[f"prior_std_{name}"].unit == specs[f"theta_std_{name}"].unit == p.unit
    assert not any("[" in name and name.split("[")[0] in ("theta", "theta_std", "prior_std") for name in specs)


# -- the model-misfit test (docs/design.md §3) ------------------------------------------------------------------------

@pytest.mark.parametrize("k", [10, 50, 200])
@pytest.mark.parametrize("z", [1.645, 3.09])
def test_the_misfit_band_is_the_chi_square_quantile(k, z):
    """The core's Wilson–Hilferty upper quantile against scipy's exact χ² quantile at p = Φ(z): within 1 %
    from 10 degrees of freedom, 0.2 % from 50 (the default window)."""
    from scipy.stats import chi2, norm

    from syncobs import native

    assert native.lib().so_chi2_upper(float(k), z) == pytest.approx(chi2.ppf(norm.cdf(z), k),
                                                                     rel=1e-2 if k < 50 else 2e-3)


def test_the_misfit_statistic_is_the_windowed_normalized_innovation(rigid_record):
    """Without updates P stays the prior (identity in the whitened z): the predicted variance is
    Σ (J_j σ_j)² + noise_floor², plus the timing floor (h γ)²/12 where the collision was applied at a sample's
    start (its stamp came after the level edge). The logged statistic against that recomputed from the logged
    innovations and sensitivities: ν² / s capped at gate², after the warm-up, averaged over the last W
    collisions."""
    model, _, meas = rigid_record
    W, floor = 8, 2e-6
    obs = AdaptiveSyncObserver(model, H, adapt=False, misfit_window=W, noise_floor=floor, warmup=1.0)
    run = obs.run(meas.F, meas.chi, collisions=meas.collisions, t_collision=meas.t_collision)
    prior = run.theta_std[0]
    after = run.t[1:] >= obs.warmup
    assert after.sum() > 3 * W
    timing = np.where(_placed_by_stamp(meas.t_collision, run.trajectory.collisions), 0.0,
                      (2.0 * _timing(model, run)) ** 2 / 12.0)
    nis = np.minimum(run.g_pre ** 2 / (((run.sensitivity * prior) ** 2).sum(axis=1) + timing + floor ** 2),
                     obs.gate ** 2)
    window = []
    for k in range(run.g_pre.size):
        if after[k]:
            window = (window + [nis[k]])[-W:]
        expected = np.mean(window) if window else 0.0
        assert run.misfit_statistic[k] == pytest.approx(expected, rel=1e-12, abs=0.0)
    counted = np.cumsum(after)
    np.testing.assert_array_equal(run.misfit, (counted >= 2 * W) & (run.misfit_statistic > run.misfit_band))
    assert run.model_misfit == bool(np.any(run.misfit))


@pytest.mark.slow
def test_a_collision_is_time_stamped_in_the_update_only_where_its_stamp_placed_it(rigid_record):
    """The innovation is g_pre itself where the collision's stamp placed it, else g_pre − h γ/2: applied at a
    sample's start, its stamp dropped (later than stamp_latency) or still to come (the level edge came first: the
    stamp then re-places the collision in the slaves, its update stays the sampled one). Stamps 5 samples late
    with stamp_latency 3 are all dropped: the run is bit for bit the run without stamps."""
    model, _, meas = rigid_record
    obs = AdaptiveSyncObserver(model, H, stamp_latency=3)
    late = _late(meas.t_collision, 5)
    with pytest.warns(LateStampWarning):
        fixed = SyncObserver(model, H, stamp_latency=3).run(meas.F, meas.chi, collisions=meas.collisions,
                                                             t_collision=late)
    assert fixed.stamps_dropped.tolist() == [np.count_nonzero(np.diff(late[:, 0]) > 0) + (late[0, 0] >= 0)]
    counted = obs.run(meas.F, meas.chi, collisions=meas.collisions)
    with pytest.warns(LateStampWarning):
        dropped = obs.run(meas.F, meas.chi, collisions=meas.collisions, t_collision=late)
    for name in ("theta", "theta_std", "g_pre", "sensitivity", "gap_noise", "accepted", "misfit_statistic"):
        np.testing.assert_array_equal(getattr(dropped, name), getattr(counted, name), err_msg=name)
    np.testing.assert_array_equal(dropped.trajectory.q, counted.trajectory.q)
    np.testing.assert_allclose(counted.g_pre, _detected_g_pre(counted) - _timing(model, counted), rtol=1e-12,
                               atol=1e-18)
    on_time = obs.run(meas.F, meas.chi, collisions=meas.collisions, t_collision=meas.t_collision)
    placed = _placed_by_stamp(meas.t_collision, on_time.trajectory.collisions)
    assert placed.sum() > 20 and (~placed).sum() > 20  # both on this record: the level edge comes first or not
    expected = _detected_g_pre(on_time) - np.where(placed, 0.0, _timing(model, on_time))
    np.testing.assert_allclose(on_time.g_pre, expected, rtol=1e-12, atol=1e-18)
    assert np.all(np.abs(_timing(model, on_time)) > 1e-12 * np.abs(expected) + 1e-18)  # the forms differ beyond it


def test_late_stamps_are_counted_and_warned_of_as_by_the_fixed_observer(rigid_record):
    """Stamps 5 samples late with stamp_latency 3: the adaptive run counts per contact the stamps it dropped, as
    the fixed observer (a second implementation) and the stamp record do, with the same LateStampWarning; with
    stamp_latency 20 none is dropped and nothing is warned of."""
    model, _, meas = rigid_record
    n = int(round(5.0 / H)) + 1
    F, chi, counts = meas.F[:n], meas.chi[:n], meas.collisions[:n]
    late = _late(meas.t_collision[:n], 5)
    stamps = [np.count_nonzero(np.diff(late[:, i]) > 0) + int(late[0, i] >= 0) for i in range(model.m)]
    with pytest.warns(LateStampWarning) as fixed_warnings:
        fixed = SyncObserver(model, H, stamp_latency=3).run(F, chi, collisions=counts, t_collision=late)
    with pytest.warns(LateStampWarning, match=rf"^{stamps[0]} time stamps of contact 1 came later than "
                                              r"stamp_latency = 3 samples and were not applied") as adaptive_warnings:
        run = AdaptiveSyncObserver(model, H, stamp_latency=3).run(F, chi, collisions=counts, t_collision=late)
    assert min(stamps) > 0
    assert run.stamps_dropped.dtype == np.int64
    assert run.stamps_dropped.tolist() == fixed.stamps_dropped.tolist() == stamps
    assert ([str(w.message) for w in adaptive_warnings if w.category is LateStampWarning]
            == [str(w.message) for w in fixed_warnings if w.category is LateStampWarning])
    assert {w.filename for w in [*adaptive_warnings, *fixed_warnings] if w.category is LateStampWarning} == {__file__}
    with warnings.catch_warnings():
        warnings.simplefilter("error", LateStampWarning)
        on_time = AdaptiveSyncObserver(model, H, stamp_latency=20).run(F, chi, collisions=counts, t_collision=late)
    assert on_time.stamps_dropped.tolist() == [0] * model.m


def test_the_exact_model_raises_no_misfit(rigid_record):
    """The exact rigid plant with exact time stamps: the innovations (the slaves still settling, θ̂ moving
    within its band) stay far inside the band."""
    model, _, meas = rigid_record
    run = AdaptiveSyncObserver(model, H, misfit_window=10, warmup=1.0).run(
        meas.F, meas.chi, collisions=meas.collisions, t_collision=meas.t_collision)
    assert run.misfit_statistic.size > 20 and not run.model_misfit
    assert np.max(run.misfit_statistic) < 0.05 * run.misfit_band
    assert "model misfit: no" in run.table()


@pytest.mark.parametrize("draw", [0, 1])
@pytest.mark.slow
def test_misfit_is_raised_outside_the_model_class_and_not_inside(draw):
    """Twins of 60 s (compliant stop, noisy sensors, level χ): drawn in-class real systems give no misfit;
    the same draws with a third mass of 3 % on mass 2 (25 Hz) or a damper of 2 N s/m between the masses
    (the one the paper's identification dropped) give one. The benchmark (bench_adaptive.py --misfit) counts
    it over ten 130 s records of each."""
    verdicts = {}
    for label, unmodelled in (("in class", None), ("third mass", Unmodelled(third_mass=0.03)),
                              ("damper", Unmodelled(inter_mass_damping=2.0))):
        exp = TwinExperiment(duration=60.0, draw=draw, seed=draw, unmodelled=unmodelled)
        meas = exp.measure()[1]
        run = AdaptiveSyncObserver(exp.model, exp.h, force_highpass_inverse=exp.force_inversion).run(meas.F, meas.chi)
        verdicts[label] = run.model_misfit
    assert verdicts == {"in class": False, "third mass": True, "damper": True}


def test_unmodelled_parts_grow_the_real_system():
    """The third mass: its own natural frequency with the host held is the declared one; nothing of the
    contact, the friction or the input acts on it; the model's coordinates keep their matrices."""
    model = paper_2dof()
    real = Unmodelled(third_mass=0.05, third_mass_frequency=30.0).apply(model)
    assert real.n == 3 and real.m == model.m and real.p == model.p
    np.testing.assert_array_equal(real.M[:2, :2], model.M)
    assert np.sqrt(real.K[2, 2] / real.M[2, 2]) / (2 * np.pi) == pytest.approx(30.0, rel=1e-12)
    assert real.M[2, 2] == pytest.approx(0.05 * model.M[1, 1])
    assert not real.B[2].any() and not real.W[2].any() and not real.W_T[2].any()
    np.testing.assert_array_equal(real.K[:2, :2] - model.K, [[0.0, 0.0], [0.0, real.K[2, 2]]])
    damped = Unmodelled(inter_mass_damping=1.5).apply(model)
    np.testing.assert_array_equal(damped.C - model.C, [[1.5, -1.5], [-1.5, 1.5]])
    with pytest.raises(ParameterRangeError, match="third_mass"):
        Unmodelled(third_mass=-0.1)
    with pytest.raises(ParameterRangeError, match="3 coordinates"):
        Unmodelled(third_mass=0.01, on=3).apply(real)
    meas = TwinExperiment(duration=1.0, unmodelled=Unmodelled(third_mass=0.03)).measure()[1]
    assert meas.q.shape[1] == model.n


@pytest.mark.slow
def test_adapt_command_warns_of_a_misfit(tmp_path, capsys):
    """`syncobs adapt` on a measurement of a real system outside the model class: a warning on stderr,
    report.md says `model misfit: yes`, and so does the adapted TOML's header."""
    from syncobs.cli import main
    from syncobs.measurement import write_csv

    meas = TwinExperiment(duration=60.0, unmodelled=Unmodelled(inter_mass_damping=2.0)).measure()[1]
    csv = tmp_path / "m.csv"
    write_csv(meas, csv)
    out = tmp_path / "adapt"
    assert main(["adapt", str(csv), "--out", str(out), "--quiet"]) == 0
    assert "warning: model misfit" in capsys.readouterr().err
    assert "**model misfit: yes**" in (out / "report.md").read_text()
    header = [line for line in (out / "adapted.toml").read_text().splitlines() if line.startswith("#")]
    assert any(line.startswith("# model misfit: yes") for line in header)
