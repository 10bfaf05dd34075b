"""Random multilane traffic with pedestrians: its configuration and plan, run loop, measures,
summary, recheck and report sections."""
