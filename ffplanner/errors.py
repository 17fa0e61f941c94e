"""The package's exception hierarchy.

Every failure ffplanner reports on purpose is an :class:`FFPlannerError`; the
subclasses carry the data a user needs to act on it (the file and field, the valid
names, the node and time, the last iterate).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class FFPlannerError(Exception):
    """Root of all ffplanner errors."""


class ConfigError(FFPlannerError):
    """A system or task file is missing, malformed or inconsistent.

    Attributes:
        message: what is wrong, without the location.
        file: the file at fault (or ``None`` for in-memory input).
        field: the dotted path of the field at fault (``"paths.tip.radius"``).
        expected: what was expected there.
    """

    def __init__(
        self, message: str, *, file: Any = None, field: str | None = None, expected: str | None = None
    ) -> None:
        self.message = message
        self.file = None if file is None else str(file)
        self.field = field
        self.expected = expected
        where = []
        if self.file:
            where.append(self.file)
        if field:
            where.append(f"field '{field}'")
        prefix = ": ".join(where)
        text = f"{prefix}: {message}" if prefix else message
        if expected:
            text += f" (expected {expected})"
        super().__init__(text)

    def relabel(self, field: str | None, file: Any = None) -> ConfigError:
        """The same error reported at another field (and file): a value checked by its
        domain class, given on the command line, in a sweep or in another file."""
        return ConfigError(self.message, file=file, field=field, expected=self.expected)


class ModelError(FFPlannerError):
    """The robot description (URDF) cannot be loaded or is not usable."""

    def __init__(self, message: str, *, file: Any = None) -> None:
        self.file = None if file is None else str(file)
        super().__init__(f"{self.file}: {message}" if self.file else message)


class OutputError(FFPlannerError):
    """An output path ffplanner may not or cannot write: an existing file or folder it did
    not create, or an I/O error (no space, read-only, no permission, not a folder).

    Attributes:
        path: the path at fault; errno: the OS error number, or ``None``.
    """

    def __init__(self, message: str, *, path: Any = None, errno: int | None = None) -> None:
        self.path = None if path is None else str(path)
        self.errno = errno
        super().__init__(message)


class UnknownNameError(ConfigError):
    """A joint, frame, output or parameter name that does not exist.

    Attributes:
        kind: ``"joint"``, ``"frame"``, ``"output"``, ...
        name: the name asked for.
        valid: the names that would have been accepted.
    """

    def __init__(
        self, kind: str, name: str, valid: Iterable[str], *, file: Any = None, field: str | None = None
    ) -> None:
        self.kind = kind
        self.name = name
        self.valid = list(valid)
        super().__init__(
            f"unknown {kind} '{name}'; valid {kind} names: {', '.join(self.valid) or '(none)'}",
            file=file,
            field=field,
        )


class UnreachablePathError(FFPlannerError):
    """The prescribed path leaves the workspace: inverse kinematics found no solution.

    Attributes:
        output: output name(s) involved; node: 0-based node index; time: time [s];
        residual: the remaining output error after the IK iterations, in ``unit``
        (``"m"`` for positions, ``"rad"`` for orientations); component: the output
        component (``"x"``) or ``None``; hint: what to change, when the cause is known
        (an ill-conditioned pose of the actuated joints), else the generic advice.
    """

    def __init__(
        self,
        output: str,
        node: int,
        time: float,
        residual: float,
        unit: str = "m",
        component: str | None = None,
        hint: str | None = None,
    ) -> None:
        self.output = output
        self.node = node
        self.time = time
        self.residual = residual
        self.unit = unit
        self.component = component
        self.hint = hint
        which = f"'{output}'" + (f" (component {component})" if component else "")
        super().__init__(
            f"the path of output {which} is out of reach at node {node} (t = {time:.4f} s): "
            f"inverse kinematics leaves an error of {residual:.3e} {unit}; "
            + (hint or "move the path into the workspace or change the initial-guess seed")
        )


class StaticEquilibriumError(FFPlannerError):
    """No static equilibrium of an elastic passive joint at a node of the guess: its
    spring cannot hold it against gravity where the outputs put the machine.

    Attributes: joint (coordinate name), node (0-based), time [s], residual [rad or m]
    (the deflection error ``(g_p + K e_p)/K_p`` Newton left).
    """

    def __init__(self, joint: str, node: int, time: float, residual: float) -> None:
        self.joint = joint
        self.node = node
        self.time = time
        self.residual = residual
        super().__init__(
            f"no static equilibrium of the elastic joint '{joint}' at node {node} "
            f"(t = {time:.4f} s): the guess leaves a deflection error of {residual:.3e} "
            "(rad or m); stiffen its spring (passive.<joint>.stiffness), move its 'rest', or "
            "change the initial-guess seed"
        )


class CountError(ConfigError):
    """The numbers of actuators, output components, closure rows and coordinates do not
    make a well-posed servo-constraint problem.

    Attributes: actuators (nu), outputs (servo components s), closures (closure rows m),
    coordinates (velocity coordinates r) and ``fix``: what to change.
    """

    def __init__(
        self,
        message: str,
        *,
        actuators: int,
        outputs: int,
        closures: int,
        coordinates: int,
        fix: str,
        file: Any = None,
        field: str | None = None,
    ) -> None:
        self.actuators = actuators
        self.outputs = outputs
        self.closures = closures
        self.coordinates = coordinates
        self.fix = fix
        super().__init__(f"{message}; {fix}", file=file, field=field)


class SingularOutputError(FFPlannerError):
    """The output Jacobian w.r.t. the joints the guess moves has lost rank: the chosen
    outputs cannot all be moved independently there (a singular output choice, not an
    unreachable path).

    Attributes: node (0-based), time [s], outputs (labels ``name.axis`` of the
    components that lose control), joints (the joints whose combination moves no
    output), sigma_min (smallest singular value), sigma_max (largest), held (the joints
    the guess holds, when the rank is lost at every pose tried: the output choice and
    the held joints are the cause, not the pose; else ``None``).
    """

    def __init__(
        self,
        node: int,
        time: float,
        outputs: list[str],
        joints: list[str],
        sigma_min: float,
        sigma_max: float,
        held: list[str] | None = None,
    ) -> None:
        self.node = node
        self.time = time
        self.outputs = list(outputs)
        self.joints = list(joints)
        self.sigma_min = sigma_min
        self.sigma_max = sigma_max
        self.held = None if held is None else list(held)
        if held is None:
            fix = (
                "choose other output components (or actuate another joint), or start from "
                "a pose away from this singularity (initial_guess.seed)"
            )
        else:
            fix = (
                f"the rank is lost at every pose tried, not only here: with {', '.join(held)} "
                "held, the actuated joints cannot move these components independently "
                "anywhere, so another seed does not help; make another joint the elastic one, "
                "or drop one of these output components"
            )
        super().__init__(
            f"the output Jacobian w.r.t. the actuated joints loses rank at node {node} "
            f"(t = {time:.4f} s): smallest singular value {sigma_min:.3e} (largest "
            f"{sigma_max:.3e}); the components {', '.join(self.outputs)} cannot be moved "
            f"independently, the joints {', '.join(self.joints)} move in a combination that "
            f"moves no output; {fix}"
        )


class AssemblyError(FFPlannerError):
    """A loop closure cannot be assembled, or is redundant, at the initial guess.

    Attributes: closure (name), node (0-based), time [s], residual [m] (None when redundant).
    """

    def __init__(
        self, message: str, closure: str, node: int = 0, time: float = 0.0, residual: float | None = None
    ) -> None:
        self.closure = closure
        self.node = node
        self.time = time
        self.residual = residual
        super().__init__(message)


class SolverError(FFPlannerError):
    """The SQP did not converge. ``result`` holds the last iterate and its diagnostics."""

    def __init__(self, message: str, result: Any = None) -> None:
        self.result = result
        super().__init__(message)
