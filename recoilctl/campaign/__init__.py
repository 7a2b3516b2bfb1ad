"""campaign: Monte Carlo campaigns -- worlds drawn from a study's spreads, flown in
batches, summarised -- and the main job's robustness check.
"""
