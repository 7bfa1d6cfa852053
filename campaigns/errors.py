"""The one error a campaign stops with when it cannot finish (not bad input: that is `ParamsError`)."""

from __future__ import annotations


class CampaignError(Exception):
    """A campaign that could not finish, said in one line: its folder is another campaign's, the cluster
    is unreachable, refused us or lost every worker, or a worker's results failed their checks.

    Whatever finished is kept in the shards (a rerun resumes from them); ``runs.parquet`` is not
    rewritten. ``twip campaign`` prints the message as one line and exits with status 1.
    """
