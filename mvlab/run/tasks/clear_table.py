"""clear_table: teach, recognise, ask when unsure, grasp and sort (``mvlab.episodes.clear_table``).

Which instances (object_set=synthetic, the procedural library of seed ``dataset.seed``): the
turntable dataset and grasp_data both use instances [0, n) of every category, n =
``dataset.instances_per_category``; the table gets instances [n, n + HELD_OUT_INSTANCES),
which neither sees, and the user teaches with ``task.teach_views`` random turntable views of
the dataset's instances of the same category. A directory of URDF folders (e.g. YCB) has one
object per category (its folder name): the user teaches with turntable views of that same
object, rendered here, as no other instance exists.

Randomness of round r: the objects from ``rng(r, 0)``, the scene seed ``rng(r, 1)``, the taught
views ``rng(r, 2)``, the camera noise of decision k ``rng(r, 3, k)``, the grasp method's
generator ``rng(r, 4, k)``. ``source=replay source.path=SESSION.mcap`` reads the rounds of a
recorded session instead of simulating them: same teaching, recognition on the recorded clouds,
grasp decisions on the world rebuilt at each recorded state, outcomes as recorded.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from mvlab.run.context import RunContext
from mvlab.run.recognition import dataset_source, pipeline_of

HELD_OUT_INSTANCES = 4  # library instances per category kept for the table
SCENE_REDRAWS = 5  # object draws tried when a layout does not fit
TURNTABLE_ELEVATIONS_DEG = (30.0, 45.0, 60.0)  # URDF folder sets: views the user teaches with
TURNTABLE_AZIMUTHS = 12


def table_objects(cfg: DictConfig, ctx: RunContext, categories: list[str],
                  rng: np.random.Generator) -> list:
    """task.objects held-out specs of ``task.categories`` categories drawn from ``categories``
    (round-robin over them, distinct instances). With ``task.fit_gripper`` only instances the
    gripper can hold (``mvlab.sim.library.fit``) are drawn, and only categories that have enough
    of them."""
    from mvlab.sim.library import build_instance

    t = cfg.task
    if not 1 <= t.categories <= len(categories):
        raise ValueError(f"task.categories={t.categories}: choose 1..{len(categories)} "
                         "(the dataset's categories)")
    per_category = -(-t.objects // t.categories)
    if t.objects < t.categories or per_category > HELD_OUT_INSTANCES:
        raise ValueError(f"task.objects={t.objects} with task.categories={t.categories}: need "
                         f"categories <= objects <= {HELD_OUT_INSTANCES} x categories")
    first, seed = int(cfg.dataset.instances_per_category), int(cfg.dataset.seed)
    if t.fit_gripper:
        draws = fitting_draws(categories, first, seed, float(cfg.sim.gripper.stroke_m),
                              t.categories, per_category, rng)
    else:
        chosen = [categories[i] for i in rng.choice(len(categories), t.categories,
                                                    replace=False)]
        draws = {c: rng.choice(HELD_OUT_INSTANCES, per_category, replace=False).tolist()
                 for c in chosen}
    chosen, picks = list(draws), {c: iter(v) for c, v in draws.items()}
    return [build_instance(c, first + next(picks[c]), seed, ctx.cache_dir / "objects")
            for c in (chosen[i % len(chosen)] for i in range(t.objects))]


def fitting_draws(categories: list[str], first: int, seed: int, stroke_m: float, count: int,
                  per_category: int, rng: np.random.Generator) -> dict[str, list[int]]:
    """``count`` categories (in a random order) with ``per_category`` held-out instance offsets
    each, among the instances the gripper can hold; categories with too few are passed over."""
    from mvlab.sim.library.fit import Fit, instance_fit

    draws: dict[str, list[int]] = {}
    for i in rng.permutation(len(categories)):
        category = categories[i]
        fitting = [k for k in range(HELD_OUT_INSTANCES)
                   if instance_fit(category, first + k, seed, stroke_m) == Fit.OK]
        if len(fitting) >= per_category:
            draws[category] = rng.choice(fitting, per_category, replace=False).tolist()
            if len(draws) == count:
                return draws
    raise ValueError(f"task.fit_gripper: only {len(draws)} categories have {per_category} "
                     f"held-out instances a {stroke_m} m stroke can hold, task.categories="
                     f"{count} needs more (set task.fit_gripper=false to draw any)")


def urdf_objects(cfg: DictConfig, rng: np.random.Generator) -> list:
    """task.categories objects of a URDF folder set (one object per folder / category)."""
    from mvlab.run.objects import resolve_object_set
    from mvlab.sim.scenes import sample_objects

    t = cfg.task
    if t.objects != t.categories:
        raise ValueError(f"task.object_set={t.object_set}: a URDF folder set holds one object "
                         f"per category; set task.objects = task.categories (got {t.objects} "
                         f"and {t.categories})")
    return sample_objects(resolve_object_set(str(t.object_set), cache_dir=Path(cfg.cache_dir),
                                             seed=int(cfg.seed)), t.objects, rng)


def dataset_teach_views(dataset, categories: list[str], n: int, rng: np.random.Generator):
    """``n`` random dataset views of each category (in name order), read in one pass."""
    from mvlab.episodes.clear_table import TeachView

    labels = dataset.labels()
    wanted: dict[int, int] = {}
    for c in categories:
        rows = [i for i, (category, _, _) in enumerate(labels) if category == c]
        if len(rows) < n:
            raise ValueError(f"dataset {dataset.key}: category {c!r} has {len(rows)} views, "
                             f"task.teach_views={n} needs more")
        wanted.update({int(i): len(wanted) for i in rng.choice(rows, n, replace=False)})
    views = {}
    for i, view in enumerate(dataset):
        if i in wanted:
            views[i] = TeachView(view.category, view.view_id, view.points, view.colors)
            if len(views) == len(wanted):
                break
    return [views[i] for i in sorted(wanted, key=wanted.get)]


def turntable_teach_views(specs: list, n: int, rng: np.random.Generator):
    """``n`` random turntable views of each object (URDF folder sets: the same object)."""
    from mvlab.data.synthetic import Turntable
    from mvlab.episodes.clear_table import TeachView

    out = []
    with Turntable() as turntable:
        for spec in sorted(specs, key=lambda s: s.category):
            views = list(turntable.views(spec, TURNTABLE_ELEVATIONS_DEG, TURNTABLE_AZIMUTHS, rng))
            for i in sorted(rng.choice(len(views), n, replace=False).tolist()):
                v = views[i]
                out.append(TeachView(spec.category, v.view_id, v.points, v.colors))
    return out


def live_scene(cfg: DictConfig, ctx: RunContext, world, r: int, categories: list[str] | None):
    """Round r's settled scene in ``world`` (objects drawn again where a layout does not fit)."""
    from mvlab.sim.scenes import generate_scene

    rng, scene_rng = ctx.rng(r, 0), ctx.rng(r, 1)
    error = None
    for _ in range(SCENE_REDRAWS):
        specs = (table_objects(cfg, ctx, categories, rng) if categories is not None
                 else urdf_objects(cfg, rng))
        try:
            scene = generate_scene(world, cfg.task.scene.value, specs, scene_rng)
        except ValueError as exc:
            error = exc
            continue
        if scene.objects:
            return scene, specs
    raise ValueError(f"round {r}: no {cfg.task.scene.value} scene of {cfg.task.objects} objects "
                     f"after {SCENE_REDRAWS} draws: {error}")


def run(cfg: DictConfig, ctx: RunContext) -> dict:
    from mvlab.episodes.clear_table import (
        ClearTableSettings,
        LiveTable,
        ModelRecogniser,
        ReplayTable,
        basket_request,
        read_rounds,
        run_round,
        summarize,
    )
    from mvlab.episodes.picking import make_picker
    from mvlab.grasp.retry import RetrySettings
    from mvlab.learn import CategoryModel
    from mvlab.run.grasping import (
        grasp_method,
        grasp_settings,
        gripper_geometry,
        network_options,
        pick_settings,
        world_config,
    )
    from mvlab.sim.world import World
    from mvlab.views import viewpoint_setup

    t = cfg.task
    if t.rounds < 1 or t.teach_views < 1 or t.objects < 1:
        raise ValueError("task.rounds, task.teach_views and task.objects must be >= 1")
    settings = ClearTableSettings(ask_below=float(t.ask_below), method=str(t.method))
    synthetic = t.object_set == "synthetic"
    dataset = dataset_source(cfg, ctx) if synthetic else None
    categories = sorted({c for c, _, _ in dataset.labels()}) if synthetic else None
    pipeline = pipeline_of(cfg)
    method = grasp_method(cfg, str(t.method), setup=viewpoint_setup(t.grasp_views.value),
                          **network_options(t))
    geometry = gripper_geometry(cfg)
    replayed = None
    if cfg.source.kind.value == "replay":
        if not cfg.source.path:
            raise ValueError("source=replay needs source.path=<clear_table session.mcap>")
        replayed = read_rounds(cfg.source.path)
        if len(replayed) < t.rounds:
            raise ValueError(f"source.path={cfg.source.path}: {len(replayed)} recorded rounds, "
                             f"task.rounds={t.rounds}")
    retry = RetrySettings() if t.avoid_failed else None
    picker = make_picker(method, grasp_settings(cfg), retry=retry,
                         pick_settings=pick_settings(cfg))
    rows = []
    with World(world_config(cfg)) as world:
        intr = world.config.intrinsics
        ctx.recorder.log_calibration(intr.matrix, intr.width, intr.height, 0)
        for r in range(t.rounds):
            if replayed is not None:
                table = ReplayTable(replayed[r], method, world, geometry, retry)
                specs = [o.spec for o in table.scene.objects]
            else:
                scene, specs = live_scene(cfg, ctx, world, r, categories)
                table = LiveTable(world, scene, picker, geometry,
                                  lambda k, r=r: ctx.rng(r, 3, k))
            present = sorted({o.category for o in table.scene.objects})
            teach = (dataset_teach_views(dataset, present, t.teach_views, ctx.rng(r, 2))
                     if synthetic else turntable_teach_views(specs, t.teach_views, ctx.rng(r, 2)))
            recogniser = ModelRecogniser(pipeline, CategoryModel(alpha=float(t.alpha),
                                                                 prior=t.prior.value))
            baskets = basket_request(present, t.baskets)
            result = run_round(table, recogniser, teach, baskets, settings, r,
                               lambda k, r=r: ctx.rng(r, 4, k), ctx.recorder)
            rows.append(result.row)
            print(story(result.row, teach, baskets), flush=True)
    summary = summarize(rows)
    summary.update(ask_below=settings.ask_below, method=settings.method,
                   source=cfg.source.kind.value, representation=pipeline.settings["encoder"])
    recording = ctx.run_dir / "session.mcap"
    total = summary["total"]
    print(f"{t.rounds} round(s): {total['cleared']} of {total['placed']} objects cleared, "
          f"{total['sorted']} sorted into their category's basket, "
          f"{total['successes']}/{total['attempts']} grasps succeeded, "
          f"{total['questions']} questions, {total['corrections']} corrections")
    rrd = recording.with_suffix(".rrd")
    print(f"view it: mvlab-rec rerun {recording} -o {rrd} && rerun {rrd}")
    return summary


def story(row: dict, teach, baskets: dict[str, str]) -> str:
    """One round in plain words: what was taught, asked, grasped, where each object went."""
    taught: dict[str, int] = {}
    for v in teach:
        taught[v.category] = taught.get(v.category, 0) + 1
    lines = [f"round {row['round']}: taught " + ", ".join(
        f"{c} ({n} views)" for c, n in taught.items())]
    for o in row["objects"]:
        guess = (f"took it for {o['predicted']} (confidence {o['confidence']:.2f})"
                 if o["predicted"] is not None else "never saw it")
        asked = ", asked the user" if o["asked"] else ""
        went = "-> in no basket"
        if o["basket"]:
            wanted = baskets[o["category"]]
            went = f"-> {o['basket']} basket " + (
                "(correct)" if o["basket"] == wanted else f"(wrong: it belongs {wanted})")
        lines.append(f"  {o['instance']} ({o['category']}): {guess}{asked}; "
                     f"{o['attempts']} grasp attempt(s) {went}")
    lines.append(f"  cleared {row['cleared']}/{row['placed']}, sorted correctly "
                 f"{row['sorted']}/{row['placed']}, grasps {row['successes']}/{row['attempts']}"
                 f", questions {row['questions']}, corrections {row['corrections']}, "
                 f"stop: {row['stop']}, {row['wall_s']:.0f} s")
    return "\n".join(lines)
