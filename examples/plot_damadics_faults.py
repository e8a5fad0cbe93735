"""
DAMADICS: what the faults do to the measurements
================================================

The DAMADICS benchmark actuator (a control valve with pneumatic servomotor
and positioner) is driven by DGen's sine inputs. A fault-free run is plotted
beside four abrupt faults, one per fault group, all with the same noise seed
so that every difference is the fault:

* f1  valve clogging (valve group): the valve cannot close beyond 25 %,
* f10 diaphragm perforation (servomotor): air leak and less diaphragm area,
* f13 rod-displacement sensor fault (positioner): X' still follows CV, but
  the true position (and so the flow F') does not,
* f18 bypass valve opened (external): extra flow, X' unchanged.

All faults start at t = 900 s (``t_from`` of Step I). Set the environment
variable ``GMDH_EXAMPLES_FAST=1`` for a short run; figures go to
``$GMDH_EXAMPLES_OUT`` or a temporary folder.
"""

import os
import tempfile
from pathlib import Path

import matplotlib

if os.environ.get("GMDH_EXAMPLES_FAST"):
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from gmdh_sklearn.damadics import Scenario, fault_free_record, run_scenarios

FAST = bool(os.environ.get("GMDH_EXAMPLES_FAST"))
out_dir = Path(os.environ.get("GMDH_EXAMPLES_OUT") or tempfile.mkdtemp())
out_dir.mkdir(parents=True, exist_ok=True)
duration = 1200 if FAST else 1500
seed = 0

faults = [(1, "big"), (10, "big"), (13, "small"), (18, "small")]
scenarios = [Scenario(f, m, duration=duration) for f, m in faults]
ok = fault_free_record(duration, random_state=seed)
# the four scenarios share DGen's inputs: they run as lanes of one time loop
runs = run_scenarios(scenarios, random_state=seed)

# %%
# Mean effect of each fault over t = 950..1199 s (normalised units)
print("fault  group       dX' mean  dF' mean")
for sc, df in zip(scenarios, runs, strict=True):
    d = (df - ok).loc[950:1199]
    print(f"{sc.name:6s} {sc.info.group:11s} {d['X'].mean():+8.3f}  "
          f"{d['F'].mean():+8.3f}")

# %%
# X' and F' around the fault start
window = slice(700, duration - 1)
fig, axes = plt.subplots(2, len(scenarios), figsize=(14, 5.5), sharex=True,
                         sharey="row")
for j, (sc, df) in enumerate(zip(scenarios, runs, strict=True)):
    for i, col in enumerate(("X", "F")):
        ax = axes[i, j]
        ax.plot(ok.loc[window].index, ok.loc[window, col], color="0.6", lw=1,
                label="fault-free")
        ax.plot(df.loc[window].index, df.loc[window, col], color="C3", lw=1,
                label=sc.name)
        ax.axvline(sc.t_from, color="k", ls=":", lw=0.8)
        ax.set_ylim(-0.05, 1.05)
        if j == 0:
            ax.set_ylabel(f"{col}' (normalised)")
        if i == 0:
            ax.set_title(f"{sc.name}: {sc.info.name}\n({sc.info.group})",
                         fontsize=9)
            ax.legend(loc="lower left", fontsize=7)
        else:
            ax.set_xlabel("time (s)")
fig.tight_layout()
path = out_dir / "damadics_faults.png"
fig.savefig(path, dpi=100)
print(f"figure written to {path}")
if not FAST:
    plt.show()
