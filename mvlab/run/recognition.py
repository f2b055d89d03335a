"""Recognition wiring: config -> view source, representation pipeline, agent."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from mvlab.run.context import RunContext


def synthetic_settings(cfg: DictConfig):
    """SyntheticDatasetSettings of the run's dataset config."""
    from mvlab.data.synthetic_dataset import SyntheticDatasetSettings

    d = cfg.dataset
    categories = d.categories if isinstance(d.categories, int) else tuple(d.categories)
    return SyntheticDatasetSettings(
        categories=categories, instances_per_category=d.instances_per_category,
        views_per_instance=d.views_per_instance, elevations_deg=tuple(d.elevations_deg),
        image_size=d.image_size, seed=d.seed,
    )


def view_source(cfg: DictConfig, ctx: RunContext):
    """The views to recognise: ``dataset_source`` (source=dataset) or a recording (replay)."""
    from mvlab.data.sources import replayed_views

    kind = cfg.source.kind.value
    if kind == "replay":
        if not cfg.source.path:
            raise ValueError("source=replay needs source.path=<recording.mcap>")
        return replayed_views(cfg.source.path, ctx.cache_dir)
    if kind != "dataset":
        raise ValueError(f"source={kind}: recognition reads source=dataset or source=replay")
    return dataset_source(cfg, ctx)


def dataset_source(cfg: DictConfig, ctx: RunContext):
    """The configured dataset itself: the synthetic dataset, or a PCD dataset."""
    from mvlab.data.sources import PcdViews

    name = cfg.dataset.name
    if name == "synthetic":
        from mvlab.data.synthetic_dataset import synthetic_dataset

        return synthetic_dataset(synthetic_settings(cfg), ctx.cache_dir)
    if not cfg.dataset.root:
        raise ValueError(f"dataset={name} needs dataset.root=<directory of the dataset>")
    checks = {"min_points": cfg.dataset.min_points, "strict": cfg.dataset.strict,
              "cache_dir": ctx.cache_dir}
    if name == "washington":
        from mvlab.data.washington import WashingtonDataset

        return PcdViews(WashingtonDataset(cfg.dataset.root, frame_stride=cfg.dataset.frame_stride),
                        **checks)
    if name == "restaurant":
        from mvlab.data.restaurant import RestaurantDataset

        return PcdViews(RestaurantDataset(cfg.dataset.root), **checks)
    raise ValueError(f"unknown dataset.name={name!r}; choose synthetic, washington or restaurant")


def viewpoint_setup_of(cfg: DictConfig):
    from mvlab.views import viewpoint_setup

    v = cfg.views
    setup = v.setup.value
    params = {"orthographic": {}, "orbit": {"azimuths": v.azimuths,
                                            "elevation_deg": v.elevation_deg},
              "sphere": {"azimuths": v.azimuths, "elevations": v.elevations}}[setup]
    return viewpoint_setup(setup, **params)


def projection_of(cfg: DictConfig):
    from mvlab.views import ProjectionSettings

    return ProjectionSettings(recognition_resolution=cfg.views.recognition_resolution,
                              grasp_resolution=cfg.views.grasp_resolution,
                              grasp_side_m=cfg.views.grasp_side_m,
                              hole_radius=cfg.views.hole_radius)


def depth_encoder(cfg: DictConfig):
    """The grasp network's bottleneck from ``grasp_checkpoint``."""
    from mvlab.grasp.checkpoint import load_checkpoint
    from mvlab.models.representation import DepthNetEncoder
    from mvlab.record.digest import file_digest

    path = Path(cfg.grasp_checkpoint)
    if not path.is_file():
        raise FileNotFoundError(
            f"grasp_checkpoint={path}: no such file; train one with `mvlab task=train_grasp` "
            "or point grasp_checkpoint at a checkpoint")
    net, _, _ = load_checkpoint(path)
    return DepthNetEncoder(net, weights_id=file_digest(path), num_threads=cfg.torch_threads)


def rgb_encoder(cfg: DictConfig):
    """``modality.rgb_encoder``: one name of ``RGB_ENCODERS``, or several joined with ``+``
    (``efficientnet_lite0+efficientnet_lite2``), whose per-view features are concatenated."""
    from mvlab.models.rgb import RGB_ENCODERS, StackedEncoder

    names = str(cfg.modality.rgb_encoder).split("+")
    for name in names:
        if name not in RGB_ENCODERS:
            raise ValueError(f"modality.rgb_encoder={cfg.modality.rgb_encoder}: unknown encoder "
                             f"{name!r}; choose from {', '.join(RGB_ENCODERS)}, or join several "
                             "with '+'")
    parts = [_rgb_encoder(cfg, name) for name in names]
    return parts[0] if len(parts) == 1 else StackedEncoder(parts)


def _rgb_encoder(cfg: DictConfig, name: str):
    from mvlab.models.rgb import make_rgb_encoder

    m = cfg.modality
    if name.startswith("efficientnet_lite"):
        return make_rgb_encoder(name, resolution=m.rgb_resolution, num_threads=cfg.torch_threads)
    if name == "vit":
        if not m.vit_model:
            raise ValueError("modality.rgb_encoder=vit needs modality.vit_model=<local directory "
                             "or Hugging Face id in your cache>")
        return make_rgb_encoder(name, source=m.vit_model, num_threads=cfg.torch_threads)
    return make_rgb_encoder(name)


def pipeline_of(cfg: DictConfig):
    """The representation pipeline the task's ``representation`` and ``modality`` name."""
    from mvlab.models.recognition import GoodEncoder, RecognitionPipeline
    from mvlab.models.representation import ObjectEncoder

    setup, projection = viewpoint_setup_of(cfg), projection_of(cfg)
    if cfg.task.representation.value == "good":
        return RecognitionPipeline(setup, projection, GoodEncoder())
    modality = cfg.modality.name.value
    encoder = ObjectEncoder(
        modality, pooling=cfg.pooling.value,
        depth_encoder=depth_encoder(cfg) if modality in ("depth", "rgbd") else None,
        rgb_encoder=rgb_encoder(cfg) if modality in ("rgb", "rgbd") else None,
        sharpen=cfg.modality.sharpen, depth_sharpen=cfg.modality.depth_sharpen,
    )
    return RecognitionPipeline(setup, projection, encoder)


def agent_factory(cfg: DictConfig):
    from mvlab.learn import CategoryModel, NearestNeighbourAgent

    if cfg.task.agent.value == "nearest_neighbour":
        return NearestNeighbourAgent
    alpha, prior = float(cfg.task.alpha), cfg.task.prior.value
    return lambda: CategoryModel(alpha=alpha, prior=prior)


def features_of(cfg: DictConfig, ctx: RunContext):
    """(source, pipeline, (N, d) features) with the feature cache under ``cache_dir``."""
    from mvlab.data.features import dataset_features
    from mvlab.data.sources import dataset_reference
    from mvlab.models.feature_cache import FeatureCache
    from mvlab.record.schemas import DATASET_METADATA

    source = view_source(cfg, ctx)
    ctx.recorder.log_metadata(DATASET_METADATA, dataset_reference(source))
    pipeline = pipeline_of(cfg)
    features = dataset_features(source, pipeline, FeatureCache(ctx.cache_dir / "features"))
    return source, pipeline, features
