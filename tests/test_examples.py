"""Every example script runs to completion in fast mode."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script, tmp_path):
    env = dict(os.environ, GMDH_EXAMPLES_FAST="1", MPLBACKEND="Agg",
               GMDH_EXAMPLES_OUT=str(tmp_path))
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, env=env,
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, (
        f"{script.name} exited with {proc.returncode}\n"
        f"--- stdout ---\n{proc.stdout[-3000:]}\n--- stderr ---\n{proc.stderr[-5000:]}"
    )


def test_there_are_examples():
    assert any(p.name == "plot_static_gmdh.py" for p in EXAMPLES)


def test_examples_and_benchmarks_import_public_names_only():
    import re

    root = Path(__file__).resolve().parents[1]
    # a private module anywhere in the path (gmdh_sklearn._x, gmdh_sklearn.a._x),
    # or a private name imported from a public one
    private = re.compile(
        r"(from|import) gmdh_sklearn(\.[a-z]\w*)*\._"
        r"|from gmdh_sklearn[\w.]* import [^#]*(?<![\w.])_[a-z]"
    )
    scripts = [*EXAMPLES, *sorted((root / "benchmarks").glob("*.py"))]
    offenders = [
        f"{p.name}:{i}"
        for p in scripts
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if private.search(line)
    ]
    assert offenders == []
