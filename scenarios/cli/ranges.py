"""Lists of numbers as the command line takes them: 'start:stop:step' (inclusive) or 'a,b,c'."""

from __future__ import annotations

import math

from v2v_controller.validation import ConfigError


def parse_values(text: str, field: str, noun: str, unit: str, max_count: int) -> list[float]:
    """The numbers `text` lists: start:stop:step (inclusive; finite, start <= stop, step > 0, at most
    `max_count` of them, counted before they are listed) or a comma-separated list. ConfigError
    naming `field` otherwise (`noun` and `unit` word the reasons: 'speeds', 'mph')."""
    usage = f"must be start:stop:step or a comma-separated list of {unit}"
    try:
        parts = [float(p) for p in text.split(":")] if ":" in text else None
        listed = None if parts is not None else [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise ConfigError(field, text, usage) from None
    if parts is None:
        return listed or []
    if len(parts) != 3:
        raise ConfigError(field, text, usage)
    start, stop, step = parts
    if not all(math.isfinite(p) for p in parts) or step <= 0 or stop < start:
        raise ConfigError(field, text, "needs finite start <= stop and step > 0")
    count = math.floor((stop - start) / step + 1e-9) + 1
    if count > max_count:
        raise ConfigError(field, text, f"lists {count:,} {noun}, more than {max_count:,}")
    return [round(start + i * step, 9) for i in range(count)]
