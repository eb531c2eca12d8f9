"""A seeded particle swarm that MAXIMISES a fitness (the paper's D and F are
distances): inertia + cognitive + social velocity update, a velocity clamp,
absorbing bounds, and the evolutionary method's rules of Fig. 9.

    PsoSettings        swarm size, iterations, coefficients, bounds, Fig. 9 rules, seed
    EvaluationTask     what the evaluation function gets: position, seed, iteration, particle
    Evaluation         what it returns: fitness, status (normal/capsized/backward), info
    ParticleSwarm      the swarm: initialise(), step(), its SwarmState; to/from JSON
    run_pso()          iterations with an executor, progress, checkpoint after each, resume

One iteration (k >= 1), in this order, with every random draw from the one
generator seeded by PsoSettings.seed, in a fixed order:

  1. particles flagged at the last evaluation (status in rerandomise_statuses,
     Fig. 9 "capsizing" and "moving backward") get a new uniform random
     position and velocity; the others move by the PSO rule
         v <- w v + c1 r1 (p_best - x) + c2 r2 (g_best - x),  |v_j| <= vmax_j
         x <- x + v,  clipped into the bounds (the velocity across a wall is zeroed)
  2. each particle mutates with probability mutation_probability (Fig. 9
     "mutant", prob < 0.2) through the mutation hook;
  3. every particle is evaluated (executor.map; each task carries its own seed,
     derived from (seed, iteration, particle), so results do not depend on how
     many workers there are);
  4. personal and global bests take evaluations whose status is not in
     rerandomise_statuses (a capsized robot's distance is not a solution).

Iteration 0 is the random initial swarm, evaluated. `iterations` counts the
updates after it (Sect. 4.1.1's "20 iterations": 21 evaluations of the swarm,
Table 5's rows 0..20).

The state after each iteration (positions, velocities, bests, the generator's
state, the history) is a JSON document; run_pso() writes it after every
iteration and continues from it bit for bit.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import CiqrError
from ..params_file import read_json_document, write_text_atomically
from .executor import Executor, InProcessExecutor

CHECKPOINT_FORMAT = "ciqr-pso-checkpoint"
CHECKPOINT_VERSION = 1
#: Fig. 9: "given the probability prob < 0.2, a few particles should be mutated".
MAX_MUTATION_PROBABILITY = 0.2


class Status(str, enum.Enum):
    """How an evaluation went (Fig. 9's cases)."""

    NORMAL = "normal"
    CAPSIZED = "capsized"
    BACKWARD = "backward"


@dataclass(frozen=True)
class PsoSettings:
    """Everything that decides a run. Bounds are per dimension, in the problem's units."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    swarm_size: int = 10
    iterations: int = 20
    inertia: float = 0.729  # Clerc-Kennedy constriction coefficients
    cognitive: float = 1.49445
    social: float = 1.49445
    #: |v_j| <= max_velocity_fraction * (upper_j - lower_j)
    max_velocity_fraction: float = 0.2
    #: Statuses whose particles are re-randomised and never become a best (Fig. 9).
    rerandomise_statuses: tuple[str, ...] = ()
    mutation_probability: float = 0.0
    #: The default mutation: Gaussian, sigma = mutation_scale * span, per dimension.
    mutation_scale: float = 0.1
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "lower", tuple(float(v) for v in self.lower))
        object.__setattr__(self, "upper", tuple(float(v) for v in self.upper))
        object.__setattr__(self, "rerandomise_statuses", tuple(Status(s).value for s in self.rerandomise_statuses))
        validate_settings(self)

    @property
    def dimensions(self) -> int:
        return len(self.lower)

    def to_json(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}


def validate_settings(s: PsoSettings) -> None:
    """CiqrError (one line) for settings no swarm can run with."""
    if s.dimensions == 0 or len(s.upper) != s.dimensions:
        raise CiqrError(f"PSO bounds need one lower and one upper value per dimension "
                        f"(got {len(s.lower)} and {len(s.upper)})")
    for j, (lo, hi) in enumerate(zip(s.lower, s.upper)):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise CiqrError(f"PSO bounds of dimension {j}: need finite lower < upper (got {lo}, {hi})")
    if s.swarm_size < 1:
        raise CiqrError(f"the swarm needs at least 1 particle (got {s.swarm_size})")
    if s.iterations < 0:
        raise CiqrError(f"iterations must be 0 or more (got {s.iterations})")
    for name in ("inertia", "cognitive", "social", "mutation_scale"):
        value = getattr(s, name)
        if not (math.isfinite(value) and value >= 0.0):
            raise CiqrError(f"PSO {name} must be a finite number >= 0 (got {value})")
    if not (0.0 < s.max_velocity_fraction <= 1.0):
        raise CiqrError(f"PSO max_velocity_fraction must be in (0, 1] (got {s.max_velocity_fraction})")
    if not (0.0 <= s.mutation_probability < MAX_MUTATION_PROBABILITY):
        raise CiqrError(f"mutation probability must be in [0, {MAX_MUTATION_PROBABILITY}) as in Fig. 9 "
                        f"(got {s.mutation_probability})")
    if not (isinstance(s.seed, int) and 0 <= s.seed < 2 ** 63):
        raise CiqrError(f"seed must be an integer in [0, 2^63) (got {s.seed})")


@dataclass(frozen=True)
class EvaluationTask:
    """One evaluation: where, and the seed of anything random in it."""

    position: tuple[float, ...]
    seed: int
    iteration: int
    particle: int


@dataclass(frozen=True)
class Evaluation:
    """The result of one evaluation. `info` (JSON values) is kept in the history."""

    fitness: float
    status: Status = Status.NORMAL
    info: Mapping[str, Any] = field(default_factory=dict)


def evaluation_seed(seed: int, iteration: int, particle: int) -> int:
    """The seed of one evaluation: a function of the run's seed and the
    evaluation's place only (never of a worker), 32 bits."""
    return int(np.random.SeedSequence(seed, spawn_key=(iteration, particle)).generate_state(1)[0])


MutationHook = Callable[[np.ndarray, np.random.Generator, np.ndarray, np.ndarray], np.ndarray]


def gaussian_mutation(scale: float) -> MutationHook:
    """x + N(0, (scale * span)^2) per dimension (the result is clipped by the swarm)."""

    def mutate(x: np.ndarray, rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        return x + rng.normal(0.0, scale * (upper - lower), size=x.shape)

    return mutate


@dataclass
class IterationRecord:
    """What one iteration did and found (a row of Table 5, a point of Fig. 15)."""

    iteration: int
    positions: list[list[float]]
    fitness: list[float]
    statuses: list[str]
    infos: list[dict[str, Any]]
    rerandomised: list[int]  # particles re-randomised before this evaluation (Fig. 9)
    mutated: list[int]
    best_fitness: float | None  # global best so far (None: nothing eligible yet)
    best_position: list[float] | None
    best_info: dict[str, Any] | None

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class SwarmState:
    """The swarm between two iterations. Missing bests are NaN / None."""

    iteration: int
    positions: np.ndarray  # (n, d)
    velocities: np.ndarray  # (n, d)
    fitness: np.ndarray  # (n,) last evaluation
    statuses: list[str]
    best_positions: np.ndarray  # (n, d) personal bests
    best_fitness: np.ndarray  # (n,) NaN where a particle has no eligible evaluation yet
    best_infos: list[dict[str, Any] | None]
    global_best: int | None  # index of the particle holding the global best
    rng_state: dict[str, Any]
    history: list[IterationRecord]

    @property
    def global_best_fitness(self) -> float | None:
        return None if self.global_best is None else float(self.best_fitness[self.global_best])

    @property
    def global_best_position(self) -> np.ndarray | None:
        return None if self.global_best is None else self.best_positions[self.global_best].copy()

    def to_json(self) -> dict[str, Any]:
        def rows(a: np.ndarray) -> list:
            return [[float(v) for v in row] for row in a]

        return {
            "iteration": self.iteration,
            "positions": rows(self.positions),
            "velocities": rows(self.velocities),
            "fitness": [_json_float(v) for v in self.fitness],
            "statuses": list(self.statuses),
            "best_positions": rows(self.best_positions),
            "best_fitness": [_json_float(v) for v in self.best_fitness],
            "best_infos": self.best_infos,
            "global_best": self.global_best,
            "rng_state": self.rng_state,
            "history": [r.to_json() for r in self.history],
        }

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "SwarmState":
        return cls(
            iteration=int(doc["iteration"]),
            positions=np.array(doc["positions"], dtype=float),
            velocities=np.array(doc["velocities"], dtype=float),
            fitness=np.array([_from_json_float(v) for v in doc["fitness"]], dtype=float),
            statuses=list(doc["statuses"]),
            best_positions=np.array(doc["best_positions"], dtype=float),
            best_fitness=np.array([_from_json_float(v) for v in doc["best_fitness"]], dtype=float),
            best_infos=list(doc["best_infos"]),
            global_best=doc["global_best"],
            rng_state=doc["rng_state"],
            history=[IterationRecord(**r) for r in doc["history"]],
        )


def _json_float(v: float) -> float | None:
    # JSON has no NaN or infinity: None stands for "none yet".
    return float(v) if math.isfinite(v) else None


def _from_json_float(v: float | None) -> float:
    return math.nan if v is None else float(v)


def _better(candidate: float, incumbent: float) -> bool:
    """Strictly better; anything beats NaN (no best yet); NaN never wins."""
    return math.isfinite(candidate) and (math.isnan(incumbent) or candidate > incumbent)


class ParticleSwarm:
    """The swarm and its update rules. `evaluate` is called through `executor.map`."""

    def __init__(self, settings: PsoSettings, evaluate: Callable[[EvaluationTask], Evaluation],
                 executor: Executor | None = None, mutate: MutationHook | None = None,
                 state: SwarmState | None = None) -> None:
        self.settings = settings
        self.evaluate = evaluate
        self.executor = executor if executor is not None else InProcessExecutor()
        self.mutate = mutate if mutate is not None else gaussian_mutation(settings.mutation_scale)
        self.lower = np.array(settings.lower)
        self.upper = np.array(settings.upper)
        self.vmax = settings.max_velocity_fraction * (self.upper - self.lower)
        self.state = state
        self._rng = np.random.default_rng(settings.seed)
        if state is not None:
            self._check_state_shape(state)
            self._rng.bit_generator.state = state.rng_state

    def _check_state_shape(self, state: SwarmState) -> None:
        n, d = self.settings.swarm_size, self.settings.dimensions
        if state.positions.shape != (n, d) or state.velocities.shape != (n, d):
            raise CiqrError(f"the checkpoint's swarm is {state.positions.shape}, these settings need ({n}, {d})")

    # ------------------------------------------------------------- iterations
    def initialise(self) -> SwarmState:
        """Iteration 0: uniform random positions and velocities, evaluated."""
        n, d = self.settings.swarm_size, self.settings.dimensions
        positions = self._rng.uniform(self.lower, self.upper, size=(n, d))
        velocities = self._rng.uniform(-self.vmax, self.vmax, size=(n, d))
        self.state = SwarmState(
            iteration=-1, positions=positions, velocities=velocities, fitness=np.full(n, math.nan),
            statuses=[Status.NORMAL.value] * n, best_positions=positions.copy(),
            best_fitness=np.full(n, math.nan), best_infos=[None] * n, global_best=None,
            rng_state={}, history=[])
        self._evaluate_and_record(0, rerandomised=[], mutated=[])
        return self.state

    def step(self) -> SwarmState:
        """One iteration: move (or re-randomise), mutate, evaluate, update the bests."""
        if self.state is None:
            return self.initialise()
        s, st = self.settings, self.state
        n, d = st.positions.shape
        x, v = st.positions.copy(), st.velocities.copy()
        # Every draw happens whatever the statuses, so the stream stays aligned.
        r1 = self._rng.random((n, d))
        r2 = self._rng.random((n, d))
        fresh_x = self._rng.uniform(self.lower, self.upper, size=(n, d))
        fresh_v = self._rng.uniform(-self.vmax, self.vmax, size=(n, d))
        mutate_draw = self._rng.random(n)

        # A particle without an eligible evaluation yet feels no pull from its
        # own best; with no global best, none from the swarm's.
        p_best = np.where(np.isnan(st.best_fitness)[:, None], x, st.best_positions)
        g_best = x if st.global_best is None else st.best_positions[st.global_best][None, :]
        v = s.inertia * v + s.cognitive * r1 * (p_best - x) + s.social * r2 * (g_best - x)
        v = np.clip(v, -self.vmax, self.vmax)
        x = x + v

        rerandomised = [i for i in range(n) if st.statuses[i] in s.rerandomise_statuses]
        for i in rerandomised:
            x[i], v[i] = fresh_x[i], fresh_v[i]

        mutated = [i for i in range(n) if mutate_draw[i] < s.mutation_probability]
        for i in mutated:
            x[i] = np.asarray(self.mutate(x[i].copy(), self._rng, self.lower, self.upper), dtype=float)

        # Absorbing walls: stop at the bound, lose the velocity across it.
        outside = (x < self.lower) | (x > self.upper)
        x = np.clip(x, self.lower, self.upper)
        v[outside] = 0.0
        st.positions, st.velocities = x, v
        self._evaluate_and_record(st.iteration + 1, rerandomised, mutated)
        return self.state

    def _evaluate_and_record(self, iteration: int, rerandomised: list[int], mutated: list[int]) -> None:
        s, st = self.settings, self.state
        tasks = [EvaluationTask(tuple(float(v) for v in st.positions[i]), evaluation_seed(s.seed, iteration, i),
                                iteration, i) for i in range(s.swarm_size)]
        results = self.executor.map(self.evaluate, tasks)
        if len(results) != len(tasks):
            raise RuntimeError(f"the executor returned {len(results)} results for {len(tasks)} tasks")
        st.fitness = np.array([float(r.fitness) for r in results])
        st.statuses = [Status(r.status).value for r in results]
        infos = [dict(r.info) for r in results]
        for i, result in enumerate(results):
            if st.statuses[i] in s.rerandomise_statuses:
                continue
            if _better(st.fitness[i], st.best_fitness[i]):
                st.best_fitness[i] = st.fitness[i]
                st.best_positions[i] = st.positions[i]
                st.best_infos[i] = infos[i]
        st.global_best = _index_of_best(st.best_fitness)
        st.iteration = iteration
        st.rng_state = self._rng.bit_generator.state
        best = st.global_best
        st.history.append(IterationRecord(
            iteration=iteration,
            positions=[[float(v) for v in row] for row in st.positions],
            fitness=[_json_float(f) for f in st.fitness],
            statuses=list(st.statuses), infos=infos,
            rerandomised=rerandomised, mutated=mutated,
            best_fitness=st.global_best_fitness,
            best_position=None if best is None else [float(v) for v in st.best_positions[best]],
            best_info=None if best is None else st.best_infos[best]))


def _index_of_best(best_fitness: np.ndarray) -> int | None:
    if np.all(np.isnan(best_fitness)):
        return None
    return int(np.nanargmax(best_fitness))  # ties: the lowest index, always the same


# ------------------------------------------------------------------ run / checkpoint
@dataclass(frozen=True)
class PsoProgress:
    """Reported after every iteration."""

    iteration: int
    iterations: int
    best_fitness: float | None
    best_position: tuple[float, ...] | None
    elapsed_s: float  # this session's wall time so far
    remaining_s: float | None  # estimate from this session's mean time per iteration


def checkpoint_document(settings: PsoSettings, state: SwarmState, problem: Mapping[str, Any]) -> dict[str, Any]:
    return {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "settings": settings.to_json(),
            "problem": dict(problem), "state": state.to_json()}


def write_checkpoint(path: Path, settings: PsoSettings, state: SwarmState, problem: Mapping[str, Any]) -> None:
    """The state as JSON, replaced atomically (an interrupted write leaves the last one)."""
    write_text_atomically(Path(path), json.dumps(checkpoint_document(settings, state, problem)) + "\n")


def read_checkpoint(path: Path, settings: PsoSettings, problem: Mapping[str, Any]) -> SwarmState:
    """The state in a checkpoint, if it was made with the same settings (iterations
    may differ: a run can be extended) and the same problem; else CiqrError."""
    path = Path(path)
    doc = read_json_document(path, what="PSO checkpoint", fmt=CHECKPOINT_FORMAT, version=CHECKPOINT_VERSION,
                             missing=f"nothing to resume: no checkpoint at {path}")
    stored = dict(doc["settings"])
    wanted = settings.to_json()
    stored.pop("iterations", None)
    wanted.pop("iterations", None)
    for key in sorted(set(stored) | set(wanted)):
        if stored.get(key) != wanted.get(key):
            raise CiqrError(f"cannot resume {path}: it was made with {key} = {stored.get(key)!r}, "
                            f"this run has {wanted.get(key)!r}")
    for key in sorted(set(doc["problem"]) | set(problem)):
        if doc["problem"].get(key) != problem.get(key):
            raise CiqrError(f"cannot resume {path}: it was made with {key} = {doc['problem'].get(key)!r}, "
                            f"this run has {problem.get(key)!r}")
    try:
        return SwarmState.from_json(doc["state"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CiqrError(f"checkpoint {path} is damaged: {exc}") from None


def run_pso(settings: PsoSettings, evaluate: Callable[[EvaluationTask], Evaluation], *,
            executor: Executor | None = None, mutate: MutationHook | None = None,
            checkpoint: Path | None = None, resume: bool = False, problem: Mapping[str, Any] | None = None,
            progress: Callable[[PsoProgress], None] | None = None,
            stop_after: int | None = None) -> SwarmState:
    """Run the swarm to `settings.iterations`, checkpointing after every iteration.

    `problem` (JSON values) names what is being optimised; a checkpoint of
    another problem is refused. With `resume`, the run continues from
    `checkpoint`. `stop_after` ends the session after that many iterations of
    it (to test resuming; a real run is simply interrupted).
    """
    problem = dict(problem or {})
    if resume and checkpoint is None:
        raise CiqrError("resume needs a checkpoint file")
    state = read_checkpoint(checkpoint, settings, problem) if resume else None
    swarm = ParticleSwarm(settings, evaluate, executor, mutate, state)
    started = time.monotonic()
    done_here = 0
    last = settings.iterations
    while swarm.state is None or swarm.state.iteration < last:
        if stop_after is not None and done_here >= stop_after:
            break
        swarm.step()
        done_here += 1
        if checkpoint is not None:
            write_checkpoint(checkpoint, settings, swarm.state, problem)
        if progress is not None:
            elapsed = time.monotonic() - started
            remaining = last - swarm.state.iteration
            best = swarm.state.global_best_position
            progress(PsoProgress(
                iteration=swarm.state.iteration, iterations=last,
                best_fitness=swarm.state.global_best_fitness,
                best_position=None if best is None else tuple(float(v) for v in best),
                elapsed_s=elapsed, remaining_s=elapsed / done_here * remaining))
    if swarm.state is None:  # stop_after=0 on a fresh run
        raise CiqrError("the swarm was stopped before its first evaluation")
    return swarm.state
