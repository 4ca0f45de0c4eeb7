"""An exported model (``diag export``) judged by ONNX Runtime, with no torch anywhere.

The ONNX graph takes spectrogram windows, ``spectrogram`` (batch, freq, frames) float32, and
gives ``probabilities`` (batch, classes); ``diag/core/numpy_features.py`` makes its input. The
file's metadata property ``propdiag`` holds, as JSON, what the ``.pt`` model file holds besides
the weights: the model's name and arguments, the feature settings, the classes, the training
settings and the precision, so an ``.onnx`` refuses data made with other features just as the
``.pt`` does, and a file without it is refused as not ours.

Opening one checks it as the ``.pt`` loader checks its file: the fields by the same rules
(``model_fields``), then against the graph (the input's frequency rows and frames, the output
``[batch, classes]``, so a huge declared output is refused before anything runs), then each
field against the checksum export wrote of it (a class list swapped or a hop changed by hand is
refused, naming the field), then one run on a small zero window, whose output must be class
probabilities, as every later run's must.

Memory is bounded before anything runs, whatever the graph holds: a window's size by
``MAX_WINDOW_CELLS`` (from the declared shapes and the metadata), and everything a graph
allocates while it runs by ONNX Runtime's shared CPU arena, capped at ``MAX_RUN_BYTES`` for
the process (a 3 KB graph that builds a [20000, 20000] tensor inside is refused, not given
1.6 GB). Nothing is constant-folded when a session opens: ORT's folding allocates outside the
arena (up to 1 GB per tensor), and our exports are folded already by the exporter.

Files are judged through the same admission of audio as the ``.pt`` path
(``admission.predict_rows``): level, rate, no rotor heard, long files in blocks.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from diag.core.admission import Runtime, predict_rows
from diag.core.feature_settings import FeatureSettings, check_features
from diag.core.model_fields import MAX_SIZE_ARGUMENT, check_fields, features_of
from diag.core.numpy_features import spectrogram
from diag.core.verdict import window_starts
from propsim.io.errors import UserError

METADATA_KEY = "propdiag"
FORMAT = "propdiag-onnx"
# 2: ``checksums``, one per field, which opening requires (a version 1 file has none)
FORMAT_VERSION = 2
PRECISIONS = ("fp32", "int8")
METADATA_TYPES = {"precision": str, "source": str, "checksums": dict}
PROBABILITY_TOLERANCE = 1e-3  # a row of class probabilities sums to 1 within this
BATCH = 64  # windows per run
INPUT, OUTPUT = "spectrogram", "probabilities"
# ONNX Runtime's QDQ propagation would move the quantisation of an int8 file's first fp32 block
# (onnx_export.single_channel_convolutions) up above its max pool, onto a uint8 max pool that is
# about 8x slower than the fp32 one; the values are the same either way (a max commutes with
# quantisation). A graph without QDQ nodes is not touched by it.
DISABLED_OPTIMIZERS = ["QDQPropagationTransformer", "ConstantFolding"]
# What one process's graphs may hold while they run: propnet judging a minute of audio in one
# window needs tens of MB, a batch of windows less; ten times more is a tampered graph.
MAX_RUN_BYTES = 1 << 30
MAX_WINDOW_CELLS = 4_000_000  # frequency rows x frames of one window: 16 MB of float32
PROBE_FRAMES = 256  # the probe of a model that takes any number of frames: at most this many
_ARENA = {"registered": False}
INSTALL_HINT = ('ONNX Runtime is not installed: pip install onnxruntime '
                '(or pip install -e ".[onnx]")')


@dataclass
class OnnxModel:
    session: object  # onnxruntime.InferenceSession
    name: str
    features: FeatureSettings
    classes: list[str]
    fixed_frames: int | None
    precision: str  # fp32 or int8
    window_frames: int | None = None  # an enrolled detector's window (verdict.window_starts)
    train_config: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    version: str = ""
    path: str = ""
    backend = "onnxruntime"
    model = None  # no torch module here

    def window_probabilities(self, windows) -> np.ndarray:
        """Class probabilities (windows, classes), float32, of spectrogram windows of one shape;
        a graph that fails on them, or answers anything but class probabilities, is refused."""
        batch = np.stack([np.asarray(w, dtype=np.float32) for w in windows])
        try:
            out = self.session.run([OUTPUT], {INPUT: batch})[0]
        except Exception as exc:  # ORT's own types, with long texts
            raise UserError(f"{self.path}: ONNX Runtime cannot judge windows of shape "
                            f"{list(batch.shape)}: {_run_failure(exc)}") from None
        check_probabilities(out, len(batch), len(self.classes), self.path)
        return out


def load_onnx_model(path: str | Path, features: FeatureSettings | None = None,
                    threads: int | None = None) -> OnnxModel:
    """Open an exported model; ``features``, if given, must equal the file's settings.
    ``threads``: ONNX Runtime's intra-op threads (default: its own choice)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such model file")
    # Read first without optimising, so nothing in the graph is folded (allocated) or run
    # before the metadata and the declared shapes are checked.
    unoptimised = runtime_session(path, threads, optimise=False)
    if [i.name for i in unoptimised.get_inputs()][:1] == ["frames"]:  # a streamnet's step graph
        from diag.core.onnx_stream import load_stream_onnx
        return load_stream_onnx(path, features, threads)
    record = _metadata(unoptimised, path)
    settings = features_of(path, record)
    if features is not None:
        check_features(settings, features, path)
    fixed = _frames(record.get("fixed_frames"), "fixed_frames", path)
    # An enrolled detector's window, which the graph (traced on one window) cannot cut.
    window = _frames(record.get("model_kwargs", {}).get("window_frames"),
                     "model_kwargs.window_frames", path)
    _check_graph(unoptimised, path, settings, record["classes"], fixed)
    _check_checksums(record, path)
    frames = window or fixed or min(PROBE_FRAMES, max(1, settings.frames_for_seconds(1.0)))
    _check_window_size(path, settings.n_bins, frames, "model_kwargs.window_frames" if window
                       else "fixed_frames" if fixed else "features")
    model = OnnxModel(runtime_session(path, threads), record["model"], settings,
                      list(record["classes"]), fixed, record.get("precision", "fp32"), window,
                      record.get("train_config", {}), record.get("metrics", {}),
                      record.get("version", ""), str(path))
    model.window_probabilities([np.zeros((settings.n_bins, frames), np.float32)])  # the probe
    return model


def _check_window_size(path: Path, rows: int, frames: int, field_name: str) -> None:
    """A window of the declared size, refused before one is made when it is beyond any model's
    (a batch of them is made for every run)."""
    if rows * frames > MAX_WINDOW_CELLS:
        raise UserError(f"{path}: propdiag metadata {field_name} gives windows of {rows} "
                        f"frequency rows x {frames} frames, {rows * frames * 4 / 1e6:.3g} MB; "
                        f"a propdiag model's window holds at most {MAX_WINDOW_CELLS:,} values")


def _frames(size, name: str, path: Path) -> int | None:
    """A number of frames the metadata gives: null, or a whole number in range."""
    if size is not None and (isinstance(size, bool) or not isinstance(size, int)
                             or not 1 <= size <= MAX_SIZE_ARGUMENT):
        raise UserError(f"{path}: propdiag metadata {name} must be null or a whole number of "
                        f"frames from 1 to {MAX_SIZE_ARGUMENT}, got {size!r}")
    return size


def runtime_session(source: Path | bytes, threads: int | None, optimise: bool = True):
    """An ONNX Runtime session on an ``.onnx`` file or a graph in memory, with the options
    every propdiag session uses; ``threads``: ORT's intra- and inter-op threads (None: its own);
    ``optimise``: False only to read what the file declares (no constant is folded)."""
    try:
        import onnxruntime as ort
    except ImportError:
        raise UserError(INSTALL_HINT) from None
    options = ort.SessionOptions()
    options.log_severity_level = 3  # errors only: a refusal stays one line, without ORT's notes
    if _bounded_arena(ort):
        options.add_session_config_entry("session.use_env_allocators", "1")
    if not optimise:
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    if threads is not None:
        options.intra_op_num_threads = options.inter_op_num_threads = threads
    try:
        model = source if isinstance(source, bytes) else str(source)
        return ort.InferenceSession(model, options, providers=["CPUExecutionProvider"],
                                    disabled_optimizers=DISABLED_OPTIMIZERS)
    except Exception:  # ORT raises its own types, with long texts, for a file that is not ONNX
        where = "the graph" if isinstance(source, bytes) else source
        raise UserError(f"{where}: not a readable ONNX model") from None


def _bounded_arena(ort) -> bool:
    """Register, once per process, ORT's shared CPU arena capped at ``MAX_RUN_BYTES``; a
    session that uses it (``session.use_env_allocators``) fails a run that would allocate more,
    instead of taking the memory. False where it cannot be registered (an ORT without it)."""
    if not _ARENA["registered"]:
        try:
            info = ort.OrtMemoryInfo("Cpu", ort.OrtAllocatorType.ORT_ARENA_ALLOCATOR, 0,
                                     ort.OrtMemType.DEFAULT)
            ort.create_and_register_allocator(info, ort.OrtArenaCfg(MAX_RUN_BYTES, -1, -1, -1))
        except Exception as exc:  # ORT's own types; "already registered" still bounds us
            if "already" not in str(exc).lower():
                return False
        _ARENA["registered"] = True
    return True


def metadata_record(session, path: Path, required: Sequence[str], what: str = "") -> dict:
    """propdiag's metadata of a graph, parsed: JSON, a mapping with the format marker and every
    ``required`` key (``what`` names the kind of graph in the refusal)."""
    text = session.get_modelmeta().custom_metadata_map.get(METADATA_KEY)
    if text is None:
        raise UserError(f"{path}: an ONNX model without propdiag's metadata (not made by "
                        f"diag export), so its feature settings are unknown")
    try:
        record = json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        raise UserError(f"{path}: propdiag metadata is not valid JSON") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise UserError(f"{path}: propdiag metadata lacks the '{FORMAT}' format marker")
    missing = [k for k in required if k not in record]
    if missing:
        raise UserError(f"{path}: propdiag metadata {what}lacks {', '.join(missing)}")
    return record


def _metadata(session, path: Path) -> dict:
    record = metadata_record(session, path, ("model", "features", "classes"))
    check_fields(path, record, METADATA_TYPES)
    version = record.get("format_version", 0)
    if version > FORMAT_VERSION:
        raise UserError(f"{path}: ONNX model format {version} is newer than this diag "
                        f"understands ({FORMAT_VERSION}); upgrade propdiag")
    if version < FORMAT_VERSION:
        raise UserError(f"{path}: ONNX model format {version}, from an older diag export, "
                        f"carries no checksums of its metadata; export the model again")
    if "checksums" not in record:
        raise UserError(f"{path}: propdiag metadata lacks checksums (the file was edited); "
                        f"export the model again")
    if record.get("precision", "fp32") not in PRECISIONS:
        raise UserError(f"{path}: propdiag metadata precision must be one of "
                        f"{', '.join(PRECISIONS)}, got {record['precision']!r}")
    inputs = [i.name for i in session.get_inputs()]
    outputs = [o.name for o in session.get_outputs()]
    if inputs != [INPUT] or outputs != [OUTPUT]:
        raise UserError(f"{path}: expected input {INPUT!r} and output {OUTPUT!r}, got "
                        f"{inputs} and {outputs}")
    return record


def _check_graph(session, path: Path, settings: FeatureSettings, classes: list,
                 fixed_frames: int | None) -> None:
    """The graph's declared input and output against the metadata, before anything runs: a
    window of (frequency rows, frames) in, one probability per class out, per window."""
    [given], [answer] = session.get_inputs(), session.get_outputs()
    shape, out = list(given.shape), list(answer.shape)
    if given.type != "tensor(float)" or answer.type != "tensor(float)":
        raise UserError(f"{path}: the graph takes {given.type} and gives {answer.type}; "
                        f"propdiag's take and give tensor(float)")
    if len(shape) != 3 or isinstance(shape[0], int):
        raise UserError(f"{path}: the graph's input {INPUT!r} is {shape}; it must be "
                        f"[batch, frequency rows, frames]")
    if shape[1] != settings.n_bins:
        raise UserError(f"{path}: propdiag metadata features give {settings.n_bins} frequency "
                        f"rows, but the graph's input {INPUT!r} takes {shape[1]}")
    takes = shape[2] if isinstance(shape[2], int) else None
    if takes != fixed_frames:
        raise UserError(f"{path}: propdiag metadata fixed_frames is {fixed_frames}, but the "
                        f"graph's input {INPUT!r} takes "
                        f"{'any number of' if takes is None else takes} frames")
    if len(out) != 2 or isinstance(out[0], int) or out[1] != len(classes):
        raise UserError(f"{path}: the graph's output {OUTPUT!r} is {out}; the metadata's "
                        f"{len(classes)} classes ({', '.join(classes)}) need "
                        f"[batch, {len(classes)}]")


def checksums(record: dict) -> dict:
    """A checksum of each field of the metadata (``checksums`` itself apart), as export
    writes them and opening checks them."""
    return {key: hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()[:16]
            for key, value in record.items() if key != "checksums"}


def _check_checksums(record: dict, path: Path) -> None:
    written, now = record["checksums"], checksums(record)
    changed = sorted(k for k in set(written) | set(now) if written.get(k) != now.get(k))
    if changed:
        raise UserError(f"{path}: propdiag metadata field {', '.join(changed)} is not what "
                        f"diag export wrote (its checksum differs): the file was edited; "
                        f"export the model again")


def check_probabilities(out, rows: int, n_classes: int, path) -> None:
    """A graph's answer for ``rows`` windows must be (rows, classes) class probabilities."""
    shape = list(np.shape(out))
    if shape != [rows, n_classes]:
        raise UserError(f"{path}: the graph's output {OUTPUT!r} has shape {shape} for {rows} "
                        f"window(s); it must be [{rows}, {n_classes}]")
    out = np.asarray(out, dtype=np.float64)
    if not _are_probabilities(out, PROBABILITY_TOLERANCE):
        raise UserError(f"{path}: the graph's output {OUTPUT!r} is not class probabilities "
                        f"(values from {out.min():.4g} to {out.max():.4g}, rows summing to "
                        f"{out.sum(axis=1).min():.4g} to {out.sum(axis=1).max():.4g}; each must "
                        f"lie in [0, 1] and each row sum to 1)")


def _are_probabilities(out: np.ndarray, tol: float) -> bool:
    """Every value finite and in [0, 1], every row summing to 1, each within ``tol``."""
    if out.size <= 16:  # one stream step's answer: Python floats, a microsecond, not a dozen
        rows = out.tolist()  # NaN and inf fail the range test
        return (all(-tol <= v <= 1 + tol for row in rows for v in row)
                and all(abs(sum(row) - 1) <= tol for row in rows))
    return bool(np.isfinite(out).all() and out.min() >= -tol and out.max() <= 1 + tol
                and np.abs(out.sum(axis=1) - 1).max() <= tol)


def _run_failure(exc: Exception) -> str:
    """ORT's reason a run failed, in words: the arena's refusal names the cap."""
    text = str(exc)
    if "Available memory of" in text:
        return (f"it needs more than the {MAX_RUN_BYTES / 1e9:.3g} GB a propdiag graph may "
                f"hold while it runs (a propdiag model needs tens of MB): not a model of ours")
    return _first_line(exc)


def _first_line(exc: Exception) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def clip_windows(model: OnnxModel, spec: np.ndarray) -> list[np.ndarray]:
    """The windows that judge one clip, as ``models.clip_windows``: the whole clip for propnet,
    half-overlapping windows of the fixed size for paper_cnn; an enrolled detector's windows
    as its torch module cuts them (``verdict.window_starts``)."""
    if model.window_frames is not None:
        size = model.window_frames
        return [spec[:, a:a + size] for a in window_starts(spec.shape[-1], size)]
    size = model.fixed_frames
    if size is None:
        return [spec]
    if spec.shape[-1] < size:
        raise UserError(f"clip has {spec.shape[-1]} frames, but this model needs windows of "
                        f"{size} frames")
    step = max(1, size // 2)
    return [spec[:, start:start + size] for start in range(0, spec.shape[-1] - size + 1, step)]


def input_probabilities(model: OnnxModel, spec: np.ndarray) -> np.ndarray:
    """(inputs, classes): the probabilities of what the torch module judges in ``spec``, one
    row per fixed window (paper_cnn), one for the whole clip (propnet, and an enrolled
    detector, whose module averages its windows' probabilities, as here)."""
    windows = clip_windows(model, spec)
    probs = np.concatenate([model.window_probabilities(windows[a:a + BATCH])
                            for a in range(0, len(windows), BATCH)])
    return probs.mean(axis=0, keepdims=True) if model.window_frames is not None else probs


def clip_probabilities(model: OnnxModel, specs: Sequence[np.ndarray]) -> np.ndarray:
    """Class probabilities per clip (clips, classes): the mean over the clip's windows."""
    return np.stack([input_probabilities(model, s).mean(axis=0) for s in specs])


def runtime(model: OnnxModel) -> Runtime:
    """The exported model as ``admission`` judges files with it."""
    return Runtime(spectrogram, lambda specs: clip_probabilities(model, specs),
                   lambda spec: input_probabilities(model, spec))


def predict(model: str | Path | OnnxModel, files: Sequence) -> list[dict]:
    """``evaluate.predict`` on ONNX Runtime, through the same admission of audio
    (``admission.predict_rows``): one ``{path, p_faulty, predicted, tone_db}`` per file, a
    ``note`` where no rotor is heard, an ``error`` for a file that cannot be judged."""
    model = model if isinstance(model, OnnxModel) else load_onnx_model(model)
    return predict_rows(model, files, runtime(model))
