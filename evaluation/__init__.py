"""The evaluation layer: our method against the baselines, the paper's results (imports toolkit only)."""
