"""Argument helpers shared by the `hairbot` subcommands and the scripts in `tools/` and `scenes/`: option types,
the checks every command runs on its arguments before doing any work (output paths, Warp devices, counts), Warp's
console output (quiet unless --verbose) and the one-line error exit of the scripts.

Cheap to import (the standard library and hairbot.errors only): `hairbot --help` imports this module.
"""

from __future__ import annotations

import argparse
import importlib.abc
import importlib.util
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from hairbot.errors import ConfigError, HairbotError


def sim_overrides(text: str) -> dict:
    """The tools' `--sim` argument (argparse type): SimConfig overrides as a JSON object."""
    value = json.loads(text)
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object of SimConfig fields, got {value!r}")
    return value


def add_demo_hair_arguments(parser: argparse.ArgumentParser) -> None:
    """--device, --preset, --style, --strands, --vertices: the options of the tools that run the demo stroke."""
    from hairbot.hair.styles import TRAIN_STYLES
    from hairbot.sim.config import PRESET_SIZES

    parser.add_argument("--device", default="cpu")
    parser.add_argument("--preset", default="cpu-small", choices=sorted(PRESET_SIZES))
    parser.add_argument("--style", default=TRAIN_STYLES[0])
    parser.add_argument("--strands", type=int, default=None)
    parser.add_argument("--vertices", type=int, default=None)


def add_verbose_argument(parser: argparse.ArgumentParser, default: object = False) -> None:
    """-v / --verbose: let Warp print its banner and module-load lines (to stderr and stdout)."""
    parser.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        default=default,
        help="show Warp's start-up banner and kernel-load lines (quiet by default)",
    )


# --- checks run before any work ----------------------------------------------------------------------------
def check_output_dir(path: Path | None, option: str = "--out") -> Path | None:
    """`path` can be (or already is) a folder to write into: not an existing file, under a writable folder.
    Raises ConfigError naming `option`; creates nothing. None passes (an optional output not asked for)."""
    if path is None:
        return None
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {path}: exists and is not a folder")
    _check_writable_under(path, path, option)
    return path


def check_output_file(path: Path | None, option: str = "--out") -> Path | None:
    """`path` can be written as a file: not an existing folder, under a writable folder. Creates nothing."""
    if path is None:
        return None
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a folder; expected a file name")
    _check_writable_under(path.parent, path, option)
    return path


def _check_writable_under(folder: Path, target: Path, option: str) -> None:
    """The nearest existing ancestor of `folder` (itself included) is a folder we may create files in."""
    p = folder.absolute()
    while not p.exists() and p.parent != p:
        p = p.parent
    if not p.is_dir():
        raise ConfigError(f"{option} {target}: {p} is a file, not a folder")
    if not os.access(p, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {target}: cannot write in {p} (permission denied)")


def check_count(value: int | None, option: str, minimum: int) -> None:
    """An integer option, when given, is at least `minimum` (None = the default, passes)."""
    if value is not None and value < minimum:
        raise ConfigError(f"{option}: expected an integer >= {minimum}, got {value}")


def check_device(device: str, option: str = "--device") -> str:
    """A Warp device that exists here ("cpu", "cuda", "cuda:N"); imports Warp. Raises ConfigError otherwise."""
    text = str(device).strip()
    if text != "cpu" and not (text == "cuda" or (text.startswith("cuda:") and text[5:].isdigit())):
        raise ConfigError(f"{option} {device!r}: expected cpu, cuda or cuda:N")
    if text == "cpu":
        return text
    import warp as wp

    count = wp.get_cuda_device_count()
    ordinal = 0 if text == "cuda" else int(text[5:])
    if count == 0:
        raise ConfigError(
            f"{option} {text}: Warp finds no CUDA device on this machine (no GPU or no NVIDIA driver); use --device cpu"
        )
    if ordinal >= count:
        raise ConfigError(f"{option} {text}: this machine has {count} CUDA device(s), cuda:0..cuda:{count - 1}")
    return text


# --- Warp's console output ----------------------------------------------------------------------------------
CUDA_DRIVER_WARNING = "Could not find or load the NVIDIA CUDA driver"
"""Part of the line Warp's native library prints to stderr, from C, on a machine without the NVIDIA driver."""

_pending_hook: list[importlib.abc.MetaPathFinder] = []


def configure_warp_output(verbose: bool = False) -> None:
    """Quiet Warp unless `verbose`: no start-up banner, no "Module ... load on device" lines (both go to stdout,
    breaking machine-readable output), and on a machine without the NVIDIA driver no "Warp CUDA warning" line
    on stderr. Warnings and errors still show.

    Warp is not imported here: if it is not loaded yet, this arranges for it to be configured (and initialised,
    with the native library's stderr filtered) the moment something imports it. Call it before the work starts.
    """
    for hook in _pending_hook:
        if hook in sys.meta_path:
            sys.meta_path.remove(hook)
    _pending_hook.clear()
    if verbose:
        if "warp" in sys.modules:
            _set_warp_verbosity(sys.modules["warp"], quiet=False)
        return
    if "warp" in sys.modules and hasattr(sys.modules["warp"], "config"):
        _quiet_warp(sys.modules["warp"])
        return
    hook = _AfterImport("warp", _quiet_warp)
    _pending_hook.append(hook)
    sys.meta_path.insert(0, hook)


def _set_warp_verbosity(wp, quiet: bool) -> None:
    config = wp.config
    if hasattr(wp, "LOG_WARNING"):  # Warp >= 1.12: one log level for the banner, module loads and warnings
        config.log_level = wp.LOG_WARNING if quiet else wp.LOG_INFO
    config.quiet = quiet  # older Warp


def _quiet_warp(wp) -> None:
    _set_warp_verbosity(wp, quiet=True)
    context = getattr(wp, "_src", None) and getattr(wp._src, "context", None)
    if context is not None and getattr(context, "runtime", None) is not None:
        return  # already initialised: its start-up lines, if any, are out
    _with_filtered_stderr(wp.init, CUDA_DRIVER_WARNING)


def _with_filtered_stderr(call: Callable[[], object], drop: str) -> None:
    """Run `call` with file descriptor 2 (where native code prints) captured; re-emit every captured line
    but those containing `drop`."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        call()
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            call()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", errors="replace")
            kept = [line for line in text.splitlines() if line.strip() and drop not in line]
            if kept:
                print("\n".join(kept), file=sys.stderr, flush=True)


class _AfterImport(importlib.abc.MetaPathFinder):
    """One-shot import hook: when `name` is first imported, run `callback(module)` right after it loads."""

    def __init__(self, name: str, callback: Callable[[object], None]):
        self.name = name
        self.callback = callback

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        if self in _pending_hook:
            _pending_hook.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        spec.loader = _CallbackLoader(spec.loader, self.callback)
        return spec


class _CallbackLoader(importlib.abc.Loader):
    def __init__(self, loader, callback):
        self._loader = loader
        self._callback = callback

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        module.__loader__ = self._loader
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        self._callback(module)

    def __getattr__(self, name):
        return getattr(self._loader, name)


# --- scripts ------------------------------------------------------------------------------------------------
def run_script(main: Callable[[], int | None], prog: str | None = None) -> None:
    """Run a script's `main()` and exit: a HairbotError (bad option, unreadable file, failed check) prints one
    line `<prog>: error: <message>` to stderr and exits 2, without a traceback."""
    prog = prog or Path(sys.argv[0]).name
    try:
        code = main()
    except HairbotError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        code = 2
    sys.exit(int(code or 0))
