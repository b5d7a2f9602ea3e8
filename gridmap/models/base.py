"""What the engine needs from an uncertainty theory: options, supports per region, a fusion, outputs.

A *theory* instance is one of two kinds, with its options fixed. An update rule
(:class:`UpdateRule`, Cartographer's ``RangeDataInserter``) updates cells reading
by reading, on the cells its geometry gives: for the cells of a cone's free region and of its echo
band it gives the support of each fused layer (:meth:`UpdateRule.free`,
:meth:`UpdateRule.echo`), written once with plain arithmetic so that the engine
calls it on arrays and the naive reference on single floats. A :class:`Fusion`
says how supports combine: order-free fusions are folded in an encoded space by
sum or minimum, in any order; scan-ordered fusions are applied scan by scan in
time order, each cell at most once per scan. A whole-log mapper
(:class:`WholeLogMapper`) is given all readings at once and searches for the map
that explains them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar, Literal, Protocol, runtime_checkable

import numpy as np

from ..errors import ParameterError

if TYPE_CHECKING:
    from ..cells.geometry import Box, Geometry
    from ..engine.accumulate import MapResult
    from ..engine.policy import Counts, Prepared
    from ..grid import GridSpec

Value = Any  # a float (reference) or an (K,) float64 array (engine)


# ---- options ------------------------------------------------------------------------


TRUE_WORDS, FALSE_WORDS = ("true", "yes", "on", "1"), ("false", "no", "off", "0")


@dataclass(frozen=True)
class Param:
    """One option of a theory: its kind and bounds are checked when the options are built.

    ``kind``: "float" (any number within the bounds), "int" (a whole number: 12.5 is refused, not
    truncated) or "bool" (true or false; 1 and 0, yes and no, on and off are taken too).
    """

    name: str
    help: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = True
    hi_open: bool = True
    unit: str = ""
    choices: tuple[str, ...] = ()  # a word-valued option
    optional: bool = False  # None allowed (its help says what None means)
    kind: Literal["float", "int", "bool"] = "float"

    def check(self, value: Any) -> Any:
        if value is None:
            if self.optional:
                return None
            raise ParameterError(f"{self.name} needs a value")
        if self.choices:
            if value not in self.choices:
                raise ParameterError(f"{self.name} must be one of {', '.join(self.choices)}; got {str(value)[:40]!r}")
            return value
        if self.kind == "bool":
            return self._truth(value)
        if isinstance(value, bool):
            raise ParameterError(f"{self.name} must be a number; got {value}")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{self.name} must be a number; got {str(value)[:40]!r}") from None
        if not math.isfinite(number):
            raise ParameterError(f"{self.name} must be a finite number; got {number}")
        below = self.lo is not None and (number <= self.lo if self.lo_open else number < self.lo)
        above = self.hi is not None and (number >= self.hi if self.hi_open else number > self.hi)
        if below or above:
            raise ParameterError(f"{self.name} must be in {self.bounds()}; got {number:g}")
        if self.kind == "int":
            if not number.is_integer():
                raise ParameterError(f"{self.name} must be a whole number; got {number:g}")
            return int(number)
        return number

    def _truth(self, value: Any) -> bool:
        if isinstance(value, bool):
            return value
        word = str(value).strip().lower()
        if isinstance(value, (int, float)) and value in (0, 1):
            return bool(value)
        if word in TRUE_WORDS or word in FALSE_WORDS:
            return word in TRUE_WORDS
        raise ParameterError(f"{self.name} must be true or false; got {str(value)[:40]!r}")

    def bounds(self) -> str:
        if self.choices:
            return " | ".join(self.choices)
        if self.kind == "bool":
            return "true | false"
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        opening = "(" if self.lo_open or self.lo is None else "["
        closing = ")" if self.hi_open or self.hi is None else "]"
        return f"{opening}{lo}, {hi}{closing}"


@dataclass(frozen=True)
class Options:
    """Base of each theory's frozen options; subclasses list their :class:`Param` in ``PARAMS``.

    Values are checked against their bounds at construction, so a theory never
    sees an option it cannot use.
    """

    PARAMS: ClassVar[tuple[Param, ...]] = ()

    def __post_init__(self) -> None:
        params = {p.name: p for p in self.PARAMS}
        for field in fields(self):
            param = params.get(field.name)
            if param is not None:
                object.__setattr__(self, field.name, param.check(getattr(self, field.name)))
        self.check()

    def check(self) -> None:
        """Checks that tie several values together; raise ParameterError."""

    def warnings(self) -> list[str]:
        """Values that are allowed but give a map the user probably did not want."""
        return []

    def as_dict(self) -> dict[str, Any]:
        return {field.name: getattr(self, field.name) for field in fields(self)}


# ---- cells and fusions --------------------------------------------------------------


@dataclass(frozen=True)
class Cells:
    """Cells of one region of some cones: their distance ``rho`` (m) and absolute bearing ``phi``
    (rad) from the sensor, the reading's range ``r`` (m) and half aperture ``half`` (rad), and
    ``miss`` (the reading is a max-range miss that only clears space) and ``band``, the half width
    (m) of the reading's echo band.

    The engine fills arrays ``(K,)`` (only the fields the theory ``needs``); the
    naive reference fills floats.
    """

    rho: Value = None
    phi: Value = None
    r: Value = None
    half: Value = None
    miss: Value = None
    band: Value = None


@dataclass(frozen=True)
class Fusion:
    """How supports combine.

    ``kind`` "add" or "min": order-free, folded in the encoded space by sum or
    minimum. ``kind`` "scan": applied scan by scan in time order; ``apply``
    takes the encoded state of distinct cells and their supports, all layers at once.
    ``combine`` is the same rule for one cell, written plainly, for the reference.
    """

    name: str
    kind: Literal["add", "min", "scan"]
    prior: Mapping[str, float] | float
    encode: Callable[[Any], Any]
    decode: Callable[[Any], Any]
    combine: Callable[[dict[str, float], Mapping[str, float]], dict[str, float]]
    apply: Callable[[dict[str, np.ndarray], Mapping[str, Any]], dict[str, np.ndarray]] | None = None
    summary: str = ""

    @property
    def order_free(self) -> bool:
        return self.kind != "scan"

    def prior_of(self, layer: str) -> float:
        return float(self.prior[layer]) if isinstance(self.prior, Mapping) else float(self.prior)

    def identity(self, layer: str) -> float:
        """The encoded value of a cell no reading has touched."""
        return float(self.encode(np.float64(self.prior_of(layer))))


def log(x: Any) -> Any:
    with np.errstate(divide="ignore"):
        return np.log(x)


def logit(s: Any) -> Any:
    with np.errstate(divide="ignore"):
        return np.log(s / (1.0 - s))


def sigmoid(x: Any) -> Any:
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(-x))


def _per_layer(
    rule: Callable[[float, float], float],
) -> Callable[[dict[str, float], Mapping[str, float]], dict[str, float]]:
    def combine(state: dict[str, float], support: Mapping[str, float]) -> dict[str, float]:
        out = dict(state)
        for layer, s in support.items():
            out[layer] = rule(state[layer], float(s))
        return out

    return combine


def bayes_rule(p: float, s: float) -> float:
    num = s * p
    den = s * p + (1 - s) * (1 - p)
    return num / den if den > 0 else p


def _unchanged(state: dict[str, float], support: Mapping[str, float]) -> dict[str, float]:
    return dict(state)


def whole_log_fusion(name: str, summary: str, *, in_order: bool) -> Fusion:
    """The fusion a whole-log theory (see ``WholeLogMapper``) names: it folds nothing cell by cell and
    only tells readers of its maps the prior of a cell no reading saw (0.5, as every probability layer
    here); ``in_order`` when its readings act one after another in time order."""
    return Fusion(
        name=name,
        kind="scan" if in_order else "add",
        prior=0.5,
        encode=logit,
        decode=sigmoid,
        combine=_unchanged,
        summary=summary,
    )


BAYES = Fusion(
    name="bayes",
    kind="add",
    prior=0.5,
    encode=logit,
    decode=sigmoid,
    combine=_per_layer(bayes_rule),
    summary="Bayes' rule on P(occ), from 0.5: sums of log-odds, order-free",
)
PRODUCT = Fusion(
    name="product",
    kind="add",
    prior=1.0,
    encode=log,
    decode=np.exp,
    combine=_per_layer(lambda a, b: a * b),
    summary="product t-norm of memberships, from 1: sums of logs, order-free",
)
MINIMUM = Fusion(
    name="min",
    kind="min",
    prior=1.0,
    encode=lambda s: s,
    decode=lambda s: s,
    combine=_per_layer(min),
    summary="minimum t-norm of memberships, from 1: order-free",
)


def confidence(rho: Value, phi: Value, r: Value, half: Value) -> Value:
    """The report's weight ``f`` (docs/theories.md): high on the axis far before the echo."""
    if np.ndim(rho) == 0:
        return min(max((abs(r - rho) / r + (half - phi) / half) / 2, 0.0), 1.0)
    f = np.abs(r - rho)
    f /= r
    f += 1.0 - phi / half
    f *= 0.5
    np.clip(f, 0.0, 1.0, out=f)
    return f


class TheoryBase(Protocol):
    """What every theory tells the engine, the writers and the manifests."""

    @property
    def name(self) -> str: ...

    @property
    def fusion(self) -> Fusion:
        """How its layers are fused (for a whole-log mapper: only the prior of a cell no reading saw)."""
        ...

    @property
    def options(self) -> Options: ...

    @property
    def layers(self) -> tuple[str, ...]:
        """The layers it keeps per cell."""
        ...

    @property
    def map_layer(self) -> str:
        """The output layer written as the map (PGM, ROS map YAML)."""
        ...

    @property
    def preview(self) -> tuple[str, ...]:
        """Output layers shown beside the map in the preview PNG."""
        ...

    def outputs(self, fused: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The layers written to disk, from the decoded fused layers."""
        ...

    def score(self, outputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """One occupancy score per cell in [0, 1], 0.5 = unknown, from the output layers."""
        ...


@runtime_checkable
class UpdateRule(TheoryBase, Protocol):
    """A theory that updates cells reading by reading: the engine folds its supports in."""

    @property
    def needs(self) -> frozenset[str]:
        """Which :class:`Cells` fields :meth:`free` and :meth:`echo` read."""
        ...

    @property
    def geometry(self) -> Geometry:
        """Which cells a reading updates: every cell of its cone, or the cells along its axis."""
        ...

    def band(self, r: Any, resolution: float) -> Any:
        """Half width (m) of each reading's echo band, per reading range ``r``."""
        ...

    def free(self, cells: Cells) -> Mapping[str, Value]:
        """Supports in the free region; layers left out keep their value."""
        ...

    def echo(self, cells: Cells) -> Mapping[str, Value]:
        """Supports in the echo band."""
        ...


@runtime_checkable
class WholeLogMapper(TheoryBase, Protocol):
    """A theory that maps all readings at once (a search over maps): the engine hands them over whole."""

    def extent(self, prepared: Prepared, resolution: float) -> Box | None:
        """The box holding every cell the readings can tell of on a grid of ``resolution`` metres, for
        fitting the grid (None: no readings)."""
        ...

    def map(
        self,
        prepared: Prepared,
        grid: GridSpec,
        *,
        counts: Counts | None = None,
        on_iteration: Callable[[int, float], None] | None = None,
    ) -> MapResult:
        """The map of ``prepared`` on ``grid``; ``on_iteration(iteration, log_posterior)`` after each pass."""
        ...


Theory = UpdateRule | WholeLogMapper


def maps_whole_log(theory: Theory) -> bool:
    """Whether the theory maps all readings at once (it cannot be fed reading by reading, split or run online)."""
    return isinstance(theory, WholeLogMapper)


def theory_label(theory: TheoryBase) -> str:
    """The theory and its fusion, as summaries and file comments name them: ``p1/bayes``."""
    return f"{theory.name}/{theory.fusion.name}"


def options_text(theory: TheoryBase) -> str:
    """The theory's options as a summary line gives them: ``eps 0.1 delta 0.05``."""

    def shown(value: Any) -> str:
        if isinstance(value, bool):
            return "on" if value else "off"
        return f"{value:g}" if isinstance(value, float) else str(value)

    return " ".join(f"{k} {shown(v)}" for k, v in theory.options.as_dict().items() if v is not None)
