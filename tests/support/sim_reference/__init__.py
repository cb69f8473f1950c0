"""The simulator's renderers as they were before they were made faster (commit c3fcd0a), frozen.

``tests/test_sim_render_equality.py`` renders through these and through ``hardware.sim`` on the same inputs and
asserts equal bytes; ``bench/render_speed.py`` times one against the other. Do not edit them to follow the
simulator: a change to what the simulator renders is a change of its output, and deserves its own test.
"""
