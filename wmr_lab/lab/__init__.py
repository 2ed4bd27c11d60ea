"""The lab layer: the lesson contract, the registry, runs (sessions), checks, classroom, demos.

Imports the physics layer only; no viser, no fastapi.
"""
