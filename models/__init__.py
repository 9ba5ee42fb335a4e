"""Bundled robot and obstacle models (installed as ``splineopt._models_data``).

Reach them through :func:`splineopt.models.robot` and :func:`splineopt.models.obstacle`.
"""
