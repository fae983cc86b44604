"""Nothing silently lost (issue 20): temporary files that are new and unique, outputs one process writes at a
time, a measurement cache that is private, verified and bounded."""

import csv
import hashlib
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from syncobs import Measurement, OutputError, write_csv
from syncobs.cosim import run_scenario
from syncobs.cosim.scenario import parse_scenario
from syncobs.mcaplog import read_run
from syncobs.mcaplog.export import export_run
from syncobs.measurement import MeasurementCache, as_csv, read_csv, read_measurement, write_measurement
from syncobs.outputs import (OutputBusyError, atomic_write, lock_path, open_partial, output_lock, output_of,
                             partial_files)
from syncobs.sweep import read_results

from helpers import replay_doc

H = 5e-5


def _measurement(n: int = 400, seed: int = 0) -> Measurement:
    t = np.arange(n) * H
    rng = np.random.default_rng(seed)
    return Measurement(t=t, F=rng.normal(size=(n, 1)), chi=(rng.random((n, 1)) < 0.1).astype(np.int8))


def _cli(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "syncobs", *args], cwd=cwd, env={**os.environ, "PYTHONUNBUFFERED": "1"},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


# -- temporary files: new, unique, never a planted file ----------------------------------------------------------

def test_temporary_files_are_unique_per_write_and_named_after_their_output(tmp_path):
    target = tmp_path / "out.bin"
    (fa, a), (fb, b) = open_partial(target), open_partial(target)
    fa.close(), fb.close()
    assert a != b and a.parent == b.parent == tmp_path
    assert re.fullmatch(rf"out\.bin\.{os.getpid()}\.[0-9a-f]+\.part", a.name)
    assert output_of(a) == output_of(b) == output_of(tmp_path / "out.bin.part") == target
    os.utime(a, ns=(1, 1))
    assert partial_files(target) == [b, a]  # newest first
    assert partial_files(tmp_path / "out") == []  # another output's prefix is not its temporary file


def test_a_planted_symlink_at_a_temporary_name_is_never_followed(tmp_path, monkeypatch):
    import syncobs.outputs as outputs_mod

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    target = tmp_path / "out.bin"
    names = iter(["aaaa", "bbbb"])
    monkeypatch.setattr(outputs_mod.secrets, "token_hex", lambda n: next(names))
    planted = tmp_path / f"out.bin.{os.getpid()}.aaaa.part"
    planted.symlink_to(victim)
    with atomic_write(target) as fh:
        fh.write(b"new")
    assert target.read_bytes() == b"new" and victim.read_text() == "precious\n" and planted.is_symlink()


def test_a_symlink_at_the_old_part_name_does_not_redirect_run_export_or_a_csv(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    data = tmp_path / "lab.csv"
    (tmp_path / "lab.csv.part").symlink_to(victim)
    write_csv(_measurement(), data)
    log = tmp_path / "run.mcap"
    (tmp_path / "run.mcap.part").symlink_to(victim)
    assert run_scenario(parse_scenario(replay_doc(tmp_path, data))).ok
    out = tmp_path / "r.csv"
    (tmp_path / "r.csv.part").symlink_to(victim)
    export_run(log, out)
    assert victim.read_text() == "precious\n"
    assert read_run(log).metadata["ended"] == "completed" and out.read_text().startswith("t,")
    assert read_csv(data).t.size == 400


# -- one writer per output -----------------------------------------------------------------------------------------

def test_an_output_locked_by_another_writer_is_refused_naming_it(tmp_path):
    data = tmp_path / "lab.csv"
    write_csv(_measurement(), data)
    log = tmp_path / "run.mcap"
    with output_lock([log]):
        with pytest.raises(OutputBusyError, match=rf"run.mcap is being written by process {os.getpid()} "):
            run_scenario(parse_scenario(replay_doc(tmp_path, data)))
    assert not log.exists() and not partial_files(log) and not lock_path(log).exists()
    assert run_scenario(parse_scenario(replay_doc(tmp_path, data))).ok  # released


def test_the_twin_measurement_file_of_a_run_is_locked(tmp_path):
    twin = tmp_path / "twin.csv"
    doc = {"name": "twinned", "step": H, "stop": 0.01, "output": str(tmp_path / "a.mcap"), "native": True,
           "measurement": {"file": str(twin), "twin": {"duration": 0.01}},
           "instances": {"replay": {"fmu": "MeasurementReplay"}, "observer": {"fmu": "SyncObserver"}},
           "connections": ["replay.F -> observer.F", "replay.chi -> observer.chi"]}
    with output_lock([twin]):  # another run (its log elsewhere) generating the same twin file
        with pytest.raises(OutputBusyError, match=rf"twin.csv is being written by process {os.getpid()} "):
            run_scenario(parse_scenario(doc))
    assert not twin.exists()
    assert run_scenario(parse_scenario(doc)).ok and read_csv(twin).t.size > 1


def test_a_lock_left_by_a_killed_process_is_taken_over(tmp_path):
    out = tmp_path / "results.csv"
    lock = lock_path(out)
    lock.write_text(f"{_dead_pid()}\n")  # what a SIGKILL leaves: the file, without its flock
    with output_lock([out]):
        assert lock.read_text() == f"{os.getpid()}\n"
    assert not lock.exists()


def test_a_lock_file_that_is_a_symlink_is_refused(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    out = tmp_path / "run.mcap"
    lock_path(out).symlink_to(victim)
    with pytest.raises(OutputError, match=r"its lock file .*\.run\.mcap\.lock is a symlink"):
        with output_lock([out]):
            pass
    assert victim.read_text() == "precious\n"


def _long_scenario(tmp_path: Path) -> Path:
    path = tmp_path / "long.toml"
    path.write_text(f'name = "long"\nstep = {H!r}\nstop = 20000.0\nnative = true\n'
                    'connections = ["plant.chi -> observer.chi"]\n'
                    '[instances.plant]\nfmu = "ImpactPlant"\nparameters = { "q0[2]" = 1.5e-3, "u0[2]" = 0.1 }\n'
                    '[instances.observer]\nfmu = "SyncObserver"\n')
    return path


def test_two_runs_to_the_same_out_one_runs_the_other_is_refused(tmp_path):
    scenario = _long_scenario(tmp_path)
    log = tmp_path / "shared.mcap"
    first = _cli("run", str(scenario), "--out", str(log), "--quiet", cwd=tmp_path)
    try:
        _wait_for(lambda: bool(partial_files(log)) and partial_files(log)[0].stat().st_size > 100_000, 120,
                  "the first run to log")
        second = subprocess.run([sys.executable, "-m", "syncobs", "run", str(scenario), "--out", str(log), "--quiet"],
                                cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2, second.stderr
        assert f"shared.mcap is being written by process {first.pid} " in second.stderr
        assert "Traceback" not in second.stderr
        assert len(partial_files(log)) == 1  # the second never opened a file of its own
    finally:
        first.terminate()
        _, err = first.communicate(timeout=60)
    assert first.returncode == 128 + 15, err
    run = read_run(log)
    assert run.finished and run.metadata["ended"] == "interrupted"
    assert run["observer"]["t"].size == int(run.metadata["steps"]) > 0
    np.testing.assert_allclose(np.diff(run["observer"]["t"]), H, rtol=1e-9)
    assert not partial_files(log) and not lock_path(log).exists()


@pytest.mark.slow
def test_two_sweeps_into_one_folder_the_second_is_refused_and_no_row_is_doubled(tmp_path):
    sweep_file = tmp_path / "big.toml"
    sweep_file.write_text('name = "big"\nsamples = 10000\nseed = 1\n[base]\nduration = 0.05\njumps = ["K"]\n'
                          '[parameters]\n"mismatch.stiffness" = { uniform = [0.9, 1.1] }\n')
    out = tmp_path / "out"
    results = out / "results.csv"
    first = _cli("sweep", str(sweep_file), "--workers", "1", "--out", str(out), cwd=tmp_path)
    try:
        _wait_for(lambda: len(read_results(results)) >= 2, 180, "two rows")
        for extra in ([], ["--resume"]):
            second = subprocess.run([sys.executable, "-m", "syncobs", "sweep", str(sweep_file), "--workers", "1",
                                     "--out", str(out), *extra], cwd=tmp_path, capture_output=True, text=True,
                                    timeout=120)
            assert second.returncode == 2, second.stderr
            assert f"results.csv is being written by process {first.pid} " in second.stderr
    finally:
        first.terminate()
        first.communicate(timeout=60)
    with results.open(newline="") as fh:
        table = list(csv.reader(fh))
    samples = [int(row[0]) for row in table[1:]]
    assert table[0][0] == "sample" and len(samples) >= 2
    assert sorted(samples) == list(range(len(samples)))  # each sample once, none missing (one worker: in order)
    assert all(len(row) == len(table[0]) for row in table)


# -- the measurement cache ---------------------------------------------------------------------------------------

def _sha32(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:32]


def _mcap(tmp_path: Path, name: str, seed: int = 0, n: int = 400) -> tuple[Path, Measurement]:
    """An MCAP measurement, and what the MCAP reader reads from it."""
    path = tmp_path / f"{name}.mcap"
    write_measurement(_measurement(n, seed), path)
    return path, read_measurement(path)


def _same(a: Measurement, b: Measurement) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("t", "F", "chi"))


def _listing(folder: Path) -> list[Path]:
    """The cache folder's files but the copies' stamps, each checked to sit beside its copy."""
    stamps = [p for p in folder.iterdir() if p.name.endswith(".stamp")]
    assert all(p.with_name(p.name[:-len(".stamp")]).is_file() for p in stamps)
    return sorted(p for p in folder.iterdir() if p not in stamps)


def test_the_cache_is_a_private_folder_and_refuses_any_other(tmp_path, monkeypatch):
    source, meas = _mcap(tmp_path, "m")
    folder = tmp_path / "cache"
    csv_copy = as_csv(source, MeasurementCache(folder=folder))
    assert csv_copy.parent == folder and (folder.stat().st_mode & 0o777) == 0o700
    assert folder.stat().st_uid == os.getuid() and _same(read_csv(csv_copy), meas)
    folder.chmod(0o777)
    with pytest.raises(OutputError, match=r"cache has mode 0777: others may write or read it; refusing"):
        as_csv(source, MeasurementCache(folder=folder))
    folder.chmod(0o700)
    real = os.getuid()
    monkeypatch.setattr(os, "getuid", lambda: real + 1)
    with pytest.raises(OutputError, match=rf"cache is owned by uid {real}, not by this user \(uid {real + 1}\)"):
        as_csv(source, MeasurementCache(folder=folder))
    monkeypatch.undo()
    link = tmp_path / "link"
    link.symlink_to(folder)
    with pytest.raises(OutputError, match=r"link: the measurement cache is not a folder \(a symlink"):
        as_csv(source, MeasurementCache(folder=link))
    default = MeasurementCache().path()
    assert default.name == f"syncobs-measurements-{os.getuid()}"


def test_a_planted_or_damaged_copy_is_not_replayed(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    monkeypatch.setattr(tempfile, "tempdir", None)
    (tmp_path / "tmp").mkdir()
    source, meas = _mcap(tmp_path, "m")
    fake = "t,F,chi\n0,99,0\n5e-05,99,0\n"
    # where the copy used to be looked for, by a name made of the path, mtime and size
    old = tmp_path / "tmp" / "syncobs-measurements"
    old.mkdir()
    st = source.stat()
    old_key = hashlib.sha256(f"{source.resolve()}|{st.st_mtime_ns}|{st.st_size}".encode()).hexdigest()[:20]
    (old / f"m-{old_key}.csv").write_text(fake)
    # and in the new folder under the source's hash, with content that is not what its name says
    cache = MeasurementCache()
    cache.path().mkdir(mode=0o700)
    planted = cache.path() / f"{_sha32(source)}-{'0' * 32}.csv"
    planted.write_text(fake)
    copy = as_csv(source)
    assert copy != planted and not planted.exists()
    assert _same(read_csv(copy), meas)
    copy.write_text(fake)  # damaged afterwards: found again, failing its hash, made again
    again = as_csv(source)
    assert _same(read_csv(again), meas) and again.name.split("-")[1] == _sha32(again)[:32] + ".csv"


def test_the_cache_keeps_the_least_recently_used_copies_within_its_bounds(tmp_path):
    folder = tmp_path / "cache"
    sources = [_mcap(tmp_path, f"m{i}", seed=i)[0] for i in range(4)]
    copies = [as_csv(s, MeasurementCache(folder=folder)) for s in sources[:2]]
    size = max(c.stat().st_size for c in copies)
    cache = MeasurementCache(folder=folder, max_bytes=2 * size + size // 2, max_entries=10)
    as_csv(sources[0], cache)  # used again: now the most recent
    third = as_csv(sources[2], cache)  # over the size bound: the least recently used goes
    assert _listing(folder) == sorted([copies[0], third])
    assert sum(p.stat().st_size for p in _listing(folder)) <= cache.max_bytes
    one = MeasurementCache(folder=folder, max_entries=1)
    fourth = as_csv(sources[3], one)
    assert _listing(folder) == [fourth]
    tiny = MeasurementCache(folder=folder, max_bytes=1)  # the copy in use stays, alone
    assert _listing(folder) == [as_csv(sources[3], tiny)] == [fourth]


def test_the_cache_removes_what_dead_writers_left(tmp_path):
    folder = tmp_path / "cache"
    source, _ = _mcap(tmp_path, "m")
    folder.mkdir(mode=0o700)
    key = _sha32(source)
    dead = folder / f"{key}.{_dead_pid()}.x1y2.part"
    live = folder / f"{key}.{os.getpid()}.z3w4.part"
    other = folder / "notes.txt"
    for d in (dead, live):
        d.mkdir()
        (d / "measurement.csv").write_text("t,F,chi\n")
    other.write_text("mine\n")
    copy = as_csv(source, MeasurementCache(folder=folder))
    assert _listing(folder) == sorted([copy, live, other])


def _hashes(monkeypatch) -> list[Path]:
    """The files the cache reads for their hashes from now on."""
    import syncobs.measurement as measurement

    read, sha = [], measurement._sha
    monkeypatch.setattr(measurement, "_sha", lambda p: read.append(Path(p)) or sha(p))
    return read


def _settle() -> None:
    """Past the granularity the cache assumes of ns timestamps (20 ms): a file made before is then settled."""
    time.sleep(0.05)


_NOTE = "a" * 12


def _same_size_rewrite(path: Path) -> None:
    """Rewrite ``path`` in place with its metadata's note ``aaa…`` as ``bbb…``: other content (so another hash,
    another copy's name), the same size."""
    content = path.read_bytes()
    assert content.count(_NOTE.encode()) == 1
    path.write_bytes(content.replace(_NOTE.encode(), _NOTE.replace("a", "b").encode()))


def _stamped(tmp_path: Path) -> tuple[MeasurementCache, Path, Path]:
    """A settled MCAP measurement's first use (the file hashed and recorded, its copy made and recorded):
    the cache, the file and the copy."""
    cache = MeasurementCache(folder=tmp_path / "cache")
    source = tmp_path / "m.mcap"
    write_measurement(_measurement(seed=0), source, metadata={"note": _NOTE})
    _settle()
    return cache, source, as_csv(source, cache)


def test_a_stamped_copy_is_used_without_reading_either_file(tmp_path, monkeypatch):
    cache, source, copy = _stamped(tmp_path)
    read = _hashes(monkeypatch)
    assert as_csv(source, cache) == copy and as_csv(source, cache) == copy
    assert read == [] and _same(read_csv(copy), read_measurement(source))


@pytest.mark.parametrize("restore_mtime", [False, True])
def test_a_source_rewritten_with_the_same_size_is_hashed_and_copied_again(tmp_path, monkeypatch, restore_mtime):
    cache, source, first = _stamped(tmp_path)
    before = source.stat()
    _same_size_rewrite(source)
    if restore_mtime:  # as rsync -t or touch -d would: the ctime still moves
        os.utime(source, ns=(before.st_atime_ns, before.st_mtime_ns))
        assert source.stat().st_mtime_ns == before.st_mtime_ns
    read = _hashes(monkeypatch)
    again = as_csv(source, cache)
    assert read[0] == source and again != first and again.name.startswith(_sha32(source))
    assert _same(read_csv(again), read_measurement(source))


def test_a_source_younger_than_the_timestamp_granularity_is_hashed_at_every_use(tmp_path, monkeypatch):
    import syncobs.measurement as measurement

    for grain in ("_FINE_GRAIN_NS", "_COARSE_GRAIN_NS"):  # every file young: a write in its tick would not show
        monkeypatch.setattr(measurement, grain, 3600 * 10**9)
    folder = tmp_path / "cache"
    source = tmp_path / "m.mcap"
    write_measurement(_measurement(seed=0), source, metadata={"note": _NOTE})
    copy = as_csv(source, MeasurementCache(folder=folder))
    read = _hashes(monkeypatch)
    assert [as_csv(source, MeasurementCache(folder=folder)) for _ in range(2)] == [copy, copy]
    assert read == [source, source]  # the copy, made here, recorded at once (its mtime set in the past)


def test_a_copy_changed_after_its_stamp_is_made_again(tmp_path, monkeypatch):
    cache, source, copy = _stamped(tmp_path)
    good = copy.read_bytes()
    st = copy.stat()
    damaged = good.replace(b"e-05,", b"e-06,", 1)
    assert damaged != good and len(damaged) == len(good)
    copy.write_bytes(damaged)
    os.utime(copy, ns=(st.st_atime_ns, st.st_mtime_ns))  # size and mtime as stamped: the ctime moved
    read = _hashes(monkeypatch)
    again = as_csv(source, cache)
    assert again == copy and copy in read and again.read_bytes() == good


def test_the_span_of_a_stamped_measurement_is_the_one_read_whole(tmp_path, monkeypatch):
    import syncobs.measurement as measurement
    from syncobs import MeasurementFileError
    from syncobs.measurement import MeasurementSpan, measurement_span

    folder = tmp_path / "cache"
    source = tmp_path / "m.mcap"
    meas = _measurement(seed=0)
    meas = Measurement(t=meas.t, F=meas.F, chi=meas.chi, q=np.ones((len(meas), 2)), u=np.zeros((len(meas), 2)))
    write_measurement(meas, source, metadata={"note": _NOTE})
    whole = MeasurementSpan.of(read_measurement(source))
    assert whole.n == 2 and whole.t_last == meas.t[-1]
    _settle()
    as_csv(source, MeasurementCache(folder=folder))  # the copy made: the span recorded with it
    reads = []
    monkeypatch.setattr(measurement, "read_measurement", lambda *a, **k: reads.append(a) or read_measurement(*a, **k))
    assert measurement_span(source, n=2, cache=MeasurementCache(folder=folder)) == whole and reads == []
    with pytest.raises(MeasurementFileError) as recorded:
        measurement_span(source, n=3, cache=MeasurementCache(folder=folder))
    with pytest.raises(MeasurementFileError) as read:
        read_measurement(source, n=3)
    assert str(recorded.value) == str(read.value) and reads == []
    _same_size_rewrite(source)  # another file: read whole again
    assert measurement_span(source, n=2, cache=MeasurementCache(folder=folder)) == whole and len(reads) == 1
