"""Robustness sweeps: reproducible whatever the parallelism, resumable, and strict about their files."""

import numpy as np
import pytest

from syncobs.sweep import SweepError, parse_sweep, read_results, run_sweep, sample_values, summarize_results

DOC = {
    "name": "small", "samples": 4, "seed": 3,
    "base": {"duration": 0.5, "rate": 20000.0, "jumps": ["K"]},
    "parameters": {"mismatch.stiffness": {"uniform": [0.9, 1.1]}, "sensors.chi_delay": {"grid": [0.0, 1e-4]}},
}


def _table(rows):
    keys = sorted(rows[0])
    return [r["sample"] for r in rows], np.array([[r[k] for k in keys] for r in rows])


def test_samples_depend_only_on_seed_and_index():
    sw = parse_sweep(DOC).as_dict()
    a = [sample_values(sw, i) for i in range(4)]
    b = [sample_values(sw, i) for i in reversed(range(4))][::-1]
    assert a == b
    assert [v["sensors.chi_delay"] for v in a] == [0.0, 1e-4, 0.0, 1e-4]  # the grid, laid out over the index
    assert all(0.9 <= v["mismatch.stiffness"] <= 1.1 for v in a)
    assert len({v["mismatch.stiffness"] for v in a}) == 4


@pytest.mark.slow
def test_serial_pool_and_dask_give_identical_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    sw = parse_sweep(DOC)
    serial = run_sweep(sw, tmp_path / "serial.csv", workers=1)
    pool = run_sweep(sw, tmp_path / "pool.csv", workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        with distributed.Client(cl) as client:
            dask = run_sweep(sw, tmp_path / "dask.csv", scheduler=client)
    ids, ref = _table(serial)
    assert ids == [0, 1, 2, 3]
    for other in (pool, dask):
        ids2, values = _table(other)
        assert ids2 == ids
        np.testing.assert_array_equal(values, ref)
    assert all(r["observer_K.e_q"] > 0 for r in serial)


def test_resume_runs_only_the_missing_samples(tmp_path, monkeypatch):
    import syncobs.sweep as sweep_mod

    sw = parse_sweep(DOC)
    path = tmp_path / "r.csv"
    calls = []
    real = sweep_mod.run_sample

    def interrupted(plain, i):
        if i == 2:
            raise KeyboardInterrupt
        calls.append(i)
        return real(plain, i)

    monkeypatch.setattr(sweep_mod, "run_sample", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sw, path, workers=1)
    assert [r["sample"] for r in read_results(path)] == [0, 1]  # what was done is kept
    calls.clear()
    monkeypatch.setattr(sweep_mod, "run_sample", lambda plain, i: calls.append(i) or real(plain, i))
    with pytest.raises(SweepError, match=r"exists with 2 samples and 0 failed; pass resume"):
        run_sweep(sw, path, workers=1)
    rows = run_sweep(sw, path, workers=1, resume=True)
    assert calls == [2, 3]
    assert [r["sample"] for r in rows] == [0, 1, 2, 3]
    fresh = run_sweep(sw, tmp_path / "fresh.csv", workers=1)
    np.testing.assert_array_equal(_table(rows)[1], _table(fresh)[1])


def test_summary_and_plots(tmp_path):
    sw = parse_sweep(dict(DOC, samples=4))
    rows = run_sweep(sw, tmp_path / "r.csv", workers=1)
    out = summarize_results(sw, rows, tmp_path / "rep")
    assert (out / "mismatch_stiffness.png").stat().st_size > 10_000
    assert (out / "sensors_chi_delay.png").is_file()
    text = (out / "sweep_report.md").read_text()
    assert "| observer_K |" in text and "| simulation |" in text


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"parameters": {"mismatch.stifness": {"uniform": [0.9, 1.1]}}},
         r"parameters.mismatch.stifness: unknown parameter \(did you mean 'mismatch.stiffness'\?\)"),
        ({"parameters": {"mismatch.stiffness": {"uniform": [1.1, 0.9]}}},
         r"parameters.mismatch.stiffness: empty range \[1.1, 0.9\]"),
        ({"parameters": {"sensors.chi_delay": {"grid": []}}}, r"parameters.sensors.chi_delay: grid needs a non-empty"),
        ({"samples": -5}, r"samples: must be a whole number from 1 to 10_000_000, got -5"),
        ({"parameters": {"mismatch.stiffness": {"gauss": [1, 0.1]}}}, r"parameters.mismatch.stiffness: give one of"),
        ({"base": {"duraton": 1.0}}, r"base.duraton: unknown key"),
        ({"base": {"excitation": "each"}}, r"base.excitation: must be one of fixed, per_sample, got 'each'"),
        ({"parameters": {}}, r"parameters: give at least one parameter"),
    ],
)
def test_bad_sweep_files_name_the_key(changes, message):
    with pytest.raises(SweepError, match=message):
        parse_sweep(dict(DOC, **changes))


def test_a_row_cut_by_a_kill_is_repaired_by_bytes_and_the_resumed_file_equals_an_uninterrupted_one(tmp_path):
    import csv
    import json

    sw = parse_sweep({**DOC, "samples": 7})
    whole = tmp_path / "whole.csv"
    full = run_sweep(sw, whole, workers=1)
    data = whole.read_bytes()
    starts = [i + 1 for i, b in enumerate(data) if b == ord("\n")]  # where each line after the first begins
    assert len(starts) == 8 and data.count(b"\r\n") == 8  # header and 7 rows, each ended by the csv module's \r\n
    results = tmp_path / "results.csv"
    results.write_bytes(data[:starts[3] + 11])  # killed 11 bytes into the row of sample 3
    (tmp_path / "results_fingerprint.json").write_bytes((tmp_path / "whole_fingerprint.json").read_bytes())
    assert read_results(results, repair=True) == full[:3]
    assert results.read_bytes() == data[:starts[3]]  # exactly the complete rows, to the byte
    rows = run_sweep(sw, results, workers=1, resume=True)
    assert rows == full
    assert results.read_bytes() == data
    summarize_results(sw, rows, tmp_path / "summary")
    with results.open(newline="") as fh:
        table = list(csv.reader(fh))
    assert {len(row) for row in table} == {len(table[0])}
    assert json.loads((tmp_path / "summary" / "summary.json").read_text())["samples"] == len(table) - 1 == 7


def test_a_damaged_row_before_the_last_is_named_not_dropped(tmp_path):
    sw = parse_sweep(DOC)
    results = tmp_path / "r.csv"
    run_sweep(sw, results, workers=1)
    lines = results.read_bytes().splitlines(keepends=True)
    lines[2] = lines[2].replace(b",", b",,", 1)
    damaged = b"".join(lines)
    results.write_bytes(damaged)
    with pytest.raises(SweepError, match=r"r.csv, line 3: not a row of this sweep \(\d+ fields where the header has"):
        run_sweep(sw, results, workers=1, resume=True)
    assert results.read_bytes() == damaged


def _full_record_rows(plain, samples):
    """The rows as the twin's full run gives them: every record kept, nothing shared between samples."""
    from syncobs.sweep import _experiment, sample_row

    return [sample_row(i, values, _experiment(plain, i, values).run().summaries)
            for i in samples for values in [sample_values(plain, i)]]


def _count_real_motions(monkeypatch) -> list:
    """The experiments whose real motion is computed from now on, in order."""
    from syncobs.twin import TwinExperiment

    computed = []
    real_motion = TwinExperiment.real_motion
    monkeypatch.setattr(TwinExperiment, "real_motion", lambda exp, **kw: computed.append(exp) or real_motion(exp, **kw))
    return computed


@pytest.mark.parametrize("parameters, base, motions", [
    ({"sensors.noise_q": {"uniform": [0.0, 1e-5]}, "sensors.chi_delay": {"grid": [0.0, 1e-4]}},
     {"collision_inputs": ["level", "time"]}, 1),
    ({"sensors.noise_F": {"uniform": [0.0, 1e-2]}}, {"adaptive": True}, 1),
    ({"mismatch.stiffness": {"uniform": [0.9, 1.1]}, "sensors.noise_q": {"uniform": [0.0, 1e-5]}},
     {"collision_inputs": ["counter"]}, 3),
])
def test_a_shared_real_motion_gives_the_rows_of_full_unshared_runs(monkeypatch, parameters, base, motions):
    import syncobs.sweep as sweep_mod

    plain = parse_sweep({"name": "shared", "samples": 3, "seed": 5, "parameters": parameters,
                         "base": {"duration": 0.4, "rate": 20000.0, "jumps": ["K", "none"], **base}}).as_dict()
    computed = _count_real_motions(monkeypatch)
    sweep_mod._REAL_MOTIONS.clear()
    rows = [sweep_mod.run_sample(plain, i) for i in range(3)]
    assert len(computed) == motions  # sensors only: one motion for all; the plant's stiffness: one each
    assert rows == _full_record_rows(plain, range(3))
    assert not sweep_mod._REAL_MOTIONS[next(iter(sweep_mod._REAL_MOTIONS))].q.flags.writeable


def test_the_real_motion_is_keyed_on_the_sign_of_a_zero(monkeypatch):
    import syncobs.sweep as sweep_mod

    plain = parse_sweep({"name": "zero", "samples": 2, "seed": 5, "base": {"duration": 0.1},
                         "parameters": {"mismatch.stop_offset": {"choice": [0.0, -0.0]}}}).as_dict()
    exps = [sweep_mod._experiment(plain, i, {"mismatch.stop_offset": v}) for i, v in enumerate((0.0, -0.0, 0.0))]
    assert exps[0].mismatch == exps[1].mismatch  # equal as numbers, yet not the same input
    computed = _count_real_motions(monkeypatch)
    sweep_mod._REAL_MOTIONS.clear()
    for exp in exps:
        sweep_mod._real_motion(plain, exp)
    assert computed == exps
    sweep_mod._real_motion(plain, exps[2])
    assert len(computed) == 3


def test_a_pool_holds_the_workers_environment_while_it_runs_and_restores_it(tmp_path, monkeypatch):
    import os

    from syncobs.sweep import WORKER_ENVIRONMENT

    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "7")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    seen = []
    sw = parse_sweep({**DOC, "samples": 2, "base": {**DOC["base"], "duration": 0.05}})
    run_sweep(sw, tmp_path / "r.csv", workers=2,
              progress=lambda done, total: seen.append({k: os.environ.get(k) for k in WORKER_ENVIRONMENT}))
    assert seen[1:] == [WORKER_ENVIRONMENT] * 2  # a worker started then (one replacing a dead one) inherits it
    assert os.environ["OPENBLAS_NUM_THREADS"] == "7" and "OMP_NUM_THREADS" not in os.environ
