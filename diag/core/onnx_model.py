"""An exported model (``diag export``) judged by ONNX Runtime, with no torch anywhere.

The ONNX graph takes spectrogram windows, ``spectrogram`` (batch, freq, frames) float32, and
gives ``probabilities`` (batch, classes); ``diag/core/numpy_features.py`` makes its input. The
file's metadata property ``propdiag`` holds, as JSON, what the ``.pt`` model file holds besides
the weights: the model's name and arguments, the feature settings, the classes, the training
settings and the precision, so an ``.onnx`` refuses data made with other features just as the
``.pt`` does, and a file without it is refused as not ours.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from diag.core.feature_settings import FeatureSettings, check_features
from diag.core.numpy_features import clip_spectrogram
from diag.core.verdict import p_faulty, window_starts
from propsim.io.errors import UserError

METADATA_KEY = "propdiag"
FORMAT = "propdiag-onnx"
FORMAT_VERSION = 1
INPUT, OUTPUT = "spectrogram", "probabilities"
# ONNX Runtime's QDQ propagation would move the quantisation of an int8 file's first fp32 block
# (onnx_export.single_channel_convolutions) up above its max pool, onto a uint8 max pool that is
# about 8x slower than the fp32 one; the values are the same either way (a max commutes with
# quantisation). A graph without QDQ nodes is not touched by it.
DISABLED_OPTIMIZERS = ["QDQPropagationTransformer"]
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
        """Class probabilities (windows, classes), float32, of spectrogram windows of one shape."""
        batch = np.stack([np.asarray(w, dtype=np.float32) for w in windows])
        return self.session.run([OUTPUT], {INPUT: batch})[0]


def load_onnx_model(path: str | Path, features: FeatureSettings | None = None,
                    threads: int | None = None) -> OnnxModel:
    """Open an exported model; ``features``, if given, must equal the file's settings.
    ``threads``: ONNX Runtime's intra-op threads (default: its own choice)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such model file")
    session = runtime_session(path, threads)
    record = _metadata(session, path)
    settings = FeatureSettings.from_dict(record["features"])
    if features is not None:
        check_features(settings, features, path)
    return OnnxModel(session, record["model"], settings, list(record["classes"]),
                     record.get("fixed_frames"), record.get("precision", "fp32"),
                     _window_frames(record, path), record.get("train_config", {}),
                     record.get("metrics", {}), record.get("version", ""), str(path))


def _window_frames(record: dict, path: Path) -> int | None:
    """An enrolled detector's window, which the graph (traced on one window) cannot cut."""
    kwargs = record.get("model_kwargs")
    size = kwargs.get("window_frames") if isinstance(kwargs, dict) else None
    if size is None:
        return None
    if isinstance(size, bool) or not isinstance(size, int) or not 1 <= size <= 100_000:
        raise UserError(f"{path}: propdiag metadata model_kwargs.window_frames must be a whole "
                        f"number of frames from 1 to 100000, got {size!r}")
    return size


def runtime_session(source: Path | bytes, threads: int | None):
    """An ONNX Runtime session on an ``.onnx`` file or a graph in memory, with the options
    every propdiag session uses; ``threads``: ORT's intra- and inter-op threads (None: its own)."""
    try:
        import onnxruntime as ort
    except ImportError:
        raise UserError(INSTALL_HINT) from None
    options = ort.SessionOptions()
    if threads is not None:
        options.intra_op_num_threads = options.inter_op_num_threads = threads
    try:
        model = source if isinstance(source, bytes) else str(source)
        return ort.InferenceSession(model, options, providers=["CPUExecutionProvider"],
                                    disabled_optimizers=DISABLED_OPTIMIZERS)
    except Exception:  # ORT raises its own types, with long texts, for a file that is not ONNX
        where = "the graph" if isinstance(source, bytes) else source
        raise UserError(f"{where}: not a readable ONNX model") from None


def _metadata(session, path: Path) -> dict:
    text = session.get_modelmeta().custom_metadata_map.get(METADATA_KEY)
    if text is None:
        raise UserError(f"{path}: an ONNX model without propdiag's metadata (not made by "
                        f"diag export), so its feature settings are unknown")
    try:
        record = json.loads(text)
    except json.JSONDecodeError:
        raise UserError(f"{path}: propdiag metadata is not valid JSON") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise UserError(f"{path}: propdiag metadata lacks the '{FORMAT}' format marker")
    if record.get("format_version", 0) > FORMAT_VERSION:
        raise UserError(f"{path}: ONNX model format {record['format_version']} is newer than "
                        f"this diag understands ({FORMAT_VERSION}); upgrade propdiag")
    missing = [k for k in ("model", "features", "classes") if k not in record]
    if missing:
        raise UserError(f"{path}: propdiag metadata lacks {', '.join(missing)}")
    inputs = [i.name for i in session.get_inputs()]
    outputs = [o.name for o in session.get_outputs()]
    if inputs != [INPUT] or OUTPUT not in outputs:
        raise UserError(f"{path}: expected input {INPUT!r} and output {OUTPUT!r}, got "
                        f"{inputs} and {outputs}")
    return record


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


def clip_probabilities(model: OnnxModel, specs: Sequence[np.ndarray]) -> np.ndarray:
    """Class probabilities per clip (clips, classes): the mean over the clip's windows."""
    return np.stack([model.window_probabilities(clip_windows(model, s)).mean(axis=0)
                     for s in specs])


def predict(model: str | Path | OnnxModel, files: Sequence) -> list[dict]:
    """``evaluate.predict`` on ONNX Runtime: one ``{path, p_faulty, predicted}`` per file."""
    model = model if isinstance(model, OnnxModel) else load_onnx_model(model)
    specs = [clip_spectrogram(f, model.features) for f in files]
    probs = clip_probabilities(model, specs)
    return [{"path": str(f), "p_faulty": round(float(p_faulty(p, model.classes)), 6),
             "predicted": model.classes[int(p.argmax())]} for f, p in zip(files, probs)]
