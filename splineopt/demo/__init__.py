"""The two demos: :mod:`.paper` (the paper's example with every engine, ``splineopt paper``) and
:mod:`.avoid` (obstacle avoidance, ``splineopt demo``), the latter split into scenes, report, figures and
the 3-D render.  Imported on demand (they load matplotlib and the geometry backends)."""
