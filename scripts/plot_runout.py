#!/usr/bin/python3
"""Fig. 10, 11 and 24 of Huet et al. (2021): (L_inf - L0)/L0, H0/H_inf and the centre of
mass displacement (x_inf - x0)/x0 against a = H0/L0, with the image method's error bars
(run-out from the 20 % and 1 % thresholds, heights from the quartiles) and the
literature's scaling laws (data/reference/scaling_laws.json).

Inputs: sweep.csv tables (tangle sweep) and/or run directories with analysis.json.
Runs of one sweep cell are also drawn as their ensemble mean with the spread (min-max).

  scripts/plot_runout.py runs/sweep_small/sweep.csv -o figures/
  scripts/plot_runout.py runs/crosses_demo -o figures/
"""
import argparse
import os
from collections import defaultdict

import numpy as np

from plot_common import draw_laws, fail, load_analysis, num, plt, read_rows, save


def runs_from(paths):
    runs = []
    for p in paths:
        if p.endswith(".csv"):
            for r in read_rows(p):
                if r.get("status") != "analysed":
                    continue
                runs.append({k: (num(v) if k not in ("cell", "regime", "status", "dir") and not k.startswith("grid_")
                                 else v) for k, v in r.items()})
        else:
            a = load_analysis(p)
            d = a.get("deposit")
            if not d:
                fail(f"{p}: analysis.json has no deposit (no snapshots?)")
            r = {k: num(d.get(k)) for k in ("a", "runout", "runout_min", "runout_max", "height_ratio",
                                             "height_ratio_min", "height_ratio_max", "com_displacement")}
            r["cell"] = os.path.basename(os.path.normpath(p))
            r["regime"] = d.get("regime", "")
            runs.append(r)
    return runs


ENSEMBLE_COLOURS = ("tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive")


def cell_label(r):
    """A sweep cell's grid values, `contact_model=point, L0=0.04` (the last part of each key)."""
    return ", ".join(f"{k[len('grid_'):].split('.')[-1]}={v}" for k, v in sorted(r.items()) if k.startswith("grid_"))


def panel(runs, key, lo, hi, ylabel, quantity, path, title):
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    colours = {"collapsed": "k", "fractured": "tab:blue", "stable": "tab:red"}
    for regime in ("collapsed", "fractured", "stable"):
        sel = [r for r in runs if r["regime"] == regime and np.isfinite(r[key]) and r["a"] > 0]
        if not sel:
            continue
        a = np.array([r["a"] for r in sel])
        y = np.array([r[key] for r in sel])
        err = None
        if lo and hi:
            ylo = np.array([r.get(lo, np.nan) for r in sel])
            yhi = np.array([r.get(hi, np.nan) for r in sel])
            err = np.vstack([np.clip(y - ylo, 0, None), np.clip(yhi - y, 0, None)])
            err = np.nan_to_num(err)
        ax.errorbar(a, y, yerr=err, fmt="o", ms=4, mfc="none", color=colours[regime], capsize=2, lw=0.8,
                    label=f"tangle, {regime} ({len(sel)})")
    # Ensemble means per cell (more than one seed). A few cells each get their own colour and
    # their grid values as the label (cells that differ by a model, not by a, would
    # otherwise be one orange cloud); many share one label.
    cells = defaultdict(list)
    for r in runs:
        if np.isfinite(r[key]) and r["a"] > 0:
            cells[r["cell"]].append(r)
    ens = [(cell_label(v[0]), np.mean([r["a"] for r in v]), np.mean([r[key] for r in v]), min(r[key] for r in v),
            max(r[key] for r in v)) for _, v in sorted(cells.items()) if len(v) > 1]
    if 0 < len(ens) <= len(ENSEMBLE_COLOURS):
        for (name, ea, ey, emin, emax), c in zip(ens, ENSEMBLE_COLOURS):
            ax.errorbar([ea], [ey], yerr=[[ey - emin], [emax - ey]], fmt="D", ms=6, color=c, capsize=3,
                        label=f"mean (min-max){': ' + name if name else ''}")
    elif ens:
        _, ea, ey, emin, emax = map(np.array, zip(*ens))
        ax.errorbar(ea, ey, yerr=[ey - emin, emax - ey], fmt="D", ms=6, color="tab:orange", capsize=3,
                    label="ensemble mean (min-max)")
    draw_laws(ax, quantity)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("$a = H_0/L_0$")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=6, loc="best")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    save(fig, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("inputs", nargs="+", help="sweep.csv files or run directories")
    ap.add_argument("-o", "--out", default=".", help="output directory")
    args = ap.parse_args()
    runs = runs_from(args.inputs)
    # A stable run has no run-out to put on a log axis.
    moved = [r for r in runs if r["regime"] != "stable"]
    if not runs:
        fail("no analysed runs")
    panel(moved or runs, "runout", "runout_min", "runout_max", "$(L_\\infty - L_0)/L_0$", "runout",
          os.path.join(args.out, "fig10_runout.png"), "Fig. 10: run-out (error bars: 20 % and 1 % thresholds)")
    panel(runs, "height_ratio", "height_ratio_min", "height_ratio_max", "$H_0/H_\\infty$", "height_ratio",
          os.path.join(args.out, "fig11_height.png"), "Fig. 11: height ratio (error bars: quartiles)")
    panel(moved or runs, "com_displacement", None, None, "$(x_\\infty - x_0)/x_0$", "com_displacement",
          os.path.join(args.out, "fig24_com.png"), "Fig. 24: centre of mass displacement")


if __name__ == "__main__":
    main()
