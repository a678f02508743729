"""What every sub-command shares: the SCENARIO/--set/--out/--json options, override parsing,
integer arguments, the default output directory and loading a scenario with its overrides."""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path
from typing import Any

from .._support.io import probe_dir, write_error
from ..errors import ConfigError

__all__ = [
    "DEFAULT_OUT_PARENT",
    "add_scenario",
    "add_set",
    "add_out",
    "add_json",
    "integer_arg",
    "parse_overrides",
    "default_out_dir",
    "out_dir",
    "interrupted_hint",
    "load_with_overrides",
    "fresh_default_dir",
    "refuse_earlier_run",
    "out_arg",
    "parse_space",
    "snapshot",
    "written_line",
    "check_scheduler",
    "cli_scheduler",
]

#: Default parent of the output directories (relative to the working directory).
DEFAULT_OUT_PARENT = Path("fracctl-out")

_SCENARIO_HELP = "built-in scenario (paper-sim1, paper-sim2) or a .toml file"

#: The file ``fracctl simulate`` writes its result to (a robot's run or a plant's).
SIMULATE_RESULT = "result.json"


def add_scenario(parser: argparse.ArgumentParser, *, optional: str | None = None) -> None:
    """The positional SCENARIO (``optional``: the help's note on when it may be left out)."""
    if optional is None:
        parser.add_argument("scenario", metavar="SCENARIO", help=_SCENARIO_HELP)
    else:
        parser.add_argument("scenario", metavar="SCENARIO", nargs="?", default=None,
                            help=f"{_SCENARIO_HELP} ({optional})")


def add_set(parser: argparse.ArgumentParser, example: str = "controller.kd=80") -> None:
    """``--set KEY=VALUE`` (repeatable), parsed by :func:`parse_overrides`."""
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help=f"override a scenario setting, e.g. {example} (repeatable)")


def add_out(parser: argparse.ArgumentParser, default: str) -> None:
    """``--out DIR`` with the default described by ``default``."""
    parser.add_argument("--out", metavar="DIR", default=None, type=out_arg,
                        help=f"output directory (default: {default}, or -2, -3 ... when an "
                             "earlier run is there; an explicit DIR holding a run is refused)")


def out_arg(text: str) -> str:
    """argparse type of ``--out``: a non-empty directory name (a usage error, exit 2)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a directory name; got {text!r}")
    return text


def add_json(parser: argparse.ArgumentParser, what: str) -> None:
    """``--json``: print ``what`` on stdout instead of the short summary."""
    parser.add_argument("--json", action="store_true",
                        help=f"print {what} on stdout instead of the short summary")


def integer_arg(text: str) -> int:
    """argparse type: an integer (a usage error, exit 2, otherwise)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer; got {text!r}") from None


def parse_overrides(items: list[str]) -> dict[str, str]:
    """``["controller.kd=80", ...]`` -> ``{"controller.kd": "80"}`` (stripped; the last wins).

    Raises
    ------
    ConfigError
        For an item without ``=`` or with an empty key.
    """
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set expects KEY=VALUE (e.g. controller.kd=80); got {item!r}")
        out[key] = value.strip()
    return out


def default_out_dir(name: str) -> Path:
    """``./fracctl-out/<name>`` with characters other than letters, digits, ``.-_`` replaced."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "run"
    return DEFAULT_OUT_PARENT / safe


def out_dir(given: str | os.PathLike | None, default: Path) -> Path:
    """The output directory: ``given`` or ``default``, checked before any work: ConfigError if
    it is a file, OutputError if nothing can be written there (read-only, under a file, too
    long a name ...).  Nothing is left behind by the check."""
    out = Path(given) if given else Path(default)
    try:
        is_file = out.exists() and not out.is_dir()
        dangling = out.is_symlink() and not out.exists()
    except OSError as exc:  # e.g. a name longer than the file system allows
        raise write_error(out, exc) from None
    if dangling:
        raise ConfigError(f"--out {str(out)!r} is a symbolic link to {os.readlink(out)!r}, "
                          "which does not exist; remove the link or create its target")
    if is_file:
        raise ConfigError(f"--out must be a directory; {str(out)!r} is a file")
    probe_dir(out)
    return out


def snapshot(directory: str | os.PathLike | None) -> dict[str, int]:
    """``{relative path: mtime_ns}`` of the files under ``directory`` (empty if it is absent)."""
    if directory is None or not Path(directory).is_dir():
        return {}
    root = Path(directory)
    return {p.relative_to(root).as_posix(): p.stat().st_mtime_ns
            for p in root.rglob("*") if p.is_file()}


def written_line(directory: str | os.PathLike, before: dict[str, int] | None = None) -> str:
    """The last line of a command: every file it wrote, ``"wrote DIR/: a.json, b.png"``.

    ``before`` is the :func:`snapshot` taken when the command started: files that are new or
    changed since are listed (sorted), so a file left by an earlier run is not.
    """
    now = snapshot(directory)
    before = before or {}
    new = sorted(k for k, v in now.items() if before.get(k) != v)
    return f"wrote {Path(directory)}/: " + (", ".join(new) if new else "nothing")


def interrupted_hint(args: argparse.Namespace, directory: str | os.PathLike) -> None:
    """Remember where a long run writes, so that Ctrl-C can say how to resume it."""
    args._resume_hint = f"fracctl {args.command} --resume {os.fspath(directory)}"


def load_with_overrides(scenario: Any, items: list[str]) -> Any:
    """The scenario (:func:`fracctl.scenario.as_scenario`) with the ``--set`` items applied."""
    from ..fjedr._scenario import as_scenario

    overrides = parse_overrides(items)
    sc = as_scenario(scenario)
    return sc.with_overrides(overrides) if overrides else sc


def fresh_default_dir(base: Path, marker: str | None = None) -> Path:
    """``base``, or ``base-2``, ``base-3`` ... when an earlier run is there (its ``marker``
    file: tune's history.jsonl by default, simulate's result.json, robust's study.json).

    The rule of every command: the default directory is numbered, an explicit ``--out`` is
    never renamed and never overwritten (:func:`refuse_earlier_run`).
    """
    from ..tuning.history import HISTORY_NAME

    name = marker or HISTORY_NAME
    candidate, k = base, 1
    while (candidate / name).exists() or (candidate / name).is_symlink():
        k += 1
        candidate = base.with_name(f"{base.name}-{k}")
    return candidate


def refuse_earlier_run(out: Path, marker: str, command: str, *, resumable: bool) -> None:
    """An explicit ``--out`` that holds an earlier run (its ``marker`` file) is refused.

    Raises
    ------
    ConfigError
        Naming the file and what to do: another --out, removing it, or ``--resume``.
    """
    if (out / marker).exists() or (out / marker).is_symlink():
        then = (f"continue it with fracctl {command} --resume {out}, or choose another --out"
                if resumable else "choose another --out or remove it")
        raise ConfigError(f"--out {str(out)!r} already holds a run ({marker}); {then}")


def parse_space(text: str | None):
    """``None`` | ``outer`` | ``all`` | ``kd,kp`` | ``kd=5:500,gamma=0.3:0.9`` (``--space``)."""
    if text is None:
        return None
    text = text.strip()
    if text in ("outer", "all", "outer+inner", "estimates", "all+estimates"):
        return text
    if "=" not in text:
        names = [t.strip() for t in text.split(",") if t.strip()]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ConfigError(f"--space: {', '.join(twice)} given twice in {text!r}; give each "
                              "parameter once")
        return names
    out: dict[str, tuple[float, float]] = {}
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        name, sep, bounds = part.partition("=")
        if name.strip() in out:
            raise ConfigError(f"--space: {name.strip()} is given twice in {text!r}; give each "
                              "parameter once")
        lo, colon, hi = bounds.partition(":")
        if not sep or not colon:
            raise ConfigError(f"--space: expected NAME=LO:HI; got {part!r}")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ConfigError(f"--space: bounds of {name.strip()} must be numbers; "
                              f"got {bounds!r}") from None
    if not out:
        raise ConfigError(f"--space: no parameter given in {text!r}")
    return out


def robust_tuning_options(args: argparse.Namespace) -> dict[str, Any]:
    """The robust-tuning options of ``fracctl tune`` and ``fracctl tune --plant`` as the
    ``robust``, ``certification`` and ``executor`` of :func:`fracctl.tune` (one place, so that
    the two commands cannot drift apart)."""
    from ..tuning.certify import DEFAULT_CERTIFY
    from ..tuning.settings import Certification, RobustSet

    return {
        "robust": RobustSet(nominal=True if args.nominal else None, risk=args.risk,
                            plant_set=args.plant_set, plant_samples=args.plant_samples),
        "certification": Certification(
            samples=DEFAULT_CERTIFY if args.certify is None else args.certify,
            seed=args.certify_seed, radius_samples=getattr(args, "radius_samples", None)),
        "executor": cli_scheduler(args.scheduler),
    }


def search_options(args: argparse.Namespace, budget: int | None) -> Any:
    """The :class:`~fracctl.tuning.Search` of the options both tune commands share."""
    from ..tuning.settings import Search

    return Search(budget=budget, seed=args.seed, popsize=args.popsize, workers=args.workers,
                  progress=False if args.no_progress else None, figures=not args.no_figures)


def check_scheduler(address: str | None) -> None:
    """``--scheduler``: ``local`` or ``tcp://HOST:PORT`` (ConfigError naming it otherwise)."""
    if address is not None:
        from ..execution.dask import check_address

        check_address(address)


def cli_scheduler(address: str | None) -> str | None:
    """The executor name of ``--scheduler``: one meaning in every command, ``local`` being a
    Dask LocalCluster (as ``fracctl robust --scheduler local``), no option local processes."""
    return "dask:local" if address == "local" else address
