"""Open-ended category learning: category model, baselines, simulated user, metrics (Sec. IV, V-C).

Works on feature vectors (numpy probability vectors) only; interaction events go to a callback.
"""

from mvlab.learn.agent import Agent, EmptyAgentError, check_distribution
from mvlab.learn.category_model import CategoryModel
from mvlab.learn.cross_validation import CrossValidationResult, cross_validate, stratified_folds
from mvlab.learn.metrics import metrics_from_events, summarize
from mvlab.learn.nearest_neighbour import NearestNeighbourAgent
from mvlab.learn.simulated_user import (
    ALL_LEARNED,
    BREAKPOINT,
    EVENT_KEYS,
    LACK_OF_DATA,
    ExperimentResult,
    ProtocolSettings,
    run_experiment,
)

__all__ = [
    "ALL_LEARNED",
    "BREAKPOINT",
    "EVENT_KEYS",
    "LACK_OF_DATA",
    "Agent",
    "CategoryModel",
    "CrossValidationResult",
    "EmptyAgentError",
    "ExperimentResult",
    "NearestNeighbourAgent",
    "ProtocolSettings",
    "check_distribution",
    "cross_validate",
    "metrics_from_events",
    "run_experiment",
    "stratified_folds",
    "summarize",
]
