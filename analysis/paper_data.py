"""The paper's Table 2, kept as data (analysis/data/paper_table2.csv).

Transcribed from Zou et al.; the paper's first row reads "1" mph, which the text ("10 mph to
70 mph", "only at a vehicle speed of 10 mph") shows is 10 mph.
"""

from __future__ import annotations

from importlib.resources import files

import pandas as pd


def paper_table2() -> pd.DataFrame:
    """One row per speed (mph): detected time (s), first TTC (s) and collision (bool) per strategy."""
    with files("analysis").joinpath("data/paper_table2.csv").open() as handle:
        table = pd.read_csv(handle)
    for strategy in ("v2v", "no_v2v"):
        table[f"{strategy}_collision"] = table[f"{strategy}_collision"].eq("YES")
    return table
