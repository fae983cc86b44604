"""The help of ``syncobs build-fmu`` names every FMU the builder knows (syncobs.fmi.interface.FMUS)."""

import re

import pytest

from syncobs.cli import main
from syncobs.fmi.interface import FMUS


def _help(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    return re.sub(r"\s+", " ", capsys.readouterr().out)


def test_build_fmu_help_names_every_fmu_the_builder_builds(capsys):
    assert len(FMUS) == 4
    text = _help(["build-fmu", "--help"], capsys)
    described = re.search(r"build the FMUs \(([^)]*)\)", text)
    assert described, text
    assert sorted(described.group(1).split(", ")) == sorted(FMUS)
    choices = re.search(r"--only \{([^}]*)\}", text).group(1).split(",")
    assert sorted(choices) == sorted(FMUS)
    overview = _help(["--help"], capsys)
    line = re.search(r"build-fmu build the FMUs \(([^)]*)\)", overview)
    assert line and sorted(line.group(1).split(", ")) == sorted(FMUS)
