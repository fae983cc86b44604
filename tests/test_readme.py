"""The README's code runs as written: its fmpy example against the built native FMUs, checked against the
offline engine (what the example must compute, by a second path)."""

import re
from pathlib import Path

import numpy as np

from syncobs import SyncObserver, paper_2dof
from syncobs.fmi.build import build_fmus

ROOT = Path(__file__).resolve().parents[1]


def _block(after: str, language: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    found = re.search(re.escape(after) + r"\s*```" + language + r"\n(.*?)```", text, flags=re.S)
    assert found, f"README: no {language} block after {after!r}"
    return found.group(1)


def test_the_minimal_fmpy_example_runs_and_is_the_offline_observer(tmp_path, monkeypatch, capsys):
    build_fmus(ROOT / "fmu_src", tmp_path / "fmus", native=True, only=("SyncObserver",))
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(_block("Minimal fmpy:", "python"), "README.md", "exec"), scope)
    result, inputs = scope["result"], scope["inputs"]
    assert float(capsys.readouterr().out.split()[-1]) == result["q[1]"][-1]
    # fmpy hands no input derivatives: the FMU holds F over each step (zoh), as the offline engine with zoh
    offline = SyncObserver(paper_2dof(), 5e-5, input_hold="zoh").run(inputs["F[1]"], inputs["chi[1]"], q0=[1e-3, 0.0])
    np.testing.assert_array_equal(result["q[1]"], offline.q[: result.size, 0])
    np.testing.assert_array_equal(result["q[2]"], offline.q[: result.size, 1])
