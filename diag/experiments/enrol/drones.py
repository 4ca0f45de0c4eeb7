"""The drones of an enrolment benchmark: for each, its enrolment audio and the clips it is judged
on (healthy, faulty, and both heard through noise at every SNR band).

A synthetic drone is a member of a family no model was pretrained on, with its own healthy
unevenness (airframe ``unevenness``): enrolled on healthy flights in its own conditions and
judged on flights elsewhere (the other of room and outdoors where its size allows, another
background, a microphone that moves more), every damage kind at drawn severities. A real drone
is enrolled on some of its source recordings and judged on the others; its faults are
propsim's damage of every kind injected into the judged clips, which measures agreement with
propsim's faults only.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import soundfile as sf

from diag.enrolment.stand_ins import KINDS, base_airframe, inject_stand_in
from diag.online.replay import severity as broken_share
from propsim.datasets.airframe import Airframe
from propsim.datasets.family import draw_airframes, load_family
from propsim.datasets.noise_bank import NoiseMix, noisy_copy
from propsim.datasets.recipe import sample_recipe
from propsim.io.audio import read_audio, resample
from propsim.io.errors import UserError
from propsim.listening.inject import recipe_signature_db
from propsim.physics.synth import render

RATE = 16000  # the shipped model's rate; every clip is judged at it
THRUSTS = ("low", "medium", "high")
COLOURS = ("white", "pink", "brown")
TEST_SEED_OFFSET = 500_000
CEILING_SEED_OFFSET = 200_000  # the ceiling's further healthy flights; under the judged ones
REAL_MARGIN_S = 1.0  # judged flights never share a seed with enrolment flights


@dataclass
class Judged:
    """The clips a drone is judged on, each raw; ``bands`` adds every one heard in noise."""
    healthy: list = field(default_factory=list)
    faulty: list = field(default_factory=list)
    kind: list = field(default_factory=list)
    severity: list = field(default_factory=list)  # share of the blade or loading lost; None
    signature_db: list = field(default_factory=list)  # the fault against the clip's own noise
    bands: dict = field(default_factory=dict)  # band -> {"healthy": [...], "faulty": [...]}


@dataclass
class Drone:
    name: str
    blades: int
    enrol_audio: list  # (seconds, samples at RATE): prefixes of it give each enrolment amount
    judged: Judged
    synthetic: bool
    note: str = ""
    # enrolment counts what its windows cover, a little under a short clip's length: a drone
    # of 1 s clips is given this much more audio, so that it is enrolled on the amount asked
    margin_s: float = 0.0
    labelled_faults: list = field(default_factory=list)  # the ceiling's (synthetic drones only)
    # the ceiling's healthy audio: seconds -> flights (the enrolment's, then more in its place)
    ceiling_healthy: Callable[[float], Iterator[np.ndarray]] | None = None


def synthetic_drones(config, seed: int) -> list:
    """The config's synthetic drones (``config`` a ``SyntheticDrones``), flights drawn from
    ``seed``: the airframes stay, the flights change with the benchmark seed."""
    if not config.airframes:
        return []
    frames = draw_airframes(load_family(config.family), config.airframes, config.seed)
    return [(frame, 1_000_003 * seed + 10_007 * i) for i, frame in enumerate(frames)]


def synthetic_drone(frame: Airframe, flights_seed: int, config, seconds: float) -> Drone:
    flights = math.ceil(seconds / config.flight_s)
    enrol = [render(sample_recipe(frame, "healthy", THRUSTS[k % 3], flights_seed + k,
                                  config.flight_s)) for k in range(flights)]
    judged = Judged()
    away = elsewhere(frame) if config.judged_in == "elsewhere" else frame
    test_seed = flights_seed + TEST_SEED_OFFSET
    for j in range(config.healthy_tests):
        judged.healthy.append(render(sample_recipe(away, "healthy", THRUSTS[j % 3],
                                                   test_seed + j, config.test_s)))
    kinds = [k for k in KINDS for _ in range(config.faults_per_kind)]
    for j, kind in enumerate(kinds):
        recipe = sample_recipe(away, kind, THRUSTS[j % 3], test_seed + 1000 + j, config.test_s)
        judged.faulty.append(render(recipe))
        judged.kind.append(kind)
        fault = recipe["fault"]
        judged.severity.append(fault.get("severity", broken_share(recipe)))
        judged.signature_db.append(recipe_signature_db(recipe))
    labelled = [render(sample_recipe(frame, kind, THRUSTS[j % 3], flights_seed + 2000 + j,
                                     config.test_s))
                for j, kind in enumerate(k for k in KINDS
                                         for _ in range(config.ceiling_faults_per_kind))]
    enrol = [np.asarray(x, np.float32) for x in enrol]

    def ceiling_healthy(seconds: float) -> Iterator[np.ndarray]:
        """``config.ceiling_audio_times`` x ``seconds`` of healthy flights in the enrolment's
        own place: the first ``seconds`` enrolled, then flights of further seeds, one at a
        time (at 300 s the whole would be a gigabyte of windows)."""
        wanted = config.ceiling_audio_times * seconds
        for k in range(math.ceil(wanted / config.flight_s)):
            yield (enrol[k] if k * config.flight_s < seconds and k < len(enrol) else
                   render(sample_recipe(frame, "healthy", THRUSTS[k % 3],
                                        flights_seed + CEILING_SEED_OFFSET + k,
                                        config.flight_s)).astype(np.float32))

    return Drone(frame.name, frame.propeller.blades, enrol, judged, synthetic=True,
                 note=f"judged {_where(frame, away)}", labelled_faults=labelled,
                 ceiling_healthy=ceiling_healthy)


def elsewhere(frame: Airframe) -> Airframe:
    """The drone flown somewhere else: the other of room and free field (where the drone and
    microphone fit the rooms), another background colour, three times the microphone jitter."""
    env = frame.environment
    if env.kind == "free_field":  # indoors, hovering low enough for the room
        low, high = env.altitude_m
        other = dataclasses.replace(env, kind="room", altitude_m=(min(low, 1.0), min(high, 1.8)))
    else:
        other = dataclasses.replace(env, kind="free_field")
    colour = COLOURS[(COLOURS.index(frame.background.colour) + 1) % len(COLOURS)]
    mic = dataclasses.replace(frame.microphone, jitter_m=min(1.0, 3 * frame.microphone.jitter_m))
    moved = dataclasses.replace(frame, environment=other,
                                background=dataclasses.replace(frame.background, colour=colour),
                                microphone=mic)
    if moved.problem() is None:
        return moved
    return dataclasses.replace(moved, environment=env)  # too large for the rooms: outdoors


def _where(frame: Airframe, away: Airframe) -> str:
    if away is frame:
        return f"in its enrolment's own conditions ({frame.environment.kind.replace('_', ' ')})"
    return (f"{away.environment.kind.replace('_', ' ')} (enrolled "
            f"{frame.environment.kind.replace('_', ' ')})")


# -- real drones --------------------------------------------------------------------------------

def real_drone(root: Path, drone, config, seed: int, seconds: float) -> Drone:
    """``drone`` (a ``real.config.Drone``) split by source recording at ``config.enrol_share``
    (drawn by ``seed``): the enrolment side's clips in drawn order up to ``seconds``, and every
    clip of the other recordings judged, with stand-ins injected into each."""
    folder = root / drone.folder
    files = sorted(p for p in folder.glob("*.wav")
                   if not p.name.startswith(config.augmented_prefix))
    if not files:
        raise UserError(f"{folder}: no recordings (.wav) to enrol a real drone on")
    groups: dict = {}
    for f in files:
        groups.setdefault(f.name.split(config.recording_separator)[0], []).append(f)
    names = sorted(groups)
    rng = np.random.default_rng(seed)
    order = [names[i] for i in rng.permutation(len(names))]
    cut = max(1, round(config.enrol_share * len(order)))
    enrol_files = [f for name in order[:cut] for f in groups[name]]
    enrol, total = [], 0.0
    for f in enrol_files:
        if total >= seconds + REAL_MARGIN_S:
            break
        enrol.append(read_clip(f).astype(np.float32))
        total += len(enrol[-1]) / RATE
    judged = Judged(healthy=[read_clip(f) for name in sorted(order[cut:]) for f in groups[name]])
    _inject_stand_ins(judged, drone.blades, np.random.default_rng(seed + 1))
    return Drone(Path(drone.folder).name, drone.blades, enrol, judged, synthetic=False,
                 note="faults are propsim's damage of every kind injected into the judged "
                      "recordings (agreement with propsim's faults, not real breaks)",
                 margin_s=REAL_MARGIN_S)


def _inject_stand_ins(judged: Judged, blades: int, rng) -> None:
    """Two stand-ins into each judged clip, the kinds taken in turn over the clips."""
    frame = base_airframe(blades)
    turn = 0
    for clip in judged.healthy:
        for _ in range(2):
            kind, turn = KINDS[turn % len(KINDS)], turn + 1
            try:
                audio, heard = inject_stand_in(clip, RATE, frame, kind, rng, blades)
            except UserError:  # no blade-pass tone heard in this clip: nothing to break
                continue
            judged.faulty.append(audio)
            judged.kind.append(kind)
            judged.severity.append(heard["severity"] if "severity" in heard else  # a break:
                                   1.0 - frame.damaged_length_in(kind)  # the length lost
                                   / frame.propeller.diameter_in)
            judged.signature_db.append(heard["signature_db"])


def read_clip(path: Path) -> np.ndarray:
    samples, rate = read_audio(path, "float64")
    return resample(samples, rate, RATE)


def hear_through_noise(judged: Judged, bank, bands, seed: int) -> None:
    """Every judged clip mixed with ``bank`` at each SNR band (``raw`` as it is)."""
    rng = np.random.default_rng(seed)
    for band in bands:
        if band == "raw":
            judged.bands[band] = {"healthy": judged.healthy, "faulty": judged.faulty}
            continue
        mix = NoiseMix(bank, (float(band), float(band)))
        judged.bands[band] = {part: [noisy_copy(np.asarray(x, np.float64), mix, RATE, rng)[0]
                                     for x in getattr(judged, part)]
                              for part in ("healthy", "faulty")}


def write_enrolment(drone: Drone, seconds: float, folder: Path) -> list[Path]:
    """The first ``seconds`` of the drone's enrolment audio as wav files for ``diag enroll``."""
    folder.mkdir(parents=True, exist_ok=True)
    paths, total = [], 0.0
    for k, clip in enumerate(drone.enrol_audio):
        if total >= seconds + drone.margin_s - 1e-9:
            break
        path = folder / f"enrol_{k:03d}.wav"
        sf.write(path, clip, RATE, subtype="FLOAT")
        paths.append(path)
        total += len(clip) / RATE
    return paths
