"""Sweeps: their definitions (spec), the engine that runs, stores and resumes them, the rechecks of
stored records, the report of many sweep folders and replays of stored runs."""
