"""The plants' kernels (``kernels.py``) compiled ahead of time, so that stepping a plant need not import Numba.

Numba's cache keeps the jitted kernels, but a process that loads one still imports Numba and sets its
compiler up: 0.25-0.5 s of the bridge's start-up (docs/speed.md), on the critical path of every ``sitl`` run, lockstep
test and campaign worker. ``build()`` (``python -m sim_bridge.compiled``, which ``make`` runs after
installing) compiles the same functions with ``numba.pycc`` into a C extension in ``sim_bridge/_aot/``; the
extension loads in milliseconds and never imports Numba.

``kernel(name)`` returns the extension's function when one was built from the kernels' current source by
this Python and Numba (the file name carries a hash of the three), and Numba's jitted one otherwise: an
edited ``kernels.py`` falls back to the JIT until ``make`` builds again, slower to start but never stale.
The two compile the same source with the same LLVM (``target_cpu`` host, no fast-math), and
``tests/test_compiled_kernels.py`` holds them equal bit for bit. ``RASMC_KERNELS=jit`` forces the JIT.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "kernels.py"
OUT_DIR = HERE / "_aot"
FORCE_JIT_ENV = "RASMC_KERNELS"

A1 = "f8[::1]"  # C-contiguous float64 vectors and matrices: what the plants pass
A2 = "f8[:, ::1]"
SIGNATURES: dict[str, str] = {
    # s, first_step, h, steps, u, p, origin, dist, faults, applied_out, accel_out, lumped_max
    "paper_advance": f"void({A1}, i8, f8, i8, {A1}, {A1}, f8, {A2}, {A2}, {A1}, {A1}, {A1})",
    # s, n0, h, steps, u, k, inv, mix, origin, dist, faults, motor_rows, winds, effects, lumped_max
    "f450_advance": f"void({A1}, i8, f8, i8, {A1}, {A1}, {A2}, {A1}, f8, {A2}, {A2}, {A2}, {A2}, {A2}, {A1})",
}


def numba_version() -> str:
    """The installed Numba's version, from its ``numba-<version>.dist-info`` beside the package (the name the
    wheel format fixes), as ``importlib.metadata`` would read it without importing that: about 30 ms of every
    bridge's start-up (docs/speed.md 12). ``importlib.metadata`` where no such directory is found (another
    kind of install); its ``PackageNotFoundError`` when Numba is not installed."""
    spec = importlib.util.find_spec("numba")
    if spec is not None and spec.origin is not None:
        site = Path(spec.origin).parent.parent
        found = [d.name[len("numba-"):-len(".dist-info")] for d in site.glob("numba-*.dist-info")]
        if len(found) == 1:
            return found[0]
    from importlib import metadata

    return metadata.version("numba")


def module_name() -> str:
    """``kernels_<hash>``: of the kernels' source, the Numba version and the Python version."""
    digest = hashlib.sha256(SOURCE.read_bytes())
    digest.update(numba_version().encode())
    digest.update(sys.version.encode())
    return f"kernels_{digest.hexdigest()[:16]}"


def _extension() -> Any | None:
    """The built extension for the current source, or None (not built, stale, the JIT forced, or no Numba
    installed: then importing ``kernels`` says so, as it always did)."""
    if os.environ.get(FORCE_JIT_ENV) == "jit":
        return None
    try:
        name = module_name()
    except ImportError:  # importlib.metadata's PackageNotFoundError is one
        return None
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = OUT_DIR / f"{name}{suffix}"
        if path.exists():
            loader = importlib.machinery.ExtensionFileLoader(name, str(path))
            spec = importlib.machinery.ModuleSpec(name, loader, origin=str(path))
            module = loader.create_module(spec)
            loader.exec_module(module)
            return module
    return None


_loaded: dict[str, Callable[..., None]] = {}


def kernel(name: str) -> Callable[..., None]:
    """``paper_advance`` or ``f450_advance``: compiled ahead of time when built, else Numba's (first call
    loads or compiles it: the plants' ``_warm_up``)."""
    if name not in _loaded:
        extension = _extension()
        if extension is not None:
            _loaded[name] = getattr(extension, name)
        else:
            from sim_bridge import kernels

            _loaded[name] = getattr(kernels, name)
    return _loaded[name]


def is_ahead_of_time(name: str) -> bool:
    """True when ``kernel(name)`` is the built extension's (no Numba in this process for it)."""
    return not hasattr(kernel(name), "py_func")


def build(out_dir: Path = OUT_DIR) -> Path:
    """Compile every kernel of ``SIGNATURES`` into one extension in ``out_dir``; older builds there are
    removed. Needs Numba's ``pycc`` and a C compiler (``gcc``); raises whatever they raise."""
    from numba.pycc import CC

    from sim_bridge import kernels

    name = module_name()
    out_dir.mkdir(parents=True, exist_ok=True)
    cc = CC(name)
    cc.output_dir = str(out_dir)
    cc.target_cpu = "host"  # as Numba's JIT compiles: the same code, the same results
    cc.verbose = False
    for function, signature in SIGNATURES.items():
        cc.export(function, signature)(getattr(kernels, function).py_func)
    cc.compile()
    built = next(out_dir.glob(f"{name}.*"))
    for old in out_dir.glob("kernels_*"):
        if old.name.split(".")[0] != name:
            old.unlink()
    return built


def main() -> int:
    """``python -m sim_bridge.compiled``: build, or say why not; the plants then use Numba's JIT (exit 0:
    a missing compiler slows start-up, it breaks nothing)."""
    try:
        path = build()
    except Exception as exc:  # any failure of pycc or the compiler means the same: JIT it is
        print(f"sim_bridge.compiled: not built ({type(exc).__name__}: {exc}); the plants will use Numba's JIT, "
              "which adds about 0.25-0.5 s to each process's start", file=sys.stderr)
        return 0
    print(f"sim_bridge.compiled: built {path.relative_to(HERE.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
