"""The `sumocfg` scenario family: the V2V controller on any SUMO scenario (a `.sumocfg`), with
SUMO's own traffic and pedestrians: docs/real-scenarios.md."""
