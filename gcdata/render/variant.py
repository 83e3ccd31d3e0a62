"""The one place Mitsuba and Dr.Jit are set up in a process: kernel cache, variant and thread count
(:func:`setup_backend`). A command's driver calls it once before its first Dr.Jit import and hands the state it
returns to its task; each task's ``setup_worker`` calls it again with that state in every worker process (local or
Ray), so no worker probes again; the engine and the CLI never touch Mitsuba. :class:`gcdata.render.scene.
SceneRenderer` refuses to build a scene in a process where this was not done (:func:`require_backend`).

Choose the Mitsuba variant: ``cuda_ad_rgb`` where a GPU works, ``llvm_ad_rgb`` where a working LLVM is found,
else ``scalar_rgb`` with a warning.

Dr.Jit 1.5 aborts the whole process (``LLVM ERROR: Cannot select ... fmaximum``) when it JIT-compiles with Debian's
default LLVM 15, so every candidate is probed in a *subprocess* that renders a tiny scene; the caller's process only
ever sets a variant that rendered there. For LLVM the probe tries drjit's default library first, then installed
``libLLVM`` versions from newest to oldest, and sets ``DRJIT_LIBLLVM_PATH`` to the one that works.

Dr.Jit's compiled kernels are cached on disk in ``$HOME/.drjit`` (drjit-core reads ``HOME`` once, when it is
imported; it has no setting of its own). :func:`use_kernel_cache` puts that cache elsewhere -- a node-local folder
that every worker on the node shares, when ``HOME`` is a slow network mount -- by importing Dr.Jit with ``HOME``
pointing at the chosen folder (kernels go to ``FOLDER/.drjit``) and restoring it at once.

The outcome of an ``auto`` probe is cached per machine, interpreter and Mitsuba/Dr.Jit version
(``$GCDATA_CACHE_DIR`` or ``~/.cache/gcdata``, file ``variant.json``), so a command does not spend two seconds
probing again; a cached LLVM library that has disappeared makes it probe anew.
"""
from __future__ import annotations

import glob
import os
import re
import subprocess
import sys
import warnings

from ..errors import ConfigError

_PROBE = r"""
import sys
import mitsuba as mi
mi.set_variant(sys.argv[1])
scene = mi.load_dict({'type': 'scene', 's': {'type': 'sphere'}, 'e': {'type': 'constant'},
                      'integrator': {'type': 'direct'},
                      'sensor': {'type': 'perspective', 'to_world': mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0]),
                                 'film': {'type': 'hdrfilm', 'width': 8, 'height': 8}}})
img = mi.render(scene, spp=2)
import drjit as dr
v = float(dr.mean(mi.TensorXf(img)).array[0])
assert v == v and v > 0.0, v
print('PROBE_OK')
"""

_chosen: str | None = None
KERNEL_CACHE_ENV = "GCDATA_KERNEL_CACHE"
_kernel_cache: str | None = None  # the folder whose .drjit this process's Dr.Jit uses


def use_kernel_cache(folder: str | os.PathLike | None = None) -> str:
    """Make Dr.Jit keep its kernels in ``folder/.drjit`` (default: ``$GCDATA_KERNEL_CACHE``, else ``$HOME``) and
    import it; returns the folder. Sets ``GCDATA_KERNEL_CACHE`` so worker processes started later share the folder.
    A ConfigError if Dr.Jit was imported earlier in this process with another folder (it cannot be moved then)."""
    global _kernel_cache
    folder = os.path.abspath(os.path.expanduser(str(folder or os.environ.get(KERNEL_CACHE_ENV) or
                                                    os.path.expanduser("~"))))
    if _kernel_cache is None and "drjit" in sys.modules:
        _kernel_cache = os.path.expanduser("~")  # imported by someone else: where it looked then (HOME unchanged)
    if _kernel_cache is not None:
        if os.path.realpath(_kernel_cache) != os.path.realpath(folder):
            raise ConfigError(f"key 'kernel_cache': Dr.Jit was already imported in this process with its kernel "
                              f"cache in {_kernel_cache}/.drjit; set {KERNEL_CACHE_ENV}={folder} before importing "
                              f"mitsuba or drjit")
        return _kernel_cache
    try:
        os.makedirs(os.path.join(folder, ".drjit"), exist_ok=True)
    except OSError as e:
        raise ConfigError(f"key 'kernel_cache': cannot make {folder}/.drjit ({e.strerror or e})") from None
    home = os.environ.get("HOME")
    os.environ["HOME"] = folder
    try:
        import drjit  # noqa: F401  -- drjit-core's jit_init reads HOME here
    finally:
        if home is None:
            del os.environ["HOME"]
        else:
            os.environ["HOME"] = home
    os.environ[KERNEL_CACHE_ENV] = folder
    _kernel_cache = folder
    return folder

FAST_INSTALL_HINT = ("install LLVM 19 for Dr.Jit's fast CPU backend, e.g. `apt-get install libllvm19` on Debian "
                     "(Debian's default LLVM 15 crashes Dr.Jit 1.5), or set DRJIT_LIBLLVM_PATH to a libLLVM >= 16")


def _probe(variant: str, env_extra: dict | None = None, timeout: float = 120.0) -> bool:
    env = dict(os.environ)
    env.update(env_extra or {})
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE, variant], env=env, capture_output=True, text=True, timeout=timeout)
    except (subprocess.TimeoutExpired, OSError):
        return False
    return r.returncode == 0 and "PROBE_OK" in r.stdout


def llvm_candidates() -> list[str]:
    """Installed libLLVM shared libraries, newest version first (LLVM 15 last: known to crash Dr.Jit 1.5)."""
    paths: set[str] = set()
    for pattern in ("/usr/lib/x86_64-linux-gnu/libLLVM*.so*", "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
                    "/usr/lib/llvm-*/lib/libLLVM*.so*", "/lib/x86_64-linux-gnu/libLLVM*.so*", "/usr/lib/libLLVM*.so*",
                    "/opt/homebrew/opt/llvm/lib/libLLVM.dylib", "/usr/local/opt/llvm/lib/libLLVM.dylib"):
        paths.update(os.path.realpath(p) for p in glob.glob(pattern))

    def version(p: str) -> int:
        m = re.search(r"LLVM[-.]?(?:so\.)?(\d+)", os.path.basename(p)) or re.search(r"llvm-(\d+)", p)
        return int(m.group(1)) if m else 0

    return sorted(paths, key=lambda p: (-version(p), p))


def choose_variant(requested: str = "auto") -> str:
    """Probe (once per process) and set the Mitsuba variant; returns its name. ``requested`` may name one; a named
    variant that does not work here is a :class:`ConfigError` (one line), raised before any asset is touched."""
    global _chosen
    use_kernel_cache()
    import mitsuba as mi

    requested = os.environ.get("GCDATA_VARIANT", requested)
    if _chosen is not None and requested in ("auto", _chosen):
        return _chosen
    if requested != "auto":
        if requested not in mi.variants():
            raise ConfigError(f"key 'variant': Mitsuba variant {requested!r} is not built into this mitsuba "
                              f"(has {', '.join(mi.variants())})")
        works = _probe(requested) or (requested.startswith("llvm") and _find_working_llvm(requested) is not None)
        if not works:
            hint = FAST_INSTALL_HINT if requested.startswith("llvm") else (
                "no working CUDA GPU and driver here" if requested.startswith("cuda") else "its probe render failed")
            raise ConfigError(f"key 'variant': Mitsuba variant {requested} does not work on this machine ({hint}); "
                              f"use 'auto'")
        mi.set_variant(requested)
        _chosen = requested
        return requested
    cached = _read_cache()
    if cached is not None:
        return adopt(cached)
    available = set(mi.variants())
    if "cuda_ad_rgb" in available and _probe("cuda_ad_rgb"):
        _chosen = "cuda_ad_rgb"
    elif "llvm_ad_rgb" in available and (_probe("llvm_ad_rgb") or _find_working_llvm("llvm_ad_rgb")):
        _chosen = "llvm_ad_rgb"
    else:
        warnings.warn(f"Mitsuba falls back to scalar_rgb, which is much slower: {FAST_INSTALL_HINT}", RuntimeWarning, stacklevel=2)
        _chosen = "scalar_rgb"
    mi.set_variant(_chosen)
    _write_cache(probed_state())
    return _chosen


def _cache_file():
    from pathlib import Path

    root = os.environ.get("GCDATA_CACHE_DIR") or os.path.join(os.environ.get("XDG_CACHE_HOME") or
                                                              os.path.expanduser("~/.cache"), "gcdata")
    return Path(root) / "variant.json"


def _cache_key() -> dict:
    import platform

    import drjit
    import mitsuba

    return {"mitsuba": mitsuba.__version__,
            "drjit": drjit.__version__,  # type: ignore[attr-defined]  # drjit's stubs omit __version__
            "python": sys.executable, "host": platform.node()}


def _read_cache() -> dict | None:
    import json

    import mitsuba as mi

    try:
        data = json.loads(_cache_file().read_text())
    except (OSError, ValueError):
        return None
    state = data.get("state") or {}
    lib = state.get("DRJIT_LIBLLVM_PATH")
    if data.get("key") != _cache_key() or state.get("variant") not in mi.variants() or (lib and not os.path.isfile(lib)):
        return None
    return state


def _write_cache(state: dict) -> None:
    import json

    from ..imageio import write_text_atomic
    from ..errors import OutputError

    try:
        write_text_atomic(_cache_file(), json.dumps({"key": _cache_key(), "state": state}, indent=1))
    except OutputError:
        pass  # a read-only home: probe again next time


def probed_state() -> dict:
    """What a worker process needs to use the variant this process probed, without probing again."""
    return {"variant": _chosen, "DRJIT_LIBLLVM_PATH": os.environ.get("DRJIT_LIBLLVM_PATH")}


def adopt(state: dict) -> str:
    """Use the variant another process of this run probed (:func:`probed_state`)."""
    global _chosen
    use_kernel_cache(state.get("kernel_cache"))
    import mitsuba as mi

    if state.get("DRJIT_LIBLLVM_PATH"):
        os.environ["DRJIT_LIBLLVM_PATH"] = state["DRJIT_LIBLLVM_PATH"]
    mi.set_variant(state["variant"])
    _chosen = state["variant"]
    return _chosen


def _find_working_llvm(variant: str) -> str | None:
    if os.environ.get("DRJIT_LIBLLVM_PATH") and _probe(variant):
        return os.environ["DRJIT_LIBLLVM_PATH"]
    for lib in llvm_candidates():
        if _probe(variant, {"DRJIT_LIBLLVM_PATH": lib}):
            os.environ["DRJIT_LIBLLVM_PATH"] = lib  # read by drjit when the LLVM backend first initialises
            return lib
    return None


def setup_backend(variant: str = "auto", kernel_cache: str | os.PathLike | None = None, threads: int | None = None,
                  state: dict | None = None) -> dict:
    """Set up Mitsuba and Dr.Jit in this process; returns the state a worker process needs to do the same.

    Without ``state`` (a command's driver): Dr.Jit's kernels go to ``kernel_cache`` (:func:`use_kernel_cache`: it
    must come before the process's first Dr.Jit import) and ``variant`` is probed (:func:`choose_variant`). With the
    ``state`` a driver returned (a task's ``setup_worker``): its kernel cache and variant, without probing.
    ``threads``: Dr.Jit's worker threads (None: its default, every core). Idempotent."""
    if state is not None and state.get("variant"):
        adopt(state)
    else:
        use_kernel_cache(kernel_cache if state is None else state.get("kernel_cache"))
        choose_variant(variant)
    if threads:
        import drjit as dr

        dr.set_thread_count(int(threads))
    return {**probed_state(), "kernel_cache": _kernel_cache}


def require_backend() -> str:
    """The variant :func:`setup_backend` (or :func:`choose_variant`) set in this process; a ConfigError if none did."""
    import mitsuba as mi

    if _chosen is None or mi.variant() != _chosen:
        raise ConfigError("Mitsuba is not set up in this process: call gcdata.render.variant.setup_backend() before "
                          "building a SceneRenderer (a task's setup_worker does it in each worker process)")
    return _chosen
