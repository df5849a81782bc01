"""Monte Carlo and grid campaigns over truth plants and controller choices (docs/robustness.md).

:mod:`.spec` reads a campaign file, :mod:`.runs` runs one closed loop of it in
the generated C, :mod:`.store` streams the results to Parquet (resumable),
:mod:`.backends` runs the batches locally or on a Dask cluster, and
:mod:`.summary` scores them. ``hydrosmc campaign``: hydrosmc/commands/campaign.py.
"""
from .backends import CampaignRun, run_campaign
from .spec import PARAMETERS, CampaignError, CampaignSpec, load_campaign, parse_campaign

__all__ = ["PARAMETERS", "CampaignError", "CampaignRun", "CampaignSpec", "load_campaign",
           "parse_campaign", "run_campaign"]
