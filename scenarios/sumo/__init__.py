"""The SUMO boundary: the one adapter (every libsumo/TraCI call), the sumo-gui overlay, and the
scene as plain SUMO files."""
