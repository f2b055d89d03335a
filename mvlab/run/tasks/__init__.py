"""One module per task; each exposes ``run(cfg, ctx) -> dict`` (the task's summary figures)."""
