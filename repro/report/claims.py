"""The paper's claims as data (reports/claims.yaml), evaluated by one generic rule set.

A claim has `id`, `source` (section), `quote` (the paper's words), optional `note`, and `checks`
(all must hold). A check names an `experiment`, a `metric` (a summary column; `fell` gives a fall
rate) and selections of runs: `where` (applies to both groups), `a`, and `b` or `value`.

Selections map a column to a value (floats compared with a tolerance), a list (any of), or an
operator mapping {gt, ge, lt, le, eq, ne: x}. Check kinds, each on means with 95 % bootstrap CIs:

- greater / less: a's CI entirely above / below b's -> supported; entirely on the wrong side ->
  not supported; CIs overlap -> inconclusive. With `min_rel_effect` (per check, or for all checks
  under the file's top-level `defaults:`), a separated difference smaller than that fraction of
  |mean(b)| is inconclusive: resolved, but too small to count as the claimed effect.
- similar: the CI of mean(a) - mean(b) inside [-tol, +tol] -> supported; entirely outside -> not
  supported; else inconclusive. tol = `abs_tol`, or `rel_tol` x |mean(b)|.
- at_most / at_least `value`: a's CI entirely on the claimed side (inclusive) -> supported; entirely
  on the other side -> not supported; else inconclusive.

A group with no runs gives "no data" (with the command that makes the runs); a group with one run
has no CI and gives "inconclusive". A claim: any check no data -> no data; else any not supported ->
not supported; else all supported -> supported; else inconclusive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from repro.report.stats import NO_DATA, Estimate, bootstrap_ci, bootstrap_diff, metric_values

SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE, NO_DATA_VERDICT = "supported", "not supported", "inconclusive", "no data"
KINDS = ("greater", "less", "similar", "at_most", "at_least")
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
    a: Estimate
    b: Estimate | None  # None for thresholds
    diff: Estimate | None  # similar only
    tolerance: float | None
    verdict: str
    detail: str
    where_label: str = "all runs"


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
    if set(defaults) - {"min_rel_effect"}:
        raise ClaimError(f"{path}: unknown default(s) {sorted(set(defaults) - {'min_rel_effect'})}")
    ids = set()
    for c in claims:
        _validate(c, path)
        for ch in c["checks"]:
            if ch["kind"] in ("greater", "less"):
                for key, value in defaults.items():
                    ch.setdefault(key, value)
        if c["id"] in ids:
            raise ClaimError(f"{path}: claim id '{c['id']}' appears twice")
        ids.add(c["id"])
    return claims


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
        unknown = set(ch) - {"experiment", "metric", "kind", "where", "a", "b", "value", "abs_tol", "rel_tol",
                             "min_rel_effect"}
        if unknown:
            raise ClaimError(f"{where}: unknown check key(s) {sorted(unknown)}")
        for key in ("experiment", "metric", "kind", "a"):
            if key not in ch:
                raise ClaimError(f"{where}: check needs `{key}`")
        if ch["kind"] not in KINDS:
            raise ClaimError(f"{where}: kind '{ch['kind']}' is not one of {', '.join(KINDS)}")
        if ch["kind"] in ("at_most", "at_least") and "value" not in ch:
            raise ClaimError(f"{where}: {ch['kind']} needs `value`")
        if ch["kind"] in ("greater", "less", "similar") and "b" not in ch:
            raise ClaimError(f"{where}: {ch['kind']} needs `b`")
        if ch["kind"] == "similar" and ("abs_tol" in ch) == ("rel_tol" in ch):
            raise ClaimError(f"{where}: similar needs exactly one of `abs_tol`, `rel_tol`")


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


def _side(a: Estimate, b: Estimate, kind: str) -> str:
    """greater/less verdict from CI separation."""
    if not (a.has_ci and b.has_ci):
        return INCONCLUSIVE
    above, below = a.lo > b.hi, a.hi < b.lo
    claimed, opposite = (above, below) if kind == "greater" else (below, above)
    return SUPPORTED if claimed else NOT_SUPPORTED if opposite else INCONCLUSIVE


def evaluate_check(ch: dict[str, Any], summaries: dict[str, pd.DataFrame], commands: dict[str, str]) -> CheckResult:
    exp, metric, kind = ch["experiment"], ch["metric"], ch["kind"]
    base = summaries.get(exp)
    common = ch.get("where") or {}
    a_where, b_where = {**common, **ch["a"]}, {**common, **(ch.get("b") or {})}
    a_label = label(ch["a"])
    b_label = label(ch.get("b")) if "b" in ch else f"{ch['value']}"
    result = CheckResult(kind, exp, metric, a_label, b_label, NO_DATA, None, None, None, NO_DATA_VERDICT, "",
                         label(common))
    if base is None or len(base) == 0:
        result.detail = f"no runs of `{exp}`; make them with `{commands.get(exp, f'repro run {exp}')}`"
        return result
    if metric not in base.columns:
        result.detail = f"`{exp}` has no column `{metric}`"
        return result
    a_df, bad = select(base, a_where)
    b_df, bad_b = select(base, b_where) if "b" in ch else (None, None)
    bad = bad or bad_b
    if bad:
        result.detail = (f"`{exp}` has no column `{bad}` (the runs do not vary it); make them with "
                         f"`{commands.get(exp, f'repro run {exp}')}`")
        return result
    va = metric_values(a_df, metric)
    result.a = bootstrap_ci(va)
    if result.a.n == 0:
        result.detail = f"no `{exp}` runs with {label(a_where)}"
        if len(a_df):
            result.verdict, result.detail = INCONCLUSIVE, _no_values(a_df, metric, "a")
        return result
    if kind in ("at_most", "at_least"):
        x = float(ch["value"])
        e = result.a
        if not e.has_ci:
            result.verdict, result.detail = INCONCLUSIVE, f"one run only (n={e.n}): no CI"
        else:
            ok = e.hi <= x + 1e-12 if kind == "at_most" else e.lo >= x - 1e-12
            wrong = e.lo > x + 1e-12 if kind == "at_most" else e.hi < x - 1e-12
            result.verdict = SUPPORTED if ok else NOT_SUPPORTED if wrong else INCONCLUSIVE
            result.detail = f"CI [{e.lo:.4g}, {e.hi:.4g}] vs {kind.replace('_', ' ')} {x:g}"
        return result
    vb = metric_values(b_df, metric)
    result.b = bootstrap_ci(vb)
    if result.b.n == 0:
        result.verdict, result.detail = NO_DATA_VERDICT, f"no `{exp}` runs with {label(b_where)}"
        if len(b_df):
            result.verdict, result.detail = INCONCLUSIVE, _no_values(b_df, metric, "b")
        return result
    if kind in ("greater", "less"):
        result.verdict = _side(result.a, result.b, kind)
        if not (result.a.has_ci and result.b.has_ci):
            result.detail = f"no CI (n = {result.a.n} vs {result.b.n})"
        else:
            rel = "above" if result.a.lo > result.b.hi else "below" if result.a.hi < result.b.lo else "overlap"
            result.detail = f"CIs {rel}" if rel == "overlap" else f"a's CI entirely {rel} b's"
            min_rel = ch.get("min_rel_effect")
            effect = abs(result.a.mean - result.b.mean) / max(abs(result.b.mean), 1e-12)
            if min_rel is not None and result.verdict == SUPPORTED and effect < float(min_rel):
                result.verdict = INCONCLUSIVE
                result.detail += f", but the difference ({100 * effect:.2g} % of b) is below the {100 * float(min_rel):g} % minimum effect"
        return result
    # similar
    d = bootstrap_diff(va, vb)
    tol = float(ch["abs_tol"]) if "abs_tol" in ch else float(ch["rel_tol"]) * abs(result.b.mean)
    result.diff, result.tolerance = d, tol
    if not d.has_ci:
        result.verdict, result.detail = INCONCLUSIVE, f"no CI (n = {result.a.n} vs {result.b.n})"
    else:
        inside = -tol <= d.lo and d.hi <= tol
        outside = d.lo > tol or d.hi < -tol
        result.verdict = SUPPORTED if inside else NOT_SUPPORTED if outside else INCONCLUSIVE
        result.detail = f"a − b = {d.mean:.3g} [{d.lo:.3g}, {d.hi:.3g}] vs ±{tol:.3g}"
    return result


def _no_values(df: pd.DataFrame, metric: str, side: str) -> str:
    """Why a group with runs has no values: e.g. a survivors-only metric where every run fell."""
    falls = int(df.fell.astype(bool).sum()) if "fell" in df.columns else 0
    return f"{side}'s {len(df)} runs have no `{metric}` ({falls} of them fell; the metric is undefined for them)"


def combine(verdicts: list[str]) -> str:
    if any(v == NO_DATA_VERDICT for v in verdicts):
        return NO_DATA_VERDICT
    if any(v == NOT_SUPPORTED for v in verdicts):
        return NOT_SUPPORTED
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


def claims_frame(results: list[ClaimResult]) -> pd.DataFrame:
    """One row per check (claims with several checks span several rows), for the CSV table."""
    rows = []
    for r in results:
        for i, ch in enumerate(r.checks):
            def num(e: Estimate | None, attr: str) -> float:
                return float("nan") if e is None else getattr(e, attr)

            rows.append({
                "claim": r.id, "source": r.source, "claim_verdict": r.verdict, "check": i + 1,
                "experiment": ch.experiment, "where": ch.where_label, "metric": ch.metric, "kind": ch.kind,
                "a": ch.a_label, "b": ch.b_label,
                "a_mean": num(ch.a, "mean"), "a_lo": num(ch.a, "lo"), "a_hi": num(ch.a, "hi"), "a_n": ch.a.n,
                "b_mean": num(ch.b, "mean"), "b_lo": num(ch.b, "lo"), "b_hi": num(ch.b, "hi"),
                "b_n": ch.b.n if ch.b is not None else np.nan,
                "diff_mean": num(ch.diff, "mean"), "diff_lo": num(ch.diff, "lo"), "diff_hi": num(ch.diff, "hi"),
                "tolerance": ch.tolerance if ch.tolerance is not None else math.nan,
                "check_verdict": ch.verdict, "detail": ch.detail,
            })  # fmt: skip
    return pd.DataFrame(rows)
