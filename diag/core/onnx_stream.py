"""A streamnet exported to ONNX: the step graph, whose stream state is explicit, and ONNX
Runtime stepping it, one small step per hop, with no torch.

``diag export`` of a streamnet (diag/core/streaming_model.py) writes its ``step`` rather than
a window judge: inputs ``frames`` (1, frequency rows, new frames, any number from 1), ``ring``
and one ``contextN`` per block with time context; outputs ``probabilities`` (1, classes) of
the window ending at the newest frame, and the next state under the same names with
``_next``. The metadata adds ``ring_frames``, ``frame_rate_hz`` and ``state`` (each state
input's name and shape) to the fields every export carries, each under its checksum.

Opening one checks, before anything runs: the fields as every export's (``onnx_model``'s
rules), the frame rate against the features, the ring against the window and the receptive
field its arguments give, the declared state shapes against those the arguments give, and the
graph's inputs and outputs against the declared state; then one step on zeros. A refusal is
one line naming the file and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from diag.core.feature_settings import FeatureSettings, check_features
from diag.core.model_fields import check_fields, features_of
from diag.core.onnx_model import (
    FORMAT_VERSION,
    METADATA_TYPES,
    OUTPUT,
    _check_checksums,
    _first_line,
    check_probabilities,
    metadata_record,
    runtime_session,
)
from diag.core.stream_shapes import ring_frames, state_shapes
from propsim.io.errors import UserError

FRAMES = "frames"
NEXT = "_next"
FRAME_RATE_TOLERANCE = 1e-9


def state_names(n_states: int) -> list[str]:
    return ["ring"] + [f"context{i}" for i in range(n_states - 1)]


@dataclass
class OnnxStreamModel:
    """An exported streamnet on ONNX Runtime: the attributes of ``onnx_model.OnnxModel``, and
    the stream (``initial_state``, ``run_step``)."""
    session: object
    name: str
    features: FeatureSettings
    classes: list[str]
    fixed_frames: int  # the window it judges
    ring_frames: int
    state_shapes: list
    precision: str = "fp32"
    window_frames = None  # windows are cut as for any fixed-window model
    train_config: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    version: str = ""
    path: str = ""
    backend = "onnxruntime"
    model = None  # no torch module here

    def initial_state(self) -> tuple:
        return tuple(np.zeros(shape, np.float32) for shape in self.state_shapes)

    def run_step(self, frames: np.ndarray, state: tuple) -> tuple[np.ndarray, tuple]:
        """(class probabilities (classes,) of the window ending at the newest frame, the next
        state) after the new frames (rows, new) arrive."""
        names = state_names(len(state))
        feed = {FRAMES: np.ascontiguousarray(frames, np.float32)[None],
                **dict(zip(names, state))}
        try:
            out = self.session.run(None, feed)
        except Exception as exc:  # ORT's own types, with long texts
            raise UserError(f"{self.path}: ONNX Runtime cannot step frames of shape "
                            f"{list(feed[FRAMES].shape)}: {_first_line(exc)}") from None
        check_probabilities(out[0], 1, len(self.classes), self.path)
        return out[0][0], tuple(out[1:])

    def window_probabilities(self, windows) -> np.ndarray:
        """Class probabilities (windows, classes) of whole windows, each one step from an
        empty stream (the window's first frames are its context, as in torch)."""
        rows = []
        for window in windows:
            window = np.asarray(window, np.float32)
            if window.shape[-1] != self.fixed_frames:
                raise UserError(f"{self.path}: this streamnet judges windows of exactly "
                                f"{self.fixed_frames} frames, got {window.shape[-1]}")
            rows.append(self.run_step(window, self.initial_state())[0])
        return np.stack(rows)


def stream_metadata(loaded) -> dict:
    """The fields a streamnet's export adds to its metadata (none for another model)."""
    model = loaded.model
    if not hasattr(model, "state_shapes"):
        return {}
    shapes = model.state_shapes()
    return {"ring_frames": model.ring_frames, "frame_rate_hz": model.kwargs["frame_rate_hz"],
            "state": [[name, list(shape)] for name, shape in zip(state_names(len(shapes)),
                                                                 shapes)]}


def is_step_graph(session) -> bool:
    return [i.name for i in session.get_inputs()][:1] == [FRAMES]


def load_stream_onnx(path: str | Path, features: FeatureSettings | None = None,
                     threads: int | None = None) -> OnnxStreamModel:
    """Open an exported streamnet (module doc), checked before anything runs. ``threads``
    defaults to one: a step is a few hundred microseconds, which a thread pool only spins on
    (a quarter more CPU per step with ORT's own choice on two cores)."""
    path = Path(path)
    threads = 1 if threads is None else threads
    unoptimised = runtime_session(path, threads, optimise=False)
    record = _metadata(unoptimised, path)
    settings = features_of(path, record)
    if features is not None:
        check_features(settings, features, path)
    shapes = _check_stream_fields(record, settings, path)
    _check_graph(unoptimised, path, settings, record, shapes)
    _check_checksums(record, path)
    kwargs = record["model_kwargs"]
    model = OnnxStreamModel(runtime_session(path, threads), record["model"], settings,
                            list(record["classes"]), kwargs["window_frames"],
                            record["ring_frames"], shapes, record.get("precision", "fp32"),
                            train_config=record.get("train_config", {}),
                            metrics=record.get("metrics", {}), version=record.get("version", ""),
                            path=str(path))
    _, state = model.run_step(np.zeros((settings.n_bins, model.fixed_frames), np.float32),
                              model.initial_state())  # the probe
    given = [list(np.shape(s)) for s in state]
    if given != [list(s) for s in shapes]:
        raise UserError(f"{path}: the step graph gives a next state of shapes {given}, but its "
                        f"metadata state declares {[list(s) for s in shapes]}")
    return model


def _metadata(session, path: Path) -> dict:
    record = metadata_record(session, path, ("model", "model_kwargs", "features", "classes",
                                             "ring_frames", "frame_rate_hz", "state",
                                             "checksums"), "of a streaming graph ")
    check_fields(path, record, {**METADATA_TYPES, "state": list})
    if record.get("format_version") != FORMAT_VERSION:
        raise UserError(f"{path}: ONNX model format {record.get('format_version')!r}; this "
                        f"diag reads format {FORMAT_VERSION}; export the model again")
    if record.get("precision", "fp32") != "fp32":
        raise UserError(f"{path}: propdiag metadata precision of a streaming graph must be "
                        f"fp32, got {record.get('precision')!r}")
    return record


def _check_stream_fields(record: dict, settings: FeatureSettings, path: Path) -> list:
    """The frame rate, the ring and the declared state against what the model's arguments
    and features give; returns the state shapes."""
    rate, wanted = record["frame_rate_hz"], settings.sample_rate / settings.hop
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (
            math.isfinite(rate) and abs(rate - wanted) <= FRAME_RATE_TOLERANCE * wanted):
        raise UserError(f"{path}: propdiag metadata frame_rate_hz is {rate!r}, but its feature "
                        f"settings give {wanted:g} frames per second")
    kwargs = record["model_kwargs"]
    try:
        window, kernels = int(kwargs["window_frames"]), [int(k) for k in kwargs["time_kernels"]]
        shapes = state_shapes(settings.n_bins, [int(c) for c in kwargs["channels"]], kernels,
                              window)
    except (KeyError, TypeError, ValueError):
        raise UserError(f"{path}: propdiag metadata model_kwargs lacks a streamnet's "
                        f"window_frames, channels and time_kernels") from None
    ring = record["ring_frames"]
    if isinstance(ring, bool) or ring != ring_frames(window, kernels) or ring < 1:
        raise UserError(f"{path}: propdiag metadata ring_frames is {ring!r}, but a window of "
                        f"{window} frames with time kernels {kernels} holds "
                        f"{ring_frames(window, kernels)}")
    declared = [[n, list(s)] for n, s in zip(state_names(len(shapes)), shapes)]
    if record["state"] != declared:
        raise UserError(f"{path}: propdiag metadata state is {record['state']!r}, but the "
                        f"model's arguments give {declared}")
    return shapes


def _check_graph(session, path: Path, settings: FeatureSettings, record: dict,
                 shapes: list) -> None:
    """The graph's inputs and outputs against the declared state, before anything runs."""
    names = state_names(len(shapes))
    inputs = {i.name: i.shape for i in session.get_inputs()}
    outputs = {o.name: o.shape for o in session.get_outputs()}
    if list(inputs) != [FRAMES, *names] or list(outputs) != [OUTPUT, *[n + NEXT for n in names]]:
        raise UserError(f"{path}: the step graph's inputs {list(inputs)} and outputs "
                        f"{list(outputs)} are not the {FRAMES!r}, state {names} and their "
                        f"next values its metadata declares")
    frames = inputs[FRAMES]
    if len(frames) != 3 or frames[:2] != [1, settings.n_bins] or isinstance(frames[2], int):
        raise UserError(f"{path}: the step graph's input {FRAMES!r} is {frames}; its metadata "
                        f"features need [1, {settings.n_bins}, new frames]")
    for name, shape in zip(names, shapes):
        for given, where in ((inputs[name], name), (outputs[name + NEXT], name + NEXT)):
            # an output's length may be symbolic (a slice of the concatenation); the probe
            # step checks what it gives
            if len(given) != len(shape) or any(
                    g != s for g, s in zip(given, shape) if where == name or isinstance(g, int)):
                raise UserError(f"{path}: the step graph's {where} is {given}, but its "
                                f"metadata state declares {list(shape)} (ring_frames "
                                f"{record['ring_frames']})")
    if outputs[OUTPUT] != [1, len(record["classes"])]:
        raise UserError(f"{path}: the step graph's output {OUTPUT!r} is {outputs[OUTPUT]}; "
                        f"the metadata's {len(record['classes'])} classes need "
                        f"[1, {len(record['classes'])}]")
