"""B combing worlds at once: each arm (MuJoCo Warp) executes its own planned stroke through the same
hairstyle (one batched Warp hair solver); writes a contact sheet of the hair after every world's stroke
(each panel labelled with its world and the strands its stroke moved). Prints the summary (JSON) on stdout;
the progress bar and any logs go to stderr.

    python scenes/batched_strokes.py --worlds 4 --out out/batched            # CPU
    python scenes/batched_strokes.py --worlds 32 --device cuda:0 --out out/b # GPU
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hairbot.commands.args import (
    add_verbose_argument,
    check_count,
    check_device,
    check_output_dir,
    configure_warp_output,
    run_script,
)
from hairbot.demos.batched_strokes import BatchedDemoConfig, run_batched_demo


def main() -> int:
    d = BatchedDemoConfig()
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--worlds", type=int, default=d.worlds, help=f"worlds (arms) at once (default {d.worlds})")
    p.add_argument("--style", default=d.style, help=f"hairstyle preset (default {d.style})")
    p.add_argument("--strands", type=int, default=d.strands)
    p.add_argument("--vertices", type=int, default=d.vertices)
    p.add_argument("--device", default=d.device, help="Warp device: cpu | cuda:0")
    p.add_argument("--seed", type=int, default=d.seed, help="seeds the random strokes")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (on stderr)")
    add_verbose_argument(p)
    a = p.parse_args()
    configure_warp_output(a.verbose)
    cfg = BatchedDemoConfig(
        worlds=a.worlds,
        style=a.style,
        strands=a.strands,
        vertices=a.vertices,
        device=a.device,
        seed=a.seed,
        progress=not a.no_progress,
    )
    check_count(a.worlds, "--worlds", 1)
    check_count(a.strands, "--strands", 1)
    check_count(a.vertices, "--vertices", 2)
    check_output_dir(a.out)
    cfg.validate()
    check_device(a.device)
    print(json.dumps(run_batched_demo(cfg, a.out), indent=1))
    return 0


if __name__ == "__main__":
    run_script(main)
