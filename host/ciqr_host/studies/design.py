"""The caterpillar leg design (Sect. 2.2-2.3): prolegs P = {l, h} (Eq. 11) on
link2 and link3, judged by D = mu1 d_c + mu2 d_t (Eq. 12).

    LegDesign                 one (l, h) pair, in cm as the paper gives it
    robot_params(design)      the simulator's RobotParams of the robot with those prolegs
    write_robot_file()        ... as a self-contained sim/robots-style .toml the World loads
    geometry_fields()         the fields that change the robot's dynamics; geometry_id() hashes them
    evaluate_design()         d_c (one-leg crawl, damage case lost3) and d_t (healthy trot)
    load_design_file()        design.json -> LegDesign (and robot_file_from_design_file())

The paper optimises one (l, h) pair for both limbs ("the limb of robot is
designed to be united"). l runs from the start of the limb; on link2, which
is shorter (a2 = 6.5 cm) than link3 (a3 = 9 cm), an l beyond the limb puts the
apex at the end of the link (a right triangle), so the proleg never overhangs
the knee servo: the robot model requires 0 < l <= link length.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import CiqrError
from ..params_file import read_json_document
from ..qtable import geometry_id_of
from .gait_trial import GaitTrial, GaitTrialResult, run_gait_trial

#: The robot the design starts from (sim/robots/ciqr.toml), and the damage
#: case of the one-leg crawl: Table 6's three legs lost, FL left (Sect. 4.1.3).
BASE_ROBOT = "ciqr"
CRAWL_DAMAGE = "lost3"
TROT_DAMAGE = "none"
DESIGN_FORMAT = "ciqr-leg-design"
DESIGN_VERSION = 1


@dataclass(frozen=True)
class LegDesign:
    """One proleg pair (Fig. 5): the same triangle on link2 and link3."""

    l_cm: float  # from the start of the limb to the foot of the altitude
    h_cm: float  # altitude of the triangle, on the ventral side


@dataclass(frozen=True)
class DesignFitness:
    """Eq. 12 and its parts for one design, cm."""

    d_c_cm: float  # one-leg caterpillar crawl (lost3), Eq. 15 distance
    d_t_cm: float  # healthy trot, Eq. 15 distance
    fitness_cm: float  # mu1 d_c + mu2 d_t
    crawl: GaitTrialResult
    trot: GaitTrialResult


def base_robot_params():
    """RobotParams of the robot the designs start from (sim/robots/ciqr.toml)."""
    from ciqr_sim.robot_model import load_robot

    return load_robot(BASE_ROBOT)


def robot_params(design: LegDesign | None, base=None):
    """RobotParams of the base robot with this design's prolegs (None: no prolegs, the normal robot)."""
    base = base if base is not None else base_robot_params()
    if design is None:
        return dataclasses.replace(base, name="normal", prolegs=dataclasses.replace(base.prolegs, enabled=False))
    if not (design.l_cm > 0.0 and design.h_cm > 0.0 and math.isfinite(design.l_cm) and math.isfinite(design.h_cm)):
        raise CiqrError(f"a proleg needs l > 0 and h > 0 cm (got l={design.l_cm}, h={design.h_cm})")
    l_m, h_m = design.l_cm / 100.0, design.h_cm / 100.0
    legs = base.legs
    if l_m > legs.a3_m:
        raise CiqrError(f"l = {design.l_cm} cm is beyond link3 ({legs.a3_m * 100:g} cm)")
    prolegs = dataclasses.replace(base.prolegs, enabled=True,
                                  link2_l_m=min(l_m, legs.a2_m), link2_h_m=h_m,
                                  link3_l_m=l_m, link3_h_m=h_m)
    return dataclasses.replace(base, name="ciqr_design", prolegs=prolegs)


def geometry_fields(params) -> dict[str, Any]:
    """The robot fields a learned behaviour depends on, flat and named with units.

    What goes in: everything that shapes the legs' contact with the ground and
    their mass: the DH link lengths, the prolegs (on/off; l and h per link;
    thickness, density and friction, which set their mass and grip), the foot
    (radius, friction). What stays out: names, fitness numbers, seeds and the
    rest of the robot (body, servos, limits), which no leg design changes. A
    robot without prolegs hashes the same whatever l and h its file still lists.
    """
    legs, pro = params.legs, params.prolegs
    fields: dict[str, Any] = {
        "a1_m": float(legs.a1_m), "a2_m": float(legs.a2_m), "a3_m": float(legs.a3_m),
        "foot_radius_m": float(legs.foot_radius_m), "foot_friction": float(legs.foot_friction),
        "prolegs": bool(pro.enabled),
    }
    if pro.enabled:
        fields.update({
            "proleg_link2_l_m": float(pro.link2_l_m), "proleg_link2_h_m": float(pro.link2_h_m),
            "proleg_link3_l_m": float(pro.link3_l_m), "proleg_link3_h_m": float(pro.link3_h_m),
            "proleg_thickness_m": float(pro.thickness_m), "proleg_density_kg_m3": float(pro.density_kg_m3),
            "proleg_friction": float(pro.friction),
        })
    return fields


def geometry_id(params) -> int:
    """robot.geometry_id of a robot: qtable.geometry_id_of() over geometry_fields()
    (CRC-32 of their canonical JSON, floats compared as float32)."""
    return geometry_id_of(geometry_fields(params))


def _toml_value(value):
    return list(value) if isinstance(value, tuple) else value


def robot_file_text(params) -> str:
    """A complete robot parameter file (no `base`), readable by ciqr_sim.robot_model.load_robot()."""
    import tomli_w

    doc: dict[str, Any] = {"name": params.name}
    for f in dataclasses.fields(params):
        if f.name == "name":
            continue
        section = getattr(params, f.name)
        doc[f.name] = {k: _toml_value(v) for k, v in dataclasses.asdict(section).items()}
    header = ("# Generated by `ciqr design` (ciqr_host.studies.design): sim/robots/ciqr.toml\n"
              f"# with the designed prolegs. Geometry id 0x{geometry_id(params):08x}.\n\n")
    return header + tomli_w.dumps(doc)


def write_robot_file(params, path: Path) -> Path:
    """Write `params` as a robot file at `path` (the World's `robot` setting takes the path)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(robot_file_text(params))
    return path


def evaluate_design(design: LegDesign | None, directory: Path, duration_s: float, mu1: float, mu2: float,
                    seed: int = 0, runner: str = "firmware") -> DesignFitness:
    """Eq. 12 for one design: crawl on one leg (lost3) and trot healthy, each `duration_s`.

    `directory` receives the robot file (the caller owns it; one per evaluation);
    `runner` is gait_trial's (the firmware in the loop, or its gaits open loop)."""
    robot = write_robot_file(robot_params(design), Path(directory) / "robot.toml")
    crawl = run_gait_trial(GaitTrial(str(robot), CRAWL_DAMAGE, "crawl", duration_s, seed, runner))
    trot = run_gait_trial(GaitTrial(str(robot), TROT_DAMAGE, "trot", duration_s, seed, runner))
    # Eq. 15's distance, the paper's "distance traveled" (design_study.py says why).
    d_c, d_t = crawl.distance_cm, trot.distance_cm
    return DesignFitness(d_c, d_t, mu1 * d_c + mu2 * d_t, crawl, trot)


# ------------------------------------------------------------- design.json
def design_document(design: LegDesign, d_c_cm: float, d_t_cm: float, fitness_cm: float,
                    extra: dict[str, Any]) -> dict[str, Any]:
    """The content of design.json: the design, Eq. 12's parts, its geometry id, and `extra`."""
    params = robot_params(design)
    return {
        "format": DESIGN_FORMAT,
        "version": DESIGN_VERSION,
        "l_cm": design.l_cm,
        "h_cm": design.h_cm,
        "d_c_cm": d_c_cm,
        "d_t_cm": d_t_cm,
        "fitness_cm": fitness_cm,
        "geometry_id": f"0x{geometry_id(params):08x}",
        "geometry_fields": geometry_fields(params),
        **extra,
    }


def load_design_file(path: Path) -> LegDesign:
    """Read design.json; CiqrError (one line) names what is wrong."""
    path = Path(path)
    doc = read_json_document(path, what="leg design file", fmt=DESIGN_FORMAT, version=DESIGN_VERSION,
                             missing=f"design file not found: {path}")
    try:
        design = LegDesign(float(doc["l_cm"]), float(doc["h_cm"]))
    except (KeyError, TypeError, ValueError):
        raise CiqrError(f"{path}: l_cm and h_cm must be numbers") from None
    params = robot_params(design)
    stored = doc.get("geometry_id")
    if stored is not None and stored != f"0x{geometry_id(params):08x}":
        raise CiqrError(f"{path}: geometry id {stored} does not match its l and h "
                        f"(0x{geometry_id(params):08x}): the base robot changed since it was designed")
    return design


def robot_file_from_design_file(design_path: Path, robot_path: Path) -> Path:
    """design.json -> a robot .toml for WorldSettings(robot=str(path))."""
    return write_robot_file(robot_params(load_design_file(design_path)), robot_path)
