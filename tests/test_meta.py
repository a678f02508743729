"""Meta-tests of the public API: unknown keywords are TypeErrors, every public name is
documented and used somewhere (in the package, the tests, the notebooks, scripts or docs)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import pytest

import fracctl

ROOT = Path(__file__).resolve().parents[1]
#: keyword-taking public callables whose keywords are data, not options (with the reason)
KEYWORDS_ARE_DATA = {
    "Scenario.with_overrides": "the keywords are dotted scenario keys (checked: ConfigError)",
    "write_npz": "the keywords are the arrays to store",
    "FrequencyResponse.plot": "matplotlib keywords",
    "NyquistData.plot": "matplotlib keywords",
    "SimResult.plot": "matplotlib keywords",
    "bode_figure": "matplotlib keywords of the lines",
    "nyquist_figure": "matplotlib keywords of the curve",
}


def _modules():
    for info in pkgutil.walk_packages(fracctl.__path__, "fracctl."):
        if info.name.endswith("__main__"):
            continue
        yield importlib.import_module(info.name)


def _public():
    """(module, qualified name, object) of every name in an ``__all__``, once per object."""
    seen: set[int] = set()
    for mod in [fracctl, *_modules()]:
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name, None)
            if obj is None or id(obj) in seen:
                continue
            seen.add(id(obj))
            yield mod, name, obj


def _callables():
    """Public functions and the public methods/constructors of public classes."""
    for mod, name, obj in _public():
        if inspect.isfunction(obj):
            yield mod, name, obj
        elif inspect.isclass(obj) and not issubclass(obj, BaseException) \
                and not getattr(obj, "_is_protocol", False):
            if "__init__" in vars(obj):
                yield mod, f"{name}.__init__", obj.__init__
            for key, val in vars(obj).items():
                if inspect.isfunction(val) and not key.startswith("_"):
                    yield mod, f"{name}.{key}", val


def _takes_kwargs(f) -> bool:
    try:
        sig = inspect.signature(f)
    except (TypeError, ValueError):  # pragma: no cover - builtins
        return False
    return any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())


def _option_calls():
    """Valid calls of every public callable that takes ``**options``, plus a bogus keyword."""
    from fracctl.fjedr import design
    from fracctl.fjedr._gates import StabilityTests, stability_margins
    from fracctl.fjedr._scenario import load_scenario
    from fracctl.fotf import s
    from fracctl.lti._kind import KIND as LTI_KIND
    from fracctl.lti._plant import LTIPlant
    from fracctl.problem._registry import as_plant, load_plant
    from fracctl.tuning.pareto import pareto

    sc = load_scenario("paper-sim1")
    G = 1 / (s**0.5 + 1)
    plant, inner, outer = design.JointPlant(), design.InnerGains(), design.OuterGains()
    return {
        "check_stability": lambda **kw: fracctl.check_stability("s + 1", **kw),
        "true_loop": lambda **kw: design.true_loop(plant, outer, inner, **kw),
        "check_joint": lambda **kw: design.check_joint(plant, inner, outer, **kw),
        "analyse": lambda **kw: design.analyse(sc, **kw),
        "StabilityTests.__init__": lambda **kw: StabilityTests(sc, **kw),
        "stability_margins": lambda **kw: stability_margins(sc, **kw),
        "FJEDRPlant.gates": lambda **kw: as_plant(sc).gates(**kw),
        "LTIPlant.gates": lambda **kw: LTIPlant("1/(s^1.5+1)").gates(**kw),
        "as_plant": lambda **kw: as_plant("paper-sim1", **kw),
        "load_plant": lambda **kw: load_plant("1/(s+1)", **kw),
        "LTIKind.load": lambda **kw: LTI_KIND.load("1/(s+1)", **kw),
        "pareto": lambda **kw: pareto(sc, [10.0], **kw),
        "FOTransferFunction.stability": lambda **kw: G.stability(**kw),
        "FOTransferFunction.poles": lambda **kw: G.poles(**kw),
        "FOTransferFunction.zeros": lambda **kw: ((s + 2) * G).zeros(**kw),
    }


def test_every_public_callable_rejects_an_unknown_keyword_with_type_error():
    calls = _option_calls()
    untested = []
    for _, name, f in _callables():
        if name in KEYWORDS_ARE_DATA:
            continue
        if _takes_kwargs(f):
            if name not in calls:
                untested.append(name)
                continue
            with pytest.raises(TypeError, match="bogus_keyword"):
                calls[name](bogus_keyword=1)
            continue
        with pytest.raises(TypeError, match="bogus_keyword"):
            f(bogus_keyword=1)
    assert untested == [], f"add a valid call of {untested} to _option_calls"


def _words() -> dict[Path, dict[str, int]]:
    """Identifier counts of every file of the package, tests, scripts, notebooks and docs."""
    files = [*ROOT.joinpath("fracctl").rglob("*.py"), *ROOT.joinpath("tests").glob("*.py"),
             *ROOT.joinpath("scripts").glob("*.py"), *ROOT.joinpath("notebooks").glob("*.ipynb"),
             *ROOT.joinpath("docs").rglob("*.md"), ROOT / "README.md"]
    out = {}
    for f in files:
        if f.is_file() and f.name != "test_meta.py":
            counts: dict[str, int] = {}
            for w in re.findall(r"[A-Za-z_][A-Za-z0-9_]*", f.read_text(encoding="utf-8")):
                counts[w] = counts.get(w, 0) + 1
            out[f] = counts
    return out


def test_every_public_name_is_documented_and_used():
    """Documented: functions and classes have a docstring. Used: the name appears in another
    file (not a package ``__init__``, whose re-exports do not count), or in its own module
    beyond its definition and its ``__all__`` entry."""
    words = _words()
    undocumented, unused = [], []
    for mod, name, obj in _public():
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and not inspect.getdoc(obj):
            undocumented.append(f"{mod.__name__}.{name}")
        home = Path(inspect.getsourcefile(mod) or "")
        elsewhere = any(counts.get(name) for f, counts in words.items()
                        if f != home and f.name != "__init__.py")
        at_home = words.get(home, {}).get(name, 0) - 2  # the definition and __all__
        if not elsewhere and at_home <= 0:
            unused.append(f"{mod.__name__}.{name}")
    assert undocumented == []
    assert unused == []
