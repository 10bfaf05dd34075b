"""The registry of V2V channel models: `v2v.model` -> the class (or factory) that builds a run's
channel. A new model is one class and one entry (register_channel_model).

It sits above the models it lists (v2v_controller.channel's abstract link, its_g5_channel's
ITS-G5), so no import goes round: the models and their configuration (ChannelConfig) know no
registry.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from v2v_controller.channel import Channel, ChannelConfig, V2VChannel
from v2v_controller.its_g5_channel import ItsG5Channel
from v2v_controller.validation import require_choice

ChannelModel = Callable[[ChannelConfig, np.random.Generator], Channel]
"""Builds a run's channel from its configuration and the run's generator (from which it spawns its
own streams, before the sensors draw: see CoSimulation)."""

CHANNEL_MODELS: dict[str, ChannelModel] = {
    "abstract": V2VChannel,
    "its_g5": ItsG5Channel,
}
"""v2v.model -> its channel model; a new model is one class and one entry (register_channel_model)."""


def register_channel_model(name: str, model: ChannelModel) -> ChannelModel:
    """Add a channel model (a plug-in's, or a test's); ValueError if the name is taken."""
    if name in CHANNEL_MODELS:
        raise ValueError(f"channel model {name!r} is already registered")
    CHANNEL_MODELS[name] = model
    return model


def check_model(name: str, field: str = "v2v.model") -> ChannelModel:
    """The model registered as `name`; ConfigError naming `field` if none is."""
    return CHANNEL_MODELS[require_choice(field, name, CHANNEL_MODELS)]


def make_channel(config: ChannelConfig, rng: np.random.Generator) -> Channel:
    """The run's channel, by its model's registry entry."""
    return check_model(config.model)(config, rng)
