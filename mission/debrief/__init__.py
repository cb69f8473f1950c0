"""``triage debrief``: one self-contained HTML page of a run, drawn from its journal and its report file.

``evidence`` and ``record`` run during a mission (they cut and journal what the page shows); ``model`` reads a
journal back, ``plots`` draws it with matplotlib (imported only by the command) and ``page`` writes the HTML.
"""
