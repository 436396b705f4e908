"""Compilation options shared by every compiled function of the package, and its disk cache.

* ``cache=True``: compiled code is kept on disk between processes, in a cache that cannot go
  stale (:func:`njit`, below);
* ``error_model="numpy"``: a division by zero gives inf/NaN (caught as a touchdown or a
  divergence by the metrics) instead of raising, and lets loops vectorise;
* fast-math flags that allow contraction into FMAs, reciprocal division and reassociation,
  but not ``nnan``/``ninf``. Even so, numba's ``math.isfinite`` folds to True under them:
  compiled code tests values with :func:`not_finite` and :func:`is_nan` instead;
* the integrators' inner kernels run without the numba runtime (:data:`JIT_KERNEL`);
* ``inline="always"`` is carried out by LLVM, not by numba (:func:`njit`; see
  :data:`JIT_INLINE`);
* on a CPU with AVX-512, 512-bit vectors (:func:`prefer_wide_vectors`; opt out with
  ``AMBROTOR_VECTOR_WIDTH=256``).

The disk cache
--------------
numba's own ``cache=True`` stamps a function's cache entry with its own source file only, so
an edit of a function *inlined* into a kernel of another module (``inline="always"``, or any
compiled callee: numba links callees into the caller's machine code) left the old code
running. The package's compiled functions are made by :func:`njit`, this module's drop-in
for numba's: each dispatcher gets a :class:`PackageFunctionCache`, whose entries are
stamped with :func:`source_stamp`, a hash of the *contents* of every source file compiled
code can be built from (:data:`COMPILED_SUBPACKAGES`; a test checks that every module
defining compiled functions, and every package module they import, is in that set). Any
edit there recompiles everything at the next run; an unchanged tree loads from the cache.
The cache lies in each module's ``__pycache__`` (``NUMBA_CACHE_DIR`` moves it; a read-only
install falls back to numba's user-wide cache directory). numba's caching of other code in
the process is unchanged: the cache is attached per dispatcher, to the package's own
functions only (``NUMBA_CACHE_LOCATOR_CLASSES``, when set, still replaces the locators).
The one process-wide numba setting the package makes is :func:`prefer_wide_vectors`'s.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
import math
import os
from pathlib import Path

import numba
from numba import njit as _numba_njit
from numba.core import cgutils, types
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    InTreeCacheLocator,
    UserProvidedCacheLocator,
    UserWideCacheLocator,
)
from numba.core.dispatcher import Dispatcher
from numba.core.extending import _Intrinsic
from numba.core.typing import signature

PACKAGE_DIR = Path(__file__).resolve().parent.parent
"""The ``ambrotor`` package folder."""

COMPILED_SUBPACKAGES = ("model", "solvers")
"""Subpackages whose sources compiled code is built from: every module defining a compiled
function, and every package module such a module imports (for the module constants numba
freezes into machine code). The cache stamp hashes all their ``.py`` files."""


def compiled_sources() -> list[Path]:
    """The source files hashed into :func:`source_stamp`, sorted."""
    return sorted(f for sub in COMPILED_SUBPACKAGES for f in (PACKAGE_DIR / sub).rglob("*.py"))


@functools.lru_cache(maxsize=None)
def _hash_files(stats: tuple) -> str:
    # keyed by (path, mtime_ns, size) of each file: a file edited in this process is re-hashed
    h = hashlib.sha256(numba.__version__.encode())
    for path, _, _ in stats:
        h.update(Path(path).relative_to(PACKAGE_DIR).as_posix().encode() + b"\0")
        h.update(Path(path).read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def source_stamp() -> str:
    """SHA-256 of the contents of :func:`compiled_sources` (and of numba's version): the
    freshness stamp of every cache entry of the package."""
    stats = []
    for f in compiled_sources():
        st = f.stat()
        stats.append((str(f), st.st_mtime_ns, st.st_size))
    return _hash_files(tuple(stats))


class _PackageStamp:
    """Locator mixin: the package's content stamp instead of the function's own file's."""

    def get_source_stamp(self):
        return source_stamp()


class PackageCacheLocator(_PackageStamp, InTreeCacheLocator):
    """Cache next to the sources (``__pycache__``), stamped by :func:`source_stamp`."""


class PackageUserWideCacheLocator(_PackageStamp, UserWideCacheLocator):
    """Fallback for a read-only install: numba's user-wide cache folder, same stamp."""


class PackageUserProvidedCacheLocator(_PackageStamp, UserProvidedCacheLocator):
    """``NUMBA_CACHE_DIR`` when set, same stamp."""


class PackageCacheImpl(CompileResultCacheImpl):
    """numba's compile-result cache with the package's locators only."""

    _locator_classes = [PackageUserProvidedCacheLocator, PackageCacheLocator,
                        PackageUserWideCacheLocator]


def _options_key(options: dict) -> str:
    return json.dumps(options, sort_keys=True, default=lambda v: sorted(map(str, v)))


class PackageFunctionCache(FunctionCache):
    """The disk cache of one of the package's dispatchers.

    Entries are stamped with :func:`source_stamp`; their key also holds the compilation
    options, so that two dispatchers of one Python function (e.g. an inlined and a
    called copy, or one with and one without the numba runtime) never load each other's
    code."""

    _impl_class = PackageCacheImpl

    def __init__(self, py_func, options: dict | None = None):
        self._options = _options_key(options or {})
        super().__init__(py_func)

    def _index_key(self, sig, codegen):
        return (*super()._index_key(sig, codegen), self._options)


def njit(signature_or_function=None, **options):
    """numba's ``njit``, with ``cache=True`` meaning the package's cache, and
    ``inline="always"`` meaning LLVM's inlining (numba's ``forceinline=True``).

    Used as ``@njit(**JIT)``, ``njit(**JIT)(func)`` or ``@njit``. With ``cache=True`` the
    dispatcher is built without numba's cache, then given a :class:`PackageFunctionCache`
    (what ``Dispatcher.enable_caching`` does with numba's), before anything is compiled.
    With signatures, they are compiled eagerly after that, as numba does.

    ``inline="always"`` is replaced by ``forceinline=True``: the function is compiled once
    per signature, as a function of its own, and marked ``alwaysinline``, so that LLVM
    inlines it into every caller (the machine code is that of numba's inlining). numba's
    own ``inline="always"`` splices the callee's bytecode into each call site and runs its
    untyped passes again there, at every level of a chain of inlined functions: for the
    integrators' deep chains of inlined functions that pass dominated the first run's
    compile time (the figures are in docs/performance.md, "Inlining by LLVM").
    """
    if options.get("inline") == "always":
        del options["inline"]
        options["forceinline"] = True
    elif options.get("inline") == "splice":
        options["inline"] = "always"  # numba's own inlining (JIT_SPLICE)
    cache = options.pop("cache", False)
    if not cache:
        return _numba_njit(signature_or_function, **options)

    def attach(func):
        disp = _numba_njit(**options)(func)
        if isinstance(disp, Dispatcher):  # not under NUMBA_DISABLE_JIT
            disp._cache = PackageFunctionCache(disp.py_func, options)
        return disp

    if inspect.isfunction(signature_or_function):
        return attach(signature_or_function)
    if signature_or_function is None:
        return attach
    sigs = signature_or_function
    sigs = list(sigs) if isinstance(sigs, (list, tuple)) else [sigs]

    def eager(func):
        disp = attach(func)
        if isinstance(disp, Dispatcher):
            for sig in sigs:
                disp.compile(sig)
            disp.disable_compile()
        return disp

    return eager


def prefer_wide_vectors() -> bool:
    """Let LLVM use 512-bit vectors where the CPU has AVX-512.

    LLVM's tuning for these CPUs prefers 256-bit vectors; the batch kernel, a block of runs
    wide, gains from the wider ones. This sets numba's CPU features
    (host features plus ``-prefer-256-bit``) before the package compiles anything. It is
    called once, at the import of this module (hence at ``import ambrotor``), and it is the
    only numba setting the package changes. That setting is process-wide: it applies to
    everything numba compiles afterwards in the process, other packages' functions too.
    It is not made on a CPU without AVX-512, when ``NUMBA_CPU_FEATURES`` is set (numba's
    value is kept), or with the opt-out ``AMBROTOR_VECTOR_WIDTH=256`` set in the
    environment before the import (see docs/performance.md). It has no effect on code
    numba has already compiled in this process.

    Returns
    -------
    bool
        Whether the setting was made.
    """
    if os.environ.get("AMBROTOR_VECTOR_WIDTH") == "256" or numba.config.CPU_FEATURES:
        return False
    try:
        import llvmlite.binding as llvm

        features = llvm.get_host_cpu_features()
    except (RuntimeError, ImportError):  # pragma: no cover - exotic hosts
        return False
    if not features.get("avx512f"):
        return False
    numba.config.CPU_FEATURES = features.flatten() + ",-prefer-256-bit"
    return True


WIDE_VECTORS = prefer_wide_vectors()

FAST_MATH = {"contract", "arcp", "nsz", "reassoc"}
JIT = {"cache": True, "error_model": "numpy", "fastmath": FAST_MATH, "forceinline": False}
"""Options of the package's compiled functions. ``forceinline`` is given (False) so that a
function called from an inlined one is not inlined too: numba would let it inherit its
caller's ``forceinline``."""
JIT_INLINE = {**JIT, "inline": "always"}
"""Options of a function inlined into its callers (by LLVM: see :func:`njit`)."""
JIT_SPLICE = {**JIT, "inline": "splice"}
"""Options of a thin layer (a loop over blocks, a copy into work arrays, the sample loop
around a step) spliced into its one caller by numba (numba's ``inline="always"``), so that
it is not compiled as a function of its own. numba links a compiled callee, with everything
below it, into its caller's LLVM module and optimises and generates machine code for that
whole module again: every compiled layer above the physics re-optimises the physics once
more. Only for functions whose callees are compiled ones (:data:`JIT_INLINE`, :data:`JIT`,
:data:`JIT_KERNEL`): numba re-runs the untyped passes of a spliced function at each call
site, which for deep chains costs more than it saves (see :func:`njit`)."""
JIT_KERNEL = {**JIT, "_nrt": False}
"""Options of the integrators' inner kernels: no numba runtime, hence no reference counting.
With it, every array passed to an inlined function is incref'd and decref'd atomically at
each call, which cost more than the physics; a kernel without the runtime cannot allocate,
so its callers pass in the work arrays."""


@njit(**JIT_INLINE)
def not_finite(x):
    """True when ``x`` is NaN or infinite (an ordered comparison, kept under fast-math)."""
    return not (abs(x) < math.inf)


@njit(**JIT_INLINE)
def is_nan(x):
    """True when ``x`` is NaN (safe under the package's fast-math flags)."""
    return x != x


def layout_entries(inner, namespace: dict, base: str, ext: str, **options):
    """The two entry points, one per state layout, of a compiled function called from Python.

    ``inner``'s last argument ``ext`` says whether the states have the extension rows
    (layout.N_STATES_EXT). The entries ``base(*args)`` and ``ext(*args)`` call
    ``inner(*args, False)`` and ``inner(*args, True)``: each passes its layout on as a
    literal constant, so numba compiles everything below it for that value and a program
    compiles only the layout it uses. The other layout's branches are still typed and
    compiled (numba prunes no branch on an argument, literal or not; tried: an untypeable
    call under ``if ext:`` fails the 16-row compilation), so large code under ``if ext:``
    belongs in functions of its own, called, not inlined. (A Python bool passed in would
    be a run-time value; ``numba.literally`` re-runs the typing at every call.)

    Parameters
    ----------
    inner : numba dispatcher
        Defined in the module whose globals are ``namespace``.
    namespace : dict
        That module's ``globals()``: the entries are defined there, under the names
        ``base`` and ``ext``, from source compiled under the module's file name, so that
        the package's disk cache (:func:`njit`) keeps them like the module's other
        functions, in the module's ``__pycache__``.
    base, ext : str
        Names of the 16-row and the 24-row entry.
    **options
        Compilation options beyond :data:`JIT` (e.g. ``nogil=True``).

    Returns
    -------
    tuple
        The two compiled entries (base, ext).
    """
    last = list(inspect.signature(inner.py_func).parameters)[-1]
    entries = constant_entries(inner, namespace, {base: {last: False}, ext: {last: True}},
                               **options)
    return entries[base], entries[ext]


def constant_entries(inner, namespace: dict, entries: dict, **options):
    """Compiled entry points of ``inner`` with some of its arguments fixed to constants.

    The generalisation of :func:`layout_entries`: ``entries`` maps each entry's name to
    the arguments it fixes ({name: {argument: value}}, values bool or int); an entry takes
    the other arguments, in ``inner``'s order, and calls ``inner`` with the fixed ones as
    literal constants, so that everything below it is compiled for those values (through
    :func:`when` and :func:`either`, only the branches they choose). A program compiles only
    the entries it calls.

    Returns
    -------
    dict
        The compiled entries by name (also defined in ``namespace``).
    """
    params = list(inspect.signature(inner.py_func).parameters)
    name = inner.py_func.__name__
    src = ""
    for entry, fixed in entries.items():
        unknown = set(fixed) - set(params)
        if unknown:
            raise ValueError(f"{name} has no argument {sorted(unknown)}")
        args = ", ".join(a for a in params if a not in fixed)
        call = ", ".join(repr(fixed[a]) if a in fixed else a for a in params)
        src += f"def {entry}({args}):\n    {name}({call})\n\n\n"
    exec(compile(src, namespace["__file__"], "exec"), namespace)  # noqa: S102
    out = {}
    for entry, fixed in entries.items():
        disp = njit(**{**JIT, **options})(namespace[entry])
        consts = ", ".join(f"{a}={v!r}" for a, v in fixed.items())
        disp.__doc__ = f":func:`{name}` with {consts} (see constant_entries)."
        namespace[entry] = out[entry] = disp
    return out


GAINS = {"full": {"mixed": False, "per_axis": False},
         "per_axis": {"mixed": False, "per_axis": True},
         "mixed": {"mixed": True, "per_axis": False}}
"""The gain structures an integrator's entry is compiled for (its arguments ``mixed`` and
``per_axis``): every block with the full product, every block with the per-axis product
(rotor.per_axis_gains), or a choice per block at run time (both compiled)."""


def layout_control_entries(inner, namespace: dict, name: str, **options):
    """The entries of an integrator called from Python, one per state layout, control and
    gain structure: :func:`constant_entries` of ``inner`` with its arguments ``ext``,
    ``sampled`` (the sampled or the continuous controller) and the gain structure's
    (:data:`GAINS`) fixed, named ``name`` + ``_base`` or ``_ext`` (+ ``_sampled``) + ``_``
    and the structure, by (ext, sampled, structure). A run compiles only its layout's, its
    control's and its gains' code."""
    names = {(ext, sampled, gains):
             f"{name}_{'ext' if ext else 'base'}{'_sampled' if sampled else ''}_{gains}"
             for ext in (False, True) for sampled in (False, True) for gains in GAINS}
    entries = constant_entries(inner, namespace, {
        n: {"ext": ext, "sampled": sampled, **GAINS[gains]}
        for (ext, sampled, gains), n in names.items()}, **options)
    return {key: entries[n] for key, n in names.items()}


class _CompiledOnly(_Intrinsic):
    """A numba intrinsic that raises TypeError when called from Python."""

    def __call__(self, *args, **kwargs):
        raise TypeError(f"{self._name}() is for compiled code (numba)")


def _compiled_only(typer):
    """``typer`` (typing context, argument types) -> (signature, codegen) as an intrinsic
    that prefers literal arguments (see :func:`when`)."""
    fn = _CompiledOnly(typer.__name__, typer, prefer_literal=True)
    fn._register()
    return fn


def _star(args):
    # the variadic arguments' types: flat where a call is typed, one StarArgTuple where
    # numba types the intrinsic's own call again
    if len(args) == 1 and isinstance(args[0], types.StarArgTuple):
        return tuple(args[0].types)
    return tuple(args)


def _resolve(typingctx, func, argtys):
    """The signature of compiled function ``func`` (a dispatcher type) called on
    ``argtys``, compiling it: what typing a call of ``func`` does."""
    return typingctx.resolve_function_type(func, argtys, {})


def _emit_call(context, builder, func, sig, argtys, values):
    """A call of compiled ``func`` (signature ``sig``) on ``values`` (of types ``argtys``),
    linked and error-checked as numba's own calls are."""
    values = [context.cast(builder, v, t, s) for v, t, s in zip(values, argtys, sig.args)]
    return context.get_function(func, sig)(builder, values)


def _emit_branch(context, builder, flag_ty, flag, ret, if_true, if_false):
    """``if_true()`` if ``flag`` else ``if_false()`` (each emits its side and returns its
    value, of type ``ret``): a run-time branch."""
    with builder.if_else(context.is_true(builder, flag_ty, flag)) as (then, otherwise):
        with then:
            a = if_true()
            from_true = builder.basic_block
        with otherwise:
            b = if_false()
            from_false = builder.basic_block
    if ret == types.none:
        return context.get_dummy_value()
    phi = builder.phi(a.type)
    phi.add_incoming(a, from_true)
    phi.add_incoming(b, from_false)
    return phi


# when() and either() are numba intrinsics: they emit the call of the chosen function
# straight into their caller. As @overloads (before), each call site compiled a wrapper
# function of its own, whose LLVM module linked and optimised again everything below the
# function it calls (numba links every compiled callee into its caller's module): a fixed
# cost per site, and one more pass over the physics where the callee is large.

@_compiled_only
def when(typingctx, flag, default, func, *args):
    """``func(*args)`` if ``flag`` else ``default``, in compiled code; with ``flag`` a
    literal constant (a state layout such as ``ext``), the branch not taken is not even
    compiled.

    numba types and compiles both sides of an ``if`` on an argument, literal or not (see
    :func:`layout_entries`): code under ``if ext:`` is compiled into the 16-row kernels
    too, and a rigid rotor's first run would compile the flexible rotor's. This intrinsic
    is typed from the literal: False gives ``default`` (``func`` is never typed), True the
    call of ``func``, emitted in the caller (no function of its own). A flag known only at
    run time gives the plain ``if``. Called from Python it raises TypeError.
    """
    args = _star(args)
    star = types.StarArgTuple(args)
    if isinstance(flag, types.BooleanLiteral) and not flag.literal_value:
        def skip(context, builder, sig, llargs):
            return llargs[1]
        return signature(default, flag, default, func, star), skip
    call = _resolve(typingctx, func, args)
    if call is None:
        return None
    if isinstance(flag, types.BooleanLiteral):
        def run(context, builder, sig, llargs):
            values = cgutils.unpack_tuple(builder, llargs[3])
            return _emit_call(context, builder, func, call, args, values)
        return signature(call.return_type, flag, default, func, star), run
    ret = typingctx.unify_pairs(types.unliteral(default), call.return_type)
    if ret is None:
        return None

    def branch(context, builder, sig, llargs):
        values = cgutils.unpack_tuple(builder, llargs[3])
        return _emit_branch(
            context, builder, flag, llargs[0], ret,
            lambda: context.cast(builder, _emit_call(context, builder, func, call, args, values),
                                 call.return_type, ret),
            lambda: context.cast(builder, llargs[1], default, ret))
    return signature(ret, flag, default, func, star), branch


@_compiled_only
def either(typingctx, flag, if_true, if_false, *args):
    """``if_true(*args)`` if ``flag`` else ``if_false(*args)``, in compiled code; with
    ``flag`` a literal constant only the function chosen is compiled (see :func:`when`).
    Called from Python it raises TypeError."""
    args = _star(args)
    star = types.StarArgTuple(args)
    if isinstance(flag, types.BooleanLiteral):
        func = if_true if flag.literal_value else if_false
        call = _resolve(typingctx, func, args)
        if call is None:
            return None

        def run(context, builder, sig, llargs):
            values = cgutils.unpack_tuple(builder, llargs[3])
            return _emit_call(context, builder, func, call, args, values)
        return signature(call.return_type, flag, if_true, if_false, star), run
    call_t = _resolve(typingctx, if_true, args)
    call_f = _resolve(typingctx, if_false, args)
    if call_t is None or call_f is None:
        return None
    ret = typingctx.unify_pairs(call_t.return_type, call_f.return_type)
    if ret is None:
        return None

    def branch(context, builder, sig, llargs):
        values = cgutils.unpack_tuple(builder, llargs[3])

        def side(func, call):
            return lambda: context.cast(
                builder, _emit_call(context, builder, func, call, args, values),
                call.return_type, ret)
        return _emit_branch(context, builder, flag, llargs[0], ret, side(if_true, call_t),
                            side(if_false, call_f))
    return signature(ret, flag, if_true, if_false, star), branch
