"""Decision rules: a stream of P(faulty), one value per hop, becomes an alarm.

Each rule has an online side (``update(p) -> (statistic, alarm)``, ``reset()``) and an offline
side (``first_alarm(ps)``: the index of the first hop at which the online rule would fire, from
a stored sequence, without a Python loop per hop), so ``diag latency`` can sweep many
thresholds over the per-hop probabilities of a flight computed once. Both sides share one
definition of the statistic; tests check that they agree.

- ``KOfN(k, n, threshold)``: alarm when at least ``k`` of the last ``n`` probabilities reach
  ``threshold``. One loud hop cannot raise it; a fault that holds for ``k`` hops does.
- ``Cusum(threshold, drift)``: Page's CUSUM on the log-odds,
  ``S_t = max(0, S_{t-1} + log(p_t / (1 - p_t)) - drift)``, alarm when ``S_t >= threshold``.
  Confident hops count for more than doubtful ones, and the floor at 0 forgets healthy history,
  so a break after a long healthy flight is seen as fast as one at take-off.
"""

from __future__ import annotations

import math
import numbers
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from propsim.io.errors import UserError

P_CLIP = 1e-6  # log-odds are bounded by about +/-13.8: one saturated hop cannot decide alone
# The bounds of every rule's numbers, wherever they come from (code, command line, detector file).
# A drift at or beyond the log-odds bound makes every increment one sign: the rule alarms always
# or never, whatever the model hears. A CUSUM threshold of 1e6 takes over 36,000 saturated hops
# (an hour at 0.1 s); beyond it nothing alarms. k-of-n counts over at most MAX_N hops.
MAX_DRIFT = math.log((1.0 - P_CLIP) / P_CLIP)
MAX_CUSUM_THRESHOLD = 1e6
MAX_N = 1000


def log_odds(p):
    """log(p / (1 - p)) with p clipped into [P_CLIP, 1 - P_CLIP]."""
    q = np.clip(np.asarray(p, dtype=np.float64), P_CLIP, 1.0 - P_CLIP)
    return np.log(q) - np.log1p(-q)


@dataclass
class KOfN:
    k: int = 3
    n: int = 5
    threshold: float = 0.5
    _recent: deque = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        _refuse("k_of_n", {"threshold": self.threshold, "k": self.k, "n": self.n})
        self.reset()

    def reset(self) -> None:
        self._recent = deque(maxlen=self.n)

    def update(self, p: float) -> tuple[float, bool]:
        """The count of high hops among the last n, and whether it reaches k."""
        self._recent.append(p >= self.threshold)
        count = sum(self._recent)
        return float(count), count >= self.k

    def statistics(self, ps) -> np.ndarray:
        """What ``update`` returns as the statistic after each hop, from a fresh start."""
        high = np.concatenate([[0], np.cumsum(np.asarray(ps) >= self.threshold)])
        start = np.maximum(np.arange(1, len(high)) - self.n, 0)
        return (high[1:] - high[start]).astype(np.float64)

    def first_alarm(self, ps) -> int | None:
        return _first(self.statistics(ps) >= self.k)

    def with_threshold(self, threshold: float) -> KOfN:
        return replace(self, threshold=float(threshold))

    def describe(self) -> dict:
        return {"rule": "k_of_n", "k": self.k, "n": self.n, "threshold": self.threshold}


@dataclass
class Cusum:
    threshold: float = 10.0
    drift: float = 0.0
    _s: float = field(default=0.0, init=False, repr=False, compare=False)

    def __post_init__(self):
        _refuse("cusum", {"threshold": self.threshold, "drift": self.drift})
        self.reset()

    def reset(self) -> None:
        self._s = 0.0

    def update(self, p: float) -> tuple[float, bool]:
        self._s = max(0.0, self._s + float(log_odds(p)) - self.drift)
        return self._s, self._s >= self.threshold

    def statistics(self, ps) -> np.ndarray:
        # The floored recursion has a closed form: with C_t the running sum of increments,
        # S_t = C_t - min(0, min_{j<=t} C_j). No loop, identical arithmetic up to rounding.
        c = np.cumsum(log_odds(ps) - self.drift)
        return c - np.minimum(np.minimum.accumulate(c), 0.0)

    def first_alarm(self, ps) -> int | None:
        return _first(self.statistics(ps) >= self.threshold)

    def with_threshold(self, threshold: float) -> Cusum:
        return replace(self, threshold=float(threshold))

    def describe(self) -> dict:
        return {"rule": "cusum", "threshold": self.threshold, "drift": self.drift}


RULES = {"cusum": Cusum, "k_of_n": KOfN}
SETTINGS = {"cusum": ("threshold", "drift"), "k_of_n": ("threshold", "k", "n")}


def rule_problem(name: str, settings: dict) -> tuple[str, str] | None:
    """The first of a rule's numbers that is the wrong type or out of its bounds, as (key,
    reason), else None: the one check behind the rules themselves and the detector file."""
    def number(key):
        value = settings[key]
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return f"must be a number, got {value!r}"
        if not math.isfinite(value):
            return f"must be a finite number, got {value}"
        return None

    def whole(key):
        value = settings[key]
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            return f"must be a whole number, got {value!r}"
        return None

    checks = {"threshold": number, "drift": number, "k": whole, "n": whole}
    for key in SETTINGS[name]:
        reason = checks[key](key)
        if reason:
            return key, reason
    if name == "cusum":
        t, drift = settings["threshold"], settings["drift"]
        if not 0.0 < t <= MAX_CUSUM_THRESHOLD:
            return "threshold", (f"must be a finite number > 0 and at most "
                                 f"{MAX_CUSUM_THRESHOLD:g} (a sum of log-odds), got {t}")
        if not abs(drift) < MAX_DRIFT:
            return "drift", (f"must lie strictly between -{MAX_DRIFT:.4g} and {MAX_DRIFT:.4g}, "
                             f"the bounds of a hop's log-odds (beyond them the rule alarms "
                             f"always or never), got {drift}")
        return None
    t, k, n = settings["threshold"], settings["k"], settings["n"]
    if not 0.0 < t <= 1.0:
        return "threshold", f"is a probability in (0, 1], got {t}"
    if not 1 <= k <= n <= MAX_N:
        return "k", f"must satisfy 1 <= k <= n <= {MAX_N}, got k {k}, n {n}"
    return None


def _refuse(name: str, settings: dict) -> None:
    problem = rule_problem(name, settings)
    if problem:
        raise UserError(f"{name.replace('_', '-')} rule: {problem[0]} {problem[1]}")


def make_rule(name: str = "cusum", threshold: float | None = None, **settings):
    """A rule by name, e.g. ``make_rule("k_of_n", 0.9, k=3, n=5)``; None keeps the default."""
    if name not in RULES:
        raise UserError(f"rule: unknown decision rule {name!r}; use one of {', '.join(RULES)}")
    if threshold is not None:
        settings["threshold"] = threshold
    return RULES[name](**settings)


def replay(rule, ps) -> int | None:
    """First alarming hop of a stored per-hop sequence in which NaN means "not judged" (the
    online detector does not call the rule on those hops), or None."""
    ps = np.asarray(ps, dtype=np.float64)
    judged = np.flatnonzero(~np.isnan(ps))
    first = rule.first_alarm(ps[judged])
    return None if first is None else int(judged[first])


def first_alarms(rule, ps, thresholds) -> np.ndarray:
    """``replay(rule.with_threshold(t), ps)`` for every t of ``thresholds``, -1 for no alarm.

    A CUSUM's statistic does not depend on its threshold, so it is computed once: the first hop
    whose statistic reaches t is the first whose running maximum does, and the running maximum
    is sorted, so one ``searchsorted`` answers every threshold (the same hops as ``replay``, no
    arithmetic changed). Other rules are replayed threshold by threshold."""
    thresholds = np.asarray(thresholds, dtype=np.float64)
    if not isinstance(rule, Cusum):
        hits = [replay(rule.with_threshold(t), ps) for t in thresholds]
        return np.array([-1 if h is None else h for h in hits], dtype=np.int64)
    ps = np.asarray(ps, dtype=np.float64)
    judged = np.flatnonzero(~np.isnan(ps))
    if not len(judged):
        return np.full(len(thresholds), -1, dtype=np.int64)
    running = np.maximum.accumulate(rule.statistics(ps[judged]))
    first = np.searchsorted(running, thresholds, side="left")
    return np.where(first < len(judged), judged[np.minimum(first, len(judged) - 1)], -1)


def default_thresholds(rule) -> np.ndarray:
    """The grid ``diag latency`` sweeps: probabilities for k-of-n, log-odds sums for CUSUM."""
    if isinstance(rule, KOfN):
        return np.unique(np.concatenate([np.linspace(0.05, 0.95, 19),
                                         1.0 - np.logspace(-1.5, -6, 10)]))
    return np.geomspace(0.05, 300.0, 48)


def _first(hits: np.ndarray) -> int | None:
    where = np.flatnonzero(hits)
    return int(where[0]) if len(where) else None
