"""Executor-independent sampling of plant parameters.

Sample ``i`` of a study with seed ``s`` draws parameter ``name`` from its own generator
``numpy.random.default_rng(SeedSequence(s, spawn_key=(i, crc32(name))))``, so a sample's
parameters depend on (seed, index, name) alone: not on the executor, the batch it travels in,
the order in which results come back, a resumed run, or which *other* parameters are
uncertain.  Widening the spread of R therefore leaves the draws of every other parameter
unchanged, which makes studies comparable parameter by parameter.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from typing import cast

import numpy as np

from .._support import validate as v
from ..errors import ConfigError
from ..problem._uncertainty import ParameterUncertainty, Uncertainty

__all__ = ["draw", "sample_parameters"]

_MAX_TRUNCATION_DRAWS = 1000


def _rng(seed: int, index: int, name: str) -> np.random.Generator:
    key = zlib.crc32(name.encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(index), key)))


def draw(spec: ParameterUncertainty, nominal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One draw of ``spec`` around ``nominal`` (same shape), see :mod:`.uncertainty`."""
    nominal = np.asarray(nominal, dtype=float)
    size = nominal.shape
    if spec.distribution == "range":
        # ParameterUncertainty's checks make low and high floats for distribution 'range'
        return rng.uniform(cast(float, spec.low), cast(float, spec.high), size=size)
    p = spec.percent / 100.0
    if spec.distribution == "uniform":
        return nominal * (1.0 + rng.uniform(-p, p, size=size))
    # truncated normal by rejection, element by element in a fixed order (reproducible)
    z = rng.standard_normal(size=size)
    flat = z.reshape(-1)
    for k in range(flat.size):
        tries = 0
        while abs(flat[k]) > 3.0:
            flat[k] = rng.standard_normal()
            tries += 1
            if tries > _MAX_TRUNCATION_DRAWS:  # pragma: no cover - probability ~ 0.0027^1000
                raise ConfigError(f"uncertainty.{spec.name}: truncated normal draw failed")
    return nominal * (1.0 + p * flat.reshape(size))


def sample_parameters(
    uncertainty: Uncertainty, nominal: Mapping[str, np.ndarray], seed: int, index: int
) -> dict[str, np.ndarray]:
    """The uncertain parameters of sample ``index`` (a dict name -> array like the nominal).

    Parameters
    ----------
    uncertainty : Uncertainty
        Which parameters vary and how.
    nominal : mapping
        Nominal (scenario) value of every parameter named in ``uncertainty``.
    seed, index : int
        Study seed and sample index (both >= 0).
    """
    seed = v.seed(seed)
    index = int(v.real("sample index", index))
    if index < 0:
        raise ConfigError(f"sample index must be >= 0; got {index}")
    out: dict[str, np.ndarray] = {}
    for spec in uncertainty.parameters:
        if spec.name not in nominal:
            raise ConfigError(
                f"unknown uncertain parameter {spec.name!r}; known parameters: {list(nominal)}"
            )
        out[spec.name] = draw(spec, nominal[spec.name], _rng(seed, index, spec.name))
    return out
