"""Controller specs: how a controller is named wherever the benchmark takes one.

A spec is one of (``DISPLAY=`` may prefix any of them, the name of its rows)::

    state_machine                 a built-in name (agents.list_controllers())
    mine=my_pkg.policies:policy   module.path:attr, imported
    my_plugin                     a name another installed package registers under the
                                  entry-point group "lsdiff_env.controllers"
    sb3:PATH                      a stable-baselines3 model (zip, run folder, rl-zoo3 log)
    onnx:PATH                     an ONNX policy (onnxruntime), observation in, action out
    torchscript:PATH              a TorchScript policy (torch.jit.load)

What ``module:attr`` (or an entry point) names may be

* an object with stable-baselines3's ``predict(obs, state, episode_start, deterministic)
  -> (action, state)``: used as it is;
* a class, or a function with no required positional parameter but ``env_id``: a factory,
  called with the keyword arguments given for the spec (``--controller-arg
  NAME:KEY=VALUE``) and with ``env_id`` when it accepts one (so a factory can calibrate
  itself per scenario, as the built-ins are); it must return an object with ``predict``
  or a plain callable;
* a function of one positional argument: a plain policy ``obs -> action``, called with a
  batch of observations ``(n, n_obs)`` (float32) and returning ``n`` actions (shape
  ``(n,)`` or ``(n, 1)``) in [-1, 1].

.. warning::
   Loading a controller **runs code**: ``module:attr`` and entry points import Python
   modules; ``sb3:`` zips and their ``vecnormalize.pkl`` are pickles; TorchScript files
   hold code that ``torch.jit.load`` runs. Benchmark only files and packages you trust.
   (An ONNX file is data, run by onnxruntime.)
"""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import import_module, metadata
from typing import Any

import numpy as np

#: the entry-point group other packages register controllers under
ENTRY_POINT_GROUP = "lsdiff_env.controllers"
#: spec prefixes that name a file, and the loader of each (``agents.loaders``)
FILE_KINDS: dict[str, str] = {"sb3": "load_sb3", "onnx": "load_onnx",
                              "torchscript": "load_torchscript"}
_DISPLAY = re.compile(r"^([A-Za-z_][\w.\-]*)=(.*)$")


class SpecError(ValueError):
    """A controller spec that cannot be parsed or resolved; the message says how to fix it."""


@dataclass(frozen=True)
class ControllerSpec:
    """A parsed controller spec.

    :param display: the name of the controller's rows in tables and ``results.json``.
    :param kind: ``"builtin"``, ``"module"``, ``"entry_point"``, ``"sb3"``, ``"onnx"``,
        ``"torchscript"`` or ``"object"`` (a Python object given to
        :func:`agents.bench.evaluate.evaluate` directly).
    :param target: the built-in or entry-point name, ``module:attr``, or the file path.
    :param obj: the object itself, for kind ``"object"``.
    """

    display: str
    kind: str
    target: str
    obj: Any = field(default=None, compare=False, repr=False)

    @property
    def text(self) -> str:
        """The spec as a user writes it (recorded in ``results.json``)."""
        body = self.target if self.kind in ("builtin", "module", "entry_point", "object") \
            else f"{self.kind}:{self.target}"
        return body if self.display == body else f"{self.display}={body}"


def entry_point_names() -> dict[str, metadata.EntryPoint]:
    """Controllers registered by installed packages under :data:`ENTRY_POINT_GROUP`."""
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def parse_spec(text: str, builtins: list[str] | tuple[str, ...]) -> ControllerSpec:
    """Parse one controller spec (see the module docstring).

    Raises
    ------
    SpecError : an empty spec, an empty path, or a name that is neither built in, nor
        ``module:attr``, nor a registered entry point (the message lists the choices).
    """
    text = text.strip()
    display = None
    match = _DISPLAY.match(text)
    if match and match.group(1) not in FILE_KINDS:
        display, text = match.group(1), match.group(2).strip()
    if not text:
        raise SpecError(f"controller spec {display!r}= names nothing: write DISPLAY=SPEC")
    kind, sep, rest = text.partition(":")
    if sep and kind in FILE_KINDS:
        if not rest.strip():
            raise SpecError(f"controller spec {text!r}: no path after '{kind}:'")
        return ControllerSpec(display or text, kind, rest.strip())
    if text in builtins:
        return ControllerSpec(display or text, "builtin", text)
    if sep:
        if not (kind and rest and all(p.isidentifier() for p in kind.split("."))
                and all(p.isidentifier() for p in rest.split("."))):
            raise SpecError(f"controller spec {text!r}: expected module.path:attr, e.g. "
                            f"my_pkg.policies:policy")
        return ControllerSpec(display or text, "module", text)
    if text in entry_point_names():
        return ControllerSpec(display or text, "entry_point", text)
    plugins = sorted(entry_point_names())
    raise SpecError(f"unknown controller {text!r}: choose a built-in ({', '.join(builtins)})"
                    + (f", an installed plugin ({', '.join(plugins)})" if plugins else "")
                    + ", module.path:attr, sb3:PATH, onnx:PATH or torchscript:PATH")


def _import_attr(target: str) -> Any:
    module, _, attr = target.partition(":")
    try:
        obj: Any = import_module(module)
    except ImportError as err:
        raise SpecError(f"controller {target!r}: cannot import {module!r} ({err}); is it on "
                        f"PYTHONPATH or installed?") from err
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise SpecError(f"controller {target!r}: module {module!r} has no attribute "
                            f"{attr!r}") from None
    return obj


def _is_factory(obj: Any) -> bool:
    """A class, or a function with no required positional parameter but ``env_id``."""
    if inspect.isclass(obj):
        return True
    try:
        params = inspect.signature(obj).parameters.values()
    except (TypeError, ValueError):
        return False
    required = [p for p in params if p.default is p.empty
                and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    return [p.name for p in required] in ([], ["env_id"])


def _call_factory(factory: Callable[..., Any], kwargs: Mapping[str, Any], env_id: str,
                  name: str) -> Any:
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):
        params = {}
    accepts_any = any(p.kind == p.VAR_KEYWORD for p in params.values())
    kw = dict(kwargs)
    if "env_id" not in kw and ("env_id" in params or accepts_any):
        kw["env_id"] = env_id
    bad = sorted(set(kw) - set(params)) if not accepts_any else []
    if bad:
        raise SpecError(f"controller {name!r}: {getattr(factory, '__name__', factory)} takes "
                        f"no argument {', '.join(map(repr, bad))} (it takes "
                        f"{', '.join(params) or 'none'})")
    return factory(**kw)


class CallablePolicy:
    """A plain policy ``obs -> action`` behind stable-baselines3's ``predict``.

    The callable gets the batch of observations ``(n, n_obs)`` (float32) and returns ``n``
    actions in [-1, 1]; a single observation ``(n_obs,)`` is passed as a batch of one.
    """

    def __init__(self, policy: Callable[[np.ndarray], Any], name: str) -> None:
        self.policy, self.name = policy, name

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Actions ``(n, 1)`` (or ``(1,)`` for one observation) from the callable."""
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs.reshape(1, -1) if single else obs
        action = np.asarray(self.policy(batch), dtype=np.float32)
        if action.shape not in ((batch.shape[0],), (batch.shape[0], 1)):
            raise SpecError(f"controller {self.name!r} returned actions of shape "
                            f"{action.shape} for a batch of {batch.shape[0]} observations: a "
                            f"callable controller gets a batch (n, n_obs) and returns (n,) or "
                            f"(n, 1) actions")
        action = action.reshape(-1, 1)
        return (action[0] if single else action), state


def as_predictor(obj: Any, name: str) -> Any:
    """``obj`` if it has ``predict``, a :class:`CallablePolicy` if it is callable."""
    if not inspect.isclass(obj) and callable(getattr(obj, "predict", None)):
        return obj
    if callable(obj):
        return CallablePolicy(obj, name)
    raise SpecError(f"controller {name!r} is a {type(obj).__name__}: expected an object with "
                    f"predict(obs, state, episode_start, deterministic), a factory returning "
                    f"one, or a callable obs -> action")


def build_controller(spec: ControllerSpec, env_id: str, kwargs: Mapping[str, Any]) -> Any:
    """The controller ``spec`` names, made for ``env_id`` (an object with ``predict``).

    Built-ins take the id's calibration (:func:`agents.bench.suite.calibration`) under the
    given ``kwargs``; factories get ``kwargs`` (and ``env_id`` if they take it); files are
    loaded by :mod:`agents.loaders` (``kwargs`` passed to the loader).
    """
    if spec.kind == "builtin":
        from agents.bench.suite import calibration
        from agents.registry import make_controller

        return make_controller(spec.target, **{**calibration(spec.target, env_id, kwargs),
                                               **kwargs})
    if spec.kind in FILE_KINDS:
        from agents import loaders

        return getattr(loaders, FILE_KINDS[spec.kind])(spec.target, **kwargs)
    if spec.kind == "object":
        obj = spec.obj
    elif spec.kind == "entry_point":
        try:
            obj = entry_point_names()[spec.target].load()
        except Exception as err:  # a plugin's import error, whatever it is
            raise SpecError(f"controller {spec.target!r} (entry point of group "
                            f"{ENTRY_POINT_GROUP!r}): loading it failed: {err!r}") from err
    else:
        obj = _import_attr(spec.target)
    if inspect.isclass(obj) or (not callable(getattr(obj, "predict", None))
                                and _is_factory(obj)):
        obj = _call_factory(obj, kwargs, env_id, spec.display)
    elif kwargs:
        raise SpecError(f"controller {spec.display!r} is not a factory: it takes no "
                        f"arguments (got {', '.join(kwargs)})")
    return as_predictor(obj, spec.display)
