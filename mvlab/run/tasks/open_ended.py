"""Open-ended evaluation: the simulated user teaches, asks and corrects (paper V-C).

Every interaction is one ``/interaction`` message; the recording flushes after each experiment,
so a killed run keeps every finished experiment. Experiment i uses seed ``seed + i``.
"""

from __future__ import annotations

from omegaconf import DictConfig

from mvlab.run.context import RunContext
from mvlab.run.recognition import agent_factory, features_of

EVENT_NS = 1_000_000  # logical time between interactions


def run(cfg: DictConfig, ctx: RunContext) -> dict:
    from mvlab.learn import ProtocolSettings, run_experiment, summarize

    source, pipeline, features = features_of(cfg, ctx)
    index = {view_id: i for i, (_, _, view_id) in enumerate(source.labels())}
    pool: dict[str, list[str]] = {}
    for category, _, view_id in source.labels():
        pool.setdefault(category, []).append(view_id)
    settings = ProtocolSettings(tau=cfg.protocol.tau, breakpoint=cfg.protocol.breakpoint,
                                teach_views=cfg.protocol.teach_views)
    make_agent = agent_factory(cfg)
    # where the asked clouds live, so `mvlab-rec rerun` can show the views (None: a PCD dataset)
    path = getattr(source, "path", None)
    views_source = None if path is None else str(path)
    clock = iter(range(0, 1 << 62, EVENT_NS))

    def emit(event: dict) -> None:
        ctx.recorder.log_event("Interaction", event, next(clock))

    results = []
    for i in range(cfg.experiments):
        ctx.recorder.log_event("Episode", {"episode": i, "event": "start", "seed": ctx.seed + i,
                                           "categories": len(pool), "views": len(index),
                                           "views_source": views_source}, next(clock))
        results.append(run_experiment(make_agent(), pool, ctx.seed + i, settings, i, emit,
                                      features=lambda view_id: features[index[view_id]]))
        ctx.recorder.boundary()
    summary = summarize(results)
    summary.update(dataset=source.key, categories=len(pool), views=len(index),
                   skipped_views=source.skipped_views, representation=pipeline.settings)
    return summary
