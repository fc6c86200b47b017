"""Loading shared by every transformers back end: device, precision, hub id vs local folder."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dovsg.errors import DovsgError


class ModelLoadError(DovsgError):
    """A configured model that cannot be found, read or run here."""


@dataclass(frozen=True)
class Placement:
    """Where a model runs: ``device`` is a torch device string, ``half`` means fp16 weights."""

    device: str
    half: bool

    @property
    def dtype(self) -> Any:
        import torch

        return torch.float16 if self.half else torch.float32


def resolve_placement(device: str = "auto", half_precision: bool = True) -> Placement:
    """``auto`` picks CUDA when present; fp16 only on CUDA (CPU kernels are fp32)."""
    import torch

    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ModelLoadError(f"device {device!r} requested but CUDA is not available here")
    return Placement(device=device, half=bool(half_precision and device.startswith("cuda")))


def source_kwargs(name: str) -> dict[str, Any]:
    """``from_pretrained`` arguments: a local folder is read with ``local_files_only``."""
    if is_local(name):
        return {
            "pretrained_model_name_or_path": str(Path(name).expanduser()),
            "local_files_only": True,
        }
    return {"pretrained_model_name_or_path": name}


def is_local(name: str) -> bool:
    path = Path(name).expanduser()
    return path.is_dir() or name.startswith((".", "/", "~"))


def model_type(name: str) -> str | None:
    """``model_type`` from a local folder's config.json (None for hub ids: not fetched here)."""
    if not is_local(name):
        return None
    if not Path(name).expanduser().is_dir():
        raise ModelLoadError(f"{name}: model folder does not exist")
    cfg = Path(name).expanduser() / "config.json"
    try:
        return str(json.loads(cfg.read_text(encoding="utf-8")).get("model_type"))
    except (OSError, ValueError) as exc:
        raise ModelLoadError(f"{cfg}: cannot read the model config ({exc})") from None


def load(loader: Any, name: str, what: str, **extra: Any) -> Any:
    """Call ``loader.from_pretrained`` and turn any failure into one clear ModelLoadError."""
    if is_local(name) and not Path(name).expanduser().is_dir():
        raise ModelLoadError(f"{name}: {what} folder does not exist")
    try:
        return loader.from_pretrained(**source_kwargs(name), **extra)
    except Exception as exc:  # hub, file-format and config errors all mean "cannot load"
        hint = "" if is_local(name) else " (offline? download it first: dovsg models download)"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelLoadError(f"{name}: cannot load {what}: {first}{hint}") from exc


def load_model(
    cls: Any, name: str, what: str, placement: Placement, family: tuple[str, ...]
) -> Any:
    """Weights on the placement's device and dtype, in eval mode; checks the model family."""
    found = model_type(name)
    if found is not None and found not in family:
        raise ModelLoadError(
            f"{name}: is a {found!r} checkpoint, "
            f"but the {what} back end expects {' or '.join(family)}"
        )
    model = load(cls, name, what, dtype=placement.dtype)
    return model.to(placement.device).eval()


def first_tensor(output: Any) -> Any:
    """transformers 5 returns model outputs from ``get_*_features``; 4.x returned tensors."""
    import torch

    if isinstance(output, torch.Tensor):
        return output
    pooled = getattr(output, "pooler_output", None)
    if pooled is None:
        raise ModelLoadError(f"unexpected feature output {type(output).__name__}")
    return pooled


def to_device(inputs: Any, placement: Placement) -> dict[str, Any]:
    """Processor outputs on the model's device; floating tensors in the model's dtype."""
    return {
        k: v.to(placement.device, placement.dtype)
        if v.is_floating_point()
        else v.to(placement.device)
        for k, v in dict(inputs).items()
    }
