"""The physics layer: models, integrators, controllers and the published reproductions.

numpy and scipy only: nothing here imports the lab, view or serve layers, viser, fastapi or
uvicorn (``tests/test_layering.py`` reads every import and fails otherwise).
"""
