"""Set C: a LiDAR scene generator written apart from the project's renderers, for people detection.

Nothing here was derived from ``hardware.sim`` or the detector's internals: its own sensor model
(32-128 beams, uniform or gradient beam spacing, tilt, noise growing with range, dropouts, mixed pixels),
its own bodies (ellipsoid segments with clothing bulk, backpacks, helmets, hi-vis strips), its own
look-alikes and clutter, and its own materials. It exists so the detector can be measured on scenes it
was never fitted or tuned on; the frozen manifest (``frozen.py``) makes sure it stays that way.
Version 1 of the generator renders set C as frozen; version 2 (set D) rests every object and person on
the terrain under it (``resting.py``; ``contact.py`` measures how far each version floats or sinks them).
"""
