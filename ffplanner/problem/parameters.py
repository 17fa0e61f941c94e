"""Sweep parameters: their names, the conversion and validation of their values, and a
task with the values applied (the nodes, the scheme, the solver, and the passive joints'
spring and damper data)."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from typing import Any

from ffplanner.errors import ConfigError, UnknownNameError

#: parameters every task has; per passive joint there are stiffness./damping./rest.<joint>
GLOBAL_PARAMETERS = (
    "nodes",
    "rho_inf",
    "max_iterations",
    "control_regularization",
    "formulation",
    "stabilized",
    "tol",
)
_TRUE, _FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")
PASSIVE_FIELDS = ("stiffness", "damping", "rest")


def valid_parameters(task) -> list[str]:
    """The sweepable parameter names of ``task`` (a :class:`~ffplanner.problem.task.Task`)."""
    names = list(GLOBAL_PARAMETERS)
    for p in task.problem.system.passive:
        names += [f"{f}.{p.name}" for f in PASSIVE_FIELDS]
    return names


def _convert(name: str, value: Any) -> float | int | str | bool:
    """Validate and convert one value of parameter ``name``."""
    fld = f"--param {name}"
    if name == "stabilized":
        if isinstance(value, bool):
            return value
        text = str(value).strip().lower()
        if text in _TRUE + _FALSE:
            return text in _TRUE
        raise ConfigError(f"got {value!r}", field=fld, expected="true or false")
    if name == "formulation":
        from ffplanner.problem.task import FORMULATIONS

        if value not in FORMULATIONS:
            raise ConfigError(f"got {value!r}", field=fld, expected="one of " + ", ".join(FORMULATIONS))
        return str(value)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"got {value!r}", field=fld, expected="a number") from None
    if not math.isfinite(x):
        raise ConfigError(f"got {value!r}", field=fld, expected="a finite number")
    if name in ("nodes", "max_iterations") and x == int(x):
        return int(x)  # counts; their ranges are checked where they are used
    return x


def parse_param(text: str) -> tuple[str, list[str]]:
    """Split ``NAME=V1,V2,...`` into the name and the raw values.

    Raises:
        ConfigError: no ``=``, an empty name or an empty value list.
    """
    if "=" not in text:
        raise ConfigError(f"got {text!r}", field="--param", expected="NAME=V1,V2,...")
    name, _, vals = text.partition("=")
    name = name.strip()
    if not name:
        raise ConfigError(f"got {text!r}", field="--param", expected="NAME=V1,V2,...")
    values = [v.strip() for v in vals.split(",") if v.strip()]
    if not values:
        raise ConfigError(
            f"no values given in {text!r}",
            field=f"--param {name}",
            expected="at least one value: NAME=V1,V2,...",
        )
    return name, values


def validate(task, params: dict[str, list]) -> dict[str, list]:
    """Check names and values of ``params`` against ``task``; returns converted values.

    Raises:
        UnknownNameError: a name that is not sweepable (the message lists the valid ones).
        ConfigError: an empty value list or a bad value.
    """
    out = _converted(task, params)
    for name, values in out.items():
        for v in values:  # each value checked once, by the class it goes into
            try:
                _apply(task, {name: v})
            except ConfigError as exc:
                raise exc.relabel(f"--param {name}") from None
    return out


def _converted(task, params: dict[str, list]) -> dict[str, list]:
    """The names checked and the values converted (their ranges are not checked here)."""
    if not params:
        raise ConfigError(
            "no parameters given", field="--param", expected="at least one --param NAME=V1,V2,..."
        )
    valid = valid_parameters(task)
    out: dict[str, list] = {}
    for name, values in params.items():
        if name not in valid:
            raise UnknownNameError("sweep parameter", name, valid, field="--param")
        values = list(values) if isinstance(values, (list, tuple)) else [values]
        if not values:
            raise ConfigError("empty value list", field=f"--param {name}", expected="at least one value")
        out[name] = [_convert(name, v) for v in values]
    return out


def expand(params: dict[str, list]) -> list[dict[str, Any]]:
    """The Cartesian product of the parameter values, in order (last name fastest)."""
    names = list(params)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(params[n] for n in names))]


def apply_parameters(task, values: dict[str, Any]):
    """A copy of ``task`` with parameter ``values`` applied (passive data rebuild the
    system with :class:`~ffplanner.model.system.System`'s constructor)."""
    params = _converted(task, {k: [v] for k, v in values.items()})
    try:  # one build; on failure, find the value at fault and name it
        return _apply(task, {k: v[0] for k, v in params.items()})
    except ConfigError:
        validate(task, params)
        raise


def _apply(task, values: dict[str, Any]):
    task = task.override(
        nodes=values.get("nodes"),
        rho_inf=values.get("rho_inf"),
        formulation=values.get("formulation"),
        stabilized=values.get("stabilized"),
        tol=values.get("tol"),
    )
    if "max_iterations" in values:
        task = replace(task, solver=replace(task.solver, max_iterations=values["max_iterations"]))
    if "control_regularization" in values:
        task = replace(
            task,
            transcription=replace(
                task.transcription, control_regularization=values["control_regularization"]
            ),
        )
    passive_changes = {k: v for k, v in values.items() if "." in k}
    if passive_changes:
        system = task.problem.system
        passive = []
        for p in system.passive:
            changes = {
                f: passive_changes[f"{f}.{p.name}"]
                for f in PASSIVE_FIELDS
                if f"{f}.{p.name}" in passive_changes
            }
            passive.append(replace(p, **changes))
        task = replace(task, problem=replace(task.problem, system=system.replace(passive=passive)))
    return task
