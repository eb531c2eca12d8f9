"""`ciqr design`'s study: PSO of P = {l, h} (Eq. 11) maximising
D = mu1 d_c + mu2 d_t (Eq. 12), as in Sect. 4.1.1, and its outputs.

    DesignSettings          the options (bounds in cm, weights, duration, seed, swarm)
    evaluate_particle()     one particle -> Evaluation (module-level: runs in workers)
    reference_fitness()     the normal robot's or the paper's design's numbers (runs in workers too)
    run_design_study()      the swarm through an executor, checkpointed, then the files:

  DIR/design.json       the best l, h, d_c, d_t, D, the geometry id and its fields,
                        the normal robot's and the paper's design's numbers beside it
  DIR/robot.toml        the designed robot, loadable by the World (WorldSettings.robot)
  DIR/iterations.csv    the best l and h after every iteration (Table 5)
  DIR/fitness.png       best and mean D per iteration (Fig. 15)
  DIR/checkpoint.json   the swarm after the last iteration (--resume continues it)

Distances (d_c, d_t) are Eq. 15's: the straight-line distance between the
start and end points of the body, in cm: the paper's "distance traveled".
The one-leg crawl with link1 fixed does not steer (Sect. 4.1.3: the robots
"shifted slightly towards the right"), so it is judged by how far it gets,
not by where.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import json
import math
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..errors import CiqrError
from ..params_file import write_text_atomically
from .design import (DesignFitness, LegDesign, base_robot_params, design_document, evaluate_design,
                     robot_file_text, robot_params, write_robot_file)
from .executor import Executor, InProcessExecutor
from .gait_trial import RUNNERS
from .pso import Evaluation, EvaluationTask, PsoProgress, PsoSettings, Status, SwarmState, run_pso

#: Table 5's final design, for comparison in design.json.
PAPER_DESIGN = LegDesign(5.47, 3.33)
#: Version of the evaluation behind the numbers (with the runner): a checkpoint
#: made with another is not resumed.
EVALUATOR_VERSION = 1
CSV_COLUMNS = ("iteration", "l_cm", "h_cm", "fitness_cm", "d_c_cm", "d_t_cm", "swarm_mean_fitness_cm")


@dataclass(frozen=True)
class DesignSettings:
    """The study's options; units in the names."""

    iterations: int = 20
    swarm_size: int = 10
    l_bounds_cm: tuple[float, float] = (2.0, 7.0)
    h_bounds_cm: tuple[float, float] = (1.0, 5.0)
    mu1: float = 0.5
    mu2: float = 0.5
    duration_s: float = 20.0
    seed: int = 0
    runner: str = "firmware"  # gait_trial.RUNNERS

    def pso_settings(self) -> PsoSettings:
        # Plain PSO (Sect. 2.3): Fig. 9's rules belong to the recovery method.
        return PsoSettings(lower=(self.l_bounds_cm[0], self.h_bounds_cm[0]),
                           upper=(self.l_bounds_cm[1], self.h_bounds_cm[1]),
                           swarm_size=self.swarm_size, iterations=self.iterations, seed=self.seed)

    def problem(self) -> dict[str, Any]:
        """What the fitness depends on besides the position (checkpoint identity)."""
        return {"study": "leg-design", "evaluator": f"{self.runner}-gait-v{EVALUATOR_VERSION}",
                "duration_s": self.duration_s,
                "mu1": self.mu1, "mu2": self.mu2,
                "base_robot_crc32": f"0x{zlib.crc32(robot_file_text(base_robot_params()).encode()):08x}"}


def validate_design_settings(s: DesignSettings) -> None:
    """CiqrError (one line) for options that cannot make a design."""
    for name, (lo, hi) in (("--l-bounds", s.l_bounds_cm), ("--h-bounds", s.h_bounds_cm)):
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            raise CiqrError(f"{name}: need 0 < MIN < MAX cm (got {lo:g} {hi:g})")
    robot_params(LegDesign(s.l_bounds_cm[1], s.h_bounds_cm[1]))  # l within link3
    for name, value in (("--mu1", s.mu1), ("--mu2", s.mu2)):
        if not (math.isfinite(value) and value >= 0.0):
            raise CiqrError(f"{name} must be a number >= 0 (got {value:g})")
    if s.runner not in RUNNERS:
        raise CiqrError(f"--runner must be one of {', '.join(RUNNERS)} (got {s.runner!r})")
    if s.mu1 == 0.0 and s.mu2 == 0.0:
        raise CiqrError("--mu1 and --mu2 are both 0: the fitness would be 0 everywhere")
    if not (math.isfinite(s.duration_s) and 0.0 < s.duration_s <= 600.0):
        raise CiqrError(f"--duration-s must be in (0, 600] s (got {s.duration_s:g})")
    s.pso_settings()  # swarm size, iterations, seed


def fitness_info(fitness: DesignFitness) -> dict[str, Any]:
    """The parts of Eq. 12 and how the two trials went (kept in the history)."""
    return {
        "d_c_cm": fitness.d_c_cm, "d_t_cm": fitness.d_t_cm, "fitness_cm": fitness.fitness_cm,
        "crawl": dataclasses.asdict(fitness.crawl) | {"distance_cm": fitness.crawl.distance_cm},
        "trot": dataclasses.asdict(fitness.trot) | {"distance_cm": fitness.trot.distance_cm},
    }


def evaluate_particle(task: EvaluationTask, duration_s: float, mu1: float, mu2: float,
                      runner: str = "firmware") -> Evaluation:
    """One particle (l_cm, h_cm) -> D of Eq. 12 (cm), run in a fresh world per trial."""
    l_cm, h_cm = task.position
    with tempfile.TemporaryDirectory(prefix="ciqr_design_") as directory:
        fitness = evaluate_design(LegDesign(l_cm, h_cm), Path(directory), duration_s, mu1, mu2, task.seed,
                                  runner)
    capsized = fitness.crawl.capsized or fitness.trot.capsized
    return Evaluation(fitness.fitness_cm, Status.CAPSIZED if capsized else Status.NORMAL, fitness_info(fitness))


def reference_fitness(design: LegDesign | None, s: DesignSettings) -> dict[str, Any]:
    """design.json's numbers for a reference robot (None: the normal robot, no prolegs)."""
    with tempfile.TemporaryDirectory(prefix="ciqr_design_") as directory:
        fitness = evaluate_design(design, Path(directory), s.duration_s, s.mu1, s.mu2, s.seed, s.runner)
    return fitness_info(fitness)


def iterations_csv(state: SwarmState) -> str:
    """Table 5: the global best after every iteration."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for record in state.history:
        fits = [f for f in record.fitness if f is not None]
        mean = sum(fits) / len(fits) if fits else math.nan
        if record.best_position is None:
            writer.writerow([record.iteration, "", "", "", "", "", f"{mean:.4f}"])
            continue
        info = record.best_info or {}
        writer.writerow([record.iteration, f"{record.best_position[0]:.4f}", f"{record.best_position[1]:.4f}",
                         f"{record.best_fitness:.4f}", f"{info.get('d_c_cm', math.nan):.4f}",
                         f"{info.get('d_t_cm', math.nan):.4f}", f"{mean:.4f}"])
    return out.getvalue()


def write_fitness_plot(state: SwarmState, path: Path) -> None:
    """Fig. 15: fitness per iteration (headless: the Agg canvas, no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    iterations = [r.iteration for r in state.history]
    best = [math.nan if r.best_fitness is None else r.best_fitness for r in state.history]
    means = []
    for r in state.history:
        fits = [f for f in r.fitness if f is not None]
        means.append(sum(fits) / len(fits) if fits else math.nan)
    figure = Figure(figsize=(6.0, 3.6), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    axes.plot(iterations, best, marker="o", label="best D")
    axes.plot(iterations, means, linestyle="--", label="swarm mean D")
    axes.set_xlabel("iteration")
    axes.set_ylabel("fitness D = mu1 d_c + mu2 d_t (cm)")
    axes.set_title("Leg design: PSO of the prolegs {l, h}")
    axes.grid(True, alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path)


def run_design_study(settings: DesignSettings, out_dir: Path, executor: Executor | None = None,
                     resume: bool = False, progress: Callable[[PsoProgress], None] | None = None,
                     stop_after: int | None = None) -> dict[str, Any]:
    """Run the swarm and write the files; return design.json's content.
    (`stop_after`: end this session after that many iterations, checkpoint kept, no files.)"""
    validate_design_settings(settings)
    out_dir = Path(out_dir)
    checkpoint = out_dir / "checkpoint.json"
    if checkpoint.exists() and not resume:
        raise CiqrError(f"{out_dir} already holds a design run: add --resume to continue it, or choose another --out")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CiqrError(f"cannot create {out_dir}: {exc.strerror or exc}") from None
    evaluate = functools.partial(evaluate_particle, duration_s=settings.duration_s, mu1=settings.mu1,
                                 mu2=settings.mu2, runner=settings.runner)
    state = run_pso(settings.pso_settings(), evaluate, executor=executor, checkpoint=checkpoint, resume=resume,
                    problem=settings.problem(), progress=progress, stop_after=stop_after)
    if state.iteration < settings.iterations:
        return {}
    if state.global_best is None:
        raise CiqrError("no particle gave a usable evaluation: nothing to design")
    best = state.global_best_position
    design = LegDesign(float(best[0]), float(best[1]))
    info = state.best_infos[state.global_best]
    robot = write_robot_file(robot_params(design), out_dir / "robot.toml")
    # The two references are independent trials: through the executor, so
    # they run side by side instead of on this process alone after the swarm.
    reference_map = (executor or InProcessExecutor()).map
    normal, paper = reference_map(functools.partial(reference_fitness, s=settings), [None, PAPER_DESIGN])
    references = {"normal": normal, "paper_table5": paper}
    references["paper_table5"].update(l_cm=PAPER_DESIGN.l_cm, h_cm=PAPER_DESIGN.h_cm)
    doc = design_document(design, info["d_c_cm"], info["d_t_cm"], info["fitness_cm"], {
        "crawl": info["crawl"], "trot": info["trot"],
        "robot_file": robot.name,
        "settings": dataclasses.asdict(settings),
        "problem": settings.problem(),
        "references": references,
    })
    write_text_atomically(out_dir / "design.json", json.dumps(doc, indent=2) + "\n")
    write_text_atomically(out_dir / "iterations.csv", iterations_csv(state))
    write_fitness_plot(state, out_dir / "fitness.png")
    return doc
