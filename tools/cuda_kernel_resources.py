"""Registers, stack (spill) bytes and code size of every CUDA kernel of a Warp module, without a GPU.

    python tools/cuda_kernel_resources.py                          # hairbot.sim.kernels for sm_90 (H100)
    python tools/cuda_kernel_resources.py hairbot.scene.batched --arch 90 --json out/kernel_resources.json

A package (such as `hairbot.sim.kernels`) stands for each of its modules that holds kernels: Warp builds
every Python module as a module of its own. Warp compiles each ahead of time with NVRTC
(`warp.compile_aot_module`; no driver needed), and the figures are read from the CUBIN's ELF: the per-kernel
EIATTR_REGCOUNT / EIATTR_FRAME_SIZE records of `.nv.info` and the size of `.text.<kernel>`. Registers bound
occupancy (65,536 per SM on sm_90: a kernel of R registers runs at most 65,536 / (R x threads per block)
blocks per SM); a non-zero frame means spills to local memory.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import re
import struct
import tempfile
from pathlib import Path

import warp as wp

EIFMT_SVAL = 0x04
EIATTR = {0x2F: "registers", 0x11: "frame_bytes"}
REGISTERS_PER_SM = 65536
MAX_THREADS_PER_SM = 2048


def _sections(elf: bytes) -> list[tuple[str, int, int, int]]:
    """(name, offset, size, link) of every section of an ELF64 file."""
    shoff = struct.unpack_from("<Q", elf, 0x28)[0]
    entsize, count, names_index = struct.unpack_from("<HHH", elf, 0x3A)
    raw = [struct.unpack_from("<IIQQQQIIQQ", elf, shoff + i * entsize) for i in range(count)]
    names_offset = raw[names_index][4]
    return [(_cstring(elf, names_offset + r[0]), r[4], r[5], r[6]) for r in raw]


def _cstring(elf: bytes, offset: int) -> str:
    return elf[offset : elf.index(b"\0", offset)].decode()


def kernel_resources(cubin: bytes) -> dict[str, dict[str, int]]:
    """Kernel name -> {"registers", "frame_bytes", "code_bytes"} from a CUBIN."""
    sections = _sections(cubin)
    symtab = next(s for s in sections if s[0] == ".symtab")
    strings = sections[symtab[3]][1]
    symbols = [
        _cstring(cubin, strings + struct.unpack_from("<I", cubin, symtab[1] + 24 * k)[0])
        for k in range(symtab[2] // 24)
    ]
    found: dict[str, dict[str, int]] = {}
    for name, offset, size, _ in sections:
        if name.startswith(".text."):
            found.setdefault(name[len(".text.") :], {})["code_bytes"] = size
        if not name.startswith(".nv.info"):
            continue
        p = offset
        while p < offset + size:
            fmt, attr = cubin[p], cubin[p + 1]
            length = struct.unpack_from("<H", cubin, p + 2)[0] if fmt == EIFMT_SVAL else 0
            if fmt == EIFMT_SVAL and attr in EIATTR and length >= 8:
                symbol, value = struct.unpack_from("<II", cubin, p + 4)
                found.setdefault(symbols[symbol], {})[EIATTR[attr]] = value
            p += 4 + length
    return {k: v for k, v in found.items() if "registers" in v}


def kernel_modules(name: str) -> list[str]:
    """The Python modules named `name`, or under package `name`, that hold Warp kernels, in name order."""
    module = importlib.import_module(name)
    names = [name]
    if hasattr(module, "__path__"):
        names += sorted(info.name for info in pkgutil.walk_packages(module.__path__, prefix=f"{name}."))
    for n in names:
        importlib.import_module(n)
    return [n for n in names if wp.get_module(n).kernels]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "module", nargs="?", default="hairbot.sim.kernels", help="Python module or package holding kernels"
    )
    parser.add_argument("--arch", type=int, default=90, help="SM architecture (90: H100/H200)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    modules = kernel_modules(args.module)
    if not modules:
        raise SystemExit(f"{args.module} holds no Warp kernels")
    resources: dict[str, dict[str, int]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in modules:
            paths = wp.compile_aot_module(name, arch=args.arch, use_ptx=False, module_dir=tmp)
            resources.update(kernel_resources(Path(paths[0]).read_bytes()))
    rows = {}
    for name, r in sorted(resources.items()):
        if "_cuda_kernel_backward" in name:
            continue
        short = re.sub(r"_cuda_kernel_forward$", "", name)
        r["max_threads_per_sm"] = min(MAX_THREADS_PER_SM, REGISTERS_PER_SM // max(r["registers"], 1))
        rows[short] = r
        print(
            f"{short:50s} {r['registers']:4d} registers  {r.get('frame_bytes', 0):5d} B stack  "
            f"{r.get('code_bytes', 0):7d} B code  <= {r['max_threads_per_sm']} threads/SM"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"module": args.module, "arch": args.arch, "kernels": rows}, indent=1))


if __name__ == "__main__":
    main()
