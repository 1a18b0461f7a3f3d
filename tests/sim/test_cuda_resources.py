"""tools/cuda_kernel_resources.py: the CUBIN reader, on a kernel compiled with NVRTC (no GPU needed)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import warp as wp

TOOL = Path(__file__).resolve().parents[2] / "tools" / "cuda_kernel_resources.py"


def load_tool():
    spec = importlib.util.spec_from_file_location("cuda_kernel_resources", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@wp.kernel
def saxpy(a: float, x: wp.array(dtype=float), y: wp.array(dtype=float)):
    i = wp.tid()
    y[i] = a * x[i] + y[i]


def test_reads_registers_and_code_size_of_every_kernel(tmp_path):
    wp.init()
    if 90 not in (wp._src.context.runtime.nvrtc_supported_archs or ()):
        pytest.skip("this Warp build cannot compile for sm_90 with NVRTC")
    tool = load_tool()
    cubin = wp.compile_aot_module(saxpy.module, arch=90, use_ptx=False, module_dir=tmp_path)[0]
    resources = tool.kernel_resources(Path(cubin).read_bytes())
    forward = [r for name, r in resources.items() if name.startswith("saxpy") and name.endswith("forward")]
    assert len(forward) == 1
    # a saxpy needs a handful of registers (at least its pointers and index), no stack, a few hundred bytes
    assert 8 <= forward[0]["registers"] <= 64
    assert forward[0].get("frame_bytes", 0) == 0
    assert 256 <= forward[0]["code_bytes"] <= 65536


def test_a_package_stands_for_its_modules_that_hold_kernels():
    tool = load_tool()
    assert tool.kernel_modules("hairbot.sim.kernels") == [
        "hairbot.sim.kernels.direct_solve",
        "hairbot.sim.kernels.step",
        "hairbot.sim.kernels.strand_solve",
    ]
    assert tool.kernel_modules("hairbot.sim.contacts") == ["hairbot.sim.contacts"]
