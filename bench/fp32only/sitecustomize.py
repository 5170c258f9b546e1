"""Time a bf16 CPU as if it were fp32-only: `PYTHONPATH=$PWD/bench/fp32only make test`.

Timing targets are for 2-core fp32-only CPUs, but `precision: auto` picks bf16 autocast on a CPU
with AVX512-bf16 or AMX-bf16, and the test suite runs many models at `auto`. Python imports
`sitecustomize` at start-up from `PYTHONPATH`, in pytest and in every process a test starts, so
hiding the two bf16 flags from `/proc/cpuinfo` here makes `utils/device.cpu_has_bf16` false
everywhere and `auto` resolve to fp32 (an absolute path: tests start processes in other
directories). Measurement only: nothing in `src/` or `tests/` uses it.
"""

import builtins
import io

_BF16_FLAGS = ("avx512_bf16", "amx_bf16")
_open = builtins.open


def _open_without_bf16(file, *args, **kwargs):
    """`open`, except that /proc/cpuinfo reads without the bf16 flags."""
    if file != "/proc/cpuinfo":
        return _open(file, *args, **kwargs)
    with _open(file, *args, **kwargs) as f:
        text = f.read()
    for flag in _BF16_FLAGS:
        text = text.replace(flag, "")
    return io.StringIO(text)


builtins.open = _open_without_bf16
