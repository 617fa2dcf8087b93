"""Exception hierarchy of adaptkin.

Every error the library raises derives from :class:`AdaptkinError`, so that a caller can catch
them all at once. Each carries what is needed to act on it: the offending value and the valid
alternatives.
"""

from __future__ import annotations

from collections.abc import Iterable


def _listing(names: Iterable[str], limit: int = 40) -> str:
    names = list(names)
    shown = ", ".join(names[:limit])
    if len(names) > limit:
        shown += f", ... ({len(names) - limit} more)"
    return shown


class AdaptkinError(Exception):
    """Base class of every error raised by adaptkin."""


class InvalidArgument(AdaptkinError, ValueError):
    """An argument has the wrong shape, type or value.

    Attributes:
        argument: Name of the offending argument.
    """

    def __init__(self, argument: str, message: str) -> None:
        self.argument = argument
        super().__init__(f"{argument}: {message}")


class NameNotFound(AdaptkinError, KeyError):
    """A name (frame, joint, parameter, robot) is not known.

    Attributes:
        kind: What kind of name was looked up ("frame", "joint", ...).
        name: The name that was asked for.
        valid: The names that would have been valid.
        hint: What would make the name valid, when it is known (also in the message, before
            the valid names); empty otherwise.
    """

    def __init__(self, kind: str, name: str, valid: Iterable[str], hint: str = "") -> None:
        self.kind = kind
        self.name = name
        self.valid = list(valid)
        self.hint = hint
        said = f": {hint}" if hint else ""
        super().__init__(f"unknown {kind} {name!r}{said}; valid {kind}s: {_listing(self.valid)}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class FrameNotFound(NameNotFound):
    """A frame name is not in the model."""

    def __init__(self, name: str, valid: Iterable[str]) -> None:
        super().__init__("frame", name, valid)


class JointNotFound(NameNotFound):
    """A joint name is not in the model (or is not of the required kind)."""

    def __init__(self, name: str, valid: Iterable[str], kind: str = "joint") -> None:
        super().__init__(kind, name, valid)


class ParameterNotFound(NameNotFound):
    """A parameter name or pattern matches no geometric parameter."""

    def __init__(self, name: str, valid: Iterable[str], hint: str = "") -> None:
        super().__init__("parameter", name, valid, hint)


class RobotNotFound(NameNotFound):
    """A robot name is not in the catalogue."""

    def __init__(self, name: str, valid: Iterable[str]) -> None:
        super().__init__("robot", name, valid)


class URDFError(AdaptkinError):
    """A URDF file cannot be read, parsed or written."""


class InvalidTask(AdaptkinError, ValueError):
    """A task (frame, axes, active joints) is ill-formed, e.g. not square."""


class NotIdentifiable(AdaptkinError):
    """The data or the task cannot determine the selected parameters.

    Attributes:
        parameters: Names of the parameters (or combinations) that cannot be identified.
        hint: What to change (e.g. which joints to move) to make them identifiable.
    """

    def __init__(self, message: str, parameters: Iterable[str] = (), hint: str = "") -> None:
        self.parameters = list(parameters)
        self.hint = hint
        text = message
        if self.parameters:
            text += f"; not identifiable: {_listing(self.parameters)}"
        if hint:
            text += f". {hint}"
        super().__init__(text)


class LogFormatError(AdaptkinError, ValueError):
    """A measurement log is malformed.

    Attributes:
        path: The file that was read.
        problems: One line per problem found, with row numbers where they apply.
    """

    def __init__(self, path: str, problems: Iterable[str]) -> None:
        self.path = path
        self.problems = list(problems)
        super().__init__(f"{path}: " + "; ".join(self.problems))


class StateFileError(AdaptkinError, ValueError):
    """A saved controller or estimator state cannot be read.

    Attributes:
        path: The file that was read.
        reason: What was wrong with it.
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path, self.reason = path, reason
        super().__init__(f"{path}: cannot load a saved state: {reason}")


class MissingExtra(AdaptkinError, ImportError):
    """An optional dependency is needed for a feature and is not installed.

    Attributes:
        extra: The pip extra that provides it, e.g. ``viewer`` for ``pip install adaptkin[viewer]``.
    """

    def __init__(self, feature: str, extra: str, module: str) -> None:
        self.extra = extra
        super().__init__(
            f"{feature} needs the optional module {module!r}; install it with "
            f"`pip install 'adaptkin[{extra}]'`"
        )
