"""The world the robot moves in: the ground's height profile and its one friction coefficient.

The world belongs to the user who sets up a simulation, never to a controller: one ground and
one mu hold in every stance instant and at every impact (DESIGN.md, Physics rules). The contact
and impact laws that use them are the simulator's (:mod:`pinhop.sim.simulate`): stance with the foot
pinned while ``lam_z >= 0`` and ``|lam_x| <= mu lam_z`` (eq. (6)), and the inelastic no-slip
touchdown impulse, physical only inside the same cone.

The ground is piecewise flat: a height for each interval between increasing step edges. Only the
height under each point is modelled, so a point touches the ground when its height reaches the
height under it; the vertical faces of the steps (risers) are no contact surfaces. A point that
moves across an edge into a higher step while below its top has run into a riser, which the
simulator reports as a fall of that point.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from pinhop.errors import ModelError

__all__ = ["Ground", "World"]


def _real(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class Ground:
    """A piecewise-flat ground height profile z = h(x).

    The height is ``heights[0]`` for x < ``edges[0]``, ``heights[k]`` for
    ``edges[k-1] <= x < edges[k]`` and ``heights[-1]`` from the last edge on (an edge belongs to
    the step on its right).

    Attributes:
        edges: x of the step edges, strictly increasing [m].
        heights: ground height of each of the ``len(edges) + 1`` intervals [m].

    Raises:
        ModelError: non-finite values, edges not strictly increasing, or the wrong number of
            heights.
    """

    edges: tuple[float, ...] = ()
    heights: tuple[float, ...] = (0.0,)

    def __post_init__(self) -> None:
        for name in ("edges", "heights"):
            values = getattr(self, name)
            try:
                values = tuple(values)
            except TypeError:
                expected = "a sequence of floats [m]"
                raise ModelError(
                    f"Ground.{name}={values!r}, expected {expected}",
                    name=name,
                    value=values,
                    expected=expected,
                ) from None
            if not all(_real(x) and math.isfinite(x) for x in values):
                raise ModelError(
                    f"Ground.{name}={values!r}, expected finite floats [m]",
                    name=name,
                    value=values,
                    expected="finite floats [m]",
                )
            object.__setattr__(self, name, tuple(float(x) for x in values))
        edges, heights = self.edges, self.heights
        if any(b <= a for a, b in itertools.pairwise(edges)):
            raise ModelError(
                f"Ground.edges={edges}, expected strictly increasing x [m]",
                name="edges",
                value=edges,
                expected="strictly increasing x [m]",
            )
        if len(heights) != len(edges) + 1:
            raise ModelError(
                f"Ground with {len(edges)} edges and {len(heights)} heights, expected "
                f"len(heights) = len(edges) + 1 = {len(edges) + 1}",
                name="heights",
                value=heights,
                expected=f"{len(edges) + 1} heights",
            )

    @classmethod
    def flat(cls, height: float = 0.0) -> Ground:
        """Flat ground at z = height [m]."""
        return cls((), (height,))

    @classmethod
    def steps(cls, steps: Iterable[tuple[float, float]], base: float = 0.0) -> Ground:
        """Ground of steps: ``base`` height up to the first edge, then each step's height.

        Args:
            steps: (x of the edge [m], height from that edge on [m]) pairs, x increasing;
                e.g. ``[(0.5, 0.02)]``: a 2 cm step up at x = 0.5 m.
            base: height before the first edge [m].
        """
        pairs = [tuple(s) for s in steps]
        if not all(len(p) == 2 for p in pairs):
            raise ModelError(
                f"Ground.steps({pairs!r}), expected (x [m], height [m]) pairs",
                name="steps",
                value=pairs,
                expected="(x [m], height [m]) pairs",
            )
        return cls(tuple(p[0] for p in pairs), (base, *(p[1] for p in pairs)))

    def height(self, x: float) -> float:
        """Ground height under x [m]."""
        if not self.edges:
            return self.heights[0]
        return self.heights[bisect.bisect_right(self.edges, x)]


@dataclass(frozen=True)
class World:
    """The ground and the friction coefficient every contact of a simulation uses.

    Attributes:
        ground: height profile (flat at z = 0 by default).
        mu: Coulomb friction coefficient of every stance instant and every impact [-], > 0;
            ``math.inf`` is the paper's ideal no-slip contact, an explicit choice for
            reproducing its figures (the default is 1).

    Raises:
        ModelError: mu not a number > 0 (or inf), or ground not a :class:`Ground`.
    """

    ground: Ground = field(default_factory=Ground)
    mu: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.ground, Ground):
            raise ModelError(
                f"World.ground={self.ground!r}, expected a pinhop.world.Ground",
                name="ground",
                value=self.ground,
                expected="a pinhop.world.Ground",
            )
        mu = self.mu
        if not (_real(mu) and mu > 0):  # nan fails mu > 0
            raise ModelError(
                f"World.mu={mu!r}, expected a friction coefficient > 0 (math.inf: ideal contact)",
                name="mu",
                value=mu,
                expected="a friction coefficient > 0",
            )
        object.__setattr__(self, "mu", float(mu))

    @property
    def ideal(self) -> bool:
        """True for the paper's ideal no-slip contact (mu = inf)."""
        return math.isinf(self.mu)
