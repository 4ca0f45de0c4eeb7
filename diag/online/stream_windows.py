"""Fine-tuning data for the streaming detector: windows of a flight, as the detector hears them.

A propsim dataset (``propsim generate``) holds clips of one constant thrust and one condition.
The detector instead judges a sliding window of a flight that ramps between thrust levels, and
in the hops right after a blade breaks its window is part healthy, part broken. A model that
never saw either calls a ramp faulty now and then (false alarms) and stays unsure while the
broken part of its window grows (delay). This module renders clips of exactly such windows:

- healthy: an excerpt of a healthy render whose thrust moves (holds and ramps drawn as in the
  online environment, with shorter holds so that most excerpts hold a ramp or its ends), from
  anywhere in the render, take-off included;
- faulty: an excerpt of a render in which a blade breaks (``fault_onset_s``, continuous phase)
  ``broken_s`` seconds before the excerpt ends, ``broken_s`` drawn in ``broken_range_s``. The
  clip is labelled faulty: the window has heard the break. Nothing before a break is labelled
  faulty.

Where this data may come from, honestly: it is synthetic, rendered from the *target airframe's
YAML*, the digital twin a user fits to their drone (``propsim fit``) before deploying. The few
real recordings of the target (the fine-tuning shots) stay the only real labels; this adds
simulated views of the same airframe in situations that are hard to record (a blade breaking
in flight). It never uses the flights that ``diag latency`` reports on: those are drawn by the
environment from their own seeds.

The folder has the dataset-folder shape of docs/ARCHITECTURE.md (``manifest.csv``, ``clips/*.wav``,
``dataset.yaml``); each row keeps its recipe plus ``excerpt_start_s``, so a clip re-renders bit
for bit: ``render(recipe)[start:start + clip samples]``.

    diag stream-windows quad_b --out DIR [--clips-per-class N]
        [--finetune propnet_B_10shots.pt --model-out propnet_B_10shots_stream.pt]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from diag.online.flight import BASE_THRUST, FAULT_CONDITIONS, draw_thrust_profile
from propsim.datasets.airframe import Airframe, load_airframe
from propsim.datasets.recipe import sample_recipe
from propsim.datasets.seeds import clip_seeds
from propsim.io.audio import write_wav
from propsim.io.console import progress_disabled
from propsim.io.dataset_folder import generated_row, write_manifest
from propsim.io.errors import UserError
from propsim.io.files import write_text, yaml_text
from propsim.physics.synth import render_with_rpm

LEAD_S = 1.0  # rendered before the excerpt (and before a break): the gain reference, reverb


def clip_plan(clips_per_class: int, seed: int) -> list[dict]:
    """Healthy clips, then faulty ones alternating prop_a / prop_b, each with its own seed."""
    conditions = ["healthy"] * clips_per_class + [
        FAULT_CONDITIONS[i % len(FAULT_CONDITIONS)] for i in range(clips_per_class)]
    return [{"id": f"stream_{c}_{i:04d}", "condition": c, "seed": clip_seed}
            for i, (c, clip_seed) in enumerate(zip(conditions, clip_seeds(seed, len(conditions))))]


def render_window(frame: Airframe, condition: str, seed: int, clip_s: float = 1.0,
                  broken_range_s=(0.15, 1.0), hold_s=(0.3, 2.0), ramp_s=(0.5, 2.0)):
    """One clip (samples, manifest row without path): an excerpt of ``clip_s`` seconds."""
    lo, hi = float(broken_range_s[0]), min(float(broken_range_s[1]), clip_s)
    if not 0 < lo <= hi:
        raise UserError(f"broken_range_s: need 0 < min <= max, got {list(broken_range_s)}")
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    total_s = LEAD_S + 2 * clip_s
    # Healthy windows may start at take-off (the detector hears it); a faulty one keeps LEAD_S
    # before its break, where the render takes its gain from.
    start_s = float(rng.uniform(0.0 if condition == "healthy" else LEAD_S, total_s - clip_s))
    broken_s = float(rng.uniform(lo, hi))
    profile = draw_thrust_profile(rng, total_s, hold_s, ramp_s)
    recipe_seed = int(rng.integers(2**63))
    onset = None if condition == "healthy" else start_s + clip_s - broken_s
    recipe = sample_recipe(frame, condition, BASE_THRUST, recipe_seed, total_s,
                           fault_onset_s=onset, thrust_profile=[list(p) for p in profile])
    fs = frame.sample_rate
    first, size = int(round(start_s * fs)), int(round(clip_s * fs))
    samples, rotor_rpm = render_with_rpm(recipe)
    row = generated_row({**recipe, "rotor_rpm": rotor_rpm}, "")
    row.update(duration_s=size / fs, excerpt_start_s=first / fs)
    return samples[first:first + size], row


def make_stream_dataset(airframe, out: str | Path, clips_per_class: int = 100,
                        clip_s: float = 1.0, seed: int = 0, broken_range_s=(0.15, 1.0),
                        progress: bool | None = None) -> Path:
    """Write the folder ``out``: ``clips_per_class`` healthy and as many faulty windows.
    ``progress``: a bar per rendered window (None: only on a terminal); 600 windows take
    minutes on two cores, and nothing else is printed meanwhile."""
    if int(clips_per_class) != clips_per_class or clips_per_class < 1:
        raise UserError(f"clips_per_class: a whole number >= 1, got {clips_per_class}")
    if not clip_s > 0:
        raise UserError(f"clip_s: must be greater than 0 seconds, got {clip_s}")
    frame = airframe if isinstance(airframe, Airframe) else load_airframe(airframe)
    out = Path(out)
    if (out / "manifest.csv").exists():
        raise UserError(f"{out}: already holds a dataset; use another folder or delete it")
    (out / "clips").mkdir(parents=True, exist_ok=True)
    rows = []
    plan = clip_plan(int(clips_per_class), seed)
    for job in tqdm(plan, desc="stream windows", unit="clip", disable=progress_disabled(progress)):
        samples, row = render_window(frame, job["condition"], job["seed"], clip_s, broken_range_s)
        path = f"clips/{job['id']}.wav"
        write_wav(out / path, samples, frame.sample_rate)
        rows.append({**row, "path": path})
    settings = {"kind": "stream windows", "airframe": frame.to_dict(), "root_seed": seed,
                "clips_per_class": int(clips_per_class), "clip_s": clip_s,
                "broken_range_s": list(broken_range_s), "lead_s": LEAD_S}
    write_text(out / "dataset.yaml", yaml_text({"settings": settings}))
    write_manifest(out, rows, "stream_windows")
    return out


# The recipe measured on quad_b (docs/online_detection.md): 300 windows per class, 30 of them for
# early stopping, the body at 0.3x the head's rate (it must learn partly broken windows).
STREAM_FINETUNE = {"new_head": False, "epochs": 30, "patience": 6, "body_lr_scale": 0.3}


def finetune_stream(model_file, airframe, out, data_dir, clips_per_class: int = 300,
                    val_per_class: int = 30, seed: int = 11, **config) -> dict:
    """Fine-tune an already fine-tuned model further on stream windows of ``airframe``.

    Renders ``make_stream_dataset(airframe, data_dir, clips_per_class, clip_s=the model's
    training window, seed=seed)`` unless ``data_dir`` already holds it, then ``train.finetune``
    keeping the model's head (its classes stay), ``val_per_class`` windows per class for early
    stopping, the rest for training. ``config``: overrides of ``STREAM_FINETUNE`` and
    ``finetune_config``.
    """
    from diag.core.model_file import load_model
    from diag.core.train import finetune, finetune_config

    if not 0 < val_per_class < clips_per_class:
        raise UserError(f"val_per_class: need 0 < val_per_class < clips_per_class, got "
                        f"{val_per_class} of {clips_per_class}")
    loaded = load_model(model_file)
    clip_s = float(loaded.train_config.get("window_s", 1.0))
    if not (Path(data_dir) / "manifest.csv").exists():
        make_stream_dataset(airframe, data_dir, clips_per_class, clip_s, seed,
                            progress=config.get("progress"))
    cfg = finetune_config(**{**STREAM_FINETUNE, "val_per_class": val_per_class,
                             "window_s": clip_s, **config})
    return finetune(model_file, data_dir, clips_per_class - val_per_class, out, cfg)


def run(args) -> int:
    """``diag stream-windows``: the dataset, and with ``args.finetune`` the tuned model too."""
    if args.finetune:
        if not args.model_out:
            raise UserError("--finetune needs --model-out")
        # Bars on a terminal (the render and every epoch), as diag finetune shows them.
        r = finetune_stream(args.finetune, args.airframe, args.model_out, args.out,
                            args.clips_per_class, max(1, args.clips_per_class // 10),
                            seed=args.seed)
        metrics = {k: v for k, v in r["metrics"].items() if k != "history"}
        print(json.dumps({"dataset": args.out, "model": r["model"], "metrics": metrics}))
        return 0
    out = make_stream_dataset(args.airframe, args.out, args.clips_per_class, args.clip_s,
                              args.seed)
    print(json.dumps({"dataset": str(out)}))
    return 0

