"""Build the mannequin head assets (mesh, signed distance grid, regions) from the implicit source.

python tools/build_head.py            # writes models/head/head.npz, head.stl
python tools/build_head.py --voxel 0.004 --out /tmp/head   # coarser, elsewhere
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hairbot.head import build_head_assets, models_dir, write_stl


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--voxel", type=float, default=0.0025, help="signed distance grid spacing, m")
    parser.add_argument("--mesh-voxel", type=float, default=0.002, help="marching-cubes spacing, m")
    parser.add_argument("--out", type=Path, default=models_dir() / "head")
    args = parser.parse_args()
    t0 = time.perf_counter()
    head = build_head_assets(voxel=args.voxel, mesh_voxel=args.mesh_voxel)
    head.save(args.out / "head.npz")
    write_stl(head, args.out / "head.stl")
    lo, hi = head.bounds
    size = (hi - lo) * 100
    print(
        f"head: {len(head.vertices)} vertices, {len(head.faces)} faces, grid {head.sdf_grid.shape} "
        f"@ {args.voxel * 1000:.1f} mm; size {size[0]:.1f} x {size[1]:.1f} x {size[2]:.1f} cm "
        f"(w x d x h); {time.perf_counter() - t0:.1f} s -> {args.out}"
    )


if __name__ == "__main__":
    main()
