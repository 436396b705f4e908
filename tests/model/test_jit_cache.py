"""The package's compiled-code cache (ambrotor.model.jit): keyed by the content of every
source file compiled code is built from, attached per dispatcher; and the one numba setting
``import ambrotor`` may change, with its opt-out."""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import pytest

import ambrotor
from ambrotor.model import jit

PACKAGE = Path(ambrotor.__file__).resolve().parent

# bearing.simplified_rhs (model/bearing.py) inlines magnet_force, which inlines
# magnet_force_inv (model/magnet.py): an edit of magnet.py changes bearing.py's machine code.
PROBE = """
import json, numpy as np
import ambrotor
from ambrotor.model import bearing as b
p = np.zeros(max(getattr(b, k) for k in dir(b) if k.startswith("B_")) + 1)
p[b.B_K0], p[b.B_GAP], p[b.B_I0], p[b.B_R], p[b.B_MASS] = 1e-5, 1e-3, 1.0, 1.0, 1.0
y, dy = np.array([0.0, 2e-4, 0.0, 0.1]), np.zeros(4)
b.simplified_rhs(0.0, y, p, dy)
print(json.dumps({"file": ambrotor.__file__, "accel": dy[2],
                  "hits": sum(b.simplified_rhs.stats.cache_hits.values()),
                  "misses": sum(b.simplified_rhs.stats.cache_misses.values())}))
"""


def _run(code: str, root: Path, **env) -> dict:
    environ = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}
    environ.update(PYTHONPATH=str(root), **env)
    out = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True,
                         text=True, check=True, timeout=300)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture
def package_copy(tmp_path) -> Path:
    """The package copied to a temporary folder, without any cache files."""
    shutil.copytree(PACKAGE, tmp_path / "ambrotor",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return tmp_path


def _index_files(root: Path) -> set[str]:
    return {str(f.relative_to(root)) for f in root.rglob("*.nbi")}


def test_an_edit_of_an_inlined_function_in_another_module_recompiles(package_copy):
    first = _run(PROBE, package_copy)
    assert Path(first["file"]).resolve().is_relative_to(package_copy)
    assert first["misses"] == 1 and first["hits"] == 0
    index = _index_files(package_copy)
    assert any("bearing.simplified_rhs" in f for f in index)

    again = _run(PROBE, package_copy)  # no edit: loaded from the cache, no new index file
    assert again["hits"] == 1 and again["misses"] == 0
    assert again["accel"] == first["accel"]
    assert _index_files(package_copy) == index

    magnet = package_copy / "ambrotor" / "model" / "magnet.py"
    text = magnet.read_text(encoding="utf-8")
    old = "    return 0.5 * K0 * b * b\n"
    assert text.count(old) == 1
    magnet.write_text(text.replace(old, "    return 2.0 * (0.5 * K0 * b * b)\n"),
                      encoding="utf-8")
    edited = _run(PROBE, package_copy)  # bearing.py untouched, no cache file deleted
    assert edited["misses"] == 1 and edited["hits"] == 0
    assert edited["accel"] == pytest.approx(2.0 * first["accel"], rel=1e-12)


def test_stamp_follows_content_not_timestamps(package_copy, monkeypatch):
    monkeypatch.setattr(jit, "PACKAGE_DIR", package_copy / "ambrotor")
    stamp = jit.source_stamp()
    target = package_copy / "ambrotor" / "solvers" / "touchdown.py"
    st = target.stat()
    os.utime(target, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # touched, same content
    assert jit.source_stamp() == stamp
    target.write_text(target.read_text(encoding="utf-8") + "\n# edit\n", encoding="utf-8")
    assert jit.source_stamp() != stamp


def _package_imports(module: str, path: Path, tree: ast.Module) -> set[str]:
    """ambrotor modules (or packages) imported by ``module`` (its file: ``path``)."""
    found = set()
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("ambrotor")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                name = f"{base}.{node.module}" if node.module else base
            else:
                name = node.module or ""
            if name.startswith("ambrotor"):
                found.add(name)
                found |= {f"{name}.{a.name}" for a in node.names}
    return found


def _modules() -> dict[str, tuple[Path, ast.Module]]:
    out = {}
    for f in PACKAGE.rglob("*.py"):
        parts = f.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = (f, ast.parse(f.read_text(encoding="utf-8")))
    return out


def _defines_compiled_code(tree: ast.Module) -> bool:
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    attrs = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    imports_numba = any(
        (isinstance(n, ast.Import) and any(a.name.split(".")[0] == "numba" for a in n.names))
        or (isinstance(n, ast.ImportFrom) and (n.module or "").split(".")[0] == "numba")
        for n in ast.walk(tree))
    compiled = {"njit", "jit", "vectorize", "guvectorize", "cfunc", "stencil", "prange",
                "JIT", "JIT_INLINE", "JIT_KERNEL", "JIT_SPLICE", "layout_entries"}
    return imports_numba or bool((names | attrs) & compiled)


def test_every_module_compiled_code_is_built_from_is_hashed():
    modules = _modules()
    hashed = {f.resolve() for f in jit.compiled_sources()}
    compiled = {m for m, (_, tree) in modules.items() if _defines_compiled_code(tree)}
    assert {"ambrotor.model.jit", "ambrotor.model.magnet", "ambrotor.solvers.rk4"} <= compiled
    # ... and, transitively, every package module they import (module constants are frozen
    # into the machine code)
    todo, closure = list(compiled), set()
    while todo:
        m = todo.pop()
        if m in closure or m not in modules:
            continue
        closure.add(m)
        todo += _package_imports(m, *modules[m])
    closure.discard("ambrotor")  # the package's __init__ only re-exports
    missing = sorted(m for m in closure if modules[m][0].resolve() not in hashed)
    assert not missing, f"add their subpackage to jit.COMPILED_SUBPACKAGES: {missing}"


def test_compiled_functions_use_the_package_njit():
    """numba's own njit/jit would bring back numba's per-file cache stamp."""
    offenders = []
    for m, (f, tree) in _modules().items():
        if m == "ambrotor.model.jit":
            continue
        for n in ast.walk(tree):
            if isinstance(n, ast.ImportFrom) and (n.module or "").split(".")[0] == "numba":
                offenders += [f"{m}: from {n.module} import {a.name}" for a in n.names
                              if a.name in {"njit", "jit", "generated_jit"}]
            if (isinstance(n, ast.Attribute) and n.attr in {"njit", "jit"}
                    and isinstance(n.value, ast.Name) and n.value.id == "numba"):
                offenders.append(f"{m}: numba.{n.attr}")
    assert not offenders


def test_dispatchers_carry_the_package_cache():
    from ambrotor.model import bearing, magnet
    from ambrotor.solvers import rk4

    dispatchers = [bearing.simplified_rhs, magnet.magnet_force_inv, jit.not_finite]
    kind = numba.core.registry.CPUDispatcher
    dispatchers += [v for v in vars(rk4).values() if isinstance(v, kind)]
    for d in dispatchers:
        assert isinstance(d._cache, jit.PackageFunctionCache), d
    # entries made by constant_entries (layout_control_entries) are cached too
    entries = [v for v in vars(rk4).values() if isinstance(v, kind)
               and (v.__doc__ or "").endswith("(see constant_entries).")]
    assert len(entries) == len(rk4.RK4_COLUMNS)


def test_options_are_part_of_the_cache_key():
    def f(x):
        return x + 1.0

    a = jit.njit(**jit.JIT)(f)
    b = jit.njit(**jit.JIT_KERNEL)(f)
    sig = (numba.float64,)
    codegen = a.targetctx.codegen()
    assert a._cache._index_key(sig, codegen) != b._cache._index_key(sig, codegen)
    plain = jit.njit(error_model="numpy")(f)  # no cache asked: numba's NullCache
    assert not isinstance(plain._cache, jit.PackageFunctionCache)


FEATURES = """
import json, os, numba
before = numba.config.CPU_FEATURES
import ambrotor
from ambrotor.model import jit
print(json.dumps({"before": before, "after": numba.config.CPU_FEATURES,
                  "wide": jit.WIDE_VECTORS}))
"""


def test_vector_width_opt_out_leaves_numba_cpu_features_alone():
    src = str(PACKAGE.parent)
    out = _run(FEATURES, Path(src), AMBROTOR_VECTOR_WIDTH="256")
    assert out["after"] == out["before"] and out["wide"] is False
    # without the opt-out the setting is made only on AVX-512 hosts, and then said so
    out = _run(FEATURES, Path(src))
    assert (out["after"] != out["before"]) == out["wide"]
    if out["wide"]:
        assert out["after"].endswith(",-prefer-256-bit")


def test_the_import_scan_sees_relative_imports_of_packages():
    tree = ast.parse("from .dopri5 import dopri5_run\nfrom ..model import jit\n")
    init = PACKAGE / "solvers" / "__init__.py"
    assert {"ambrotor.solvers.dopri5", "ambrotor.model.jit"} <= _package_imports(
        "ambrotor.solvers", init, tree)
    assert "ambrotor.model.jit" in _package_imports(
        "ambrotor.solvers.rk4", PACKAGE / "solvers" / "rk4.py", tree)
