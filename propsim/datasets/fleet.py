"""One dataset folder for a whole randomised fleet: N airframes drawn from a family, their clips.

The folder is a dataset folder (docs/ARCHITECTURE.md) whose manifest names every clip's
airframe, plus ``airframes/<name>.yaml``, the resolved YAML of each drawn airframe, so any
member can be generated, rendered or fitted again on its own. Resume and worker invariance are
those of ``propsim.datasets.dataset``: each clip and its row file are written atomically, the
manifest last.
"""

from __future__ import annotations

from pathlib import Path

from propsim.datasets.airframe import THRUST_LEVELS
from propsim.datasets.dataset import (
    MAX_CLIPS,
    cell_counts,
    check_run,
    clip_plan,
    prepare_folder,
    render_plan,
    writing_folder,
)
from propsim.datasets.family import (
    Family,
    check_airframe_count,
    draw_airframes,
    family_conditions,
)
from propsim.datasets.noise_bank import NoiseMix
from propsim.datasets.seeds import clip_seeds
from propsim.io.errors import UserError
from propsim.io.files import write_text, yaml_text


def generate_fleet(family: Family, out: str | Path, airframes: int | None = None,
                   clips_per_cell: int = 2, duration_s: float = 6.0, seed: int = 0,
                   workers: int = 1, progress: bool | None = None,
                   noise: NoiseMix | None = None, executor=None) -> Path:
    """Write (or finish writing) the fleet's dataset folder ``out`` and return it.

    ``clips_per_cell`` healthy clips per thrust level and member, and about as many faulty
    ones, split over prop_a, prop_b and the family's kinds of damage (at least one each).
    ``noise`` mixes a noise bank into every clip (a recipe step).
    """
    n = check_airframe_count(family.airframes if airframes is None else airframes)
    counts = cell_counts(family_conditions(family, clips_per_cell))
    clips = n * sum(counts.values()) * len(THRUST_LEVELS)
    if clips > MAX_CLIPS:
        raise UserError(f"airframes: {n} airframes of {clips // n} clips each are {clips} clips, "
                        f"more than {MAX_CLIPS}; draw fewer airframes or fewer clips per cell")
    frames = draw_airframes(family, n, seed)
    check_run(workers, duration_s, max(f.sample_rate for f in frames))
    # The file's name only: the members' resolved YAML below is what identifies the fleet, and
    # a folder made in one checkout must resume (and be reused) from any other.
    settings = {"family": family.name, "family_file": Path(family.source).name, "airframes": n,
                "root_seed": seed, "clips_per_cell": counts, "duration_s": duration_s,
                "members": [f.to_dict() for f in frames]}
    if noise is not None:  # only then, so folders made without noise resume as before
        settings.update(noise.settings())
    with writing_folder(out) as out:
        clips = prepare_folder(out, settings)
        plan_frames, plan = _member_plans(out, frames, counts, duration_s, seed)
        render_plan(plan_frames, plan, clips, workers, f"propsim {family.name}", progress,
                    noise, executor)
    return out


def _member_plans(out: Path, frames: list, counts: dict, duration_s: float, seed: int):
    """Every member's clips in one plan (its resolved YAML kept under ``out/airframes``)."""
    members = out / "airframes"
    members.mkdir(exist_ok=True)
    plan_frames, plan = [], []
    for frame, root in zip(frames, clip_seeds(seed, len(frames))):
        write_text(members / f"{frame.name}.yaml", yaml_text(frame.to_dict()))
        jobs = clip_plan(frame, counts, duration_s, root)
        plan_frames += [frame] * len(jobs)
        plan += jobs
    return plan_frames, plan
