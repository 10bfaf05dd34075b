"""The benchmark behind `v2v-sim bench` (measure) and its crowded road (crowd)."""
