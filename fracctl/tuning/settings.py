"""The settings of :func:`fracctl.tune`, grouped in frozen descriptions.

``tune(plant, space, objective, search=Search(...), gates=Gates(...), robust=RobustSet(...),
certification=Certification(...), executor=..., out=..., resume=...)``. A field left ``None``
takes its default, or, when a run is resumed, the value in the history's header
(:func:`fracctl.tuning.resume.restore_settings`); the names of the fields are the keys of
``tuning.json``'s ``settings`` (and of the history's header), so a run's files describe the
settings it ran with. ``fracctl tune`` builds these objects from its options.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from .certify import DEFAULT_CERTIFY

__all__ = ["Search", "Gates", "RobustSet", "Certification", "flat_settings", "check_group"]


@dataclass(frozen=True)
class Search:
    """How the search runs.

    Attributes
    ----------
    budget : int or None
        Distinct candidates to evaluate (>= 1), the initial design included; default 400
        (robust design) or 480 (nominal design).
    seed : int or None
        Seed (>= 0, default 0): a seed fixes the whole run, however many workers run.
    popsize : int or None
        CMA-ES population (default from the dimension).
    sigma0 : float or None
        CMA-ES initial step in the unit cube (default 0.25).
    initial : int or None
        Size of the seeded Sobol' initial design (default 64 robust, ``2 * popsize`` nominal).
    workers : int or None
        Parallel simulations of the local executor (default: the usable cores).
    progress : bool or None
        Progress on stderr: None a bar on a terminal, else a line every few seconds; False:
        silent.
    figures : bool
        Draw the comparison figures when ``out`` is given.
    evaluator : callable or None
        Replaces the batch simulator (:class:`fracctl.tuning.search.Problem`).
    margins : callable or None
        Replaces the plant's gates (:class:`fracctl.tuning.search.Problem`).
    """

    budget: int | None = None
    seed: int | None = None
    popsize: int | None = None
    sigma0: float | None = None
    initial: int | None = None
    workers: int | None = None
    progress: bool | None = None
    figures: bool = True
    evaluator: Callable[..., Any] | None = None
    margins: Callable[..., Any] | None = None


@dataclass(frozen=True)
class Gates:
    """The thresholds of the plant's stability gates (``plant.gates()``).

    Attributes
    ----------
    delta : float or None
        Required margin [rad] of the paper's and the true-loop tests (default 0.05).
    delta_s : float or None
        Required s-plane angle margin of those tests (default 0.2 rad; 0 switches it off).
    delta_full : float or None
        Required s-plane angle margin [rad] of the full-loop (and inner-loop) test (0.03).
    full_loop : bool
        Include the full-loop test.
    margin : str or None
        The margin compared with ``delta``: ``"w"`` (default, the paper's rule
        ``min |arg w| - pi/(2m)``) or ``"s"`` (``min |arg s| - pi/2``).
    """

    delta: float | None = None
    delta_s: float | None = None
    delta_full: float | None = None
    full_loop: bool = True
    margin: str | None = None


@dataclass(frozen=True)
class RobustSet:
    """The robust design: the plant set each candidate is evaluated on.

    Attributes
    ----------
    nominal : bool or None
        True: design for the nominal plant alone; False: the robust design (the plant's
        robust gate, then its plant set); None: robust when the plant has a robust design.
    risk : str or None
        Risk measure over the plant set: ``"q95"`` (default), ``"q90"``, ``"max"``,
        ``"mean"``.
    plant_set : str or None
        ``"adversarial"`` (default: the nominal, the gate's worst and sampled plants) or
        ``"sampled"``.
    plant_samples : int or None
        Sampled plants per candidate (default 4).
    worst_plants : int or None
        Worst plants of the gate per candidate (default 2; adversarial only).
    """

    nominal: bool | None = None
    risk: str | None = None
    plant_set: str | None = None
    plant_samples: int | None = None
    worst_plants: int | None = None


@dataclass(frozen=True)
class Certification:
    """The fresh Monte-Carlo of the tuned and the starting design at the end.

    Attributes
    ----------
    samples : int
        Fresh samples (default 200; 0: no certification).
    seed : int or None
        Seed of the samples (default the search's seed + 1000003: never the search's).
    radius_samples : int or None
        Fresh plants per level of the robustness radius of both designs
        (:mod:`fracctl.robustness.radius`; default 50 for a plant whose robust gate has named
        constraints, the robot's, else 0; 0: none).
    """

    samples: int = DEFAULT_CERTIFY
    seed: int | None = None
    radius_samples: int | None = None


def flat_settings(search: Search, gates: Gates, robust: RobustSet) -> dict[str, Any]:
    """The settings a resumed run may take from the history's header, by their header names
    (``None``: not given)."""
    names = ("seed", "popsize", "sigma0", "initial")
    out: dict[str, Any] = {n: getattr(search, n) for n in names}
    out.update({k: v for k, v in asdict(gates).items() if k != "full_loop"})
    out.update(asdict(robust))
    return out


def check_group(name: str, value: Any, cls: type) -> Any:
    """``value`` when it is a ``cls`` (``cls()`` for None); else a ConfigError (also a
    TypeError) naming the group and its class."""
    from ..errors import UnknownOptionError

    if value is None:
        return cls()
    if not isinstance(value, cls):
        raise UnknownOptionError(f"{name} must be a fracctl.tuning.{cls.__name__}; got "
                                 f"{type(value).__name__}")
    return value
