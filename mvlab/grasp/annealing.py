"""Simulated annealing of grasp candidates over closing angle and opening width (paper Sec. V-A).

The grasp point stays where it was sampled; each candidate runs its own Markov chain over
(phi, w), all chains advancing together so that one vectorised fitness evaluation serves every
candidate per iteration. Iteration i (of n) has temperature T_i = T_0 (T_end / T_0)^(i / (n - 1))
(geometric cooling) and proposes phi' = phi + N(0, a_i^2) (wrapped to [-pi/2, pi/2): a parallel
gripper is symmetric under phi -> phi + pi) and w' = clip(w + N(0, b_i^2), w_min, stroke), the
steps a_i, b_i shrinking as sqrt(T_i / T_0). With probability ``angle_jump_probability`` the
angle is instead drawn uniformly: on a box, grasps across either side are separated by
colliding angles, and local steps alone often leave a chain on the side it started at.

Metropolis acceptance: always when the score does not drop, otherwise with probability
exp((score' - score) / T_i). The score is the fitness of valid states and, for invalid ones,
minus how far the opening falls short of the clearance opening, as a share of the stroke (so a
chain that starts in collision is pushed to open up or to turn towards a narrower side). The
best-scoring state a chain visits is its result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mvlab.grasp.fitness import (
    CandidateSet,
    FingerGeometry,
    FitnessSettings,
    FitnessTerms,
    prepare_candidates,
)
from mvlab.grasp.representation import wrap_grasp_angle


@dataclass(frozen=True)
class AnnealingSettings:
    """Cooling schedule (fitness units), proposal steps (radians, metres), the fitness used."""

    iterations: int = 150
    start_temperature: float = 0.02
    end_temperature: float = 0.001
    angle_step_rad: float = 0.6
    width_step_m: float = 0.01
    min_width_m: float = 0.005
    angle_jump_probability: float = 0.2
    fitness: FitnessSettings = field(default_factory=FitnessSettings)

    def __post_init__(self) -> None:
        if self.iterations < 1:
            raise ValueError(f"AnnealingSettings.iterations must be >= 1, got {self.iterations}")
        if not 0 < self.end_temperature <= self.start_temperature:
            raise ValueError("AnnealingSettings: need 0 < end_temperature <= start_temperature, "
                             f"got {self.end_temperature} and {self.start_temperature}")
        for name in ("angle_step_rad", "width_step_m", "min_width_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"AnnealingSettings.{name} must be > 0, got {value}")
        if not 0 <= self.angle_jump_probability <= 1:
            raise ValueError("AnnealingSettings.angle_jump_probability must be in [0, 1], "
                             f"got {self.angle_jump_probability}")

    def temperatures(self) -> np.ndarray:
        """(iterations,) temperature of each iteration."""
        fraction = np.arange(self.iterations) / max(self.iterations - 1, 1)
        return self.start_temperature * (self.end_temperature / self.start_temperature) ** fraction


@dataclass(frozen=True)
class GraspCandidate:
    """A grasp to refine: grasp point (camera x, y, metres), closing angle (rad), opening (m)."""

    x_m: float
    y_m: float
    phi: float
    width_m: float


@dataclass(frozen=True)
class Refinement:
    """Annealed candidates: best angles (C,) rad, openings (C,) m, their fitness terms, and the
    fitness of the starting states (C,)."""

    phi: np.ndarray
    width_m: np.ndarray
    terms: FitnessTerms
    initial_fitness: np.ndarray


def anneal(candidates: CandidateSet, phi0: np.ndarray, width0_m: np.ndarray,
           settings: AnnealingSettings, rng: np.random.Generator) -> Refinement:
    """Refine all candidates' angles and openings from starting values (C,) (rad, metres)."""
    if candidates.settings != settings.fitness:
        raise ValueError("anneal: the candidates were prepared with other FitnessSettings than "
                         "settings.fitness")
    if settings.min_width_m > candidates.stroke_m:
        raise ValueError(f"AnnealingSettings.min_width_m ({settings.min_width_m}) exceeds the "
                         f"gripper stroke ({candidates.stroke_m})")
    phi = wrap_grasp_angle(phi0).reshape(-1)
    width = np.clip(np.asarray(width0_m, dtype=np.float64).reshape(-1), settings.min_width_m,
                    candidates.stroke_m)
    terms = candidates.evaluate(phi, width)
    initial = terms.fitness
    score = _score(terms, width, candidates.stroke_m)
    best_phi, best_width, best_score = phi.copy(), width.copy(), score.copy()
    steps = np.array([settings.angle_step_rad, settings.width_step_m])
    for temperature in settings.temperatures():
        scale = steps * np.sqrt(temperature / settings.start_temperature)
        step = rng.normal(size=(candidates.count, 2)) * scale
        new_phi = wrap_grasp_angle(phi + step[:, 0])
        leap = rng.random(candidates.count) < settings.angle_jump_probability
        new_phi[leap] = rng.uniform(-np.pi / 2, np.pi / 2, size=int(leap.sum()))
        new_width = np.clip(width + step[:, 1], settings.min_width_m, candidates.stroke_m)
        new_score = _score(candidates.evaluate(new_phi, new_width), new_width, candidates.stroke_m)
        gain = new_score - score
        accept = (gain >= 0) | (rng.random(candidates.count) < np.exp(np.minimum(gain, 0)
                                                                       / temperature))
        phi = np.where(accept, new_phi, phi)
        width = np.where(accept, new_width, width)
        score = np.where(accept, new_score, score)
        improved = score > best_score
        best_phi[improved], best_width[improved] = phi[improved], width[improved]
        best_score[improved] = score[improved]
    return Refinement(phi=best_phi, width_m=best_width,
                      terms=candidates.evaluate(best_phi, best_width), initial_fitness=initial)


def _score(terms: FitnessTerms, width_m: np.ndarray, stroke_m: float) -> np.ndarray:
    """What the chains maximise: fitness when valid, else minus the opening's shortfall."""
    shortfall = np.maximum(terms.clearance_m - width_m, 0.0) / stroke_m
    return np.where(terms.valid, terms.fitness, -shortfall)


def refine(candidate: GraspCandidate, cloud_cam: np.ndarray, normals: np.ndarray,
           geometry: FingerGeometry, settings: AnnealingSettings,
           rng: np.random.Generator) -> tuple[float, float, float]:
    """Anneal one candidate on an object cloud (N, 3) with normals (N, 3), camera frame.

    Returns the best (phi rad, width m, fitness). For many candidates on one cloud, use
    ``prepare_candidates`` and ``anneal`` once: they share each iteration's evaluation.
    """
    candidates = prepare_candidates(cloud_cam, normals, [[candidate.x_m, candidate.y_m]],
                                    geometry, settings.fitness)
    result = anneal(candidates, np.array([candidate.phi]), np.array([candidate.width_m]),
                    settings, rng)
    return float(result.phi[0]), float(result.width_m[0]), float(result.terms.fitness[0])
