"""``drifter reproduce``: the paper's Sec. IV in one command, beside the paper and the physical limit.

Writes a report folder: ``report.md`` (the caveats, a verdict per claim with its rule,
the settings, tables, figures), every number as CSV/JSON, the parameters and options as
TOML, the software versions. The folder appears whole or not at all
(:mod:`~drifter.experiments.reproduce.folder`). The work is deterministic; the dives run
on all cores; compute times are measured last, alone. ``docs/reproduce.md`` describes the
report and every rule.

Modules: :mod:`.config` (what runs), :mod:`.stages` (the computations), :mod:`.claims`
(the verdicts, rules in :mod:`.claims_settling` and :mod:`.claims_steady`, vocabulary in
:mod:`.verdicts`), :mod:`.tables`, :mod:`.figures`, :mod:`.markdown` (writing the folder).
"""

from __future__ import annotations

import time
from pathlib import Path

from drifter.experiments.reproduce.claims import judge
from drifter.experiments.reproduce.config import ReproduceConfig
from drifter.experiments.reproduce.figures import make_figures
from drifter.experiments.reproduce.folder import staged_folder
from drifter.experiments.reproduce.markdown import compute_summary, write_data, write_markdown
from drifter.experiments.reproduce.stages import run_stages
from drifter.params import DrifterParams
from drifter.progress import Progress, report

__all__ = ["ReproduceConfig", "reproduce"]


def reproduce(
    out: str | Path,
    config: ReproduceConfig | None = None,
    params: DrifterParams | None = None,
    progress: Progress | None = None,
) -> Path:
    """Run the validation and write the report folder ``out``; return the path of ``report.md``.

    Parameters
    ----------
    out : path
        Report folder. An existing one is replaced only once the new report is complete;
        a folder holding other files (no ``report.md``) is refused.
    config : ReproduceConfig, optional
        What to run (default: the full validation).
    params : DrifterParams, optional
        The drifter, for every stage (default: the paper's).
    progress : Progress, optional
        Told of the work done, stage by stage.
    """
    config = config or ReproduceConfig()
    params = params or DrifterParams()
    start = time.perf_counter()
    with staged_folder(out) as folder:
        run = run_stages(config, params, progress)
        report(progress, "figures", 0, None)
        figures = make_figures(folder / "figures", run)
        verdicts = judge(run.rows, run.limits, compute_summary(run.compute), config.protocol.duration)
        wall = time.perf_counter() - start
        write_data(folder, run, verdicts, wall)
        write_markdown(folder, run, verdicts, figures, wall)
    return Path(out).absolute() / "report.md"
