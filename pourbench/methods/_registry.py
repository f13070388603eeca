"""Method registry: built-ins by name, third-party methods by entry point.

:data:`BUILTINS` is the one list of built-in methods: the default run, the public class
names of :mod:`pourbench.methods` and the conformance suite all derive from it, so a new
built-in is one module plus one entry here.  Plugins declare
``[project.entry-points."pourbench.methods"] name = "pkg.module:Class"``.
Everything is imported lazily, only for the names asked for.  A plugin that fails to
import is reported with its distribution, version and error; a plugin may not take the
name of a built-in.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import sys
import traceback
import uuid
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ._base import TrajectoryGenerator

ENTRY_POINT_GROUP = "pourbench.methods"

BUILTINS = {
    "lstm": "pourbench.methods._lstm:LSTMGenerator",
    "lstm-robust": "pourbench.methods._lstm_robust:RobustLSTMGenerator",
    "phase-bc": "pourbench.methods._phase_bc:PhaseBCPolicy",
    "force-servo": "pourbench.methods._force_servo:ForceServo",
    "dmp": "pourbench.methods._baselines:DMPGenerator",
    "gmr": "pourbench.methods._baselines:GMRGenerator",
    "gmr-ds": "pourbench.methods._baselines:GMRDynamicGenerator",
    "fpca": "pourbench.methods._baselines:FPCAGenerator",
    "promp": "pourbench.methods._baselines:ProMPGenerator",
    "knn": "pourbench.methods._baselines:KNNGenerator",
    "mean": "pourbench.methods._baselines:MeanGenerator",
}


@dataclass
class MethodInfo:
    name: str
    target: str
    origin: str  # "built-in" or "<distribution> <version>"
    error: str | None = None
    cls: type | None = None


class UnknownMethodError(KeyError):
    def __str__(self):
        return str(self.args[0])


def _plugin_entries():
    infos = {}
    problems = []
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, "dist", None)
        origin = f"{dist.name} {dist.version}" if dist is not None else "unknown distribution"
        if ep.name in BUILTINS:
            problems.append(MethodInfo(ep.name, ep.value, origin,
                                       error=f"refused: the name {ep.name!r} belongs to a built-in method"))
            continue
        if ep.name in infos:
            problems.append(MethodInfo(ep.name, ep.value, origin,
                                       error=f"refused: {ep.name!r} is already provided by {infos[ep.name].origin}"))
            continue
        infos[ep.name] = MethodInfo(ep.name, ep.value, origin)
    return infos, problems


#: what to install for a method tagged ``requires_torch`` (and the learned ``frc`` environment)
TORCH_EXTRA = "pip install 'pourbench[torch]'"


def torch_available() -> bool:
    """Whether torch can be imported here (found, not imported: torch is an optional extra)."""
    import importlib.util

    return importlib.util.find_spec("torch") is not None


def _import(info: MethodInfo) -> MethodInfo:
    if info.cls is None and info.error is None:
        module, _, attr = info.target.partition(":")
        try:
            obj = importlib.import_module(module)
            for part in attr.split("."):
                obj = getattr(obj, part)
            info.cls = obj
            declared = getattr(obj, "name", None)
            if info.origin != "built-in" and declared != info.name:
                info.cls, info.error = None, (f"refused: the entry point {info.name!r} ({info.target}, from "
                                              f"{info.origin}) names a class whose `name` is {declared!r}; results "
                                              "are filed under one and keyed under the other: make them the same")
        except Exception as exc:  # a broken plugin must not break the others
            if isinstance(exc, ModuleNotFoundError) and exc.name == "torch":  # an optional extra, not a bug
                info.error = f"method {info.name!r} needs torch, which is not installed: {TORCH_EXTRA}"
            else:
                last = traceback.format_exception_only(type(exc), exc)[-1].strip()
                info.error = f"failed to import {info.target} from {info.origin}: {last}"
    return info


def method_infos(load: bool = False) -> list[MethodInfo]:
    """Every known method (built-ins first), plus refused or broken plugins."""
    plugins, problems = _plugin_entries()
    infos = [MethodInfo(n, t, "built-in") for n, t in BUILTINS.items()] + list(plugins.values())
    if load:
        infos = [_import(i) for i in infos]
    return infos + problems


def available_methods() -> list[str]:
    """Names of the built-in, plugin and registered (:func:`register_class`) methods that
    can be asked for (not imported).  Any ``module:Class`` import path can be asked for too."""
    plugins, _ = _plugin_entries()
    return list(BUILTINS) + sorted(plugins) + sorted(set(_REGISTERED) - set(BUILTINS) - set(plugins))


#: classes given to this process by name (``run_benchmark(methods={"mine": MyGenerator})``):
#: a class of a script or notebook, with the checks an entry point's class gets
_REGISTERED: dict[str, type] = {}


def is_import_path(name: str) -> bool:
    """Whether ``name`` reads as ``package.module:Class`` (a class asked for by where it lives)."""
    module, colon, attr = name.partition(":")
    return bool(colon and module and attr) and all(p.isidentifier() for p in module.split(".") + attr.split("."))


def _checked_class(obj, where: str) -> type:
    from ._base import TrajectoryGenerator

    if not (isinstance(obj, type) and issubclass(obj, TrajectoryGenerator)):
        raise TypeError(f"{where} is {obj!r}, not a subclass of pourbench.methods.TrajectoryGenerator")
    if not isinstance(getattr(obj, "name", None), str) or obj.name in ("", "base"):
        raise TypeError(f"{where}: {obj.__name__} must set a class attribute `name` (the label results are "
                        "reported under)")
    return obj


def register_class(name: str, cls: type) -> str:
    """Make ``cls`` (a :class:`~pourbench.methods.TrajectoryGenerator` subclass) the method
    ``name`` in this process; a built-in's or a plugin's name is refused.  Returns ``name``."""
    _checked_class(cls, f"method {name!r}")
    plugins, _ = _plugin_entries()
    if name in BUILTINS or name in plugins:
        raise ValueError(f"the name {name!r} belongs to a {'built-in' if name in BUILTINS else 'plugin'} method; "
                         "give the class another name")
    _REGISTERED[name] = cls
    return name


def registered_class(name: str) -> type | None:
    """The class registered in this process under ``name`` (:func:`register_class`), else None."""
    return _REGISTERED.get(name)


@functools.cache
def _import_path_class(target: str) -> type:
    module, _, attr = target.partition(":")
    try:
        obj = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except Exception as exc:
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        raise ImportError(f"cannot import the method {target}: {last}") from None
    return _checked_class(obj, target)


def get_method_class(name: str) -> type:
    """The class of method ``name``: a built-in, a plugin's entry point, a class registered
    in this process, or a ``package.module:Class`` import path."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    if is_import_path(name) and name not in BUILTINS:
        return _import_path_class(name)
    if name in BUILTINS:
        info = MethodInfo(name, BUILTINS[name], "built-in")
    else:
        plugins, problems = _plugin_entries()
        if name not in plugins:
            refused = [p.error for p in problems if p.name == name]
            why = refused[0] if refused else f"unknown method {name!r}; available: {', '.join(available_methods())}"
            raise UnknownMethodError(why)
        info = plugins[name]
    info = _import(info)
    if info.error:
        raise ImportError(info.error)
    return info.cls


def is_builtin(name: str) -> bool:
    """Whether ``name`` is a built-in method, whose code is pourbench's own and identified by
    its version; anything else is third-party code."""
    return name in BUILTINS


def _package_digest(root: Path) -> str:
    """sha256 over the relative paths and bytes of every file of a package folder (compiled
    caches left out: they follow from the sources)."""
    digest = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                    and p.suffix not in (".pyc", ".pyo")):
        digest.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


@functools.cache
def method_code_identity(name: str) -> dict:
    """What identifies the code of a third-party method in its jobs' keys: its distribution
    and version (an entry point's) and a digest of every file of its top-level package (or
    of its module, when it is a single file), so that editing a plugin, even without a new
    version, recomputes its jobs.  A class without a source file (defined in ``__main__``,
    a notebook, ``exec``) gets a fresh random token: its results are never reused.

    Built-ins return ``{}``: their code is identified by pourbench's version (their keys
    stay what they were)."""
    if is_builtin(name):
        return {}
    cls = get_method_class(name)
    plugins, _ = _plugin_entries()
    ident = {"origin": plugins[name].origin if name in plugins else
             "registered in the process" if name in _REGISTERED else "import path"}
    module = sys.modules.get(cls.__module__)
    source = getattr(module, "__file__", None)
    if cls.__module__ == "__main__" or not source:
        ident["unreproducible"] = uuid.uuid4().hex  # nothing to recognise it by next time
        return ident
    top = sys.modules.get(cls.__module__.partition(".")[0])
    top_file = Path(getattr(top, "__file__", None) or source)
    root = top_file.parent if top_file.name == "__init__.py" else top_file
    ident["code"] = _package_digest(root) if root.is_dir() else hashlib.sha256(root.read_bytes()).hexdigest()[:16]
    return ident


def get_method(name: str, **params) -> TrajectoryGenerator:
    """An unfitted instance of method ``name`` with ``params``."""
    return get_method_class(name)(**params)


#: the built-ins tagged ``requires_torch`` (known without importing them, so that a run without
#: torch says which extra to install before any work; a test holds it to their tags)
TORCH_METHODS = ("lstm", "lstm-robust", "phase-bc")

#: built-ins a run takes only when named, and why
NOT_IN_DEFAULT_RUN = {
    "lstm-robust": "replaced by phase-bc, the learned force-feedback policy that pours (issue 22); "
                   "its training alone cost 54 % of the 0.4.0 default run",
}


def default_methods() -> tuple[str, ...]:
    """The methods a run takes when none are named: every built-in but :data:`NOT_IN_DEFAULT_RUN`."""
    return tuple(name for name in BUILTINS if name not in NOT_IN_DEFAULT_RUN)


def builtin_class_modules() -> dict[str, str]:
    """Public class name -> module (relative to :mod:`pourbench.methods`) of every built-in."""
    out = {}
    for target in BUILTINS.values():
        module, _, cls = target.partition(":")
        out[cls] = "." + module.rpartition(".")[2]
    return out


_TAG_COLUMNS = (("force_feedback", "force"), ("closed_loop", "closed-loop"), ("learned", "learned"),
                ("stochastic", "seeds"), ("checkpoint_selection", "checkpoints"), ("requires_torch", "torch"))


def _tag_summary(cls) -> str:
    return " ".join(label for tag, label in _TAG_COLUMNS if cls.get_tag(tag)) or "-"


def registry_report() -> str:
    """The ``pourbench methods`` table: name, origin, what it declares (its tags), status."""
    lines = [f"{'method':12s} {'origin':28s} {'declares':52s} status"]
    for info in method_infos(load=True):
        status = "ok" if info.error is None else info.error
        tags = _tag_summary(info.cls) if info.cls is not None and hasattr(info.cls, "get_tag") else "?"
        lines.append(f"{info.name:12s} {info.origin:28s} {tags:52s} {status}")
    return "\n".join(lines)
