"""The only module that names a device. Everything else asks here.

`auto` means CUDA when present, else CPU. bf16 autocast is used where the hardware runs it
natively: CUDA with bf16 support, or a CPU with AVX512-bf16 / AMX-bf16.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch

from ropelab.utils.errors import UserError


def resolve_device(name: str = "auto") -> torch.device:
    """Map "auto" | "cpu" | "cuda" | "cuda:N" to a torch.device, with a clear error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise UserError(f"--device {name} asked for CUDA, but torch sees no CUDA device")
    if name != "cpu" and not name.startswith("cuda"):
        raise UserError(f"unknown device {name!r}: use auto, cpu or cuda")
    return torch.device(name)


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), for timings that must name their machine."""
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or "unknown CPU"


# /proc/cpuinfo flag -> name, for the features a timing depends on: bf16 autocast is fast only
# with AVX512-bf16 or AMX-bf16 (emulated without them, slower than fp32: docs/benchmarks.md)
CPU_FEATURES = {"amx_bf16": "AMX-bf16", "avx512_bf16": "AVX512-bf16", "avx512f": "AVX-512",
                "avx2": "AVX2"}


def cpu_features() -> list[str]:
    """The CPU_FEATURES this CPU has, by name (empty where /proc/cpuinfo is unreadable)."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = set(next((line for line in f if line.startswith("flags")), "").split())
    except OSError:
        return []
    return [name for flag, name in CPU_FEATURES.items() if flag in flags]


def cpu_has_bf16() -> bool:
    """True when this CPU has native bf16 instructions (AVX512-bf16 or AMX-bf16)."""
    return bool({"AMX-bf16", "AVX512-bf16"} & set(cpu_features()))


def resolve_precision(precision: str, device: torch.device) -> torch.dtype:
    """Map "auto" | "fp32" | "bf16" to the autocast dtype (float32 means no autocast)."""
    if precision == "fp32":
        return torch.float32
    if precision == "bf16":
        return torch.bfloat16
    if precision != "auto":
        raise UserError(f"unknown precision {precision!r}: use auto, fp32 or bf16")
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float32
    return torch.bfloat16 if cpu_has_bf16() else torch.float32


@contextlib.contextmanager
def autocast(device: torch.device, dtype: torch.dtype) -> Iterator[None]:
    """Autocast to `dtype` on `device`, or nothing for float32."""
    if dtype == torch.float32:
        yield
        return
    with torch.autocast(device_type=device.type, dtype=dtype):
        yield
