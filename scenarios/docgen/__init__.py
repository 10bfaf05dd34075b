"""Documents generated from the code: docs/configuration.md from the configuration's dataclasses
(`python -m scenarios.docgen.configuration`) and each family's measures table
(`python -m scenarios.docgen.measures`); tests keep them current."""
