"""Parameter studies beyond the paper, each a :class:`Study` run by :func:`dosctl.sweep`.

One module per study, over one description of a study (:mod:`dosctl.studies.study`: a point
function, its default grid and its summary):

* :mod:`~dosctl.studies.regimes` — (a) where the optimal IID attack sits in the region (lower
  bound, upper bound, interior; label ``eq24``), :data:`regime_study`;
* :mod:`~dosctl.studies.memory` — (b) what memory (Section VI) gains over the best IID attack
  on the paper system, in the paper's model, the exact expectation and the closed loop,
  :data:`memory_gain_study` (alias :data:`memory_study`);
* :mod:`~dosctl.studies.random_plants` — (c) the same question on random plants,
  :data:`random_plant_study`;
* :mod:`~dosctl.studies.detection` — (d) detection-aware attacks under an alarm budget,
  :data:`detection_study`;
* :mod:`~dosctl.studies.fit` — (e) the paper's unknown parameters: which setting of a
  documented family comes closest to its twelve terminal costs, under each reading of the
  detection constraint, :data:`fit_study` (then :func:`fit_residuals`);
* :mod:`~dosctl.studies.defender` — (e) the defender's frontier: monitors calibrated to a common
  false-alarm rate, the worst attack against each under an alarm budget, the recommended
  monitor, :data:`defender_study`;
* :mod:`~dosctl.studies.jamming` — (f) the energy-limited jammer: its certified worst schedule
  against its budget, whether one consecutive block is optimal, and the paper's IID attacker
  at the same expected number of lost packets, :data:`jamming_study`; against each monitor of
  ``dosctl defend`` under an alarm budget, :func:`jamming_monitor_table`;
* the one seeded random-plant generator is :mod:`dosctl.model.random_systems` (core).

Every point function is module level (picklable for process and dask executors), takes plain
values and returns a flat ``dict`` of plain values: one tidy row of a sweep. Every study is
called as ``study(executor=None, grid=None, *, progress=False, out=None, seed=0)`` and returns
the tidy DataFrame; the ``summarise_*`` functions reduce it to small tables. Every study
accepts any :class:`concurrent.futures.Executor`; the full ``regime_study()`` (1,000 points)
takes seconds to minutes (``benchmarks/bench_sweep.py``).

The tests check every claim of the study modules: the points against direct computation, the
regime rules on random designs, and a two-process sweep against the serial one. Notebook
``notebooks/09_sweeps_beyond_the_paper.ipynb`` shows the results.
"""

from __future__ import annotations

from ..attacks.exact import exact_attack_quadratic
from ._common import study_system as _paper  # _paper(): the paper system, cached
from .defender import (
    ALL_MONITORS,
    CLI_MONITORS,
    DEFAULT_BUDGET,
    MONITOR_FAMILIES,
    PAPER_MONITOR,
    defence_game_table,
    defender_grid,
    defender_point,
    defender_study,
    frontier_summary,
    frontier_table,
    make_monitor,
    monitor_label,
    plot_frontier,
    recommend_monitor,
)
from .detection import detection_grid, detection_point, detection_study
from .fit import (
    FIT_READINGS,
    best_fit,
    fit_grid,
    fit_point,
    fit_residuals,
    fit_study,
    fitted_costs,
    mean_path_schedule,
    open_loop_schedule,
    receding_check,
    summarise_fit,
)
from .jamming import (
    iid_equivalent_count,
    jamming_grid,
    jamming_monitor_table,
    jamming_point,
    jamming_study,
    summarise_jamming,
)
from .memory import (
    MEMORY_PAYS_RTOL,
    memory_gain_grid,
    memory_gain_point,
    memory_gain_study,
    memory_study,
    summarise_memory_gain,
)
from .random_plants import (
    random_plant,
    random_plant_grid,
    random_plant_point,
    random_plant_study,
    random_plant_sweep_point,
    summarise_random_plants,
)
from .regimes import (
    REGIMES,
    _regime_design,
    classify_regime,
    regime_grid,
    regime_map,
    regime_point,
    regime_study,
    summarise_regimes,
)
from .study import Grid, Study, run_study

__all__ = [
    "ALL_MONITORS",
    "CLI_MONITORS",
    "DEFAULT_BUDGET",
    "FIT_READINGS",
    "MEMORY_PAYS_RTOL",
    "MONITOR_FAMILIES",
    "PAPER_MONITOR",
    "REGIMES",
    "Grid",
    "Study",
    "best_fit",
    "classify_regime",
    "defence_game_table",
    "defender_grid",
    "defender_point",
    "defender_study",
    "detection_grid",
    "detection_point",
    "detection_study",
    "exact_attack_quadratic",
    "fit_grid",
    "fit_point",
    "fit_residuals",
    "fit_study",
    "fitted_costs",
    "frontier_summary",
    "frontier_table",
    "iid_equivalent_count",
    "jamming_grid",
    "jamming_monitor_table",
    "jamming_point",
    "jamming_study",
    "make_monitor",
    "mean_path_schedule",
    "memory_gain_grid",
    "memory_gain_point",
    "memory_gain_study",
    "memory_study",
    "monitor_label",
    "open_loop_schedule",
    "plot_frontier",
    "random_plant",
    "random_plant_grid",
    "random_plant_point",
    "random_plant_study",
    "random_plant_sweep_point",
    "receding_check",
    "recommend_monitor",
    "regime_grid",
    "regime_map",
    "regime_point",
    "regime_study",
    "run_study",
    "summarise_fit",
    "summarise_jamming",
    "summarise_memory_gain",
    "summarise_random_plants",
    "summarise_regimes",
]

# ``_paper`` and ``_regime_design`` stay reachable here: benchmarks/bench_sweep.py clears their
# caches to time cold starts.
_CACHES = (_paper, _regime_design)
