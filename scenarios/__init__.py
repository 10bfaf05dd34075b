"""Scenarios on SUMO: the paper's case study, the SUMO adapter, the runner, sweeps and the CLI."""
