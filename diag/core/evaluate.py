"""Scoring a model on a dataset folder, predicting single files, and showing the results.

Whole clips are judged: propnet reads the full clip at once, paper_cnn averages its class
probabilities over half-overlapping windows of its fixed size (``models.clip_probabilities``).
``p_faulty`` is always 1 - P(healthy), so a three-class model scores as a detector too.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from sklearn import metrics as skm

from diag.core.admission import check_long_enough, is_long, predict_rows
from diag.core.data import CLASS_SETS, Dataset, class_index, load_datasets
from diag.core.features import samples_spectrogram
from diag.core.long_files import in_file_order, long_file_probabilities, torch_runtime
from diag.core.model_file import LoadedModel, as_loaded, p_faulty
from diag.core.models import clip_probabilities
from propsim.datasets.airframe import CONDITIONS, THRUST_LEVELS
from propsim.io.audio import read_audio
from propsim.io.errors import UserError
from propsim.io.files import write_figure
from propsim.listening.heard import rotor_heard


def evaluate(model_file: str | Path | LoadedModel, dataset,
             plots: str | Path | None = None) -> dict:
    """Metrics of the model on every clip of ``dataset`` (a folder or a Dataset)."""
    loaded = as_loaded(model_file)
    data = load_datasets([dataset])
    specs, unheard, long = [], [], {}
    for i, clip in enumerate(data.clips):
        if is_long(clip.path):  # judged in blocks: memory stays flat whatever the length
            long[i] = long_file_probabilities(loaded, clip.path)[0]
            continue
        samples, rate = read_audio(clip.path)
        specs.append(samples_spectrogram(samples, rate, loaded.features, clip.path))
        check_long_enough(loaded, specs[-1], clip.path)
        if not rotor_heard(samples, rate).heard:
            unheard.append(str(clip.path))
    probs = in_file_order(clip_probabilities(loaded.model, specs) if specs else None, long,
                      len(data.clips), len(loaded.classes))
    result = score(probs, data, loaded.classes)
    # Scored all the same (a dataset's truth is the user's), but said: no rotor was heard in them.
    result = {"model": loaded.path, "dataset": data.name, **result, "no_rotor_heard": unheard}
    if plots is not None:
        result["plots"] = [str(plot_confusion(result, Path(plots) / "confusion.png"))]
    return result


def predict(model_file: str | Path | LoadedModel, files: Sequence) -> list[dict]:
    """One row per file, in the order given, each judged on its own (``admission.predict_rows``,
    the same admission of audio as an ``.onnx``'s): ``{path, p_faulty, predicted, tone_db}``;
    for a file with no rotor in it (toneless noise) ``predicted`` is None and ``note`` says
    why; for one that cannot be judged (unreadable, silent, absurdly loud, too short, wrong
    rate) ``error`` holds the reason and the other files are judged all the same."""
    loaded = as_loaded(model_file)
    return predict_rows(loaded, files, torch_runtime(loaded))


def score(probs, dataset: Dataset, classes: Sequence[str]) -> dict:
    """Metrics from per-clip class probabilities (clips, classes) against the dataset's truth.

    A three-class model on a dataset without usable conditions is scored healthy/faulty.
    """
    probs = np.asarray(probs, dtype=np.float64)
    classes = list(classes)
    faulty_p = p_faulty(probs, classes)
    truth, pred, names = _truth_and_prediction(probs, dataset, classes)
    faulty = np.array([c.label == "faulty" for c in dataset.clips])
    labels = list(range(len(names)))
    binary = len(names) == 2
    result = {
        "n": len(truth),
        "accuracy": float(skm.accuracy_score(truth, pred)),
        "balanced_accuracy": _balanced(truth, pred),
        # F1 needs both sides of the truth; on a one-class set it is undefined, like ROC AUC.
        "f1": (float(skm.f1_score(truth, pred, labels=labels,
                                  average="binary" if binary else "macro", zero_division=0))
               if len(np.unique(truth)) > 1 else None),
        "roc_auc": (float(skm.roc_auc_score(faulty, faulty_p))
                    if 0 < faulty.sum() < len(faulty) else None),
        "classes": names,
        "confusion": skm.confusion_matrix(truth, pred, labels=labels).tolist(),
    }
    for column in ("thrust", "condition"):
        if dataset.has(column):
            result[f"by_{column}"] = _breakdown(dataset, column, truth == pred)
    return result


def _truth_and_prediction(probs, dataset, classes):
    predicted = probs.argmax(axis=1)
    if tuple(classes) != CLASS_SETS["binary"]:
        try:
            truth = np.array([class_index(c, classes) for c in dataset.clips])
            return truth, predicted, classes
        except UserError:
            pass  # no usable conditions: fall back to healthy / faulty
    healthy = classes.index("healthy")
    truth = np.array([int(c.label == "faulty") for c in dataset.clips])
    return truth, (predicted != healthy).astype(int), ["healthy", "faulty"]


def _balanced(truth, pred) -> float:
    # Balanced accuracy over the classes present (sklearn warns when a class is absent).
    present = np.unique(truth)
    return float(np.mean([(pred[truth == k] == k).mean() for k in present]))


def _breakdown(dataset: Dataset, column: str, correct: np.ndarray) -> dict:
    values = [getattr(c, column) or "" for c in dataset.clips]
    out = {}
    for value in sorted(set(values), key=_natural_order):
        mask = np.array([v == value for v in values])
        out[value] = {"n": int(mask.sum()), "accuracy": float(correct[mask].mean())}
    return out


def _natural_order(value: str) -> tuple:
    """low, medium, high and healthy, prop_a, prop_b in that order; anything else after, a-z."""
    known = (*THRUST_LEVELS, *CONDITIONS)
    return (known.index(value), "") if value in known else (len(known), value)


def format_table(result: dict) -> str:
    """A plain-text report: headline metrics, confusion matrix, breakdowns."""
    lines = [f"model    {result.get('model', '')}", f"dataset  {result.get('dataset', '')}",
             f"clips    {result['n']}", ""]
    for key in ("accuracy", "balanced_accuracy", "f1", "roc_auc"):
        value = result[key]
        lines.append(f"{key:<18} {'n/a' if value is None else f'{value:.4f}'}")
    if result.get("no_rotor_heard"):
        lines.append(f"no rotor heard in {len(result['no_rotor_heard'])} of {result['n']} clips "
                     f"(silence or toneless noise), first {result['no_rotor_heard'][0]}")
    names = result["classes"]
    width = max(8, *(len(n) for n in names)) + 2
    lines += ["", "confusion (rows: truth, columns: predicted)",
              " " * width + "".join(f"{n:>{width}}" for n in names)]
    for name, row in zip(names, result["confusion"]):
        lines.append(f"{name:<{width}}" + "".join(f"{v:>{width}}" for v in row))
    for column in ("thrust", "condition"):
        part = result.get(f"by_{column}")
        if part:
            lines += ["", f"by {column:<15}{'n':>6}{'accuracy':>10}"]
            lines += [f"   {value:<15}{row['n']:>6}{row['accuracy']:>10.4f}"
                      for value, row in part.items()]
    return "\n".join(lines)


def _confusion_title(result: dict) -> str:
    """Which model on which data: ``title`` if the caller gave one, else the file names."""
    if result.get("title"):
        return result["title"]
    model, data = Path(result.get("model") or "model").name, result.get("dataset") or "data"
    return f"{model} on {Path(str(data)).name}"


def plot_confusion(result: dict, path: str | Path) -> Path:
    """Confusion-matrix PNG, written to a temporary name and renamed into place."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{path.parent}: cannot create the plot folder: "
                        f"{exc.strerror or exc}") from None
    matrix, names = np.array(result["confusion"]), result["classes"]
    fig, ax = plt.subplots(figsize=(1.2 * len(names) + 2, 1.2 * len(names) + 1.5))
    ax.imshow(matrix, cmap="Blues")
    for (i, j), v in np.ndenumerate(matrix):
        ax.text(j, i, str(v), ha="center", va="center",
                color="white" if v > matrix.max() / 2 else "black")
    ax.set(xticks=range(len(names)), yticks=range(len(names)), xticklabels=names,
           yticklabels=names, xlabel="predicted", ylabel="truth")
    ax.set_title(f"{_confusion_title(result)}\naccuracy {100 * result['accuracy']:.1f}%, "
                 f"n = {result['n']} clips", fontsize=9, wrap=True)
    fig.tight_layout()
    try:
        write_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)
    return path
