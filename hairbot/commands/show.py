"""`hairbot show`: a PNG of a hair state (a HairState .npz, or a strands .npz with `positions` [S, N, 3], which is
voxelized first), optionally with a stroke's motion map over it or side by side with a second state.

    hairbot show state.npz --out state.png
    hairbot show strands.npz --stroke stroke.json --out motion.png
    hairbot show before.npz --compare after.npz --out diff.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

VIEW_NAMES = ("front", "right", "back", "left")
"""hairbot.viz.VIEWS, named here so that building the parser does not import the renderer."""
DEFAULT_VIEWS = ("front", "right", "back")
"""hairbot.viz.DEFAULT_VIEWS."""
_ZIP_MAGIC = b"PK\x03\x04"
_NPY_MAGIC = b"\x93NUMPY"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "show",
        help="render a hair state (or strands) to PNG",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("input", type=Path, help="HairState .npz, or strands .npz with 'positions' [S, N, 3]")
    parser.add_argument("--out", type=Path, help="PNG to write (default: the input with .png)")
    parser.add_argument("--compare", type=Path, help="second state or strands file: render A | B | difference")
    parser.add_argument("--stroke", type=Path, help="stroke .json: draw its motion map over the state")
    parser.add_argument("--views", default=",".join(DEFAULT_VIEWS), help=f"comma-separated, of {list(VIEW_NAMES)}")
    parser.add_argument("--scale", type=int, default=4, help="pixels per voxel")
    parser.add_argument("--index", type=int, default=0, help="which state of a batched state file")
    parser.add_argument("--no-head", action="store_true", help="leave out the mannequin")
    parser.add_argument("--seed", type=int, default=0, help="down-sampling seed when voxelizing strands")
    parser.set_defaults(func=run)


def _check_npz(path: Path) -> None:
    """The file exists and is a .npz (zip) archive; raises HairFileError saying what it is otherwise."""
    from hairbot.errors import HairFileError

    try:
        with open(path, "rb") as f:
            magic = f.read(len(_NPY_MAGIC))
    except FileNotFoundError:
        raise HairFileError(path, "no such file") from None
    except IsADirectoryError:
        raise HairFileError(path, "is a folder, not a hairbot state/strands file (.npz)") from None
    except OSError as exc:
        raise HairFileError(path, f"cannot read it ({exc.strerror or exc})") from None
    if magic.startswith(_NPY_MAGIC):
        raise HairFileError(
            path, "a single numpy array (.npy), not a hairbot state/strands file (.npz with 'format' or 'positions')"
        )
    if not magic.startswith(_ZIP_MAGIC):
        raise HairFileError(path, "not a hairbot state/strands file (expected a .npz archive)")


def load_state(path: Path, index: int = 0, seed: int = 0):
    """A HairState file (one state of a batch: `index`), or a strands file voxelized on the default grid."""
    import zipfile

    import numpy as np

    from hairbot.errors import HairFileError
    from hairbot.state.grid import FILE_FORMAT, HairState
    from hairbot.state.voxelize import voxelize_strands

    _check_npz(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            entries = set(z.files)
            positions = z["positions"] if "positions" in entries and "format" not in entries else None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise HairFileError(path, f"not a readable .npz file ({type(exc).__name__}: {exc})") from None
    if "format" in entries:
        state = HairState.load(path)
        if state.batch_shape:
            if len(state.batch_shape) != 1 or not 0 <= index < state.batch_shape[0]:
                raise HairFileError(path, f"--index {index} out of range for batch shape {state.batch_shape}")
            state = state[index]
        return state
    if positions is None:
        raise HairFileError(path, f"expected a '{FILE_FORMAT}' file or an entry 'positions', found {sorted(entries)}")
    if positions.ndim != 3 or positions.shape[-1] != 3:
        raise HairFileError(path, f"positions: expected [S, N, 3], found shape {positions.shape}")
    return voxelize_strands(positions, seed=seed)


def run(args: argparse.Namespace) -> int:
    from hairbot.commands.args import check_output_file
    from hairbot.errors import ConfigError

    views = tuple(v.strip() for v in args.views.split(",") if v.strip())
    unknown = [v for v in views if v not in VIEW_NAMES]
    if unknown or not views:
        raise ConfigError(
            f"--views: unknown view {unknown[0] if unknown else args.views!r}; expected a "
            f"comma-separated list of {list(VIEW_NAMES)}"
        )
    if args.scale < 1:
        raise ConfigError(f"--scale: expected pixels per voxel >= 1, got {args.scale}")
    out = args.out if args.out is not None else args.input.with_suffix(".png")
    check_output_file(out)
    for path in (args.input, args.compare):
        if path is not None:
            _check_npz(path)
    stroke = None
    if args.stroke is not None:
        from hairbot.stroke import Stroke

        stroke = Stroke.load(args.stroke)

    from hairbot.viz import render_comparison, render_motion, render_state, save_png

    head = not args.no_head
    state = load_state(args.input, args.index, args.seed)
    if args.compare is not None:
        other = load_state(args.compare, args.index, args.seed)
        image = render_comparison(state, other, views, args.scale, head, titles=(args.input.stem, args.compare.stem))
    elif stroke is not None:
        image = render_motion(state, stroke, views=views, scale=args.scale, head=head)
    else:
        image = render_state(state, views, args.scale, head, title=args.input.stem)
    out = save_png(out, image)
    print(f"wrote {out} ({image.shape[1]} x {image.shape[0]})")
    return 0
