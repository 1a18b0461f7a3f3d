"""B combing worlds at once: each arm (MuJoCo Warp) executes its own planned stroke through the same
hairstyle (one batched Warp hair solver); writes a contact sheet of the hair after every world's stroke.

    python scenes/batched_strokes.py --worlds 4 --out out/batched            # CPU
    python scenes/batched_strokes.py --worlds 32 --device cuda:0 --out out/b # GPU
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hairbot.demos.batched_strokes import BatchedDemoConfig, run_batched_demo


def main() -> None:
    d = BatchedDemoConfig()
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--worlds", type=int, default=d.worlds)
    p.add_argument("--style", default=d.style)
    p.add_argument("--strands", type=int, default=d.strands)
    p.add_argument("--vertices", type=int, default=d.vertices)
    p.add_argument("--device", default=d.device)
    p.add_argument("--seed", type=int, default=d.seed)
    a = p.parse_args()
    cfg = BatchedDemoConfig(worlds=a.worlds, style=a.style, strands=a.strands, vertices=a.vertices, device=a.device,
                            seed=a.seed)
    print(json.dumps(run_batched_demo(cfg, a.out), indent=1))


if __name__ == "__main__":
    main()
