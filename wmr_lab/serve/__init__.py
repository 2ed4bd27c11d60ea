"""The serve layer: viser servers and sessions per tab, the FastAPI app, API routes, the guard."""
