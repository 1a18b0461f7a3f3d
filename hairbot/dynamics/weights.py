"""Saved learned dynamics models: a folder with `model.safetensors` (every parameter and buffer, codebooks
included) and `config.json` beside it ({"format", "version", "architecture", "model": the config's `to_json()`};
"architecture" names the config class, `hairbot.dynamics.presets.ARCHITECTURES`; files without it, written
before the baselines, are "latent-editing").

Loading never unpickles (safetensors holds raw tensors; the config is JSON). Every problem - a missing folder or
file, unreadable JSON, unknown config keys, a truncated or corrupt tensor file, tensors whose names or shapes do
not match what the config builds - is one `WeightFileError` line naming the file and the problem.
Both files are written atomically (temporary file beside them, then renamed).
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load as load_safetensors
from safetensors.torch import save as save_safetensors

from hairbot.assets import REPO_ROOT
from hairbot.dynamics.network import DynamicsNetwork
from hairbot.dynamics.presets import ModelConfig, architecture_of, config_from_json
from hairbot.errors import ConfigError, HairbotError
from hairbot.files import atomic_write

WEIGHTS_FILE = "model.safetensors"
"""Name of the tensor file inside a saved model's folder."""
CONFIG_FILE = "config.json"
"""Name of the config file inside a saved model's folder."""
FILE_FORMAT = "hairbot.LearnedDynamics"
"""Value of `format` in config.json."""
FILE_VERSION = 1
"""Version of the saved layout."""
SHIPPED: dict[str, str] = {"cpu-small": str(REPO_ROOT / "models" / "dynamics" / "cpu-small")}
"""Names of shipped weights -> their folders in the repository (how each was trained and how well it predicts:
the folder's README.md)."""


class WeightFileError(HairbotError):
    """A saved dynamics model is missing, truncated, of another format, or inconsistent with its config."""

    def __init__(self, path: object, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


def build_model(config: ModelConfig, autoencoder=None) -> DynamicsNetwork:
    """The untrained network of a config: for a `DynamicsModelConfig` the `LatentEditor` that
    `controlnet.conditioning` names (ControlNet or V-FiLM; one level when not hierarchical, V-1layer), built on
    `autoencoder` if given; V-UNet for a `VUNetConfig`; PC-GNN for a `PointGNNConfig`."""
    architecture = architecture_of(config)
    if architecture == "v-unet":
        from hairbot.dynamics.vunet import VUNetDynamics

        return VUNetDynamics(config)
    if architecture == "pc-gnn":
        from hairbot.dynamics.pcgnn import PointGNNDynamics

        return PointGNNDynamics(config)
    from hairbot.dynamics.controlnet import ControlNetDynamics
    from hairbot.dynamics.film import FiLMDynamics

    kind = {"controlnet": ControlNetDynamics, "film": FiLMDynamics}[config.controlnet.conditioning]
    return kind(config, autoencoder)


def save_model(model: DynamicsNetwork, folder: str | Path) -> Path:
    """Write `folder/model.safetensors` and `folder/config.json`; returns the folder."""
    folder = Path(folder)
    tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    data = save_safetensors(tensors, metadata={"format": FILE_FORMAT, "version": str(FILE_VERSION)})
    atomic_write(folder / WEIGHTS_FILE, lambda f: f.write(data))
    meta = {
        "format": FILE_FORMAT,
        "version": FILE_VERSION,
        "architecture": architecture_of(model.config),
        "model": model.config.to_json(),
    }
    text = json.dumps(meta, indent=2) + "\n"
    atomic_write(folder / CONFIG_FILE, lambda f: f.write(text.encode()))
    return folder


def resolve(name_or_path: str | Path) -> Path:
    """The folder of a saved model: an existing path (a `hairbot train` run folder: its model/), or a shipped
    name."""
    path = Path(name_or_path)
    if (path / "model" / CONFIG_FILE).is_file():
        return path / "model"  # a `hairbot train dynamics` run folder: its exported model
    if path.exists():
        return path
    name = str(name_or_path)
    if name in SHIPPED:
        return Path(SHIPPED[name])
    if "/" not in name and "\\" not in name and not name.startswith("."):
        raise WeightFileError(
            name, f"no such folder, and no shipped weights of that name (shipped: {', '.join(sorted(SHIPPED))})"
        )
    raise WeightFileError(path, "no such folder")


def read_config(folder: Path) -> ModelConfig:
    """The model config in folder/config.json (of its "architecture"; none: latent-editing)."""
    path = folder / CONFIG_FILE
    if not path.is_file():
        raise WeightFileError(path, "missing (a saved model holds config.json beside model.safetensors)")
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise WeightFileError(path, f"not readable JSON ({type(exc).__name__}: {exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FILE_FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise WeightFileError(path, f"expected format '{FILE_FORMAT}', found {found!r}")
    if meta.get("version") != FILE_VERSION:
        raise WeightFileError(path, f"expected version {FILE_VERSION}, found {meta.get('version')!r}")
    try:
        return config_from_json(meta.get("architecture", "latent-editing"), meta.get("model"))
    except ConfigError as exc:
        raise WeightFileError(path, f"invalid model config: {exc}") from None


def read_tensors(folder: Path) -> dict[str, torch.Tensor]:
    """Every tensor in folder/model.safetensors (CPU)."""
    path = folder / WEIGHTS_FILE
    if not path.is_file():
        raise WeightFileError(path, "missing (a saved model holds model.safetensors beside config.json)")
    try:
        return load_safetensors(path.read_bytes())
    except (SafetensorError, OSError, ValueError) as exc:
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise WeightFileError(path, f"not a readable safetensors file (truncated or corrupt: {detail})") from None


def check_tensors(path: Path, expected: dict[str, torch.Tensor], found: dict[str, torch.Tensor]) -> None:
    """Raise WeightFileError unless `found` has exactly `expected`'s names, shapes and dtypes."""
    missing = sorted(set(expected) - set(found))
    extra = sorted(set(found) - set(expected))
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"missing {len(missing)} tensors the config builds (first: {missing[:3]})")
        if extra:
            parts.append(f"{len(extra)} tensors the config does not build (first: {extra[:3]})")
        raise WeightFileError(path, "does not match config.json: " + "; ".join(parts))
    for name, tensor in expected.items():
        got = found[name]
        if tuple(got.shape) != tuple(tensor.shape) or got.dtype != tensor.dtype:
            raise WeightFileError(
                path,
                f"does not match config.json: {name} is {got.dtype} {tuple(got.shape)}, the config builds "
                f"{tensor.dtype} {tuple(tensor.shape)}",
            )


def load_model(name_or_path: str | Path, device: str | torch.device = "cpu") -> DynamicsNetwork:
    """The saved model in a folder (see `resolve`), in eval mode, its pre-trained part frozen."""
    folder = resolve(name_or_path)
    if not folder.is_dir():
        raise WeightFileError(folder, "expected a folder holding model.safetensors and config.json")
    config = read_config(folder)
    tensors = read_tensors(folder)
    model = build_model(config)
    check_tensors(folder / WEIGHTS_FILE, model.state_dict(), tensors)
    model.load_state_dict(tensors, strict=True)
    return model.freeze_pretrained().to(device).eval()
