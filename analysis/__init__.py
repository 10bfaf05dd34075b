"""Results as data: per-run summaries, the paper's Table 2, result files and every plot."""
