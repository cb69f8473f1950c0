"""The respiration skill's development generator and its evaluation (``respiration_eval.py --dev``)."""
