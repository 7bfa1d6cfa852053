"""Monte Carlo campaigns: a campaign file's runs on dask.distributed, a tidy table, a report.

`load_campaign` reads a campaign file (``campaigns/examples/*.toml`` document every key);
`run_campaign` samples its runs deterministically, maps them in chunks over a cluster (a
`LocalCluster` by default) and writes one row per run as Parquet, resuming from what an earlier
call finished; `write_report` gives success rates with Wilson intervals, KPI distributions and
the inputs that drive failure. A campaign that cannot finish (its folder is another's, the cluster
is unreachable or lost its workers, a result failed its checks) raises `CampaignError`. An
`Engine` says what runs the runs (`SimulationEngine`: the whole run in one C call by default, or
the per-step simulator on the generated C or NumPy).

Examples
--------
>>> from twip.campaigns import EXAMPLES_DIR, load_campaign, run_campaign   # doctest: +SKIP
>>> campaign = load_campaign(EXAMPLES_DIR / "mass.toml")                    # doctest: +SKIP
>>> result = run_campaign(campaign, "build/campaigns/mass")                 # doctest: +SKIP
>>> result.table.num_rows                                                   # doctest: +SKIP
52
"""

from pathlib import Path

from .campaign_runner import SYNCHRONOUS, CampaignResult, run_campaign
from .engines import Engine, SimulationEngine, Simulator
from .errors import CampaignError
from .spec import Campaign, Spread, load_campaign

#: The shipped example campaigns.
EXAMPLES_DIR = Path(__file__).resolve().parent / "examples"
#: Imported at first use: the report's matplotlib and scipy.stats cost a worker process 2 s at each start.
_LAZY = {"wilson_interval": "campaign_report", "write_report": "campaign_report"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["EXAMPLES_DIR", "SYNCHRONOUS", "Campaign", "CampaignError", "CampaignResult", "Engine", "SimulationEngine",
           "Simulator", "Spread", "load_campaign", "run_campaign", "wilson_interval", "write_report"]
