"""``gmdh-monitor fit`` / ``run`` end to end on plant-like CSVs, and bad input."""

import itertools
import subprocess
import sys

import joblib
import numpy as np
import pandas as pd
import pytest

from gmdh_sklearn.monitor_cli import main

SIGNALS = ["CV", "P1", "P2", "T1", "X", "F"]
SPECS = ["--residual", "F=X,P1,P2,T1", "--residual", "X=CV,P1,P2,T1"]
#: A small network, a constant band and 3 folds: the quick test fits in about
#: a second (the slow tests run the defaults).
SMALL = ["--max-layers", "1", "--one-network", "--band", "constant", "--cv", "3",
         "-q"]
ONSET = 600  # the bias starts this many seconds into the watched record
BIAS = 0.15  # added to F: 3 x the plant's sensor noise sigma on F


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    """Fault-free CSVs (two records, a gap, a few NaN rows; ``ff_hour.csv``
    a third record more) and the watched record, fault-free and biased."""
    from gmdh_sklearn.damadics import PLANT_NOISE, fault_free_records

    recs = fault_free_records(
        1200, [11, 12, 13, 14], excitation="dgen", noise=dict(PLANT_NOISE)
    )
    parts, t0 = [], 0
    for r in recs:
        d = r[SIGNALS].reset_index(drop=True)
        d.insert(0, "time", t0 + np.arange(len(d), dtype=float))
        t0 += len(d) + 300
        parts.append(d)
    folder = tmp_path_factory.mktemp("plant")
    ff = pd.concat(parts[:2], ignore_index=True)
    ff.loc[500:503, "F"] = np.nan
    ff.to_csv(folder / "ff.csv", index=False)
    hour = pd.concat([*parts[:2], parts[3]], ignore_index=True)
    hour.loc[500:503, "F"] = np.nan
    hour.to_csv(folder / "ff_hour.csv", index=False)
    new = parts[2].copy()
    new.loc[new["time"] - new["time"].iloc[0] >= ONSET, "F"] += BIAS
    new.to_csv(folder / "bias.csv", index=False)
    parts[2].to_csv(folder / "ok.csv", index=False)
    return folder


def _fit(plant, out, *extra):
    return main(["fit", str(plant / "ff.csv"), *SPECS, "--out", str(out), *SMALL,
                 *extra])


@pytest.fixture(scope="module")
def fitted(plant, tmp_path_factory):
    """The folder of one quick ``gmdh-monitor fit`` on the fault-free CSV."""
    folder = tmp_path_factory.mktemp("fitted")
    assert _fit(plant, folder) == 0
    return folder


def test_fit_then_run_alarms_the_bias_not_the_fault_free_part(plant, fitted, tmp_path,
                                                              capsys):
    for name in ("detector.joblib", "report.md", "fit.png"):
        assert (fitted / name).is_file()
    report = (fitted / "report.md").read_text()
    assert "missing values at t=500.0..503.0 (in F)" in report
    assert "gap of 301 s" in report
    assert "| F | X, P1, P2, T1 |" in report

    assert main(["run", str(fitted / "detector.joblib"), str(plant / "bias.csv"),
                 "--out", str(tmp_path), "-q"]) == 0
    alarms = pd.read_csv(tmp_path / "alarms.csv")
    assert len(alarms) == 1200  # one row per input row
    t = alarms["time"] - alarms["time"].iloc[0]
    before, after = alarms[t < ONSET], alarms[t >= ONSET]
    assert before["alarm"].sum() == 0
    assert after["alarm"].any()
    first = after.loc[after["alarm"] == 1].iloc[0]
    assert first["residuals"] == "F"
    assert first["statistic_F"] > first["threshold_F"]
    assert (tmp_path / "run.png").is_file()
    summary = capsys.readouterr().out
    assert "1 alarm episode(s)" in summary


@pytest.mark.slow
def test_default_network_keeps_the_fault_free_record_quiet(plant, tmp_path):
    # an hour of history: from 40 minutes the calibrated thresholds sit at the
    # edge of a new record's fault-free excursions (monitoring.md, little history)
    out = tmp_path / "fit"
    history = plant / "ff_hour.csv"
    assert main(["fit", str(history), *SPECS, "--out", str(out), "-q"]) == 0
    assert main(["run", str(out / "detector.joblib"), str(plant / "ok.csv"),
                 "--out", str(tmp_path), "-q"]) == 0
    assert pd.read_csv(tmp_path / "alarms.csv")["alarm"].sum() == 0
    assert main(["run", str(out / "detector.joblib"), str(plant / "bias.csv"),
                 "--out", str(tmp_path), "-q"]) == 0
    alarms = pd.read_csv(tmp_path / "alarms.csv")
    t = alarms["time"] - alarms["time"].iloc[0]
    assert alarms.loc[t >= ONSET, "alarm"].mean() > 0.5


@pytest.mark.slow
def test_run_keeps_missing_rows_and_dates(plant, tmp_path, monkeypatch):
    """Date-time stamps in, the same stamps out; NaN rows have no alarm."""
    df = pd.read_csv(plant / "ff.csv")
    df["time"] = pd.Timestamp("2024-03-01") + pd.to_timedelta(df["time"], unit="s")
    df.to_csv(tmp_path / "ff_dates.csv", index=False)
    assert main(["fit", str(tmp_path / "ff_dates.csv"), *SPECS, "--out",
                 str(tmp_path), *SMALL]) == 0
    assert main(["run", str(tmp_path / "detector.joblib"),
                 str(tmp_path / "ff_dates.csv"), "--out", str(tmp_path), "-q"]) == 0
    alarms = pd.read_csv(tmp_path / "alarms.csv")
    assert alarms["time"].tolist() == df["time"].astype(str).tolist()
    assert alarms.loc[500:503, "alarm"].isna().all()
    assert (alarms.loc[500:503, "segment"] == -1).all()
    assert alarms["alarm"].notna().sum() == len(df) - 4
    # a long record is monitored a few whole segments per call: the same output
    from gmdh_sklearn.monitor_cli import _screen

    monkeypatch.setattr(_screen, "CHUNK_ROWS", 300)
    assert main(["run", str(tmp_path / "detector.joblib"),
                 str(tmp_path / "ff_dates.csv"), "--out", str(tmp_path / "c"),
                 "-q"]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "c" / "alarms.csv"), alarms)


def test_config_file_gives_the_same_detector(plant, tmp_path):
    pytest.importorskip("tomllib")
    (tmp_path / "m.toml").write_text(
        'time = "time"\n[residuals]\nF = ["X", "P1", "P2", "T1"]\n'
        '[detector]\ncv = 3\nstatistic = "ewma"\nband = "constant"\n'
        '[network]\nmax_layers = 1\n'
    )
    assert main(["fit", str(plant / "ff.csv"), "--config", str(tmp_path / "m.toml"),
                 "--out", str(tmp_path), "-q"]) == 0
    det = joblib.load(tmp_path / "detector.joblib")["detector"]
    assert det.statistic == "ewma" and det.cv == 3
    assert list(det.outputs_) == ["F"]
    assert [m.neuron for m in det.estimator] == ["narx_auto", "narx_auto_increment"]
    assert all(m.max_layers == 1 and m.degree == 2 for m in det.estimator)


# ------------------------------------------------------------------ bad input
def _bad(capsys, argv):
    code = main([*argv, "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    return err[0]


@pytest.fixture()
def small_csv(tmp_path):
    rng = np.random.default_rng(0)
    n = 400
    df = pd.DataFrame({"time": np.arange(n, dtype=float),
                       "u": rng.normal(size=n), "y": rng.normal(size=n)})
    df.to_csv(tmp_path / "d.csv", index=False)
    return tmp_path, df


def test_missing_column(capsys, small_csv):
    folder, _ = small_csv
    msg = _bad(capsys, ["fit", str(folder / "d.csv"), "--residual", "y=u,w",
                        "--out", str(folder)])
    assert "no column(s) w" in msg and "it has: time, u, y" in msg


def test_non_numeric_data(capsys, small_csv):
    folder, df = small_csv
    df["u"] = df["u"].astype(object)
    df.loc[7, "u"] = "broken"
    df.to_csv(folder / "d.csv", index=False)
    msg = _bad(capsys, ["fit", str(folder / "d.csv"), "--residual", "y=u",
                        "--out", str(folder)])
    assert "column 'u' is not numeric" in msg and "'broken' in data row 8" in msg


def test_time_going_backwards(capsys, small_csv):
    folder, df = small_csv
    df.loc[10, "time"] = 3.0
    df.to_csv(folder / "d.csv", index=False)
    msg = _bad(capsys, ["fit", str(folder / "d.csv"), "--residual", "y=u",
                        "--out", str(folder)])
    assert "goes backwards at data row 11" in msg and "sort the file" in msg


def test_too_little_fault_free_data(capsys, small_csv):
    folder, _ = small_csv
    msg = _bad(capsys, ["fit", str(folder / "d.csv"), "--residual", "y=u",
                        "--out", str(folder)])
    # 5 folds of 80 rows, 60 washed out at each start: 100 samples; 0.001 needs 999
    assert "too little fault-free data" in msg
    assert "100 out-of-fold samples" in msg and "at least 999 samples" in msg
    assert not (folder / "detector.joblib").exists()


def test_unreadable_files(capsys, small_csv):
    folder, _ = small_csv
    msg = _bad(capsys, ["fit", str(folder / "nope.csv"), "--residual", "y=u",
                        "--out", str(folder)])
    assert "no such file" in msg
    (folder / "d.parquet").write_bytes(b"not parquet")
    msg = _bad(capsys, ["fit", str(folder / "d.parquet"), "--residual", "y=u",
                        "--out", str(folder)])
    assert "Parquet" in msg
    msg = _bad(capsys, ["run", str(folder / "d.csv"), str(folder / "d.csv"),
                        "--out", str(folder)])
    assert "saved detector" in msg


def test_bad_specs_and_settings(capsys, small_csv):
    folder, _ = small_csv
    data = str(folder / "d.csv")
    assert "not OUTPUT=INPUT" in _bad(
        capsys, ["fit", data, "--residual", "y", "--out", str(folder)])
    assert "no residual models" in _bad(capsys, ["fit", data, "--out", str(folder)])
    assert "no time column 'when'" in _bad(
        capsys, ["fit", data, "--residual", "y=u", "--time", "when", "--out",
                 str(folder)])
    assert "must be > 0" in _bad(
        capsys, ["fit", data, "--residual", "y=u", "--cv", "0", "--out", str(folder)])
    assert "false_alarm_rate" in _bad(
        capsys, ["fit", data, "--residual", "y=u", "--false-alarm-rate", "0.7",
                 "--out", str(folder)])


@pytest.mark.slow
def test_entry_point_runs_as_a_module():
    proc = subprocess.run([sys.executable, "-m", "gmdh_sklearn.monitor_cli", "fit",
                           "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "--residual" in proc.stdout


@pytest.mark.slow
def test_run_with_a_saved_isolator_adds_the_diagnosis(plant, fitted, tmp_path):
    from gmdh_sklearn import FaultIsolator
    from gmdh_sklearn.damadics import PLANT_NOISE, fault_free_records

    bundle = joblib.load(fitted / "detector.joblib")
    frames, labels, groups = [], [], []
    recs = fault_free_records(1200, [21, 22, 23, 24], noise=dict(PLANT_NOISE))
    for i, rec in enumerate(recs):
        out, label = ("F", "F bias") if i % 2 == 0 else ("X", "X bias")
        d = rec[SIGNALS].reset_index(drop=True)
        d.loc[300:, out] += 3 * PLANT_NOISE[out]
        frames.append(d)
        labels += ["OK"] * 300 + [label] * (len(d) - 300)
        groups += [i] * len(d)
    X = pd.concat(frames, ignore_index=True)[bundle["columns"]]
    from threadpoolctl import threadpool_limits

    iso = FaultIsolator(bundle["detector"], windows=(30,), cv=2, random_state=0)
    with threadpool_limits(limits=1, user_api="openmp"):  # small fits, shared cores
        iso.fit(X, np.array(labels), groups=np.array(groups))
    joblib.dump(iso, tmp_path / "iso.joblib")
    assert main(["run", str(fitted / "detector.joblib"), str(plant / "bias.csv"),
                 "--isolator", str(tmp_path / "iso.joblib"), "--out", str(tmp_path),
                 "-q"]) == 0
    alarms = pd.read_csv(tmp_path / "alarms.csv", keep_default_na=False)
    on = alarms["alarm"] == 1
    assert on.any()
    assert (alarms.loc[~on, "diagnosis"] == "OK").all()
    assert (alarms.loc[on, "diagnosis"].str.contains("F bias")).mean() > 0.8


def test_config_without_a_toml_reader_says_what_to_do(capsys, small_csv, monkeypatch):
    """Python 3.10 without tomli: one line naming both ways out."""
    folder, _ = small_csv
    (folder / "m.toml").write_text('[residuals]\ny = ["u"]\n')
    monkeypatch.setitem(sys.modules, "tomllib", None)
    monkeypatch.setitem(sys.modules, "tomli", None)
    msg = _bad(capsys, ["fit", str(folder / "d.csv"), "--config",
                        str(folder / "m.toml"), "--out", str(folder)])
    assert "needs Python 3.11+ (tomllib) or the tomli package" in msg
    assert "--residual" in msg


def test_run_checks_the_new_data_before_any_work(capsys, plant, fitted, tmp_path):
    df = pd.read_csv(plant / "ok.csv")
    df.drop(columns="P2").to_csv(tmp_path / "new.csv", index=False)
    run = ["run", str(fitted / "detector.joblib"), str(tmp_path / "new.csv"),
           "--out", str(tmp_path)]
    assert "no column(s) P2" in _bad(capsys, run)
    df.loc[6, "time"] = df.loc[5, "time"]
    df.to_csv(tmp_path / "new.csv", index=False)
    assert "repeats a time at data row 7" in _bad(capsys, run)
    assert not (tmp_path / "alarms.csv").exists()


@pytest.mark.slow
def test_several_records_in_parallel_give_each_its_own_alarms(plant, fitted, tmp_path,
                                                              capsys):
    det = str(fitted / "detector.joblib")
    for name in ("bias", "ok"):
        assert main(["run", det, str(plant / f"{name}.csv"), "--out",
                     str(tmp_path / "one" / name), "-q"]) == 0
    capsys.readouterr()
    assert main(["run", det, str(plant / "bias.csv"), str(plant / "ok.csv"),
                 "--n-jobs", "2", "--out", str(tmp_path / "many"), "-q"]) == 0
    summary = capsys.readouterr().out
    assert summary.index("bias.csv") < summary.index("ok.csv")
    for name in ("bias", "ok"):
        pd.testing.assert_frame_equal(
            pd.read_csv(tmp_path / "many" / name / "alarms.csv"),
            pd.read_csv(tmp_path / "one" / name / "alarms.csv"),
        )
    code = main(["run", det, str(plant / "ok.csv"), str(plant / "ok.csv"),
                 "--out", str(tmp_path), "-q"])
    assert code == 2
    assert "share the file name 'ok'" in capsys.readouterr().err


@pytest.mark.slow
def test_dask_cluster_screens_the_records_like_local_workers(plant, fitted, tmp_path):
    distributed = pytest.importorskip("distributed")
    det = str(fitted / "detector.joblib")
    files = [str(plant / "bias.csv"), str(plant / "ok.csv")]
    assert main(["run", det, *files, "--out", str(tmp_path / "local"), "-q"]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        assert main(["run", det, *files, "--dask", cluster.scheduler_address,
                     "--out", str(tmp_path / "dask"), "-q"]) == 0
    for name in ("bias", "ok"):
        pd.testing.assert_frame_equal(
            pd.read_csv(tmp_path / "dask" / name / "alarms.csv"),
            pd.read_csv(tmp_path / "local" / name / "alarms.csv"),
        )


@pytest.mark.slow  # the client tries to connect for its 30-s timeout
def test_dask_without_a_scheduler_is_one_line(capsys, small_csv):
    pytest.importorskip("distributed")
    folder, _ = small_csv
    msg = _bad(capsys, ["fit", str(folder / "d.csv"), "--residual", "y=u",
                        "--dask", "tcp://127.0.0.1:1", "--out", str(folder)])
    assert "--dask: cannot connect to 'tcp://127.0.0.1:1'" in msg


def test_follow_prints_the_alarms_of_the_batch_run(plant, fitted, tmp_path, capsys):
    """A file that grows in steps (a partial last line too): --follow prints
    an ALARM line for exactly the rows the batch run alarms."""
    import threading
    import time

    source = (plant / "bias.csv").read_text()
    # a gap and missing values in the watched record: the cuts of the batch run
    lines = source.splitlines(keepends=True)
    head, rows = lines[0], lines[1:]
    rows[300] = ",".join(rows[300].split(",")[:-1]) + ",\n"  # F missing
    rows = [*rows[:700], *(_shift_time(r, 500.0) for r in rows[700:])]
    whole = tmp_path / "whole.csv"
    whole.write_text(head + "".join(rows))
    assert main(["run", str(fitted / "detector.joblib"), str(whole), "--out",
                 str(tmp_path / "batch"), "-q"]) == 0
    batch = pd.read_csv(tmp_path / "batch" / "alarms.csv")
    expected = batch.loc[batch["alarm"] == 1, "time"].map(str).tolist()
    capsys.readouterr()

    grown = tmp_path / "grown.csv"
    status = []
    follower = threading.Thread(target=lambda: status.append(main([
        "run", str(fitted / "detector.joblib"), str(grown), "--follow", "--poll",
        "0.02", "--idle-timeout", "1.5", "-q"])))
    follower.start()
    text = head + "".join(rows)
    # steps through the file, some of them mid-line
    cuts = [c * len(text) // 1000 for c in (0, 17, 18, 500, 501, 777, 1000)]
    for a, b in itertools.pairwise(cuts):
        with open(grown, "a") as fh:
            fh.write(text[a:b])
        time.sleep(0.1)
    follower.join(timeout=120)
    assert status == [0]
    out = capsys.readouterr().out.splitlines()
    printed = [line.split()[0] for line in out if "  ALARM  " in line]
    assert expected and printed == expected
    assert out[-1].endswith(f"followed {len(batch) - 1} rows, {len(expected)} alarmed")


def _shift_time(row, dt):
    t, rest = row.split(",", 1)
    return f"{float(t) + dt},{rest}"
