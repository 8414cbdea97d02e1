"""Layering of the numeric core: ``dynamics`` depends on numpy/numba only, and every kernel is a
cached, GIL-free njit function."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import numba
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

import dynamics

FORBIDDEN = ("pydantic", "schemas", "service", "zenoh")
REPO = Path(__file__).resolve().parents[2]
DYN = REPO / "dynamics"


def _sources():
    files = sorted(DYN.rglob("*.py"))
    assert len(files) >= 8, f"expected the dynamics sources, found {files}"
    return files


def _imported_roots(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    roots = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots += [(a.name.split(".")[0], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and node.module:
                roots.append((node.module.split(".")[0], node.lineno))
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) in (
            "import_module",
            "__import__",
        ):
            for arg in node.args[:1]:
                if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                    roots.append((arg.value.split(".")[0], node.lineno))
    return roots


def test_dynamics_sources_import_no_service_layers():
    offences = []
    for f in _sources():
        for root, line in _imported_roots(f):
            if root in FORBIDDEN:
                offences.append(f"{f.relative_to(REPO)}:{line} imports {root}")
    assert not offences, "dynamics/ must not import schemas/service/pydantic/zenoh:\n" + "\n".join(offences)


def test_importing_dynamics_loads_no_service_layers():
    code = (
        "import dynamics.model, dynamics.integrator, sys; "
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r}); "
        "assert not bad, bad"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"importing dynamics pulled in service layers:\n{r.stderr}"


def _dynamics_modules():
    names = [m.name for m in pkgutil.walk_packages(dynamics.__path__, "dynamics.")]
    return [importlib.import_module(n) for n in names]


def _kernels():
    found = {}
    for mod in _dynamics_modules():
        for attr, obj in vars(mod).items():
            if isinstance(obj, numba.core.dispatcher.Dispatcher) and obj.py_func.__module__ == mod.__name__:
                found[f"{mod.__name__}.{attr}"] = obj
    return found


def test_every_kernel_is_cached_and_nogil():
    kernels = _kernels()
    for required in ("dynamics.model.substep", "dynamics.model.derive_parameters", "dynamics.integrator.step",
                     "dynamics.integrator.simulate", "dynamics.tires.brush.brush_forces",
                     "dynamics.suspension.wheel_loads", "dynamics.driveline.engine",
                     "dynamics.brakes.brake_torque_limits", "dynamics.steering.steering_wheel_torque"):
        assert required in kernels, f"{required} is not an njit kernel"
    problems = []
    for name, k in kernels.items():
        if not isinstance(k, CPUDispatcher) or not k.targetoptions.get("nopython", False):
            problems.append(f"{name}: not an njit (nopython CPU) kernel")
        if k.targetoptions.get("nogil") is not True:
            problems.append(f"{name}: nogil is {k.targetoptions.get('nogil')!r}")
        if isinstance(k._cache, NullCache):
            problems.append(f"{name}: compiled without cache=True")
    assert not problems, "\n".join(problems)

