"""campaign: Monte Carlo campaigns -- the plan and its worlds drawn from a study's spreads,
flown in batches into a records file, summarised -- a campaign's folder, and the main job's
robustness check.
"""

from recoilctl.campaign.campaign_plan import (Plan, campaign_scenario, distributions_of,
                                              model_of, plan, plan_of, planned_timing)
from recoilctl.campaign.campaign_worlds import start_state, world
from recoilctl.campaign.campaign_flights import run_task, sample_metrics
from recoilctl.campaign.campaign_batches import (BATCH, batches, fly_in_memory, fly_tasks,
                                                 read_records, run)
from recoilctl.campaign.campaign_summary import EXIT_TOL_DEG, METRICS, failures, summary, worst
from recoilctl.campaign.robustness import Robustness, assess, flyable, flown_scenario
from recoilctl.campaign.campaign_folder import RECORDS, SUMMARY, CampaignResult, fly

__all__ = ["BATCH", "EXIT_TOL_DEG", "METRICS", "RECORDS", "SUMMARY", "CampaignResult", "Plan",
           "Robustness", "assess", "batches", "campaign_scenario", "distributions_of",
           "failures", "flown_scenario", "fly", "fly_in_memory", "fly_tasks", "flyable",
           "model_of", "plan", "plan_of", "planned_timing", "read_records", "run", "run_task",
           "sample_metrics", "start_state", "summary", "world", "worst"]
