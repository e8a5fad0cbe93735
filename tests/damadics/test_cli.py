"""End-to-end tests of the gmdh-damadics CLI on a tiny subset."""

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from gmdh_sklearn.damadics import _cli
from gmdh_sklearn.damadics._cli import (
    build_parser,
    config_from_args,
    main,
    validate_args,
)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """One quick CLI run on two faults (7 scenarios), shared by the tests."""
    out = tmp_path_factory.mktemp("report")
    cap = pytest.MonkeyPatch()
    import io

    stdout, stderr = io.StringIO(), io.StringIO()
    cap.setattr(sys, "stdout", stdout)
    cap.setattr(sys, "stderr", stderr)
    results = []

    def run_and_keep(*args, **kwargs):
        results.append(_cli.run_benchmark_original(*args, **kwargs))
        return results[-1]

    cap.setattr(_cli, "run_benchmark_original", _cli.run_benchmark, raising=False)
    cap.setattr(_cli, "run_benchmark", run_and_keep)
    try:
        status = main(
            [
                "--scenarios",
                "f18,f19",
                "--quick",
                "--out",
                str(out),
                "--n-jobs",
                "1",
                "--seed",
                "3",
            ]
        )
    finally:
        cap.undo()
    return out, status, stdout.getvalue(), stderr.getvalue(), results[0]


def test_cli_writes_report_csvs_and_pngs(report):
    out, status, _, _, _ = report
    assert status == 0
    for name in (
        "report.md",
        "scenarios.csv",
        "table1.csv",
        "table2.csv",
        "table2_published.csv",
        "table2_comparison.csv",
        "validation_fault_free.csv",
        "table2_heatmap.png",
        "fig8_system_vs_model.png",
        "fig9_residuals_f18_S.png",
    ):
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 100, name
    scen = pd.read_csv(out / "scenarios.csv")
    assert len(scen) == 7
    assert set(scen["fault"]) == {"f18", "f19"}
    assert set(scen["label"]) <= {"DM_F", "DM_X", "DM_F,X", "ND"}
    # the big bypass opening and flow-sensor faults are seen by the F residual
    big = scen[(scen["mode"] == "B")]
    assert big["detected"].all()
    assert big["label"].str.contains("DM_F").all()
    assert (big["t_dt"] >= 0).all() and (big["t_dt"] <= 60).all()
    t1 = pd.read_csv(out / "table1.csv")
    assert len(t1) == 6 and set(t1["output"]) == {"F", "X"}
    assert (t1[["SSE_t", "SSE_v"]] > 0).all().all()
    val = pd.read_csv(out / "validation_fault_free.csv")
    assert len(val) == 2 and val["r_fd"].between(0, 1).all()


def test_cli_prints_tables_and_summary(report):
    out, _, stdout, stderr, _ = report
    assert "## Table 1" in stdout and "dynamic GMDH" in stdout
    assert "## Table 2" in stdout and "| f18 |" in stdout
    assert "Detected scenarios:" in stdout and "False detection rate" in stdout
    assert "time-compressed" in stdout  # f18 incipient ran compressed
    assert "simulating 7 Step-I scenarios" in stderr  # progress goes to stderr
    text = (out / "report.md").read_text()
    assert "## Table 2" in text and "time-compressed" in text
    assert "--scenarios f18,f19" in text  # the command is recorded


def _exit_line(capsys, argv):
    """Exit status and stderr of an invalid command line."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    return exc.value.code, err


def test_cli_quiet_and_bad_arguments(tmp_path, capsys):
    for argv, match in [
        (["--scenarios", "f3B"], "--scenarios: DGen defines no mode B"),
        (["--n-jobs", "x"], "--n-jobs: invalid int value"),
        (["--n-jobs", "0"], "--n-jobs: must be a positive number"),
    ]:
        code, err = _exit_line(capsys, [*argv, "--out", str(tmp_path)])
        assert code == 2 and match in err and err.count("\n") == 1, err


def test_cli_report_falls_back_when_writing_fails(report, tmp_path, capsys):
    *_, result = report
    (tmp_path / "report.md").mkdir()  # the report file cannot be written
    where, status = _cli._write_report_or_fallback(
        result, tmp_path, command="gmdh-damadics", figures=False
    )
    err = capsys.readouterr().err
    assert status == 1 and where != str(tmp_path)
    assert f"the results are written to {where} instead" in err
    text = (Path(where) / "report.md").read_text()
    assert "## Table 2" in text
    assert len(pd.read_csv(Path(where) / "scenarios.csv")) == 7


def test_parser_defaults():
    args = build_parser().parse_args([])
    cfg = config_from_args(args)
    assert args.out == "damadics-report"
    assert cfg.scenarios is None and not cfg.full and cfg.random_state == 0
    assert cfg.n_jobs >= 1
    cfg = config_from_args(
        build_parser().parse_args(
            ["--full", "--scenarios", "1,2", "--seed", "5", "--n-jobs", "2"]
        )
    )
    assert cfg.full and cfg.scenarios == [("f1", "S"), ("f1", "M")]
    assert cfg.random_state == 5 and cfg.n_jobs == 2


def test_python_m_entry_point_help():
    res = subprocess.run(
        [sys.executable, "-m", "gmdh_sklearn.damadics", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 0
    assert "--scenarios" in res.stdout and "--full" in res.stdout
    assert "--quick" not in res.stdout  # hidden option


def test_isolation_is_default_and_no_isolation_skips_it():
    cfg = config_from_args(build_parser().parse_args([]))
    assert cfg.isolation and cfg.isolation_training is None  # the default set
    assert not config_from_args(build_parser().parse_args(["--no-isolation"])).isolation
    cfg = config_from_args(build_parser().parse_args(["--quick"]))
    assert cfg.isolation and cfg.isolation_training.n_per_fault == 1
    text = build_parser().format_help()
    assert "--no-isolation" in text and "--isolation " not in text


def test_deprecated_isolation_flag_warns_and_changes_nothing(tmp_path, capsys):
    parser = build_parser()
    args = parser.parse_args(["--isolation", "--out", str(tmp_path)])
    cfg = validate_args(parser, args)
    assert "--isolation is deprecated" in capsys.readouterr().err
    assert cfg == validate_args(parser, parser.parse_args(["--out", str(tmp_path)]))


def test_cli_default_run_reports_table3(report):
    out, _, stdout, _, result = report
    csv = pd.read_csv(out / "table3.csv")
    assert list(csv.columns) == [
        "fault", "mode", "isolated", "diagnosis", "t_it", "r_fi", "r_ti", "r_mi",
        "fs_i", "dacc",
    ]
    assert len(csv) == 7 and set(csv["fault"]) == {"f18", "f19"}
    assert (out / "table3_confusion.png").stat().st_size > 100
    text = (out / "report.md").read_text()
    assert "## Table 3 — fault isolation" in text and "Isolability structure" in text
    assert "## Table 3 — fault isolation (summary)" in stdout
    s = result.isolation.summary
    assert f"**{s['n_isolated']} / 7**" in stdout
    assert 0 < result.timings["isolation_s"] < result.timings["total_s"]


@pytest.mark.slow
def test_plant_noise_flag_gives_the_report_of_the_public_plant_like_call(tmp_path):
    """``gmdh-damadics --plant-noise`` is ``run_benchmark(BenchmarkConfig
    .plant_like())``: the same tables, cell for cell (small configuration)."""
    from gmdh_sklearn.damadics import BenchmarkConfig, run_benchmark, write_report

    flags = ["--scenarios", "f18B", "--no-table1", "--no-isolation",
             "--no-figures", "--quiet", "--n-jobs", "1", "--quick"]
    assert main(["--plant-noise", *flags, "--out", str(tmp_path / "cli")]) == 0
    cfg = BenchmarkConfig.plant_like(
        scenarios="f18B", table1=False, isolation=False, n_jobs=1
    ).quick()
    write_report(run_benchmark(cfg), tmp_path / "api", figures=False)
    for name in ("scenarios.csv", "table2_comparison.csv", "validation_fault_free.csv"):
        cli = pd.read_csv(tmp_path / "cli" / name)
        api = pd.read_csv(tmp_path / "api" / name)
        pd.testing.assert_frame_equal(cli, api)
    assert len(pd.read_csv(tmp_path / "api" / "scenarios.csv")) == 1
