"""Fast closed-loop simulation of the FJEDR under the paper's controllers: ``simulate(scenario)``.

``simulate("paper-sim1")`` takes a Scenario, a built-in name or a TOML path. Modules::

    structure.py  SimStructure (what is baked into a binary) and cache_key(scenario)
    layout.py     ParamLayout (from the scenario's dataclass fields), StateLayout, signal rows
    step.py       the sample step in named stages (reference, outer law, inner law, metrics,
                  plant, divergence)
    codegen.py    loops over the step, C code generation, compilation, the binary cache
    native.py     the C driver that runs the compiled step in native loops (ctypes)
    lanes.py      the step on SIMD lanes (one plant per lane) and the batch's lane pool
    batch.py      simulate_batch(scenarios): many closed loops in one call
    simulator.py  CompiledSimulator: inputs, metrics-only and batch runs, signals
    run.py        simulate() -> SimResult (result.py)
    reference.py  an independent NumPy loop of the same algorithm (tests and benchmarks only)
"""

from __future__ import annotations

from ._batch import simulate_batch
from ._codegen import binary_path, c_compiler, cache_dir
from ._layout import ParamLayout, StateLayout
from ._result import SimResult
from ._run import simulate
from ._simulator import CompiledSimulator, initial_conditions
from ._structure import SimStructure, cache_key

__all__ = [
    "SimResult",
    "CompiledSimulator",
    "simulate",
    "simulate_batch",
    "initial_conditions",
    "SimStructure",
    "ParamLayout",
    "StateLayout",
    "cache_key",
    "cache_dir",
    "binary_path",
    "c_compiler",
]
