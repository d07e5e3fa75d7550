"""docs/tutorial.md runs as written: its files are written, its commands give their exit codes."""

from __future__ import annotations

import json
import re
import shlex

from conftest import REPO
from jumpopt.cli import main

TUTORIAL = REPO / "docs" / "tutorial.md"


def blocks(text: str) -> list[tuple[str, str]]:
    return re.findall(r"```(yaml|console)\n(.*?)```", text, flags=re.S)


def test_the_tutorial_runs_as_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    ran = 0
    for kind, body in blocks(TUTORIAL.read_text(encoding="utf-8")):
        if kind == "yaml":
            name = re.match(r"# file: (\S+)\n", body).group(1)
            (tmp_path / name).write_text(body, encoding="utf-8")
            continue
        command, expected = re.match(r"\$ jumpopt (.*)\n# exit (\d)\n", body).groups()
        code = main(shlex.split(command))
        output = capsys.readouterr()
        assert code == int(expected), (command, output.err)
        ran += 1
    assert ran == 7
    replanned = json.loads((tmp_path / "out" / "6deg" / "summary.json").read_text())
    assert replanned["details"]["warm_start"]["guess"] == "solution"
    assert replanned["solver"]["iterations"] <= 6
    assert "ZMP lies" in (tmp_path / "out" / "heuristic" / "summary.json").read_text()
    import csv

    rows = list(csv.DictReader((tmp_path / "out" / "sweep" / "sweep.csv").open()))
    assert len(rows) == 3 * 2
    assert {(r["variant"], r["outcome"]) for r in rows} == {("heuristic", "violates"),
                                                            ("optimized", "ok")}
    assert (tmp_path / "my_jump_1kHz.csv").read_text().count("\n") > 100
