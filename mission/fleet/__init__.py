"""The fleet: several robots and one operator station sharing a site over Zenoh (``docs/fleet.md``).

Messages (``messages``) and key expressions (``keys``) are plain Python; only ``transport`` imports zenoh, and
only when a fleet is used, so ``mission`` imports without the ``fleet`` extra installed.
"""
