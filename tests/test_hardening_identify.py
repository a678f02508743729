"""Hardening table, identify family: records and templates that cannot be identified - a
missing column, NaN samples, time that goes back, too few samples, an input that never
changes, an output that never moves, a template that does not parse or names a parameter
twice, bounds that exclude the start, a fit that does not converge (exit 1, its best point
written whole), a file over the input size limit. One line, exit 2, nothing written."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _hardening import Case, assert_clean, params

from fracctl._support.io import MAX_INPUT_BYTES


def _csv(name: str = "d.csv", n: int = 200, *, nan_rows=(), time=None, u=None, y=None,
         index: bool = True):
    """A first-order step test: y = 2 (1 - exp(-(t - 1) / 3)) after a unit step at t = 1."""

    def setup(tmp):
        t = np.linspace(0.0, 20.0, n) if time is None else np.asarray(time, float)
        uu = np.where(t >= 1.0, 1.0, 0.0) if u is None else np.asarray(u, float)
        yy = np.where(t >= 1.0, 2 * (1 - np.exp(-(t - 1.0) / 3.0)), 0.0) if y is None else \
            np.asarray(y, float)
        yy = yy + 1e-3 * np.random.default_rng(0).standard_normal(t.size)
        for k in nan_rows:
            yy[k] = np.nan
        lines = [(",t,u,y" if index else "t,u,y")]
        for i in range(t.size):
            cells = [f"{t[i]:.10g}", f"{uu[i]:.10g}", "" if np.isnan(yy[i]) else f"{yy[i]:.10g}"]
            lines.append(",".join(([str(i)] if index else []) + cells))
        (tmp / name).write_text("\n".join(lines) + "\n")

    return setup


def _run(*extra, data="d.csv"):
    return ("identify", f"{{tmp}}/{data}", "--time", "t", "--input", "u", "--output", "y",
            "--out", "{tmp}/o", "--no-figures", *extra)


def _says(*words: str):
    def check(res, tmp):
        for w in words:
            if w not in res.err:
                return f"the message does not say {w!r}: {res.err.strip()!r}"
        if (tmp / "o").exists() and any((tmp / "o").iterdir()):
            return f"files written: {sorted(p.name for p in (tmp / 'o').iterdir())}"
        return None

    return check


def _text_file(name: str, text: str):
    def setup(tmp):
        (tmp / name).write_text(text)

    return setup


def _text(text: str):
    return _text_file("d.csv", text)


def _huge(tmp):
    with open(tmp / "d.csv", "wb") as fh:  # a sparse file: instant, no disk used
        fh.write(b",t,u,y\n")
        fh.truncate(MAX_INPUT_BYTES + 10)


def _not_converged(res, tmp):
    path = tmp / "o" / "identification.json"
    if not path.exists():
        return "the best point was not written"
    d = json.loads(path.read_text())
    if d["converged"] is not False or "did not converge" not in res.err:
        return f"converged={d['converged']!r}, stderr {res.err.strip()!r}"
    return None


_T_BACK = np.linspace(0.0, 20.0, 200)
_T_BACK[50] = _T_BACK[48]

CASES = [
    Case("missing-column", _run("--output", "temperature"), setup=_csv(),
         check=_says("'temperature'", "'t', 'u', 'y'")),
    Case("misspelt-column-npz", ("identify", "{tmp}/d.npz", "--time", "time", "--input", "u",
                                 "--output", "y", "--out", "{tmp}/o"),
         setup=lambda tmp: np.savez(tmp / "d.npz", t=np.arange(3.0), u=np.ones(3),
                                    y=np.ones(3)),
         check=_says("'time'", "'t', 'u', 'y'")),
    Case("nan-samples", _run(), setup=_csv(nan_rows=(10, 11, 150)),
         check=_says("3 row(s)", "11, 12, 151", "--dropna")),
    Case("nan-samples-dropna", _run("--dropna", "--model", "fopdt"),
         setup=_csv(nan_rows=(10, 11, 150)), codes=(0,)),
    Case("time-goes-back", _run(), setup=_csv(time=_T_BACK), check=_says("increase strictly",
                                                                       "sample 51")),
    Case("too-few-samples", _run("--model", "fo1"), setup=_csv(n=30),
         check=_says("30 samples", "40")),
    Case("input-never-changes", _run(), setup=_csv(u=np.ones(200)),
         check=_says("never changes", "--input-baseline")),
    Case("output-never-moves", _run("--input-baseline", "0"),
         setup=_text("t,u,y\n" + "".join(f"{k},{int(k >= 5)},5\n" for k in range(200))),
         check=_says("never moves")),
    Case("template-does-not-parse", _run("--model", "K/(a s^ + 1)", "--free", "K,a"),
         setup=_csv(), check=_says("does not parse")),
    Case("template-unknown-name", _run("--model", "fo3"), setup=_csv(),
         check=_says("fo3", "fopdt, fo1, fo2")),
    Case("free-names-twice", _run("--model", "K/(a s + 1)", "--free", "K,a,K"), setup=_csv(),
         check=_says("twice")),
    Case("free-name-not-in-template", _run("--model", "K/(a s + 1)", "--free", "K,a,L"),
         setup=_csv(), check=_says("'L'")),
    Case("template-name-not-free", _run("--model", "K/(a s + 1) exp(-L s)", "--free", "K,a"),
         setup=_csv(), check=_says("'L'", "--free")),
    Case("bounds-exclude-start", _run("--model", "K/(a s + 1)", "--free", "K,a=1:2",
                                      "--start", "a=5"), setup=_csv(),
         check=_says("a = 5", "[1, 2]")),
    Case("bounds-reversed", _run("--model", "K/(a s + 1)", "--free", "K,a=2:1"), setup=_csv(),
         check=_says("LO < HI")),
    Case("split-out-of-range", _run("--split", "1.5"), setup=_csv(), check=_says("split")),
    Case("start-malformed", _run("--model", "fo1", "--start", "alpha"), setup=_csv(),
         check=_says("NAME=VALUE")),
    Case("not-a-number-cell", _run(), setup=_text("t,u,y\n0,0,0\n1,1,abc\n"),
         check=_says("line 3", "'abc'")),
    Case("file-over-the-limit", _run(), setup=_huge, check=_says("larger than the limit"),
         max_s=2.0),
    Case("too-many-samples", ("identify", "{tmp}/d.npz", "--time", "t", "--input", "u",
                              "--output", "y", "--out", "{tmp}/o"),
         setup=lambda tmp: np.savez(tmp / "d.npz", t=np.arange(300_000.0),
                                    u=np.arange(300_000.0) % 2, y=np.arange(300_000.0) % 3),
         check=_says("300000 samples", "decimate"), max_s=2.0),
    Case("missing-file", _run(data="nope.csv"), check=_says("cannot read")),
    Case("frequency-without-phase", ("identify", "{tmp}/d.csv", "--frequency", "t",
                                     "--magnitude", "y", "--out", "{tmp}/o"),
         setup=_csv(), check=_says("--phase")),
    Case("frequency-with-time-options", ("identify", "{tmp}/d.csv", "--frequency", "t",
                                         "--magnitude", "y", "--phase", "u", "--split", "0.5",
                                         "--bootstrap", "5", "--out", "{tmp}/o"),
         setup=_csv(), check=_says("--split", "--bootstrap", "frequency response")),
    Case("no-columns-named", ("identify", "{tmp}/d.csv", "--out", "{tmp}/o"), setup=_csv(),
         check=_says("--time", "--input", "--output")),
    Case("from-fit-needs-a-model-file", ("tune", "--plant", "1/(s+1)", "--plant-uncertainty",
                                         "from-fit", "--out", "{tmp}/o"),
         check=_says("from-fit", "model.toml")),
    Case("from-fit-without-uncertainty", ("tune", "--plant", "{tmp}/m.toml",
                                          "--plant-uncertainty", "from-fit", "--out", "{tmp}/o"),
         setup=_text_file("m.toml", '[plant]\ntransfer_function = "1/(s+1)"\n'),
         check=_says("[uncertainty]")),
    Case("max-evaluations-zero", _run("--model", "fo1", "--max-evaluations", "0"),
         setup=_csv(), check=_says("max_evaluations", "positive integer")),
    Case("fit-does-not-converge", _run("--model", "fo1", "--max-evaluations", "2"),
         setup=_csv(), codes=(1,), check=_not_converged),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)
