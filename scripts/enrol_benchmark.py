"""Enrolment measured: real drones (if ../shared/realdata is here) and synthetic ones, with the
naive healthy-only baseline beside it.

    python scripts/enrol_benchmark.py [--seconds 10 60] [--synthetic 6] [--out FILE.json]

Real Bebop 2 and Mambo (DroneAudioDataset, raw clips only): enrolled on the first E seconds of
clips in name order (the clips are cut from source recordings named in order), judged on the
last 40% of the clips, never one source recording on both sides; raw, and mixed with ESC-50
fold 4 (never in enrolment's noise) at 20, 10, 0 and -5 dB; stand-ins injected into the judged
clips (propsim's broken blades: agreement with propsim's faults only).

Synthetic: airframes drawn from ``fleet_uneven`` at a seed the shipped model never saw (its 40
training airframes are seed 13), each enrolled on 12 healthy flights of 5 s, every flight in a
room, microphone place and recorder of its own, and judged on other flights: healthy, every
damage kind, raw and mixed with ESC-50 fold 4 at 10 and 0 dB.

Baseline: the naive healthy-only detector: a clip's mean log spectrum, its distance to the
nearest enrolled clip, the threshold the 99th percentile of the enrolment clips' own
leave-one-out distances.

Prints one table per drone set and writes every figure as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import soundfile as sf
import torch
from sklearn.metrics import roc_auc_score

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diag.core.features import spectrogram  # noqa: E402
from diag.core.model_file import load_model  # noqa: E402
from diag.core.shipped_model import shipped_model_path  # noqa: E402
from diag.enrolment.enrol import EnrolConfig, enrol  # noqa: E402
from diag.enrolment.stand_ins import BASE_BY_BLADES  # noqa: E402
from propsim.datasets.airframe import load_airframe  # noqa: E402
from propsim.datasets.family import FAMILIES, draw_airframes, load_family  # noqa: E402
from propsim.datasets.noise_bank import NoiseMix, load_noise_bank, noisy_copy  # noqa: E402
from propsim.datasets.recipe import sample_recipe  # noqa: E402
from propsim.io.audio import read_audio, resample  # noqa: E402
from propsim.io.errors import UserError  # noqa: E402
from propsim.listening.inject import draw_injection, inject  # noqa: E402
from propsim.physics.damage import DAMAGE_KINDS  # noqa: E402
from propsim.physics.noise_mix import realdata_root  # noqa: E402
from propsim.physics.synth import render  # noqa: E402

FS = 16000
REAL = {"bebop": 3, "membo": 2}  # folder: blades per propeller
SNRS_REAL = (20.0, 10.0, 0.0, -5.0)
SNRS_SYNTHETIC = (10.0, 0.0)
SYNTHETIC_SEED = 2026
THRUSTS = ("low", "medium", "high")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, nargs="+", default=[10.0, 60.0])
    parser.add_argument("--synthetic", type=int, default=6, help="synthetic airframes")
    parser.add_argument("--out", default="work/enrol_benchmark.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    results = {"real": real_drones(args.seconds), "synthetic": synthetic_drones(args.synthetic)}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1))
    print(f"wrote {args.out}")


# -- real drones -------------------------------------------------------------------------------

def real_drones(seconds_list) -> dict:
    root = realdata_root()
    if root is None:
        print("no shared real data: real drones skipped")
        return {}
    noise = load_noise_bank("esc50-test")
    out = {}
    for drone, blades in REAL.items():
        files = sorted(p for p in (root / "alemadi" / drone).glob("*.wav")
                       if not p.name.startswith("mixed_"))
        judged = files[int(0.6 * len(files)):]
        clips = [_read(p) for p in judged]
        rng = np.random.default_rng(0)
        noisy = {snr: [_mixed(x, noise, snr, rng) for x in clips] for snr in SNRS_REAL}
        stand_ins = _injected(clips, load_airframe(BASE_BY_BLADES[blades]), blades, rng)
        for seconds in seconds_list:
            enrol_files = _first_seconds(files[: int(0.6 * len(files))], seconds)
            row = judge(enrol_files, clips, noisy, stand_ins, blades)
            out[f"{drone}_{seconds:g}s"] = row
            print_row(f"{drone} enrolled on {seconds:g} s", row)
    return out


def _first_seconds(files, seconds):
    """The first files that hold ``seconds`` (and a clip's margin: enrolment counts only what
    its windows cover)."""
    chosen, total = [], 0.0
    for f in files:
        if total >= seconds + 1.0:
            break
        chosen.append(f)
        total += sf.info(str(f)).duration
    return chosen


def _injected(clips, frame, blades, rng) -> dict:
    audio, signature = [], []
    for x in clips:
        for kind in ("prop_a", "prop_b"):
            injection = {**draw_injection(frame, kind, rng), "blades": blades}
            try:
                y, heard = inject(x, FS, injection)
            except UserError:
                continue
            audio.append(y)
            signature.append(heard["signature_db"])
    return {"audio": audio, "signature_db": np.asarray(signature)}


# -- synthetic drones --------------------------------------------------------------------------

def synthetic_drones(n: int) -> dict:
    if n < 1:
        return {}
    frames = draw_airframes(load_family(FAMILIES / "fleet_uneven.yaml"), n, SYNTHETIC_SEED)
    noise = load_noise_bank("esc50-test") if realdata_root() else load_noise_bank("synthetic")
    out = {}
    for i, frame in enumerate(frames):
        with tempfile.TemporaryDirectory() as tmp:
            enrol_files = []
            for k in range(12):
                path = Path(tmp) / f"flight_{k:02d}.wav"
                recipe = sample_recipe(frame, "healthy", THRUSTS[k % 3], 1000 * i + k, 5.0)
                sf.write(path, render(recipe), FS, subtype="FLOAT")
                enrol_files.append(path)
            clips, kinds = _synthetic_tests(frame, 1000 * i + 500)
            rng = np.random.default_rng(i)
            healthy = [c for c, k in zip(clips, kinds) if k == "healthy"]
            faulty = [(c, k) for c, k in zip(clips, kinds) if k != "healthy"]
            noisy = {snr: [_mixed(x, noise, snr, rng) for x in healthy] for snr in SNRS_SYNTHETIC}
            noisy_faulty = {snr: [_mixed(c, noise, snr, rng) for c, _ in faulty]
                            for snr in SNRS_SYNTHETIC}
            row = judge(enrol_files, healthy, noisy,
                        {"audio": [c for c, _ in faulty], "kind": [k for _, k in faulty],
                         "noisy": noisy_faulty}, frame.propeller.blades)
            out[frame.name] = row
            print_row(f"synthetic {frame.name}", row)
    return out


def _synthetic_tests(frame, seed) -> tuple[list, list]:
    kinds = ["healthy"] * 12 + [k for k in ("prop_a", "prop_b", *DAMAGE_KINDS) for _ in range(4)]
    clips = []
    for j, kind in enumerate(kinds):
        recipe = sample_recipe(frame, kind, THRUSTS[j % 3], seed + j, 2.0)
        clips.append(render(recipe).astype(np.float64))
    return clips, kinds


# -- judging -----------------------------------------------------------------------------------

def judge(enrol_files, healthy, noisy: dict, faulty: dict, blades: int) -> dict:
    """Ours and the baseline on the same clips."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "drone.pt"
        enrol(enrol_files, out, load_model(shipped_model_path()),
              EnrolConfig(blades=blades, noise="real" if realdata_root() else "synthetic"),
              progress=False)
        model = load_model(out)
    ours = scorer_ours(model)
    naive = scorer_naive([_read(f) for f in enrol_files])
    return {"enrolled_s": model.metrics["enrolled_s"],
            "ours": figures(ours, healthy, noisy, faulty),
            "naive": figures(naive, healthy, noisy, faulty)}


def scorer_ours(loaded):
    """Log-odds of "faulty" (0 at the enrolled threshold) of each clip."""
    def score(clips):
        with torch.inference_mode():
            return np.array([float(loaded.model(spectrogram(np.asarray(c, np.float32),
                                                            loaded.features)[None])[0, 1])
                             for c in clips])
    return score


def scorer_naive(enrolled):
    """Distance to the nearest enrolled clip's mean log spectrum, minus the threshold."""
    features = np.stack([_log_spectrum(x) for x in enrolled])
    gaps = np.sqrt(((features[:, None] - features[None]) ** 2).sum(-1))
    np.fill_diagonal(gaps, np.inf)
    threshold = np.quantile(gaps.min(1), 0.99)

    def score(clips):
        f = np.stack([_log_spectrum(np.asarray(x)) for x in clips])
        d = np.sqrt(((f[:, None] - features[None]) ** 2).sum(-1)).min(1)
        return d - threshold
    return score


def _log_spectrum(x) -> np.ndarray:
    from diag.core.feature_settings import FeatureSettings
    return spectrogram(np.asarray(x, np.float32), FeatureSettings()).mean(1).numpy()


def figures(score, healthy, noisy: dict, faulty: dict) -> dict:
    s_h = score(healthy)
    s_f = score(faulty["audio"]) if faulty["audio"] else np.zeros(0)
    row = {"false_alarms_raw": float(np.mean(s_h > 0)),
           "false_alarms_noisy": {f"{snr:g}": float(np.mean(score(c) > 0))
                                  for snr, c in noisy.items()}}
    if "signature_db" in faulty:  # real drones: stand-ins, by whether they can be heard
        audible = faulty["signature_db"] >= 0
        row |= {"stand_ins": int(len(s_f)), "audible": int(audible.sum()),
                "detected_audible": _share(s_f[audible] > 0),
                "detected_all": _share(s_f > 0),
                "auc_audible": _auc(s_h, s_f[audible]), "auc_all": _auc(s_h, s_f)}
        noisy_scores = np.concatenate([score(c) for c in noisy.values()])
        row["auc_audible_vs_noisy_healthy"] = _auc(noisy_scores, s_f[audible])
    else:  # synthetic drones: every kind of damage
        kinds = np.asarray(faulty["kind"])
        row["auc_by_kind"] = {k: _auc(s_h, s_f[kinds == k]) for k in dict.fromkeys(kinds)}
        row["detected_by_kind"] = {k: _share(s_f[kinds == k] > 0) for k in dict.fromkeys(kinds)}
        row["auc_all"] = _auc(s_h, s_f)
        row["auc_noisy"] = {f"{snr:g}": _auc(score(noisy[snr]), score(c))
                            for snr, c in faulty["noisy"].items()}
    return row


def print_row(name: str, row: dict) -> None:
    for method in ("ours", "naive"):
        r = row[method]
        noisy = " ".join(f"{k}dB {100 * v:.1f}%" for k, v in r["false_alarms_noisy"].items())
        extra = (f"audible stand-ins {r['audible']}/{r['stand_ins']} detected "
                 f"{_pct(r['detected_audible'])} AUC {_num(r['auc_audible'])}; all AUC "
                 f"{_num(r['auc_all'])}" if "audible" in r else
                 f"AUC all {_num(r['auc_all'])} noisy {r['auc_noisy']} by kind "
                 f"{ {k: round(v, 3) for k, v in r['auc_by_kind'].items()} }")
        print(f"{name:32s} {method:5s} false alarms raw {100 * r['false_alarms_raw']:.1f}%, "
              f"noisy {noisy}; {extra}", flush=True)


def _read(path) -> np.ndarray:
    x, rate = read_audio(path, "float64")
    return resample(x, rate, FS)


def _mixed(x, bank, snr, rng) -> np.ndarray:
    return noisy_copy(np.asarray(x, np.float64), NoiseMix(bank, (snr, snr)), FS, rng)[0]


def _auc(healthy, faulty):
    if not len(faulty) or not len(healthy):
        return None
    return float(roc_auc_score(np.r_[np.zeros(len(healthy)), np.ones(len(faulty))],
                               np.r_[healthy, faulty]))


def _share(flags):
    return float(np.mean(flags)) if len(flags) else None


def _pct(v):
    return "-" if v is None else f"{100 * v:.1f}%"


def _num(v):
    return "-" if v is None else f"{v:.3f}"


if __name__ == "__main__":
    main()
