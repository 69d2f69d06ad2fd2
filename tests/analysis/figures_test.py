#!/usr/bin/python3
"""End-to-end test of `tangle analyze`, `tangle sweep --table` and the figure scripts on
synthetic run directories written to the snapshot spec (docs/output.md) by h5py: a
block of 4 x 4 x 2 mm bricks behind a gate, which either stays (stable) or has its top
half moved past the gate (collapsed). Checks analysis.json's numbers and that every
PNG exists and is not empty.

  figures_test.py TANGLE_ANALYZE_BINARY WORK_DIR
"""
import json
import math
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SIZE = np.array([4e-3, 4e-3, 2e-3])
W, L0, NX, NY, NZ = 20e-3, 20e-3, 5, 5, 10


def block(nx, ny, nz, x0=0.0, z0=0.0):
    return np.array([[x0 + (i + 0.5) * SIZE[0], (j + 0.5) * SIZE[1], z0 + (k + 0.5) * SIZE[2]]
                     for i in range(nx) for j in range(ny) for k in range(nz)])


def walls(g):
    spec = [("floor", "plane", [0, 0, 0], [0, 0, 1]), ("back", "plane", [0, 0, 0], [1, 0, 0]),
            ("end", "plane", [0.3, 0, 0], [-1, 0, 0]), ("side_low", "plane", [0, 0, 0], [0, 1, 0]),
            ("side_high", "plane", [0, W, 0], [0, -1, 0]), ("gate", "rectangle", [L0, W / 2, 0.05], [-1, 0, 0])]
    for k, (name, kind, p, n) in enumerate(spec):
        w = g.create_group(str(k))
        w.attrs["name"] = name
        w.attrs["kind"] = kind
        w.attrs["point"] = np.array(p, float)
        w.attrs["normal"] = np.array(n, float)
        w.attrs["u"] = np.array([0, 1, 0], float)
        w.attrs["v"] = np.array([0, 0, 1], float)
        w.attrs["half_u"] = W / 2 if kind == "rectangle" else 0.0
        w.attrs["half_v"] = 0.05 if kind == "rectangle" else 0.0
        w.attrs["active"] = np.int64(0 if name == "gate" else 1)


def contacts_of(x, mass):
    """Vertical neighbours carry the weight above them; floor and side contacts."""
    ia, ib, wall, point, normal, force = [], [], [], [], [], []
    key = {tuple(np.round(p / SIZE * 2).astype(int)): k for k, p in enumerate(x)}
    for k, p in enumerate(x):
        above = sum(1 for q in x if abs(q[0] - p[0]) < 1e-9 and abs(q[1] - p[1]) < 1e-9 and q[2] > p[2])
        up = key.get(tuple(np.round((p + [0, 0, SIZE[2]]) / SIZE * 2).astype(int)))
        if up is not None:
            ia.append(min(k, up)); ib.append(max(k, up)); wall.append(-1)
            point.append(p + [0, 0, SIZE[2] / 2]); normal.append([0, 0, 1 if k < up else -1])
            force.append([0, 0, (above) * mass * 9.81])
        right = key.get(tuple(np.round((p + [SIZE[0], 0, 0]) / SIZE * 2).astype(int)))
        if right is not None:
            ia.append(min(k, right)); ib.append(max(k, right)); wall.append(-1)
            point.append(p + [SIZE[0] / 2, 0, 0]); normal.append([1, 0, 0]); force.append([0.01 * mass * 9.81, 0, 0])
        if p[2] < SIZE[2]:
            ia.append(k); ib.append(0); wall.append(0); point.append([p[0], p[1], 0]); normal.append([0, 0, 1])
            force.append([0, 0, (above + 1) * mass * 9.81])
        if p[1] < SIZE[1]:
            ia.append(k); ib.append(3); wall.append(3); point.append([p[0], 0, p[2]]); normal.append([0, 1, 0])
            force.append([0, 1e-4, 1e-5])
    return ia, ib, wall, point, normal, force


def write_snapshot(path, x, label, t, with_contacts=True):
    n = len(x)
    vol = SIZE.prod()
    mass = 770 * vol
    half = SIZE / 2
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "tangle-snapshot"
        f.attrs["version"] = np.int64(1)
        f.attrs["case"] = "synthetic"
        f.attrs["phase"] = "done" if label == "final" else "settle"
        f.attrs["label"] = label
        f.attrs["t"] = float(t)
        f.attrs["sim_time"] = float(t + 1)
        f.attrs["step"] = np.uint64(1000)
        f.attrs["N"] = np.uint64(n)
        f.attrs["gravity"] = np.array([0, 0, -9.81])
        p = f.create_group("particles")
        p["id"] = np.arange(n, dtype=np.uint32)
        p["type"] = np.zeros(n, np.uint16)
        p["x"] = x
        p["q"] = np.tile([1.0, 0, 0, 0], (n, 1))
        p["v"] = np.zeros((n, 3))
        p["omega"] = np.zeros((n, 3))
        speed = 0.01 * x[:, 0] / x[:, 0].max()
        p["speed"] = speed
        p["contacts"] = np.zeros(n, np.uint32)
        p["radius"] = np.full(n, np.linalg.norm(half))
        t0 = f.create_group("types").create_group("0")
        for k, v in dict(name="brick", shape="box", mass=mass, volume=vol, density=770.0,
                         bounding_radius=float(np.linalg.norm(half))).items():
            t0.attrs[k] = v
        t0.attrs["inertia"] = np.array([1e-9, 1e-9, 1e-9])
        t0["kind"] = np.array([1], np.uint8)
        t0["position"] = np.zeros((1, 3))
        t0["rotation"] = np.eye(3).reshape(1, 3, 3)
        t0["half_extents"] = half.reshape(1, 3)
        t0["radius"] = np.array([np.linalg.norm(half)])
        t0["half_height"] = np.zeros(1)
        t0["crust"] = np.array([1e-4])
        walls(f.create_group("walls"))
        if with_contacts:
            ia, ib, wall, point, normal, force = contacts_of(x, mass)
            c = f.create_group("contacts")
            force = np.array(force, float)
            normal = np.array(normal, float)
            fn = (force * normal).sum(1)
            c["id_a"] = np.array(ia, np.uint32)
            c["id_b"] = np.array(ib, np.uint32)
            c["wall"] = np.array(wall, np.int32)
            c["piece_a"] = np.zeros(len(ia), np.uint16)
            c["piece_b"] = np.zeros(len(ia), np.uint16)
            c["point"] = np.array(point, float)
            c["normal"] = normal
            c["overlap"] = np.full(len(ia), 1e-6)
            c["force"] = force
            c["fn"] = fn
            c["ft"] = force - fn[:, None] * normal
        r = f.create_group("render")
        corners = np.array([[sx, sy, sz] for sz in (-1, 1) for sy, sx in ((-1, -1), (-1, 1), (1, 1), (1, -1))])
        r["hex_points"] = (x[:, None, :] + corners[None, :, :] * half).reshape(-1, 3)
        r["hex_cells"] = np.arange(8 * n, dtype=np.int64).reshape(n, 8)
        r["hex_id"] = np.arange(n, dtype=np.uint32)
        r["hex_type"] = np.zeros(n, np.int32)
        r["hex_speed"] = speed
        r["hex_contacts"] = np.zeros(n, np.uint32)
        for k in ("sphere_points",):
            r[k] = np.zeros((0, 3))
        r["sphere_radius"] = np.zeros(0)
        r["sphere_speed"] = np.zeros(0)
        r["sphere_id"] = np.zeros(0, np.uint32)


def make_run(d, collapsed):
    os.makedirs(os.path.join(d, "snapshots"), exist_ok=True)
    x0 = block(NX, NY, NZ)
    write_snapshot(os.path.join(d, "snapshots", "snap_000000.h5"), x0, "before_gate", 0.0)
    if collapsed:  # the top half slides past the gate: a 10 x 5 x 5 block
        x1 = np.vstack([block(NX, NY, NZ // 2), block(NX, NY, NZ // 2, x0=L0)])
    else:
        x1 = x0.copy()
    write_snapshot(os.path.join(d, "snapshots", "snap_000001.h5"), x1, "final", 0.5)
    h0 = NZ * SIZE[2]
    tau = math.sqrt(h0 / 9.81)
    with open(os.path.join(d, "timeseries.csv"), "w") as f:
        f.write("phase,t,mean_speed,max_speed,mean_omega,ke_trans,ke_rot,contacts,wall_contacts,"
                "com_x,com_y,com_z,front,height\n")
        f.write("settle,-0.01,0.001,0.002,0,0,0,10,10,0.01,0.01,0.01,0.02,0.02\n")
        for k in range(60):
            t = k * 0.005
            v = 0.3 * math.sqrt(9.81 * h0) * (t / tau) * math.exp(1 - t / tau) if collapsed else 0.0
            f.write(f"run,{t:.6e},{v:.6e},{2 * v:.6e},0,0,0,10,10,0.01,0.01,0.01,0.02,0.02\n")
    with open(os.path.join(d, "summary.json"), "w") as f:
        json.dump({"case": "synthetic", "N": len(x0), "H0": h0, "L0": L0, "W0": W,
                   "H_inf": h0 / 2 if collapsed else h0, "L_inf": 2 * L0 if collapsed else L0,
                   "regime": "collapsed" if collapsed else "stable"}, f)


def check(cond, what):
    if not cond:
        print("FAIL:", what)
        sys.exit(1)


def run(cmd):
    print("$", " ".join(cmd))
    r = subprocess.run(cmd, capture_output=True, text=True)
    sys.stdout.write(r.stdout)
    sys.stderr.write(r.stderr)
    check(r.returncode == 0, f"exit status {r.returncode} of {' '.join(cmd)}")
    return r.stdout


def pngs_ok(d, names):
    for n in names:
        p = os.path.join(d, n)
        check(os.path.exists(p) and os.path.getsize(p) > 2000, f"{p} missing or empty")


def main():
    exe, work = sys.argv[1], sys.argv[2]
    shutil.rmtree(work, ignore_errors=True)
    run_dir = os.path.join(work, "run")
    make_run(run_dir, collapsed=True)
    run([exe, "analyze", run_dir, "--pixel", "0.5e-3"])
    a = json.load(open(os.path.join(run_dir, "analysis.json")))
    d = a["deposit"]
    # Exact with a 0.5 mm pixel: every edge lies on a pixel edge.
    check(abs(d["L0"] - 0.020) < 1e-9 and abs(d["H0"] - 0.020) < 1e-9, f"L0, H0 = {d['L0']}, {d['H0']}")
    check(abs(d["L_inf"] - 0.040) < 1e-9 and abs(d["H_inf"] - 0.010) < 1e-9, f"L_inf, H_inf = {d['L_inf']}, {d['H_inf']}")
    check(d["regime"] == "collapsed", d["regime"])
    check(abs(d["runout"] - 1.0) < 1e-9 and abs(d["height_ratio"] - 2.0) < 1e-9, "scaled run-out and height")
    check(abs(d["com_displacement"] - 1.0) < 1e-9, f"com {d['com_displacement']}")  # x0 = 10 mm -> 20 mm
    n = a["network"]
    check(n["regions"]["whole"]["floor_contacts"] == NX * NY, "floor contacts")
    check(n["regions"]["whole"]["side_contacts"] == NX * NZ, "side contacts")
    check(abs(n["weight_share"]["floor"] - 1.0) < 1e-9, f"floor carries the weight: {n['weight_share']}")
    check(a["fabric"]["pairs"] == NX * NY * (NZ - 1) + (NX - 1) * NY * NZ, "fabric pairs")
    for f in ("profile_x.csv", "profile_y.csv", "force_pdf.csv", "fabric.csv", "speed_scaled.csv"):
        check(os.path.getsize(os.path.join(run_dir, f)) > 0, f)
    run([sys.executable, os.path.join(REPO, "scripts", "figures"), run_dir, "-o", os.path.join(work, "fig_run")])
    pngs_ok(os.path.join(work, "fig_run"), ["fig06_before_gate.png", "fig06_final.png", "fig10_runout.png",
                                            "fig11_height.png", "fig24_com.png", "fig12_speed.png",
                                            "fig15_force_pdf.png", "fig17_fabric.png"])

    # A sweep of two cells x two seeds: one cell always collapses, the other is intermittent.
    sweep = os.path.join(work, "sweep.toml")
    with open(sweep, "w") as f:
        f.write('base = "none.toml"\nout = "sw"\nseeds = [1, 2]\n[grid]\nL0 = [0.02, 0.03]\n')
    for cell, seeds in (("L0=0.02", (True, True)), ("L0=0.03", (True, False))):
        for s, collapsed in zip((1, 2), seeds):
            d = os.path.join(work, "sw", cell, f"seed_{s}")
            make_run(d, collapsed)
            run([exe, "analyze", d, "--quiet"])
    out = run([exe, "sweep", sweep, "--table"])
    check("4 rows" in out, out)
    run([sys.executable, os.path.join(REPO, "scripts", "figures"), "--sweep", os.path.join(work, "sw")])
    pngs_ok(os.path.join(work, "sw", "figures"), ["fig09_flowmap.png", "fig10_runout.png", "fig11_height.png",
                                                  "fig12_speed.png", "fig15_force_pdf.png", "fig17_fabric.png"])
    rows = [line.split(",") for line in open(os.path.join(work, "sw", "figures", "flowmap.csv")).read().split()[1:]]
    check([r[0] for r in rows] == ["L0=0.02", "L0=0.03"], rows)
    check(rows[0][3:] == ["collapsed", "1", "2"] and rows[1][3:] == ["intermittent", "0.5", "2"], rows)
    # H0 measured with the default 0.43 mm pixel: within half a pixel of 20 mm.
    check(all(abs(float(r[2]) - 0.020) <= 0.215e-3 + 1e-12 for r in rows), rows)
    # A cell's label names its grid values, strings kept (a sweep over the contact models).
    sys.path.insert(0, os.path.join(REPO, "scripts"))
    import plot_runout
    label = plot_runout.cell_label({"grid_simulation.contact_model": "point", "grid_L0": "0.04", "a": 1.2})
    check(label == "L0=0.04, contact_model=point", label)
    print("figures test: OK")


if __name__ == "__main__":
    main()
