"""The cells of the passes of sim/prediction_sweeps.sh (KEEP_CSV=1, exact model), for the
analyses of sim/prediction_convergence.sh and sim/prediction_shadow.sh. Not a tool of its own.

load(work, name, tool) reads work/name/exact/*/sweep.csv and returns, per cell keyed by
(map, x, y) as written: bounded (the simulator keeps every actuated |dq| inside the envelope for
the run, without a fault), t (the envelope time, or the stop reason), accept (the prediction's
verdict) and div (predict_divergence_rad, the shadow's largest divergence; inf: lost).
It exits naming `tool` when the pass has no cells."""
import csv
import glob
import os
import sys


def load(work, name, tool):
    cells = {}
    for f in sorted(glob.glob(os.path.join(work, name, "exact", "*", "sweep.csv"))):
        m = os.path.basename(os.path.dirname(f))
        with open(f) as fh:
            for r in csv.DictReader(fh):
                cells[(m, r["x"], r["y"])] = {
                    "bounded": r["t_envelope_s"] == "" and r["stop"] == "duration",
                    "t": r["t_envelope_s"] or r["stop"],
                    "accept": r["predict"] == "accept",
                    "div": float(r["predict_divergence_rad"]),
                }
    if not cells:
        sys.exit(tool + ": no cells in pass " + name)
    return cells
