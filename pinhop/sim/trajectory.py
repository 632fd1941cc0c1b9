"""The log of a hybrid simulation: events, samples, and the dense output of each phase."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.errors import StateError

__all__ = ["Event", "Segment", "Trajectory", "constant_dense", "hermite_dense"]


@dataclass
class Event:
    """A hybrid event.

    Attributes:
        kind: "liftoff", "touchdown", "push", "slip", "fall", "inconsistent_liftoff" or
            "inconsistent_touchdown".
        t: time [s].
        q: configuration at the event.
        v: velocity at the event (before the impact, for a touchdown).
        info: details (impulse, post-impact velocity, foot acceleration, which point fell ...).
    """

    kind: str
    t: float
    q: np.ndarray
    v: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        def plain(x: Any) -> Any:
            if isinstance(x, np.ndarray):
                return x.tolist()
            if isinstance(x, (np.floating, np.integer, np.bool_)):
                return x.item()
            return x

        return {
            "kind": self.kind,
            "t": self.t,
            "q": self.q.tolist(),
            "v": self.v.tolist(),
            "info": {k: plain(val) for k, val in self.info.items()},
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Event:
        return cls(d["kind"], float(d["t"]), np.array(d["q"]), np.array(d["v"]), d["info"])


@dataclass
class Segment:
    """One continuous phase: [t0, t1] and its dense output y(t) = (q, v)."""

    phase: str
    t0: float
    t1: float
    dense: Callable[[np.ndarray | float], np.ndarray]


class Trajectory:
    """The log of a hybrid simulation.

    Attributes:
        t: sample times (N,) [s] (the integrator's accepted steps and the event times; an
            event time appears twice, as the last sample of one phase and the first of the
            next, e.g. before and after a touchdown impact).
        q: configurations (N, 4).
        v: velocities (N, 4).
        a: accelerations (N, 4).
        tau: applied (clipped) elbow torque (N,) [N m].
        tau_saturated: True where the controller's torque exceeded the limit and was clipped.
        lam: contact force of the ground on the robot (N, 2) [N], zero in flight.
        phase: "stance" or "flight" for each sample (N,).
        events: the hybrid events in time order.
    """

    def __init__(
        self, samples: dict[str, np.ndarray], events: list[Event], segments: list[Segment]
    ):
        self.t = samples["t"]
        self.q = samples["q"]
        self.v = samples["v"]
        self.a = samples["a"]
        self.tau = samples["tau"]
        self.tau_saturated = samples["tau_saturated"]
        self.lam = samples["lam"]
        self.phase = samples["phase"]
        self.events = events
        self._segments = segments
        self.final: tuple[str, np.ndarray, np.ndarray] = (
            str(self.phase[-1]),
            self.q[-1].copy(),
            self.v[-1].copy(),
        )
        """(phase, q, v) from which the motion goes on (after the impact, for a touchdown)."""

    @classmethod
    def concatenate(cls, parts: list[Trajectory]) -> Trajectory:
        """One trajectory of consecutive runs (each starting where the previous one ended)."""
        if not parts:
            raise StateError("parts=[], expected at least one trajectory to concatenate")
        names = ("t", "q", "v", "a", "tau", "tau_saturated", "lam", "phase")
        samples = {n: np.concatenate([getattr(p, n) for p in parts]) for n in names}
        events = [e for p in parts for e in p.events]
        segments = [s for p in parts for s in p._segments]
        whole = cls(samples, events, segments)
        whole.final = parts[-1].final
        return whole

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def events_of(self, kind: str) -> list[Event]:
        """The events of one kind, in time order."""
        return [e for e in self.events if e.kind == kind]

    def segments(self) -> list[tuple[str, float, float]]:
        """The continuous phases as (phase, t0, t1)."""
        return [(s.phase, s.t0, s.t1) for s in self._segments]

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at time(s) t from the dense output (right-continuous at events)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        if ts.min() < self.t[0] - 1e-12 or ts.max() > self.t[-1] + 1e-12:
            raise StateError(
                f"t in [{ts.min()}, {ts.max()}], expected times inside the trajectory's "
                f"[{self.t[0]}, {self.t[-1]}]"
            )
        starts = np.array([s.t0 for s in self._segments])
        index = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(starts) - 1)
        y = np.empty((ts.size, 8))
        for k in np.unique(index):
            mask = index == k
            y[mask] = np.asarray(self._segments[k].dense(ts[mask])).T
        if np.ndim(t) == 0:
            return y[0, :4], y[0, 4:]
        return y[:, :4], y[:, 4:]

    def save(self, path: str | Path) -> None:
        """Write the log to a ``.npz`` file (events and phases as JSON)."""
        np.savez_compressed(
            path,
            t=self.t,
            q=self.q,
            v=self.v,
            a=self.a,
            tau=self.tau,
            tau_saturated=self.tau_saturated,
            lam=self.lam,
            phase=np.array(self.phase, dtype=str),
            events=json.dumps([e.to_json() for e in self.events]),
            segments=json.dumps([(s.phase, s.t0, s.t1) for s in self._segments]),
        )

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a log written by :meth:`save`; its dense output is rebuilt as cubic Hermite
        interpolation of the samples (q with v, v with a) within each phase."""
        with np.load(path) as f:
            samples = {k: f[k] for k in ("t", "q", "v", "a", "tau", "tau_saturated", "lam")}
            samples["phase"] = f["phase"].astype(str)
            events = [Event.from_json(e) for e in json.loads(str(f["events"]))]
            bounds = json.loads(str(f["segments"]))
        segments = []
        for phase, t0, t1 in bounds:
            mask = (samples["t"] >= t0) & (samples["t"] <= t1) & (samples["phase"] == phase)
            ts = samples["t"][mask]
            y = np.hstack([samples["q"][mask], samples["v"][mask]])
            dy = np.hstack([samples["v"][mask], samples["a"][mask]])
            if ts.size < 2:  # a phase of zero duration (e.g. a stance that could not start)
                segments.append(Segment(phase, t0, t1, constant_dense(y[0])))
                continue
            segments.append(Segment(phase, t0, t1, hermite_dense(ts, y, dy, dy)))
        return cls(samples, events, segments)


def constant_dense(y: np.ndarray) -> Callable[[np.ndarray | float], np.ndarray]:
    """Dense output of a phase of zero duration: y at any time."""
    return lambda s: np.repeat(y[:, None], np.size(s), axis=1)


def hermite_dense(
    ts: np.ndarray, ys: np.ndarray, d_start: np.ndarray, d_end: np.ndarray
) -> Callable[[np.ndarray | float], np.ndarray]:
    """Piecewise cubic Hermite dense output of fixed steps, each with its own end slopes.

    Args:
        ts: step boundaries (N,) [s], increasing.
        ys: states at the boundaries (N, 8).
        d_start: dy/dt at each boundary as the start of the step after it (N, 8).
        d_end: dy/dt at each boundary as the end of the step before it (N, 8); the two differ
            where the held torque steps (a tick).

    Returns:
        y(s) as an (8, len(s)) array (s clipped to [ts[0], ts[-1]]).
    """

    def dense(s: np.ndarray | float) -> np.ndarray:
        times = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), ts[0], ts[-1])
        i = np.clip(np.searchsorted(ts, times, side="right") - 1, 0, max(ts.size - 2, 0))
        if ts.size < 2:
            return np.repeat(ys[:1].T, times.size, axis=1)
        h = (ts[i + 1] - ts[i])[:, None]
        u = (times - ts[i])[:, None] / h
        h00 = (1 + 2 * u) * (1 - u) ** 2
        h10 = u * (1 - u) ** 2
        h01 = u * u * (3 - 2 * u)
        h11 = u * u * (u - 1)
        y = h00 * ys[i] + h10 * h * d_start[i] + h01 * ys[i + 1] + h11 * h * d_end[i + 1]
        return y.T

    return dense
