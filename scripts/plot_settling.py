#!/usr/bin/python3
"""Fig. 22: mean translational and rotational speed against time for the settling runs
of scripts/validate/settling; writes the PNG and updates docs/validation.md."""
import csv
import glob
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    t, v, w = [], [], []
    with open(path) as f:
        for row in csv.DictReader(f):
            t.append(float(row["t"]))
            v.append(max(float(row["mean_speed"]), 1e-300))
            w.append(max(float(row["mean_omega"]), 1e-300))
    return t, v, w


def main(runs, docs):
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    rows = []
    for d in sorted(glob.glob(os.path.join(runs, "memory_*"))):
        mem = "memory_true" in d
        t, v, w = read(os.path.join(d, "timeseries.csv"))
        style = "-" if mem else ":"
        ax[0].semilogy(t, v, style, color="C0" if mem else "C3", lw=1)
        ax[1].semilogy(t, w, style, color="C0" if mem else "C3", lw=1)
        tail = max(1, len(v) // 10)  # residual: mean over the last 10 % of the run
        rows.append((os.path.basename(d), mem, sum(v[-tail:]) / tail, sum(w[-tail:]) / tail))
    for a, label in zip(ax, ["mean speed [m/s]", "mean angular speed [rad/s]"]):
        a.set_xlabel("t [s]")
        a.set_ylabel(label)
        a.grid(True, which="both", alpha=0.3)
    ax[0].plot([], [], "-", color="C0", label="with memory")
    ax[0].plot([], [], ":", color="C3", label="without memory")
    ax[0].legend()
    fig.suptitle("750 spheres settling in a box (paper Fig. 22)")
    fig.tight_layout()
    os.makedirs(docs, exist_ok=True)
    png = os.path.join(docs, "fig22_settling.png")
    fig.savefig(png, dpi=120)

    table = ["| run | memory | residual mean speed [m/s] | residual mean angular speed [rad/s] |",
             "|---|---|---|---|"]
    for name, mem, v, w in rows:
        table.append(f"| {name} | {'yes' if mem else 'no'} | {v:.3g} | {w:.3g} |")
    section = ("## Residual velocity (Appendix B 1, Fig. 22)\n\n"
               "`scripts/validate/settling`: 750 spheres of 1 mm radius, e_n = e_t = 0.5, mu = 0.5, "
               "mu_r = 0.1, k_n from delta_max = 1 % R at 1 m/s, dt = T_c/20; residual = mean over the "
               "last 10 % of 1.5 s. Paper: below 1e-10 m/s and 1e-8 rad/s with memory, above 1e-4 m/s "
               "and 1e-1 rad/s without.\n\n" + "\n".join(table) +
               "\n\n![Fig. 22](fig22_settling.png)\n")
    md = os.path.join(docs, "validation.md")
    text = open(md).read() if os.path.exists(md) else "# Validation\n\n"
    pattern = re.compile(r"## Residual velocity.*?(?=\n## |\Z)", re.S)
    text = pattern.sub(section.rstrip("\n"), text) if pattern.search(text) else text.rstrip("\n") + "\n\n" + section
    with open(md, "w") as f:
        f.write(text)
    print(f"wrote {png} and {md}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
