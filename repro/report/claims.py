"""The paper's claims as data (reports/claims.yaml), evaluated by one rule for every kind of check.

A claim has `id`, `source` (section), `quote` (the paper's words), optional `note`, and `checks`
(all must hold). A check names an `experiment`, a `metric` (a summary column; `fell` gives a fall
rate) and selections of runs: `where` (applies to both groups), `a`, and `b` or `value`; and its
margin, fixed in the file before the runs: `margin` (in the metric's units) or `margin_rel` (a
fraction of |mean(b)|), with `margin_reason` saying where the number comes from. A threshold check
(at_most / at_least) has no margin: its `value` is the boundary, and `margin_reason` says why that value.
A file-level `defaults:` block may give `margin` / `margin_rel` and `margin_reason` for the greater /
less checks that set none.

Selections map a column to a value (floats compared with a tolerance), a list (any of), or an
operator mapping {gt, ge, lt, le, eq, ne: x}.

The effect and its interval (repro.report.stats). For two groups, the effect is d = mean(a) − mean(b)
with a 95 % interval. Every controller sees the same randomized conditions per seed (common random
numbers), so the groups are paired: by `seed` and by every other sweep coordinate (`axis_*`) that takes
the same values in a and in b (the coordinates a and b differ in are the compared ones; runs of one seed
pooled over a compared coordinate, e.g. heights 0.26-0.30 m, are averaged per seed first). With at least
two pairs the interval is the paired t interval of the mean difference (n = pairs); otherwise Welch's t
interval (n = runs of each group). Rates (`fell`) use score intervals: Newcombe's paired interval when
the runs pair one to one, else Newcombe's hybrid interval. For a threshold, the effect is mean(a) with
its t interval (Wilson's for a rate).

One rule, three verdicts: **supported** when the interval lies entirely beyond the boundary on the claimed
side; **refuted** when it lies entirely on the other side; **inconclusive** when it straddles the boundary.

- greater (margin m >= 0): supported lo > +m; refuted hi < +m; else inconclusive. less: the mirror
  (boundary −m). A refutation says which: the opposite (hi < −m), equivalence within ±m (−m < lo), or an
  interval such as [−2m, +0.5m] that shows neither but excludes every effect of at least m, which is
  what the claim asserts (the claimed side has one boundary, +m).
- similar (band ±m): supported when the interval is inside [−m, +m]; refuted when it is entirely above +m
  or below −m; else inconclusive.
- at_most / at_least `value`: the interval of mean(a) entirely at or below / at or above `value` ->
  supported; entirely on the other side -> refuted; else inconclusive.

A group with no runs gives "no data" (with the command that makes the runs); a group whose runs all
lack the metric (a survivors-only metric where every run fell) gives "inconclusive" with that reason;
one value or one pair gives no interval and "inconclusive". A claim: any check no data -> no data; else
any refuted -> refuted; else all supported -> supported; else inconclusive.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from repro.report.stats import (
    NO_EFFECT, Effect, metric_values, newcombe_interval, newcombe_paired_interval, paired_interval, t_interval,
    welch_interval, wilson_interval,
)  # fmt: skip

SUPPORTED, REFUTED, INCONCLUSIVE, NO_DATA_VERDICT = "supported", "refuted", "inconclusive", "no data"
VERDICTS = (SUPPORTED, REFUTED, INCONCLUSIVE, NO_DATA_VERDICT)
KINDS = ("greater", "less", "similar", "at_most", "at_least")
DIFFERENCE_KINDS = ("greater", "less", "similar")
BINARY_METRICS = ("fell",)
CHECK_KEYS = {"experiment", "metric", "kind", "where", "a", "b", "value", "margin", "margin_rel", "margin_reason"}
DEFAULT_KEYS = {"margin", "margin_rel", "margin_reason"}
_RENAMED = {"abs_tol": "margin", "rel_tol": "margin_rel", "min_rel_effect": "margin_rel"}
_EPS = 1e-12
_OPS = {
    "gt": lambda c, x: c > x + 1e-9,
    "ge": lambda c, x: c >= x - 1e-9,
    "lt": lambda c, x: c < x - 1e-9,
    "le": lambda c, x: c <= x + 1e-9,
    "eq": lambda c, x: _eq(c, x),
    "ne": lambda c, x: ~_eq(c, x),
}


class ClaimError(ValueError):
    pass


@dataclass
class CheckResult:
    kind: str
    experiment: str
    metric: str
    a_label: str
    b_label: str  # the other group, or the threshold
    a: Effect  # mean of group a with its interval
    b: Effect | None  # None for thresholds
    effect: Effect | None  # a − b (paired or Welch), or mean(a) for a threshold; the verdict's interval
    margin: float | None  # resolved margin in the metric's units (None for thresholds)
    margin_label: str  # e.g. "5 % of |b| = 0.0157", "±0.5", "threshold 0.5"
    margin_reason: str
    verdict: str
    detail: str
    where_label: str = "all runs"

    @property
    def n_label(self) -> str:
        return self.effect.n_label() if self.effect is not None and self.effect.n else "–"


@dataclass
class ClaimResult:
    id: str
    source: str
    quote: str
    note: str
    verdict: str
    checks: list[CheckResult] = field(default_factory=list)


def load_claims(path: Path) -> list[dict[str, Any]]:
    data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    claims = data.get("claims") if isinstance(data, dict) else None
    if not isinstance(claims, list):
        raise ClaimError(f"{path}: expected a top-level `claims:` list")
    defaults = data.get("defaults") or {}
    if set(defaults) - DEFAULT_KEYS:
        bad = sorted(set(defaults) - DEFAULT_KEYS)
        raise ClaimError(f"{path}: unknown default(s) {bad}" + _renamed_hint(bad))
    ids = set()
    for c in claims:
        if isinstance(c, dict):
            for ch in c.get("checks") or []:
                if isinstance(ch, dict) and ch.get("kind") in ("greater", "less") and not ({"margin", "margin_rel"} & set(ch)):
                    for key, value in defaults.items():
                        ch.setdefault(key, value)
        _validate(c, path)
        if c["id"] in ids:
            raise ClaimError(f"{path}: claim id '{c['id']}' appears twice")
        ids.add(c["id"])
    return claims


def _renamed_hint(keys: list[str]) -> str:
    hints = [f"`{k}` is now `{_RENAMED[k]}`" for k in keys if k in _RENAMED]
    return f" ({'; '.join(hints)}, with a `margin_reason`)" if hints else ""


def _validate(c: Any, path: Path) -> None:
    if not isinstance(c, dict) or "id" not in c:
        raise ClaimError(f"{path}: every claim needs an `id`")
    where = f"{path}: claim {c['id']}"
    unknown = set(c) - {"id", "source", "quote", "note", "checks"}
    if unknown:
        raise ClaimError(f"{where}: unknown key(s) {sorted(unknown)}")
    checks = c.get("checks")
    if not isinstance(checks, list) or not checks:
        raise ClaimError(f"{where}: `checks` must be a non-empty list")
    for ch in checks:
        if not isinstance(ch, dict):
            raise ClaimError(f"{where}: every check must be a mapping")
        unknown = sorted(set(ch) - CHECK_KEYS)
        if unknown:
            raise ClaimError(f"{where}: unknown check key(s) {unknown}" + _renamed_hint(unknown))
        for key in ("experiment", "metric", "kind", "a"):
            if key not in ch:
                raise ClaimError(f"{where}: check needs `{key}`")
        kind = ch["kind"]
        if kind not in KINDS:
            raise ClaimError(f"{where}: kind '{kind}' is not one of {', '.join(KINDS)}")
        if kind in ("at_most", "at_least"):
            if "value" not in ch:
                raise ClaimError(f"{where}: {kind} needs `value`")
            if {"margin", "margin_rel"} & set(ch):
                raise ClaimError(f"{where}: {kind} has no margin: its `value` is the boundary")
        else:
            if "b" not in ch:
                raise ClaimError(f"{where}: {kind} needs `b`")
            if ("margin" in ch) == ("margin_rel" in ch):
                raise ClaimError(f"{where}: {kind} needs exactly one of `margin`, `margin_rel`")
            m = ch.get("margin", ch.get("margin_rel"))
            if not isinstance(m, (int, float)) or isinstance(m, bool) or not m >= 0:
                raise ClaimError(f"{where}: the margin must be a number >= 0 (got {m!r})")
        if not str(ch.get("margin_reason") or "").strip():
            raise ClaimError(f"{where}: check needs a `margin_reason` (why this margin or threshold)")


def _eq(col: pd.Series, x: Any) -> pd.Series:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return col == x
    num = pd.to_numeric(col, errors="coerce")
    return (num - x).abs() <= 1e-9


def select(df: pd.DataFrame, where: dict[str, Any] | None) -> tuple[pd.DataFrame, str | None]:
    """Rows matching every condition; the second value names a column that does not exist."""
    for col, cond in (where or {}).items():
        if col not in df.columns:
            return df.iloc[0:0], col
        c = df[col]
        if isinstance(cond, dict):
            mask = pd.Series(True, index=df.index)
            for op, x in cond.items():
                if op not in _OPS:
                    raise ClaimError(f"unknown operator '{op}' (known: {', '.join(_OPS)})")
                num = c if op in ("eq", "ne") else pd.to_numeric(c, errors="coerce")
                mask &= _OPS[op](num, x).fillna(False).astype(bool)
        elif isinstance(cond, list):
            mask = pd.Series(False, index=df.index)
            for x in cond:
                mask |= _eq(c, x)
        else:
            mask = _eq(c, cond)
        df = df[mask.to_numpy(dtype=bool)]
    return df, None


def label(where: dict[str, Any] | None) -> str:
    parts = []
    for k, v in (where or {}).items():
        if isinstance(v, dict):
            sym = {"gt": ">", "ge": "≥", "lt": "<", "le": "≤", "eq": "=", "ne": "≠"}
            parts.extend(f"{k} {sym.get(op, op)} {x}" for op, x in v.items())
        else:
            parts.append(f"{k}={v}")
    return ", ".join(parts) or "all runs"


# --- pairing by seed (common random numbers) ---


def _cell(x: Any) -> Any:
    if isinstance(x, (float, np.floating)):
        return "nan" if not math.isfinite(float(x)) else round(float(x), 9)
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    return str(x)


def pair_keys(a_df: pd.DataFrame, b_df: pd.DataFrame) -> list[str]:
    """The columns that pair a run of a with a run of b: `seed`, and every sweep coordinate (axis_*, but
    axis_seed) that takes the same set of values in both groups. [] when there is no `seed` column."""
    if "seed" not in a_df.columns or "seed" not in b_df.columns:
        return []
    keys = ["seed"]
    for col in sorted(c for c in a_df.columns if c.startswith("axis_") and c != "axis_seed" and c in b_df.columns):
        if set(map(_cell, a_df[col])) == set(map(_cell, b_df[col])):
            keys.append(col)
    return keys


@dataclass(frozen=True)
class Pairs:
    a: np.ndarray  # per key: mean of a's values
    b: np.ndarray
    one_to_one: bool  # every matched key held exactly one run on each side
    runs_used: int  # runs with a value whose key has a value on the other side too


def paired_values(a_df: pd.DataFrame, b_df: pd.DataFrame, metric: str) -> Pairs:
    """Per pairing key (pair_keys), the mean of a's and of b's metric values, for the keys where both
    groups have a value."""
    keys = pair_keys(a_df, b_df)
    if not keys:
        return Pairs(np.array([]), np.array([]), False, 0)

    def per_key(df: pd.DataFrame) -> dict[tuple, list[float]]:
        out: dict[tuple, list[float]] = {}
        vals = metric_values(df, metric)
        for key, v in zip(df[keys].itertuples(index=False, name=None), vals):
            out.setdefault(tuple(_cell(k) for k in key), []).append(float(v))
        return out

    ka, kb = per_key(a_df), per_key(b_df)
    xa, xb, one_to_one, used = [], [], True, 0
    for key in sorted(set(ka) & set(kb), key=str):
        va, vb = np.asarray(ka[key]), np.asarray(kb[key])
        one_to_one &= va.size == 1 and vb.size == 1
        va, vb = va[np.isfinite(va)], vb[np.isfinite(vb)]
        if va.size and vb.size:
            xa.append(float(va.mean()))
            xb.append(float(vb.mean()))
            used += va.size + vb.size
    return Pairs(np.asarray(xa), np.asarray(xb), one_to_one, used)


def is_binary(df: pd.DataFrame, metric: str) -> bool:
    return metric in BINARY_METRICS or (metric in df.columns and df[metric].dtype == bool)


def group_interval(df: pd.DataFrame, metric: str) -> Effect:
    v = metric_values(df, metric)
    return wilson_interval(v) if is_binary(df, metric) else t_interval(v)


def difference(a_df: pd.DataFrame, b_df: pd.DataFrame, metric: str) -> tuple[Effect, str]:
    """mean(a) − mean(b): paired by seed where at least two pairs exist, else unpaired (module docstring);
    with a note on how the runs were paired (pooled per seed; runs left out)."""
    binary = is_binary(a_df, metric) or is_binary(b_df, metric)
    p = paired_values(a_df, b_df, metric)
    va, vb = metric_values(a_df, metric), metric_values(b_df, metric)
    if p.a.size >= 2 and (not binary or p.one_to_one):
        e = newcombe_paired_interval(p.a, p.b) if binary else paired_interval(p.a, p.b)
        have = int(np.isfinite(va).sum() + np.isfinite(vb).sum())
        notes = [] if p.one_to_one else ["runs averaged per seed first"]
        if have > p.runs_used:
            notes.append(f"{have - p.runs_used} run(s) without a partner left out")
        return e, "; ".join(notes)
    return (newcombe_interval(va, vb) if binary else welch_interval(va, vb)), ""


# --- the rule ---


def verdict(kind: str, lo: float, hi: float, boundary: float) -> str:
    """The one rule: `boundary` is the margin m (greater / less / similar) or the threshold value."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return INCONCLUSIVE
    m = boundary
    tol = _EPS * max(1.0, abs(m))
    if kind == "greater":
        return SUPPORTED if lo > m + tol else REFUTED if hi < m - tol else INCONCLUSIVE
    if kind == "less":
        return SUPPORTED if hi < -m - tol else REFUTED if lo > -m + tol else INCONCLUSIVE
    if kind == "similar":
        if -m - tol <= lo and hi <= m + tol:
            return SUPPORTED
        return REFUTED if lo > m + tol or hi < -m - tol else INCONCLUSIVE
    if kind == "at_most":
        return SUPPORTED if hi <= m + tol else REFUTED if lo > m + tol else INCONCLUSIVE
    if kind == "at_least":
        return SUPPORTED if lo >= m - tol else REFUTED if hi < m - tol else INCONCLUSIVE
    raise ClaimError(f"kind '{kind}' is not one of {', '.join(KINDS)}")


def _why(kind: str, v: str, lo: float, hi: float, m: float) -> str:
    g = lambda x: f"{x:.3g}"  # noqa: E731
    if kind in ("at_most", "at_least"):
        side = {SUPPORTED: "entirely on the claimed side of", REFUTED: "entirely on the other side of",
                INCONCLUSIVE: "straddles"}[v]
        return f"interval {side} {g(m)}"
    if kind == "similar":
        return {SUPPORTED: f"interval inside ±{g(m)}", REFUTED: f"interval entirely outside ±{g(m)}",
                INCONCLUSIVE: f"interval straddles ±{g(m)}"}[v]
    sign = 1.0 if kind == "greater" else -1.0
    b = sign * m
    if v == SUPPORTED:
        return f"interval entirely beyond {b:+.3g} (the margin)"
    if v == INCONCLUSIVE:
        return f"interval straddles {b:+.3g} (the margin)"
    if (kind == "greater" and hi < -m) or (kind == "less" and lo > m):
        return f"the opposite holds: interval entirely beyond {-b:+.3g}"
    if -m < lo and hi < m:
        return f"equivalent within ±{g(m)}: the interval is inside the margin"
    return f"the effect is smaller than the margin: interval entirely short of {b:+.3g}"


def evaluate_check(ch: dict[str, Any], summaries: dict[str, pd.DataFrame], commands: dict[str, str]) -> CheckResult:
    exp, metric, kind = ch["experiment"], ch["metric"], ch["kind"]
    base = summaries.get(exp)
    common = ch.get("where") or {}
    a_where, b_where = {**common, **ch["a"]}, {**common, **(ch.get("b") or {})}
    threshold = kind in ("at_most", "at_least")
    a_label = label(ch["a"])
    b_label = f"{ch['value']}" if threshold else label(ch.get("b"))
    reason = " ".join(str(ch.get("margin_reason", "")).split())
    if threshold:
        margin_label = f"threshold {float(ch['value']):g}"
    elif "margin_rel" in ch:
        margin_label = f"{100 * float(ch['margin_rel']):g} % of |mean(b)|"
    else:
        margin_label = f"{'±' if kind == 'similar' else ''}{float(ch.get('margin', 0.0)):g}"
    result = CheckResult(kind, exp, metric, a_label, b_label, NO_EFFECT, None, None, None, margin_label, reason,
                         NO_DATA_VERDICT, "", label(common))
    if base is None or len(base) == 0:
        result.detail = f"no runs of `{exp}`; make them with `{commands.get(exp, f'repro run {exp}')}`"
        return result
    if metric not in base.columns:
        result.detail = f"`{exp}` has no column `{metric}`"
        return result
    a_df, bad = select(base, a_where)
    b_df, bad_b = (None, None) if threshold else select(base, b_where)
    bad = bad or bad_b
    if bad:
        result.detail = (f"`{exp}` has no column `{bad}` (the runs do not vary it); make them with "
                         f"`{commands.get(exp, f'repro run {exp}')}`")
        return result
    result.a = group_interval(a_df, metric)
    if result.a.n == 0:
        result.detail = f"no `{exp}` runs with {label(a_where)}"
        if len(a_df):
            result.verdict, result.detail = INCONCLUSIVE, _no_values(a_df, metric, "a")
        return result
    if threshold:
        x = float(ch["value"])
        e = result.effect = result.a
        if not e.has_ci:
            result.verdict, result.detail = INCONCLUSIVE, f"one run only (n={e.n}): no interval"
        else:
            result.verdict = verdict(kind, e.lo, e.hi, x)
            result.detail = f"{_why(kind, result.verdict, e.lo, e.hi, x)} ({e.method}, n = {e.n})"
        return result
    result.b = group_interval(b_df, metric)
    if result.b.n == 0:
        result.verdict, result.detail = NO_DATA_VERDICT, f"no `{exp}` runs with {label(b_where)}"
        if len(b_df):
            result.verdict, result.detail = INCONCLUSIVE, _no_values(b_df, metric, "b")
        return result
    if "margin_rel" in ch:
        m = float(ch["margin_rel"]) * abs(result.b.mean)
        result.margin_label = f"{100 * float(ch['margin_rel']):g} % of |mean(b)| = {m:.3g}"
    else:
        m = float(ch.get("margin", 0.0))
    result.margin = m
    d, how = difference(a_df, b_df, metric)
    result.effect = d
    if not d.has_ci:
        result.verdict = INCONCLUSIVE
        result.detail = (f"no interval ({d.n_label()}" + (")" if d.paired else
                         f"; {'fewer than two runs in a group' if min(d.n_a, d.n_b) < 2 else 'no pairs'})"))
        return result
    result.verdict = verdict(kind, d.lo, d.hi, m)
    result.detail = f"{_why(kind, result.verdict, d.lo, d.hi, m)} ({d.method}, {d.n_label()}" + (f"; {how})" if how else ")")
    return result


def _no_values(df: pd.DataFrame, metric: str, side: str) -> str:
    """Why a group with runs has no values: e.g. a survivors-only metric where every run fell."""
    falls = int(df.fell.astype(bool).sum()) if "fell" in df.columns else 0
    return f"{side}'s {len(df)} runs have no `{metric}` ({falls} of them fell; the metric is undefined for them)"


def combine(verdicts: list[str]) -> str:
    if any(v == NO_DATA_VERDICT for v in verdicts):
        return NO_DATA_VERDICT
    if any(v == REFUTED for v in verdicts):
        return REFUTED
    if all(v == SUPPORTED for v in verdicts):
        return SUPPORTED
    return INCONCLUSIVE


def evaluate_claims(
    claims: list[dict[str, Any]], summaries: dict[str, pd.DataFrame], commands: dict[str, str] | None = None
) -> list[ClaimResult]:
    out = []
    for c in claims:
        checks = [evaluate_check(ch, summaries, commands or {}) for ch in c["checks"]]
        out.append(ClaimResult(
            id=str(c["id"]), source=str(c.get("source", "")), quote=" ".join(str(c.get("quote", "")).split()),
            note=" ".join(str(c.get("note", "")).split()), verdict=combine([ch.verdict for ch in checks]),
            checks=checks,
        ))  # fmt: skip
    return out


# --- the headline claims conditional on foot width (issue 14, item 5) ---

HEADLINE_EXPERIMENT = "controller-comparison"
FOOT_EXPERIMENT = "foot-shape"
FOOT_AXIS = "axis_robot.foot.half_width"
FOOT_WIDTHS = (0.08, 0.12, 0.20)


def headline_claims(claims: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The claims with a check on the controller comparison."""
    return [c for c in claims if any(ch["experiment"] == HEADLINE_EXPERIMENT for ch in c["checks"])]


def retarget_to(claim: dict[str, Any], experiment: str, where: dict[str, Any]) -> dict[str, Any]:
    """A copy of a claim whose controller-comparison checks read another experiment's runs, narrowed by `where`."""
    c = copy.deepcopy(claim)
    for ch in c["checks"]:
        if ch["experiment"] == HEADLINE_EXPERIMENT:
            ch["experiment"] = experiment
            ch["where"] = {**(ch.get("where") or {}), **where}
    return c


def retarget(claim: dict[str, Any], width: float) -> dict[str, Any]:
    """A copy of a claim whose controller-comparison checks read the foot-shape runs at one half-width."""
    return retarget_to(claim, FOOT_EXPERIMENT, {FOOT_AXIS: float(width)})


def evaluate_by_foot(
    claims: list[dict[str, Any]], summaries: dict[str, pd.DataFrame], commands: dict[str, str] | None = None,
    widths: tuple[float, ...] = FOOT_WIDTHS,
) -> list[tuple[float, list[ClaimResult]]]:
    """The headline claims evaluated on the foot-shape runs, per foot half-width."""
    heads = headline_claims(claims)
    return [(w, evaluate_claims([retarget(c, w) for c in heads], summaries, commands)) for w in widths]


# --- the flat-ground headline claims under pushes (issue 14: "whether it holds ... under pushes") ---

PUSH_EXPERIMENT = "push-recovery"
PUSH_CASES: tuple[tuple[str, dict[str, Any]], ...] = tuple(
    (f"{d} {j} N s", {"axis_randomize.push.direction": d, "cond_push_impulse_ns": float(j)})
    for d in ("sagittal", "lateral") for j in (0, 40, 80)
)  # fmt: skip


def flat_headline_claims(claims: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Headline claims all of whose controller-comparison checks are on flat ground (push-recovery is flat)."""
    def flat(ch: dict[str, Any]) -> bool:
        return ch["experiment"] != HEADLINE_EXPERIMENT or (ch.get("where") or {}).get("terrain_kind") == "flat"

    return [c for c in headline_claims(claims) if all(flat(ch) for ch in c["checks"])]


def evaluate_under_pushes(
    claims: list[dict[str, Any]], summaries: dict[str, pd.DataFrame], commands: dict[str, str] | None = None,
    cases: tuple[tuple[str, dict[str, Any]], ...] = PUSH_CASES,
) -> list[tuple[str, list[ClaimResult]]]:
    """The flat-ground headline claims evaluated on the push-recovery runs, per push direction and impulse
    (10 s runs, one push at 5-6 s; statistics from 1 s, so the push is inside the window)."""
    heads = flat_headline_claims(claims)
    return [(label, evaluate_claims([retarget_to(c, PUSH_EXPERIMENT, where) for c in heads], summaries, commands))
            for label, where in cases]


def fmt_num(e: Effect | None, attr: str) -> float:
    return float("nan") if e is None else getattr(e, attr)


def check_row(ch: CheckResult) -> dict[str, Any]:
    e = ch.effect
    return {
        "experiment": ch.experiment, "where": ch.where_label, "metric": ch.metric, "kind": ch.kind,
        "a": ch.a_label, "b": ch.b_label,
        "a_mean": fmt_num(ch.a, "mean"), "a_lo": fmt_num(ch.a, "lo"), "a_hi": fmt_num(ch.a, "hi"), "a_n": ch.a.n,
        "b_mean": fmt_num(ch.b, "mean"), "b_lo": fmt_num(ch.b, "lo"), "b_hi": fmt_num(ch.b, "hi"),
        "b_n": ch.b.n if ch.b is not None else np.nan,
        "effect": "mean(a)" if ch.kind in ("at_most", "at_least") else "mean(a) - mean(b)",
        "effect_mean": fmt_num(e, "mean"), "effect_lo": fmt_num(e, "lo"), "effect_hi": fmt_num(e, "hi"),
        "interval": e.method if e is not None else "", "paired": bool(e.paired) if e is not None else False,
        "n": e.n if e is not None else 0, "n_label": ch.n_label,
        "margin": ch.margin if ch.margin is not None else math.nan, "margin_label": ch.margin_label,
        "margin_reason": ch.margin_reason, "check_verdict": ch.verdict, "detail": ch.detail,
    }  # fmt: skip


def claims_frame(results: list[ClaimResult]) -> pd.DataFrame:
    """One row per check (claims with several checks span several rows), for the CSV table."""
    rows = []
    for r in results:
        for i, ch in enumerate(r.checks):
            rows.append({"claim": r.id, "source": r.source, "claim_verdict": r.verdict, "check": i + 1,
                         **check_row(ch)})
    return pd.DataFrame(rows)


# --- the headline claims per simulator setting (issue 16: "is it the controller or the simulator?") ---

PHYSICS_EXPERIMENT = "physics-sensitivity"
REFERENCE = "reference"


def _same(col: pd.Series, value: Any) -> np.ndarray:
    """Rows whose axis value equals `value` (numbers to 1e-9; lists such as solref element by element)."""
    def eq(x: Any) -> bool:
        x = x.tolist() if hasattr(x, "tolist") else x
        if isinstance(x, str) and x.startswith("["):  # the summary table keeps list axes as their JSON text
            try:
                x = json.loads(x)
            except ValueError:
                pass
        if isinstance(value, (list, tuple)):
            return isinstance(x, (list, tuple)) and len(x) == len(value) and all(
                abs(float(a) - float(b)) <= 1e-9 for a, b in zip(x, value))
        if isinstance(value, (int, float)) and not isinstance(value, bool) and isinstance(x, (int, float)):
            return abs(float(x) - float(value)) <= 1e-9
        return x == value
    return np.array([eq(x) for x in col], dtype=bool)


def one_at_a_time_cases(df: pd.DataFrame, varied: dict[str, list[Any]], base: dict[str, Any]
                        ) -> list[tuple[str, pd.DataFrame]]:  # fmt: skip
    """The reference (every varied path at its base value), then each (path = value), as row subsets."""
    ref = np.ones(len(df), dtype=bool)
    for path in varied:
        col = f"axis_{path}"
        ref &= _same(df[col], base[path]) if col in df.columns else False
    out = [(REFERENCE, df[ref])]
    for path, values in varied.items():
        col = f"axis_{path}"
        for v in values:
            rows = _same(df[col], v) if col in df.columns else np.zeros(len(df), dtype=bool)
            out.append((f"{path.split('.')[-1]} {v}", df[rows]))
    return out


def evaluate_by_case(
    claims: list[dict[str, Any]], cases: list[tuple[str, pd.DataFrame]], summaries: dict[str, pd.DataFrame],
    commands: dict[str, str] | None = None, experiment: str = PHYSICS_EXPERIMENT,
) -> list[tuple[str, list[ClaimResult]]]:
    """The headline claims evaluated by the one rule on each case's runs (their controller-comparison checks
    read the case's rows of `experiment`; other checks read what they always read)."""
    out = []
    for name, rows in cases:
        key = f"{experiment}[{name}]"
        cmds = {**(commands or {}), key: (commands or {}).get(experiment, f"repro run {experiment}")}
        results = evaluate_claims([retarget_to(c, key, {}) for c in headline_claims(claims)], {**summaries, key: rows}, cmds)
        out.append((name, results))
    return out


ROBUST, SETTING_DEPENDENT, UNTESTABLE, INCOMPLETE = "robust", "setting-dependent", "untestable", "incomplete"


def robustness(by_case: list[tuple[str, list[ClaimResult]]], complete: dict[str, bool] | None = None) -> dict[str, str]:
    """Per claim, over the cases (the reference first):
    - incomplete: some case has no data for it, or lacks some of the reference's runs (`complete`);
    - untestable: no case decides it (inconclusive everywhere): nothing to be robust about;
    - robust: the same decided verdict (supported or refuted) in every case;
    - setting-dependent: otherwise (the verdict differs between cases)."""
    verdicts: dict[str, list[str]] = {}
    for _, results in by_case:
        for r in results:
            verdicts.setdefault(r.id, []).append(r.verdict)
    missing = complete is not None and not all(complete.values())
    out = {}
    for cid, vs in verdicts.items():
        if missing or NO_DATA_VERDICT in vs or len(vs) < len(by_case):
            out[cid] = INCOMPLETE
        elif set(vs) == {INCONCLUSIVE}:
            out[cid] = UNTESTABLE
        elif len(set(vs)) == 1:
            out[cid] = ROBUST
        else:
            out[cid] = SETTING_DEPENDENT
    return out


def case_completeness(cases: list[tuple[str, pd.DataFrame]], keys: tuple[str, ...] = ("controller", "terrain_kind", "seed")
                      ) -> dict[str, bool]:  # fmt: skip
    """Per case: does it hold every (controller, terrain, seed) the reference holds (usable runs only)?"""
    def runs(df: pd.DataFrame) -> set[tuple]:
        return set(map(tuple, df[list(keys)].astype(str).to_numpy())) if len(df) else set()

    ref = runs(cases[0][1]) if cases else set()
    return {name: bool(ref) and runs(df) >= ref for name, df in cases}
