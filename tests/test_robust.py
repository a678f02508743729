"""Monte-Carlo machinery: uncertainty tables, executor-independent sampling, statistics,
streaming to DIR, resume and bad input (with an injected closed-form model; the compiled
simulator is exercised in test_robust_sim.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _standins import STUDY_NOMINAL, study_closed_form

from fracctl._support.io import read_jsonl
from fracctl.errors import ConfigError
from fracctl.execution import Batch, CallableEvaluator, run_batch
from fracctl.problem._uncertainty import as_uncertainty
from fracctl.robustness import (
    FunctionModel,
    SerialExecutor,
    Uncertainty,
    robust,
    sample_parameters,
    summarize,
)
from fracctl.robustness.study import default_batch_size, make_batches

NOMINAL = STUDY_NOMINAL
KNOWN = tuple(NOMINAL)
closed_form = study_closed_form


def model():
    return FunctionModel("closed-form", NOMINAL, closed_form)


# ------------------------------------------------------------------------------ uncertainty
def test_uncertainty_table_defaults_and_overrides():
    unc = Uncertainty.from_dict(
        {"percent": 5, "R": {"percent": 20}, "phi": {"distribution": "range", "low": 0,
                                                     "high": 0.5}},
        KNOWN,
    )
    assert unc.names == KNOWN  # canonical (plant) order
    assert unc["R"].percent == 20 and unc["k_b"].percent == 5 and unc["m"].percent == 5
    assert (unc["phi"].low, unc["phi"].high) == (0.0, 0.5)
    again = Uncertainty.from_dict(unc.to_dict(), KNOWN)
    assert again == unc
    only = Uncertainty.from_dict({"parameters": ["k_b"], "R": {"percent": 3}}, KNOWN)
    assert only.names == ("R", "k_b")  # a per-parameter table adds it to the list
    assert as_uncertainty(7.5, KNOWN) == Uncertainty.uniform(7.5, KNOWN)
    # the table's distribution and percent are the defaults of every listed parameter
    scen = Uncertainty.from_dict({"distribution": "normal", "parameters": ["R", "m"],
                                  "m": {"percent": 5}}, KNOWN)
    assert scen.names == ("R", "m")
    assert (scen["R"].distribution, scen["R"].percent, scen["m"].percent) == ("normal", 10, 5)
    assert scen["m"].distribution == "normal"


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"percent": 100}, r"uncertainty \(percent\) must be in \[0, 100\); got 100"),
        ({"percent": -1}, r"must be in \[0, 100\); got -1"),
        ({"R": {"percent": 150}}, r"uncertainty.R \(percent\) must be in \[0, 100\); got 150"),
        ({"Rr": {"percent": 5}}, r"unknown uncertain parameter 'Rr'"),
        ({"parameters": ["R", "mass"]}, r"unknown uncertain parameter 'mass'"),
        ({"R": {"distribution": "cauchy"}}, r"uncertainty.R.distribution must be one of"),
        ({"distribution": "cauchy"}, r"uncertainty.distribution must be one of"),
        ({"R": {"distribution": "normal", "percent": 40}}, r"3 \* percent < 100"),
        ({"phi": {"distribution": "range", "low": 1}}, r"needs both low and high"),
        ({"phi": {"distribution": "range", "low": 1, "high": 0}}, r"low must be <= high"),
        ({"R": {"pct": 5}}, r"unknown key uncertainty.R.pct"),
        ({"R": 5}, r"uncertainty.R must be a table"),
        ({"saturation_threshold": 1.5}, r"saturation_threshold must be in \[0, 1\)"),
        ({"relative": {"R": 0.1}}, r"uncertainty.relative \(fractions per parameter\) is not"),
        ({"phi": {"low": 0, "high": 1}}, r"uncertainty.phi: low / high are the bounds of"),
        (5, r"uncertainty must be a table; got 5"),
    ],
)
def test_uncertainty_bad_input(table, match):
    with pytest.raises(ConfigError, match=match):
        Uncertainty.from_dict(table, KNOWN)


# ------------------------------------------------------------------------------- sampling
def test_samples_depend_on_seed_and_index_only():
    unc = Uncertainty.uniform(10, KNOWN)
    nom = model().nominal()
    forward = [sample_parameters(unc, nom, 7, i) for i in range(20)]
    backward = [sample_parameters(unc, nom, 7, i) for i in reversed(range(20))][::-1]
    for a, b in zip(forward, backward, strict=True):
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    other_seed = sample_parameters(unc, nom, 8, 3)
    assert not np.array_equal(other_seed["R"], forward[3]["R"])
    # widening R's spread and dropping m leaves the k_b draws untouched
    unc2 = Uncertainty.from_dict({"parameters": ["R", "k_b"], "R": {"percent": 40}}, KNOWN)
    s2 = sample_parameters(unc2, nom, 7, 3)
    np.testing.assert_array_equal(s2["k_b"], forward[3]["k_b"])
    # same uniform variate, four times the spread
    np.testing.assert_allclose(s2["R"] / 1.6 - 1, 4 * (forward[3]["R"] / 1.6 - 1), rtol=1e-12)
    assert "m" not in s2


@pytest.mark.slow
def test_uniform_and_truncated_normal_moments():
    n = 4000
    unc = Uncertainty.from_dict(
        {"parameters": ["R", "k_b", "phi"], "k_b": {"distribution": "normal", "percent": 10},
         "phi": {"distribution": "range", "low": 0.2, "high": 0.6}},
        KNOWN,
    )
    nom = model().nominal()
    draws = [sample_parameters(unc, nom, 11, i) for i in range(n)]
    u = np.array([d["R"] for d in draws]).ravel() / 1.6 - 1
    z = np.array([d["k_b"] for d in draws]).ravel() / 0.26 - 1
    phi = np.array([d["phi"] for d in draws]).ravel()
    assert u.min() >= -0.1 and u.max() <= 0.1
    # uniform on [-a, a]: mean 0, variance a^2 / 3
    assert abs(u.mean()) < 4 * 0.1 / math.sqrt(3 * u.size)
    assert u.var() == pytest.approx(0.01 / 3, rel=0.06)
    # normal truncated at +-3 sd: variance sd^2 (1 - 2*3*phi(3) / (2*Phi(3) - 1))
    pdf3 = math.exp(-4.5) / math.sqrt(2 * math.pi)
    mass = math.erf(3 / math.sqrt(2))
    assert np.abs(z).max() <= 0.3 + 1e-15
    assert z.var() == pytest.approx(0.01 * (1 - 6 * pdf3 / mass), rel=0.06)
    # absolute range: uniform on [0.2, 0.6], mean 0.4, variance 0.4^2 / 12
    assert phi.min() >= 0.2 and phi.max() <= 0.6
    assert phi.mean() == pytest.approx(0.4, abs=4 * 0.4 / math.sqrt(12 * phi.size))
    assert phi.var() == pytest.approx(0.16 / 12, rel=0.06)


# ----------------------------------------------------------------------------- batches
def test_run_batch_isolates_failing_samples():
    spec = CallableEvaluator(closed_form)
    params = [
        {"R": np.array([1.6, 1.6]), "k_b": np.array([0.26, 0.26])},
        {"R": np.array([1.9, 1.6]), "k_b": np.array([0.26, 0.26])},  # raises
        {"R": np.array([1.6, 1.4]), "k_b": np.array([0.26, 0.26])},  # diverges
    ]
    recs = run_batch(spec, Batch(0, (4, 5, 6), tuple(params)))
    assert [r["index"] for r in recs] == [4, 5, 6]
    assert [r["status"] for r in recs] == ["ok", "failed", "diverged"]
    assert recs[0]["metrics"]["err"] == pytest.approx(2.0, abs=1e-15)  # sum(kb/kb0) = 2
    assert "ValueError: R[0] = 1.9000 out of the model's range" == recs[1]["error"]


def test_batching_covers_every_index_once():
    idx = list(range(3, 103))
    batches = make_batches(idx, [{}] * len(idx), default_batch_size(len(idx), 2))
    # ceil(100 / 8) = 13 rounded up to the 8 lanes of the widest batch kernel
    assert default_batch_size(100, 2) == 16 and default_batch_size(10_000, 2) == 64
    assert default_batch_size(3, 2) == 3  # never more than the samples
    assert sorted(i for b in batches for i in b.indices) == idx
    assert max(len(b) for b in batches) == 16


# --------------------------------------------------------------------------- statistics
@pytest.mark.slow
def test_study_statistics_match_an_independent_count(tmp_path):
    unc = Uncertainty.from_dict(
        {"parameters": ["R", "k_b"], "percent": 10, "chatter_threshold": 0.05}, KNOWN
    )
    res = robust(model(), unc, samples=60, seed=3, executor=SerialExecutor(), out=tmp_path / "s")
    nom = model().nominal()
    # independent re-derivation of every outcome from the sampled parameters
    ok, div, fail, chat, sat = [], [], [], [], []
    for i in range(60):
        p = sample_parameters(unc, nom, 3, i)
        r = p["R"] / 1.6
        if r[0] > 1.08:
            fail.append(i)
            continue
        if r[1] < 0.92:
            div.append(i)
        else:
            ok.append((i, float(np.sum((r - 1) ** 2) + np.sum(p["k_b"] / 0.26))))
        if np.max(1 - r) > 0.05:
            chat.append(i)
        if p["k_b"][0] / 0.26 - 1 > 0.01:
            sat.append(i)
    s = res.summary
    assert s["counts"]["ok"] == len(ok) and s["counts"]["diverged"] == len(div)
    assert [f["index"] for f in s["failed"]] == fail and fail and div
    assert s["chattering_indices"] == chat and s["saturated_indices"] == sat
    completed = 60 - len(fail)
    assert res.fractions["diverged"] == pytest.approx(len(div) / completed)
    assert res.fractions["chattering"] == pytest.approx(len(chat) / completed)
    assert res.fractions["failed"] == pytest.approx(len(fail) / 60)
    vals = np.array([v for _, v in ok])
    m = res.metrics["err"]
    assert m["mean"] == pytest.approx(vals.mean(), rel=1e-12)
    assert m["q95"] == pytest.approx(np.quantile(vals, 0.95), rel=1e-12)
    worst_i = ok[int(np.argmax(vals))][0]
    assert m["worst_index"] == worst_i and m["worst"] == pytest.approx(vals.max(), rel=1e-12)
    np.testing.assert_allclose(m["worst_parameters"]["R"], sample_parameters(unc, nom, 3,
                                                                             worst_i)["R"])
    # every sample is accounted for, failures with their message
    assert [r["index"] for r in res.records] == list(range(60))
    assert all("out of the model's range" in f["error"] for f in s["failed"])
    # files: one line per sample, summary identical to the returned one
    lines = read_jsonl(tmp_path / "s" / "samples.jsonl")
    assert sorted(r["index"] for r in lines) == list(range(60))
    saved = json.loads((tmp_path / "s" / "robust.json").read_text())
    assert saved["summary"]["counts"] == s["counts"]
    assert (tmp_path / "s" / "summary.md").read_text().startswith("# Robustness study")
    assert (tmp_path / "s" / "metrics_hist.png").stat().st_size > 1000
    fig = res.plot("hist")  # one panel per metric of the model
    assert [ax.get_title() for ax in fig.axes] == ["err", "chatter", "saturated_fraction_ss"]


def test_summary_counts_missing_samples():
    unc = Uncertainty.uniform(10, ("R",))
    recs = [{"index": 0, "status": "ok", "metrics": {"x": 1.0}, "parameters": {}},
            {"index": 2, "status": "ok", "metrics": {"x": 3.0}, "parameters": {}}]
    s = summarize(recs, unc, samples=3)
    assert s["missing"] == [1] and s["metrics"]["x"]["mean"] == 2.0
    assert s["metrics"]["x"]["std"] == pytest.approx(math.sqrt(2.0))


# -------------------------------------------------------------------------------- resume
@pytest.mark.slow
def test_resume_runs_only_missing_and_failed_samples(tmp_path):
    out = tmp_path / "study"
    unc = Uncertainty.from_dict({"parameters": ["R", "k_b"]}, KNOWN)
    full = robust(model(), unc, samples=40, seed=5, executor="serial", out=tmp_path / "full",
                  figures=False)
    robust(model(), unc, samples=40, seed=5, executor="serial", out=out, figures=False)
    lines = (out / "samples.jsonl").read_text().splitlines()
    # simulate an interruption: keep 15 lines and a torn 16th
    (out / "samples.jsonl").write_text("\n".join(lines[:15]) + "\n" + lines[15][:20])
    (out / "robust.json").unlink()
    kept = {json.loads(x)["index"] for x in lines[:15]}
    failed_kept = {json.loads(x)["index"] for x in lines[:15] if '"failed"' in x}
    res = robust(model(), unc, samples=40, seed=5, executor="serial", resume=out,
                 figures=False)
    assert res.timings["simulated"] == 40 - len(kept) + len(failed_kept)
    assert res.records == full.records
    assert res.summary == full.summary
    # raising the sample count on resume extends the study with identical first samples
    more = robust(model(), unc, samples=50, seed=5, executor="serial", resume=out,
                  figures=False)
    assert more.timings["simulated"] == 10 + len(full.failed)
    assert more.records[:40] == full.records


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"samples": 0}, r"samples must be a positive integer; got 0"),
        ({"samples": -3}, r"samples must be a positive integer; got -3"),
        ({"samples": 2.5}, r"samples must be a positive integer; got 2.5"),
        ({"seed": -1}, r"seed must be a non-negative integer; got -1"),
        ({"uncertainty": 100.0}, r"must be in \[0, 100\); got 100"),
        ({"uncertainty": {"bogus": {"percent": 1}}}, r"unknown uncertain parameter 'bogus'"),
        ({"executor": "tcp://nohost"}, r"scheduler must be 'local' or tcp://HOST:PORT"),
        ({"executor": "threads"}, r"executor must be 'local', 'serial'"),
        ({"batch_size": 0}, r"batch_size must be a positive integer; got 0"),
    ],
)
def test_bad_input_leaves_no_directory(tmp_path, kwargs, match):
    out = tmp_path / "never"
    args = {"samples": 4, "seed": 0, "executor": "serial", **kwargs}
    with pytest.raises(ConfigError, match=match):
        robust(model(), out=out, **args)
    assert not out.exists()


def test_existing_study_is_not_overwritten_and_resume_checks_it(tmp_path):
    out = tmp_path / "s"
    robust(model(), 10, samples=3, seed=0, executor="serial", out=out, figures=False)
    before = (out / "samples.jsonl").read_text()
    with pytest.raises(ConfigError, match=r"already holds a robust study; use --resume"):
        robust(model(), 10, samples=3, seed=0, executor="serial", out=out)
    with pytest.raises(ConfigError, match=r"seed differs from the study's"):
        robust(model(), 10, samples=3, seed=1, executor="serial", resume=out)
    with pytest.raises(ConfigError, match=r"samples must be >= the study's 3; got 2"):
        robust(model(), 10, samples=2, seed=0, executor="serial", resume=out)
    with pytest.raises(ConfigError, match=r"no study.json there"):
        robust(model(), 10, samples=3, executor="serial", resume=tmp_path / "x")
    assert (out / "samples.jsonl").read_text() == before


@pytest.mark.slow
def test_report_figures_have_titles_and_units(tmp_path):
    from fracctl.fjedr._plotting import figure_problems
    from fracctl.robustness.report import box_figure, hist_figure, sensitivity_figure

    unc = Uncertainty.from_dict({"parameters": ["R", "k_b"], "percent": 10}, KNOWN)
    res = robust(model(), unc, samples=12, seed=1, executor=SerialExecutor(), out=tmp_path / "s")
    for fig in (hist_figure(res), box_figure(res), sensitivity_figure(res, "err")):
        assert figure_problems(fig) == []
    # phi's nominal value is 0: +-10 % of it never varies, so it gets no sensitivity panel
    flat = Uncertainty.from_dict({"parameters": ["R", "phi"], "percent": 10}, KNOWN)
    res = robust(model(), flat, samples=6, seed=1, executor=SerialExecutor())
    assert [ax.get_title() for ax in sensitivity_figure(res, "err").axes] == ["R"]
    from fracctl.robustness.report import FIGURES

    drawn = {f.stem for f in (tmp_path / "s").glob("*.png")}
    assert drawn and drawn <= set(FIGURES)  # every figure written is one of the listed names


def test_resume_takes_the_directory_like_tune(tmp_path):
    unc = Uncertainty.from_dict({"parameters": ["R", "k_b"], "percent": 10}, KNOWN)
    first = robust(model(), unc, samples=6, seed=3, executor=SerialExecutor(), out=tmp_path,
                   figures=False)
    more = robust(model(), unc, samples=8, seed=3, executor=SerialExecutor(), resume=tmp_path,
                  figures=False)
    failed = [r["index"] for r in first.records if r["status"] == "failed"]
    assert more.timings["simulated"] == 2 + len(failed)  # the new and the failed samples
    assert [r for r in more.records[:6] if r["index"] not in failed] == [
        r for r in first.records if r["index"] not in failed]
    with pytest.raises(ConfigError, match="either out=DIR or resume=DIR"):
        robust(model(), unc, samples=8, seed=3, executor="serial", out=tmp_path / "x",
               resume=tmp_path)


def test_resume_true_with_out_still_works_and_warns(tmp_path):
    unc = Uncertainty.from_dict({"parameters": ["R", "k_b"], "percent": 10}, KNOWN)
    first = robust(model(), unc, samples=5, seed=2, executor="serial", out=tmp_path,
                   figures=False)
    with pytest.warns(DeprecationWarning, match=r"resume=True, out=DIR\) is deprecated"):
        again = robust(model(), unc, samples=5, seed=2, executor="serial", out=tmp_path,
                       resume=True, figures=False)
    assert again.timings["simulated"] == len(first.failed)  # only the failed ones re-run
    assert again.summary == first.summary
