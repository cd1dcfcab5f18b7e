"""A campaign's summary: rates and metric intervals per controller and case, and ECDF figures.

For every controller and case (a setpoint, or a scenario): the runs, the failures (rows with status
``"error"``), and over the runs that ended ok the rate of surfacing and of settling in
the 2 % band, each with its Wilson 95 % interval; and for each metric of :data:`REPORTED`
the median and the central 95 % interval of its distribution over the drifters (the
2.5 % and 97.5 % quantiles). Quantiles are order statistics (NumPy's ``inverted_cdf``,
no interpolation), so a run that never settled (``inf``) counts as the slowest, never as
a number; an interval from fewer than 40 runs is the range of the runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from drifter.campaign.store import Store
from drifter.io import atomic_write, read_toml, write_rows_csv
from drifter.report import format_value, markdown_table, save_figure

__all__ = ["REPORTED", "campaign_report", "metric_rows", "rate_rows"]

REPORTED = ("settling_2pct_s", "settling_5pct_s", "overshoot_pct", "rmse_m", "steady_p95_m",
            "starts_per_h", "energy_j")
Z95 = 1.959963984540054  # the 97.5 % quantile of the standard normal


def campaign_report(folder: str | Path, out: str | Path | None = None) -> list[Path]:
    """Write ``rates.csv``, ``metrics.csv``, ``report.md`` and ``ecdf_<metric>.png`` for the
    campaign in ``folder`` into ``out`` (default ``folder/report``); return the files."""
    folder = Path(folder)
    out = Path(out) if out is not None else folder / "report"
    columns = _columns(Store(folder).read())
    order = read_toml(folder / "spec.toml")["campaign"]
    cases = [*order["setpoints"], *order.get("scenarios", [])]
    groups = [(c, case) for c in order["controllers"] for case in cases
              if np.any((columns["controller"] == c) & _case(columns, case))]
    rates, metrics = rate_rows(columns, groups), metric_rows(columns, groups)
    files = [write_rows_csv(out / "rates.csv", rates), write_rows_csv(out / "metrics.csv", metrics)]
    files.append(atomic_write(out / "report.md", _markdown(folder, rates, metrics, columns)))
    files += [_ecdf_figure(columns, groups, name, out / f"ecdf_{name}.png") for name in REPORTED]
    return files


Case = float | str  # a setpoint [m] or a scenario's name


def _case(columns: dict[str, np.ndarray], case: Case) -> np.ndarray:
    """The rows of a case: a dive to the setpoint ``case``, or the scenario named ``case``."""
    if isinstance(case, str):
        return columns["scenario"] == case
    return (columns["setpoint"] == case) & (columns["scenario"] == "")


def _label(case: Case) -> str:
    return case if isinstance(case, str) else f"r = {case:g} m"


def _keys(case: Case) -> dict[str, Any]:
    """A case as a row's ``setpoint`` [m] (NaN for a scenario) and ``scenario`` ("" for a dive)."""
    return {"setpoint": math.nan, "scenario": case} if isinstance(case, str) else {"setpoint": case,
                                                                                   "scenario": ""}


def _case_of(row: dict[str, Any]) -> Case:
    return row["scenario"] or row["setpoint"]


def rate_rows(columns: dict[str, np.ndarray], groups: Sequence[tuple[str, Case]]) -> list[dict[str, Any]]:
    """One row per group: runs, failures, surfacing and settling rates with Wilson 95 % intervals."""
    rows = []
    for controller, case in groups:
        mask = (columns["controller"] == controller) & _case(columns, case)
        ok = mask & (columns["status"] == "ok")
        n, n_ok = int(mask.sum()), int(ok.sum())
        row: dict[str, Any] = {"controller": controller, **_keys(case), "runs": n,
                               "failed": n - n_ok, "failure_rate": (n - n_ok) / n}
        for name, hits in (("surfaced", columns["surfaced"][ok] == 1.0),
                           ("settled_2pct", np.isfinite(columns["settling_2pct_s"][ok]))):
            lo, hi = wilson(int(hits.sum()), n_ok)
            row.update({f"{name}_rate": hits.mean() if n_ok else math.nan, f"{name}_lo": lo,
                        f"{name}_hi": hi})
        rows.append(row)
    return rows


def metric_rows(columns: dict[str, np.ndarray], groups: Sequence[tuple[str, Case]]) -> list[dict[str, Any]]:
    """One row per group and metric of :data:`REPORTED`: median and 2.5 % / 97.5 % quantiles
    (over the runs where the metric is defined: a scenario run has no settling time)."""
    rows = []
    for controller, case in groups:
        ok = (columns["controller"] == controller) & _case(columns, case) & (columns["status"] == "ok")
        for name in REPORTED:
            values = columns[name][ok]
            values = values[~np.isnan(values)]
            q = (np.quantile(values, [0.5, 0.025, 0.975], method="inverted_cdf") if values.size
                 else [math.nan] * 3)
            rows.append({"controller": controller, **_keys(case), "metric": name,
                         "n": int(values.size), "median": float(q[0]), "p2_5": float(q[1]),
                         "p97_5": float(q[2])})
    return rows


def wilson(hits: int, n: int) -> tuple[float, float]:
    """Wilson score 95 % interval of a rate of ``hits`` in ``n`` trials (NaN for none)."""
    if n == 0:
        return math.nan, math.nan
    p = hits / n
    centre = (p + Z95**2 / (2 * n)) / (1 + Z95**2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / (1 + Z95**2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _columns(table: Any) -> dict[str, np.ndarray]:
    names = ["controller", "setpoint", "status", "message", *REPORTED, "surfaced"]
    out = {"scenario": np.array(table.column("scenario").to_pylist() if "scenario" in table.column_names
                                else [""] * table.num_rows, dtype=object)}
    for name in names:
        column = table.column(name)
        if name in ("controller", "status", "message"):
            out[name] = np.array(column.to_pylist(), dtype=object)
        else:  # nulls (the metrics of failed runs) as NaN
            out[name] = np.array([math.nan if v is None else float(v) for v in column.to_pylist()])
    return out


def _interval(rows: list[dict[str, Any]], controller: str, case: Case, metric: str) -> str:
    row = next(r for r in rows if (r["controller"], _case_of(r), r["metric"]) == (controller, case, metric))
    return f"{format_value(row['median'])} [{format_value(row['p2_5'])}, {format_value(row['p97_5'])}]"


def _markdown(folder: Path, rates: list[dict[str, Any]], metrics: list[dict[str, Any]],
              columns: dict[str, np.ndarray]) -> str:
    rate_table = [{"controller": r["controller"], "case": _label(_case_of(r)), "runs": r["runs"],
                   "failed": r["failed"],
                   "surfaced": f"{format_value(r['surfaced_rate'], 3)} [{format_value(r['surfaced_lo'], 3)}, "
                               f"{format_value(r['surfaced_hi'], 3)}]",
                   "settled 2 %": f"{format_value(r['settled_2pct_rate'], 3)} "
                                  f"[{format_value(r['settled_2pct_lo'], 3)}, "
                                  f"{format_value(r['settled_2pct_hi'], 3)}]"} for r in rates]
    metric_table = [{"controller": r["controller"], "case": _label(_case_of(r)),
                     **{m: _interval(metrics, r["controller"], _case_of(r), m) for m in REPORTED}}
                    for r in rates]
    parts = [f"# Campaign {folder}\n",
             "## Rates\n", "Rates over the runs that ended ok, with Wilson 95 % intervals.\n",
             markdown_table(rate_table),
             "\n## Metrics\n", "Median [2.5 %, 97.5 %] over the drifters of each case (order statistics; "
             "inf: not settled within the run).\n", markdown_table(metric_table)]
    failed = columns["message"][columns["status"] == "error"]
    if failed.size:
        messages, counts = np.unique(failed, return_counts=True)
        top = sorted(zip(counts, messages, strict=True), reverse=True)[:10]
        parts += ["\n## Failures\n", markdown_table([{"runs": int(c), "error": m} for c, m in top])]
    return "\n".join(parts) + "\n"


def _ecdf_figure(columns: dict[str, np.ndarray], groups: Sequence[tuple[str, Case]], metric: str,
                 path: Path) -> Path:
    """The ECDF of ``metric`` per controller, one panel per case (a curve below 1 at its right
    end: the rest of the runs are at inf, undefined or failed; the legend counts the finite values)."""
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(case for _, case in groups))
    fig, axes = plt.subplots(1, len(cases), figsize=(4 * len(cases), 3.4), squeeze=False,
                             sharey=True)
    for ax, case in zip(axes[0], cases, strict=True):
        for controller in dict.fromkeys(c for c, k in groups if k == case):
            mask = (columns["controller"] == controller) & _case(columns, case)
            values = np.sort(columns[metric][mask & (columns["status"] == "ok")])
            finite = values[np.isfinite(values)]
            label = f"{controller} ({finite.size}/{int(mask.sum())})"
            if finite.size:  # from 0 at the first value up to the share of runs with a finite value
                ax.step(np.r_[finite[0], finite], np.r_[0, np.arange(1, finite.size + 1)] / mask.sum(),
                        where="post", label=label)
            else:
                ax.plot([], [], label=label)
        ax.set_title(_label(case))
        ax.set_xlabel(metric)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fraction of runs")
    axes[0][0].set_ylim(0, 1.02)
    axes[0][0].legend(fontsize="small")
    fig.tight_layout()
    return save_figure(fig, path)
