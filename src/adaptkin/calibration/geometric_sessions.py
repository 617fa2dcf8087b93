r"""One arm geometry fitted on several sessions, each with its own tracker frame (and, if asked,
its own marker): a laser tracker moved between stations, motion-capture sessions in other
frames, a marker body mounted again.

The parameters of a :class:`~adaptkin.model.geometric_model.GeometricModel` split into the
*shared* ones (joint origins and zero offsets; the marker unless it is per session) and the
*per-session* ones (``base.*``; ``marker.*`` with ``per_session=("base", "marker")``). For ``S``
sessions the combined vector is

.. math::  \Theta = (\theta_{shared}, \theta_{1}, \dots, \theta_{S}),

session ``s`` being measured by the single-session model at ``theta^(s)``: the shared values and
session ``s``'s block in their places (:meth:`SessionGeometry.session_theta`), so that every
equation, frame and unit is that model's (its docstring). Each combined parameter is named
``<name>`` when shared and ``<name>@<s>`` (``s`` from 1) when per session.

:class:`SessionGeometry` offers what :func:`adaptkin.calibration.geometric_fit.fit_geometry`
reads of a model (size, parameters, names, chain, robot, frame, ``linearize``), with the
session of each sample in an extra last column of the configurations: the fit, its
identifiability analysis (the pivoted QR sees the gauge between the bases and the first joint's
origin as it sees one base), priors, robust rejection and statistics then run unchanged on all
sessions at once. :func:`fit_sessions` registers each session's base (and marker) on its own
first, then fits everything together.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from adaptkin.calibration.geometric_fit import FitSettings, GeometryFit, fit_geometry
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel, Linearization, Measurement
from adaptkin.model.geometry_parameters import GeometryParameter, ParameterVector

__all__ = [
    "SessionGeometry",
    "SessionLinearization",
    "fit_sessions",
    "registered_start",
    "session_configurations",
]


class SessionGeometry(ParameterVector):
    """``sessions`` sessions of ``geometry`` sharing all but the ``per_session`` kinds (module
    docstring).

    Args:
        geometry: The single-session model with its selected parameters (base and, with
            ``"marker"`` in ``per_session``, marker among them).
        sessions: How many sessions (>= 1).
        per_session: Kinds with a value per session: ``("base",)`` or ``("base", "marker")``.

    Raises:
        InvalidArgument: Fewer than one session, another kind, or a per-session kind that
            ``geometry`` does not select.
    """

    def __init__(
        self, geometry: GeometricModel, sessions: int, per_session: Sequence[str] = ("base",)
    ) -> None:
        kinds = tuple(per_session)
        if sessions < 1:
            raise InvalidArgument("sessions", f"need at least one, got {sessions}")
        if not kinds or any(k not in ("base", "marker") for k in kinds):
            raise InvalidArgument("per_session", f"kinds 'base' and 'marker' only, got {kinds}")
        missing = [k for k in kinds if not any(p.kind == k for p in geometry.parameters)]
        if missing:
            raise InvalidArgument(
                "per_session", f"the model selects no {', '.join(missing)} parameter"
            )
        self.geometry, self.sessions, self.per_session = geometry, int(sessions), kinds
        self.shared = [k for k, p in enumerate(geometry.parameters) if p.kind not in kinds]
        self.own = [k for k, p in enumerate(geometry.parameters) if p.kind in kinds]
        self.parameters: list[GeometryParameter] = [geometry.parameters[k] for k in self.shared]
        for s in range(1, self.sessions + 1):
            self.parameters += [
                replace(geometry.parameters[k], name=f"{geometry.parameters[k].name}@{s}")
                for k in self.own
            ]
        self.names = [p.name for p in self.parameters]
        self.robot, self.frame, self.chain = geometry.robot, geometry.frame, geometry.chain
        self.base = geometry.base

    def block(self, session: int) -> slice:
        """The columns of session ``session``'s own parameters (0-based)."""
        start = len(self.shared) + session * len(self.own)
        return slice(start, start + len(self.own))

    def session_theta(self, theta: np.ndarray, session: int) -> np.ndarray:
        """The single-session model's ``theta`` of session ``session`` (0-based)."""
        out = np.empty(self.geometry.size)
        out[self.shared] = theta[: len(self.shared)]
        out[self.own] = theta[self.block(session)]
        return out

    def combined(self, thetas: Sequence[np.ndarray]) -> np.ndarray:
        """The combined vector of per-session single-session vectors (the shared values are
        the first session's)."""
        out = np.empty(self.size)
        out[: len(self.shared)] = np.asarray(thetas[0])[self.shared]
        for s, theta in enumerate(thetas):
            out[self.block(s)] = np.asarray(theta)[self.own]
        return out

    def linearize(self, theta: object) -> SessionLinearization:
        return SessionLinearization(self, self.check(theta).copy())

    def base_pose(self, theta: np.ndarray, session: int = 0):  # type: ignore[no-untyped-def]
        """Session ``session``'s base pose (``pin.SE3``)."""
        return self.geometry.base_pose(self.session_theta(theta, session))


class SessionLinearization:
    """Every session's :class:`~adaptkin.model.geometric_model.Linearization` at ``theta``,
    evaluated on configurations whose last column is the session (0-based)."""

    def __init__(self, sessions: SessionGeometry, theta: np.ndarray) -> None:
        self.sessions, self.theta = sessions, theta
        self._lins: dict[int, Linearization] = {}

    def session(self, s: int) -> Linearization:
        """Session ``s``'s linearisation (built once)."""
        if s not in self._lins:
            g = self.sessions
            self._lins[s] = g.geometry.linearize(g.session_theta(self.theta, s))
        return self._lins[s]

    def _columns(self, s: int) -> np.ndarray:
        g = self.sessions
        columns = np.empty(g.geometry.size, dtype=int)
        columns[g.shared] = np.arange(len(g.shared))
        columns[g.own] = np.arange(g.block(s).start, g.block(s).stop)
        return columns

    def evaluate_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x (K, 3), R (K, 3, 3), Y (K, 6, P))`` at configurations ``q`` (K, nq + 1)."""
        q = np.asarray(q, dtype=float)
        K, P = len(q), self.sessions.size
        x, R, Y = np.empty((K, 3)), np.empty((K, 3, 3)), np.zeros((K, 6, P))
        index = _session_index(q[:, -1], self.sessions.sessions)
        for s in np.unique(index):
            rows = np.flatnonzero(index == s)
            xs, Rs, Ys = self.session(int(s)).evaluate_many(q[rows, :-1])
            x[rows], R[rows] = xs, Rs
            Y[np.ix_(rows, np.arange(6), self._columns(int(s)))] = Ys
        return x, R, Y

    def evaluate(self, q: np.ndarray) -> Measurement:
        """One configuration (nq + 1,)."""
        q = np.asarray(q, dtype=float)
        s = int(_session_index(q[-1:], self.sessions.sessions)[0])
        m = self.session(s).evaluate(q[:-1])
        Y = np.zeros((6, self.sessions.size))
        Y[:, self._columns(s)] = m.Y
        return Measurement(m.x, m.R, Y, m.J)


def _session_index(column: np.ndarray, sessions: int) -> np.ndarray:
    index = np.rint(column).astype(int)
    if np.any(index < 0) or np.any(index >= sessions) or np.any(np.abs(column - index) > 0):
        raise InvalidArgument("q", f"the last column must be a session index in 0..{sessions - 1}")
    return index


def session_configurations(qs: Sequence[np.ndarray]) -> np.ndarray:
    """The sessions' configurations (K_s, nq) stacked, the session index appended."""
    return np.vstack([np.hstack([q, np.full((len(q), 1), float(s))]) for s, q in enumerate(qs)])


def registered_start(
    combined: SessionGeometry,
    qs: Sequence[np.ndarray],
    xs: Sequence[np.ndarray],
    Rs: Sequence[np.ndarray] | None,
    settings: FitSettings | None = None,
) -> np.ndarray:
    """The combined start: each session's base (and marker; the first session's for a shared
    one) registered on its own at the nominal joints (:func:`~adaptkin.calibration.
    geometric_fit.fit_geometry` on the base and marker parameters only, no priors, no
    rejection); the joints at the nominal."""
    geometry = combined.geometry
    frame_names = [p.name for p in geometry.parameters if p.kind in ("base", "marker")]
    registration = GeometricModel(geometry.robot, geometry.frame, frame_names, geometry.base,
                                  geometry.marker)  # fmt: skip
    plain = replace(settings or FitSettings(), priors=None, outlier_threshold=None)
    thetas = []
    for s, (q, x) in enumerate(zip(qs, xs, strict=True)):
        reg = fit_geometry(registration, q, x, None if Rs is None else Rs[s], plain,
                           statistics=False)  # fmt: skip
        theta = np.zeros(geometry.size)
        for k, name in enumerate(geometry.names):
            if name in registration.names:
                theta[k] = reg.theta[registration.names.index(name)]
        thetas.append(theta)
    return combined.combined(thetas)


def fit_sessions(
    geometry: GeometricModel,
    qs: Sequence[np.ndarray],
    xs: Sequence[np.ndarray],
    Rs: Sequence[np.ndarray] | None = None,
    per_session: Sequence[str] = ("base",),
    settings: FitSettings | None = None,
) -> tuple[SessionGeometry, GeometryFit]:
    """Fit ``geometry`` on several sessions at once (module docstring), from
    :func:`registered_start`.

    Args:
        geometry: The single-session model (base among its parameters).
        qs, xs, Rs: Per session: full configurations (K_s, nq), measured points (K_s, 3) [m] and,
            for pose data, orientations (K_s, 3, 3).
        per_session: ``("base",)`` or ``("base", "marker")``.
        settings: Fit settings (priors act on the shared joint kinds as for one session).

    Returns:
        ``(sessions, fit)``: the combined model and the fit (its ``theta`` is combined; use
        :meth:`SessionGeometry.session_theta` for a session's).

    Raises:
        InvalidArgument: Sessions of different counts in ``qs``, ``xs``, ``Rs``, or none.
    """
    if len(qs) != len(xs) or (Rs is not None and len(Rs) != len(qs)) or len(qs) < 1:
        raise InvalidArgument("qs", "need as many configurations, points (and rotations) sessions")
    combined = SessionGeometry(geometry, len(qs), per_session)
    start = registered_start(combined, qs, xs, Rs, settings)
    R_all = None if Rs is None else np.concatenate([np.asarray(R) for R in Rs])
    fit = fit_geometry(combined, session_configurations(qs), np.vstack(xs), R_all, settings,  # type: ignore[arg-type]
                       theta0=start)  # fmt: skip
    return combined, fit
