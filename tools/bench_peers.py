"""Benchmark the `physical` preset against converged references and, where installed, peer rod simulators.

    python tools/bench_peers.py --device cpu --json out/bench_peers.json
    python tools/bench_peers.py --device cuda:0 --strands 50 --json out/bench_peers_gpu.json

Cases (the issue's): a clamped horizontal cantilever, 21 vertices of 1 cm, r 1 mm, E 1e8 Pa, rho 1300 kg/m^3,
released under gravity 9.81 m/s^2 for 1/6 s, at dt 1/600 and 1/120 (5 substeps): the tip's path against
`hairbot.sim.physical.reference.planar_cantilever` (the same discrete strand, inextensible, integrated by
DOP853 to rtol 1e-10); and the static sag of 22-vertex cantilevers (E 1e10 and 2e9 Pa) against Euler-Bernoulli
at the preset's dt 0.01. Every row gives steps/s (all strands of the batch per step), the largest segment
stretch, and the tip error as a fraction of the tip's excursion; the `paper` preset runs the same strands for
comparison (its compliances are not a material: the gap is what the issue measured).

Peers, each optional and skipped with a line when its package is missing (install them in an environment of
their own): dismech-newton (`dismech`), NVIDIA Newton's cables (`newton`), PyElastica (`elastica`). Their
adapters are not written yet: a present package is reported as found, not run.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import platform
import time
from pathlib import Path

import numpy as np
import warp as wp

from hairbot.sim import HairSolver, Material, SimConfig
from hairbot.sim.physical.reference import cantilever_sag, horizontal_cantilever, planar_cantilever

MATERIAL = Material(youngs_modulus=1e8, poisson_ratio=0.5, radius=1e-3, density=1300.0)
DURATION = 1.0 / 6.0
PEERS = {"dismech-newton": "dismech", "newton (VBD cables)": "newton", "pyelastica": "elastica"}


def cantilevers(strands: int, vertices: int, segment: float = 0.01) -> np.ndarray:
    angles = 2.0 * np.pi * np.arange(strands) / strands
    origin = (0.0, 0.0, 0.6)
    return np.stack([horizontal_cantilever(vertices, segment, (np.cos(a), np.sin(a), 0.0), origin) for a in angles])


def config(preset: str, dt: float) -> SimConfig:
    cfg = SimConfig.preset(preset).replace(
        dt=dt, inter_strand_contacts=False, head_contacts=False, gravity=(0.0, 0.0, -9.81), gravity_mode="always"
    )
    if preset != "physical":
        cfg = cfg.replace(max_speed=0.0)
    return cfg


def dynamic_case(preset: str, dt: float, strands: int, device: str) -> dict:
    vertices, segment = 21, 0.01
    steps = int(round(DURATION / dt))
    ref = planar_cantilever(MATERIAL, vertices, segment, -9.81, dt * np.arange(1, steps + 1))
    hair = cantilevers(strands, vertices, segment)
    material = MATERIAL if preset == "physical" else None
    solver = HairSolver(hair, config(preset, dt), device=device, material=material)
    solver.step()  # compile
    solver = HairSolver(hair, config(preset, dt), device=device, material=material)
    direction = (hair[:, -1] - hair[:, 0]) / np.linalg.norm(hair[:, -1] - hair[:, 0], axis=-1, keepdims=True)
    worst, stretch, elapsed = 0.0, 0.0, 0.0
    for k in range(steps):
        t0 = time.perf_counter()
        solver.step()
        wp.synchronize_device(device)
        elapsed += time.perf_counter() - t0
        x = solver.positions()[0].astype(np.float64)
        tip = x[:, -1] - x[:, 0]
        along = np.einsum("sj,sj->s", tip, direction)
        worst = max(worst, float(np.hypot(along - ref[k, 0], tip[:, 2] - ref[k, 1]).max()))
        seg = np.linalg.norm(np.diff(x, axis=1), axis=-1)
        stretch = max(stretch, float(np.abs(seg / segment - 1.0).max()))
    excursion = float(np.linalg.norm(ref - [(vertices - 1) * segment, 0.0], axis=1).max())
    return {
        "case": f"cantilever {strands} x {vertices}, dt 1/{round(1 / dt)}",
        "solver": f"hairbot {preset}",
        "steps_per_s": steps / elapsed,
        "max_stretch": stretch,
        "tip_error": worst / excursion,
    }


def static_case(youngs_modulus: float, device: str) -> dict:
    vertices, segment = 22, 0.01
    material = MATERIAL.replace(youngs_modulus=youngs_modulus, bend_damping=0.02)
    solver = HairSolver(cantilevers(1, vertices, segment), config("physical", 0.01), device=device, material=material)
    for _ in range(150):
        solver.step()
    x = solver.positions()[0, 0]
    sag = float(x[0, 2] - x[-1, 2])
    expected = cantilever_sag(material, (vertices - 2) * segment, 9.81)
    return {
        "case": f"static sag E {youngs_modulus:.0e} Pa, dt 0.01",
        "solver": "hairbot physical",
        "sag_m": sag,
        "euler_bernoulli_m": expected,
        "sag_ratio": sag / expected,
    }


def peers() -> list[dict]:
    rows = []
    for name, module in PEERS.items():
        found = importlib.util.find_spec(module) is not None
        line = f"{name}: {'installed, no adapter yet: not run' if found else f'skipped ({module} not installed)'}"
        print(line)
        rows.append({"peer": name, "installed": found, "ran": False})
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cpu", help="Warp device: cpu | cuda:0")
    p.add_argument("--strands", type=int, default=50, help="strands of the dynamic cantilever case")
    p.add_argument("--presets", nargs="+", default=["physical", "paper"], help="hairbot presets to run")
    p.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = p.parse_args()
    wp.init()
    rows = []
    for preset in args.presets:
        for dt in (1.0 / 600.0, 1.0 / 120.0):
            rows.append(dynamic_case(preset, dt, args.strands, args.device))
            r = rows[-1]
            print(
                f"{r['solver']:18s} {r['case']:32s} {r['steps_per_s']:8.1f} steps/s  stretch {r['max_stretch']:.1e}"
                f"  tip error {r['tip_error']:.2%}"
            )
    if "physical" in args.presets:
        for e in (1e10, 2e9):
            rows.append(static_case(e, args.device))
            print(f"{rows[-1]['solver']:18s} {rows[-1]['case']:32s} sag / Euler-Bernoulli {rows[-1]['sag_ratio']:.4f}")
    peer_rows = peers()
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        info = {"device": args.device, "machine": platform.processor() or platform.machine(), "warp": wp.__version__}
        args.json.write_text(json.dumps({"info": info, "rows": rows, "peers": peer_rows}, indent=1))


if __name__ == "__main__":
    main()
