"""The pure core: sensing, the V2V channel, TTC and braking on immutable world snapshots.

Nothing in this package imports libsumo: every function works on plain data, so it is unit-tested
in milliseconds and any simulator backend is an adapter around it.
"""
