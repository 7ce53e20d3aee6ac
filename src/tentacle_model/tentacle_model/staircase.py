"""
The Preisach model's memory: the staircase of alternating input extrema.

The Preisach model's memory: the staircase of alternating input extrema, with the wiping-out
rule and prefix sums of its closed trapezoids (eq. 2.13), so that an update costs O(1) surface
evaluations.
"""

from __future__ import annotations


from .forc_surface import ForcSurface


class Staircase:
    """
    Alternating extrema [m0, M1, m1, M2, ...]; the last element is the current input.

    m0 is the grid's lower bound (saturated martensite). Odd length: the input is at (or
    falling towards) a minimum; even length: rising towards a maximum. ``prefix[s][k]``
    is the strain of the first k closed trapezoids of surface s (eq. 2.13); ``base[s]``
    is everything but the one term that moves with the current input, so that an update
    that wipes nothing costs one surface evaluation.
    """

    __slots__ = ("low", "high", "points", "prefix", "surfaces", "base")

    def __init__(self, surfaces: list[ForcSurface], low: float, high: float):
        self.surfaces = surfaces
        self.low, self.high = low, high
        self.points = [low]
        self.prefix = [[0.0] for _ in surfaces]
        self.base = [0.0 for _ in surfaces]

    def copy(self) -> "Staircase":
        new = Staircase.__new__(Staircase)
        new.surfaces, new.low, new.high = self.surfaces, self.low, self.high
        new.points = list(self.points)
        new.prefix = [list(p) for p in self.prefix]
        new.base = list(self.base)
        return new

    def reset(self, temperature: float) -> None:
        """Saturate: cooled below beta0, then heated monotonically to ``temperature``."""
        self.points = [self.low]
        self.prefix = [[0.0] for _ in self.surfaces]
        self.base = [0.0 for _ in self.surfaces]
        self.push(temperature)

    def _rebase(self) -> None:
        s = self.points
        if len(s) % 2 == 0 or len(s) == 1:
            self.base = [p[-1] for p in self.prefix]
        else:
            self.base = [p[-1] + f(s[-2], s[-3]) for f, p in zip(self.surfaces, self.prefix)]

    def _pop_pair(self) -> None:
        del self.points[-3:-1]
        for p in self.prefix:
            p.pop()

    def push(self, value: float) -> None:
        """Apply input ``value`` with the wiping-out rule (Alg. 1, lines 7–16)."""
        x = min(max(value, self.low), self.high)
        s = self.points
        if len(s) % 2 == 0:  # rising
            if x >= s[-1]:
                s[-1] = x
                if len(s) >= 4 and x >= s[-3]:
                    while len(s) >= 4 and s[-1] >= s[-3]:
                        self._pop_pair()
                    self._rebase()
                return
            s.append(x)  # reversal at the maximum s[-2]
        else:  # falling (or at m0)
            if x <= s[-1]:
                if len(s) == 1:
                    return
                s[-1] = x
                if not ((len(s) >= 5 and x <= s[-3]) or (len(s) == 3 and x <= s[0])):
                    return
            else:
                if len(s) >= 3:  # the minimum s[-1] closes the trapezoid of max s[-2]
                    for surface, p in zip(self.surfaces, self.prefix):
                        p.append(p[-1] + surface(s[-2], s[-3]) - surface(s[-2], s[-1]))
                s.append(x)
                while len(s) >= 4 and s[-1] >= s[-3]:
                    self._pop_pair()
                self._rebase()
                return
        while len(s) >= 5 and s[-1] <= s[-3]:
            self._pop_pair()
        if len(s) == 3 and s[-1] <= s[0]:
            self.points = [self.low]
            for p in self.prefix:
                del p[1:]
        self._rebase()

    def value(self, k: int) -> float:
        """Sum of FORC increments (eq. 2.15/2.17) of surface k over the staircase."""
        s = self.points
        if len(s) == 1:
            return 0.0
        if len(s) % 2 == 0:
            return self.base[k] + self.surfaces[k](s[-1], s[-2])
        return self.base[k] - self.surfaces[k](s[-2], s[-1])

    @property
    def rising(self) -> bool:
        return len(self.points) % 2 == 0

    def path_segments(self, upward: bool):
        """
        Monotone continuation from the current input, one segment per wiping event.

        Yields (t_start, t_end, f) where f(k, T) is surface k's staircase sum after
        moving monotonically to T between t_start and t_end.
        """
        s = list(self.points)
        prefix = [list(p) for p in self.prefix]
        surfaces = self.surfaces
        current = s[-1]
        if upward:
            if len(s) % 2 == 1:  # close the running minimum, start a new maximum
                if len(s) >= 3:
                    for surface, p in zip(surfaces, prefix):
                        p.append(p[-1] + surface(s[-2], s[-3]) - surface(s[-2], s[-1]))
                s.append(current)
            while True:
                m_prev = s[-2]
                limit = s[-3] if len(s) >= 4 else self.high
                pk = [p[-1] for p in prefix]
                yield current, limit, (lambda k, T, m=m_prev, pk=pk: pk[k] + surfaces[k](T, m))
                if len(s) < 4:
                    return
                current = limit
                del s[-3:-1]
                for p in prefix:
                    p.pop()
        else:
            if len(s) == 1:
                return
            if len(s) % 2 == 0:  # reversal at the running maximum
                s.append(current)
            while True:
                top, m_before = s[-2], s[-3]
                limit = s[-3] if len(s) >= 5 else self.low
                pk = [p[-1] + f(top, m_before) for f, p in zip(surfaces, prefix)]
                yield current, limit, (lambda k, T, M=top, pk=pk: pk[k] - surfaces[k](M, T))
                if len(s) < 5:
                    return
                current = limit
                del s[-3:-1]
                for p in prefix:
                    p.pop()
