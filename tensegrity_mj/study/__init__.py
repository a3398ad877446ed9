"""Studies over many collisions: the paper's Monte Carlo comparison (tensegrity vs prop guard),
the scale study, and the resumable parallel sweep runner they run on.

- :mod:`.sweep`: executors (local process pool; pluggable) and the resumable JSONL runner.
- :mod:`.montecarlo`: directions, study frames, one wall case, the study and its summary.
- :mod:`.scale`: geometrically scaled specs and the ratio of max stresses against scale.
- :mod:`.figures`: Fig. 4-like sphere maps and the Fig. 5-like scale plot.
- :mod:`.cli`: ``tensegrity-mj study montecarlo`` and ``tensegrity-mj study scale``.
"""
