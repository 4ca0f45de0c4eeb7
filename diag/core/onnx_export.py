"""``diag export``: a model file as an ONNX graph for ONNX Runtime, in fp32 or static int8.

The graph judges spectrogram windows (``onnx_model.INPUT``) and gives class probabilities; it
starts at the spectrogram, not at audio, because the streaming detector computes only the new
STFT frames of each 0.1 s hop and keeps the rest (a graph from audio would redo the whole
window's STFT every hop), and ONNX's STFT operator is the least portable part of a runtime.
The other half is ``numpy_features``. Export traces the layers as built (``nn.MaxPool2d`` and
``avg_pool2d``), not the hand-written inference shortcuts, which branch on the input's shape
and would freeze one frame count into the graph.

``int8``: ONNX Runtime's static quantisation (QDQ, per-channel int8 weights, uint8 activations)
with activation ranges from windows of clips the user names. Weights use 7 bits
(``reduce_range``): on x86 CPUs without VNNI, ONNX Runtime's uint8 x int8 convolution sums
pairs of products in 16 bits, which saturate at 8 bits and moved P(faulty) by up to 0.35 on
quad_b (bench/bench_onnx.py); with 7 bits it moved by 0.02 and no clip's verdict changed.
Every weight-bearing node is int8 (batch norm is folded into the convolutions on export) but a
convolution over the one-channel spectrogram, which int8 kernels run slowest and which holds
almost no weights; the closing softmax stays fp32 as well, so the output is class probabilities
summing to 1 (``onnx_model`` refuses a graph whose output is not), not uint8 steps of 1/255.
The size stays above a quarter of fp32's: the int8 weights are exactly a quarter of the fp32
ones, and the biases, the scales, the quantise nodes and the metadata that both files carry
come on top (bench/bench_onnx.py prints where the bytes are).
"""

from __future__ import annotations

import io
import json
import os
import secrets
import shutil
import tempfile
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from torch import nn

from diag.core.admission import admitted_spectrogram
from diag.core.model_file import LoadedModel, check_model_output, load_model
from diag.core.numpy_features import spectrogram
from diag.core.onnx_model import (
    FORMAT,
    FORMAT_VERSION,
    INPUT,
    METADATA_KEY,
    OUTPUT,
    checksums,
    runtime_session,
)
from diag.core.onnx_stream import stream_metadata
from diag.core.stream_export import trace_step
from diag.core.streaming_model import is_streaming
from propsim.io.audio_blocks import read_audio_start
from propsim.io.errors import UserError
from propsim.io.files import atomic_path, shown_at
from propsim.listening.heard import rotor_heard

OPSET = 17
AUDIO_SUFFIXES = (".wav", ".flac", ".ogg")
MAX_CALIBRATION_WINDOWS = 256


class _Probabilities(nn.Module):
    """The model and its softmax: the whole judge of one window."""

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def forward(self, spectrogram: torch.Tensor) -> torch.Tensor:
        return self.model(spectrogram).softmax(dim=1)


def export_onnx(model_path: str | Path, out: str | Path, int8: bool = False,
                calibration=(), force: bool = False) -> Path:
    """Write ``out`` (atomically) from the model file ``model_path``; returns ``out``. An
    existing ``out`` that is not an export of ours is replaced only with ``force``."""
    out = Path(out)
    _check_request(out, int8, calibration, [model_path, *calibration], force)
    loaded = load_model(model_path)
    if int8 and is_streaming(loaded):
        raise UserError(f"{model_path}: --int8 of a streamnet is not supported yet; export "
                        f"it in fp32 (its step is about 0.2 ms on one core already)")
    # Every calibration clip admitted, and its windows cut, before anything is traced.
    windows = calibration_windows(loaded, calibration_clips(calibration)) if int8 else []
    with scratch_beside(out) as tmp:
        fp32 = tmp / "fp32.onnx"
        _trace(loaded, fp32)
        final = fp32
        if int8:
            final = tmp / "int8.onnx"
            with _temporary_files_in(tmp):  # ONNX Runtime's quantiser's own scratch too
                _quantise(fp32, final, windows)
        _finish(loaded, final, out, "int8" if int8 else "fp32")
    return out


SCRATCH = ".{name}.export-{pid}-{tag}.part"  # beside the output: never in the system temp


def scratch_folders(out: Path) -> list[Path]:
    """Scratch folders of exports to ``out``, finished or killed, found beside it."""
    return sorted(out.parent.glob(SCRATCH.format(name=out.name, pid="*", tag="*")))


@contextmanager
def scratch_beside(out: Path):
    """A scratch folder beside ``out`` (hidden, ``.NAME.export-PID-TAG.part``), removed at the
    end whatever happens; one a killed export left is removed by the next export to ``out``
    (unless the process that made it still runs). Nothing goes to the system temporary folder,
    which a kill would leave behind where no one looks."""
    for stale in scratch_folders(out):
        try:
            pid = int(stale.name[len(f".{out.name}.export-"):].split("-")[0])
        except ValueError:
            continue
        if pid != os.getpid() and not _running(pid):
            shutil.rmtree(stale, ignore_errors=True)
    tmp = out.parent / SCRATCH.format(name=out.name, pid=os.getpid(), tag=secrets.token_hex(4))
    try:
        tmp.mkdir()
    except OSError as exc:
        raise UserError(f"{out}: cannot make the export's scratch folder beside it: "
                        f"{exc.strerror or exc}") from None
    try:
        yield tmp
    except OSError as exc:  # a full disk while tracing: the user's output, not the scratch
        raise shown_at(exc, tmp, out, whole=True) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


@contextmanager
def _temporary_files_in(folder: Path):
    """Python's temporary files and folders (``tempfile``) made in ``folder`` meanwhile."""
    before = tempfile.tempdir
    tempfile.tempdir = str(folder)
    try:
        yield
    finally:
        tempfile.tempdir = before


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: it runs
        return True
    return True


def window_frames(loaded: LoadedModel) -> int:
    """Frames of the window the model judges online: its fixed size, or its training window."""
    return loaded.fixed_frames or loaded.features.frames_for_seconds(
        loaded.train_config.get("window_s", 1.0))


def _check_request(out: Path, int8: bool, calibration, inputs, force: bool) -> None:
    if out.suffix.lower() != ".onnx":
        raise UserError(f"--out {out}: an ONNX model file must end in .onnx")
    # The rule every model output keeps: never an input, a folder, or another file unforced.
    check_model_output(out, inputs, force, is_ours=is_exported_model)
    if int8 and not calibration:
        raise UserError("--int8 needs --calibration FILES: clips whose activations set the "
                        "int8 ranges (a few dozen of the drone's own, healthy and faulty)")
    if calibration and not int8:
        raise UserError("--calibration is only used with --int8")


def calibration_clips(sources) -> list[Path]:
    """Audio files from files and folders (searched recursively); each must exist."""
    files = []
    for source in map(Path, sources):
        if source.is_dir():
            found = sorted(p for p in source.rglob("*") if p.suffix.lower() in AUDIO_SUFFIXES)
            if not found:
                raise UserError(f"calibration: {source}: a folder with no audio files")
            files += found
        elif source.is_file():
            files.append(source)
        else:
            raise UserError(f"calibration: {source}: no such file or folder")
    return files


def _trace(loaded: LoadedModel, path) -> None:
    """The graph written to ``path`` (a file name, or a binary file object); a streamnet's is
    its step graph (diag/core/stream_export.py)."""
    if is_streaming(loaded):
        return trace_step(loaded, path)
    frames = window_frames(loaded)
    example = torch.zeros(1, loaded.features.n_bins, frames)
    axes = {0: "batch"} if loaded.fixed_frames else {0: "batch", 2: "frames"}
    module = _Probabilities(loaded.model.eval())
    # The TorchScript exporter on purpose: it needs no onnxscript, and it warns that it is old.
    # paper_cnn's shape check is a constant in the trace, as it should be (its window is fixed).
    try:
        with torch.enable_grad(), warnings.catch_warnings():  # enable_grad: the layers as built
            warnings.simplefilter("ignore", DeprecationWarning)
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            target = str(path) if isinstance(path, Path) else path
            torch.onnx.export(module, (example,), target, dynamo=False, opset_version=OPSET,
                              input_names=[INPUT], output_names=[OUTPUT],
                              dynamic_axes={INPUT: axes, OUTPUT: {0: "batch"}})
    finally:
        loaded.model.eval()  # the exporter leaves the module in training mode (dropout on)


def calibration_windows(loaded: LoadedModel, files) -> list[np.ndarray]:
    """Back-to-back windows of the model's online size, cut from each clip, at most 256. Each
    clip is admitted as a judged one is (``admission.admitted_spectrogram``: not silent, not
    absurdly loud, the model's band), and must hold a rotor: ranges set on silence or noise
    are not the drone's, and the int8 model would judge every clip alike.

    Only the start of a clip that can give windows is read (``calibration_seconds``): no clip
    gives more than 256, so a two-hour recording is not read whole for a few minutes of it.
    The windows kept are halved whenever they reach twice 256, so memory is bounded however
    many clips there are; a set of up to 512 windows is chosen from exactly as before."""
    frames = window_frames(loaded)
    seconds = calibration_seconds(loaded.features, frames)
    windows, unheard = [], []
    for path in files:
        try:
            samples, rate = read_audio_start(path, seconds)
            spec = admitted_spectrogram(samples, rate, loaded.features, path, spectrogram)
        except UserError as exc:
            raise UserError(f"calibration: {exc}") from None
        heard = rotor_heard(samples, rate)
        if not heard.heard:
            unheard.append(f"{path} ({heard.reason})")
        windows += [spec[:, i:i + frames].copy()  # a copy: the clip's spectrogram goes
                    for i in range(0, spec.shape[1] - frames + 1, frames)]
        if len(windows) > 2 * MAX_CALIBRATION_WINDOWS:
            windows = windows[::2]
    if unheard:
        raise UserError(f"calibration: no rotor heard in {len(unheard)} of {len(files)} clips, "
                        f"first {unheard[0]}; calibrate on clips of the drone flying")
    if not windows:
        raise UserError(f"calibration: no clip is as long as the model's window of {frames} "
                        f"frames")
    step = max(1, len(windows) // MAX_CALIBRATION_WINDOWS)
    return windows[::step][:MAX_CALIBRATION_WINDOWS]


def calibration_seconds(features, frames: int) -> float:
    """Seconds of a clip that hold ``MAX_CALIBRATION_WINDOWS`` back-to-back windows of
    ``frames``, and a second more (the resampler's edge, the spectrogram's last frame)."""
    samples = features.n_fft + (MAX_CALIBRATION_WINDOWS * frames - 1) * features.hop
    return samples / features.sample_rate + 1.0


def _quantise(fp32: Path, int8: Path, windows) -> None:
    from onnxruntime.quantization import (
        CalibrationDataReader,
        QuantFormat,
        QuantType,
        quant_pre_process,
        quantize_static,
    )

    class Windows(CalibrationDataReader):
        def __init__(self, windows):
            self.items = iter([{INPUT: w[None].astype(np.float32)} for w in windows])

        def get_next(self):
            return next(self.items, None)

    prepared = fp32.with_name("prepared.onnx")  # shapes inferred, as the quantiser wants
    quant_pre_process(str(fp32), str(prepared), skip_symbolic_shape=True)
    quantize_static(str(prepared), str(int8), Windows(windows),
                    quant_format=QuantFormat.QDQ, per_channel=True, reduce_range=True,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                    nodes_to_exclude=(single_channel_convolutions(prepared)
                                      + softmax_nodes(prepared)))


def single_channel_convolutions(graph: Path) -> list[str]:
    """Names of the Conv nodes that read one input channel (the spectrogram itself): they stay
    fp32. ONNX Runtime's uint8 convolution runs them several times slower than fp32 (a 3x3
    kernel over one channel is too short a dot product for its int8 kernels; 1.8 ms against
    0.3 ms for propnet's first block), and they hold almost no weights (72 of propnet's 98k)."""
    import onnx

    model = onnx.load(str(graph))
    shapes = {t.name: tuple(t.dims) for t in model.graph.initializer}
    return [node.name for node in model.graph.node
            if node.op_type == "Conv" and len(shapes.get(node.input[1], ())) == 4
            and shapes[node.input[1]][1] == 1]


def softmax_nodes(graph: Path) -> list[str]:
    """Names of the Softmax nodes: they stay fp32, so the probabilities are not rounded to the
    1/255 steps of a uint8 output (rows would sum to 1 only within 1/255 per class, and every
    P(faulty) would be one of 256 values); a softmax over a few classes costs nothing."""
    import onnx

    return [node.name for node in onnx.load(str(graph)).graph.node if node.op_type == "Softmax"]


def is_exported_model(path: Path) -> bool:
    """An ONNX file that ``diag export`` wrote (its propdiag metadata is there), valid or not."""
    try:
        session = runtime_session(path, 1, optimise=False)
    except UserError:
        return False
    return METADATA_KEY in session.get_modelmeta().custom_metadata_map


def compact_names(model) -> None:
    """Drop what the quantiser adds besides the graph: the shapes it inferred (``value_info``)
    and its long generated names (``onnx::Conv_77_quantized_zero_point``, one per tensor and
    node, 12% of propnet's int8 file). Tensors get short names, nodes none (names are optional
    in ONNX); the graph's input and output keep theirs."""
    graph = model.graph
    del graph.value_info[:]
    names: dict[str, str] = {INPUT: INPUT, OUTPUT: OUTPUT, "": ""}

    def short(name: str) -> str:
        return names.setdefault(name, format(len(names), "x"))

    for value in list(graph.initializer) + list(graph.input) + list(graph.output):
        value.name = short(value.name)
    for node in graph.node:
        node.name, node.doc_string = "", ""
        node.input[:] = [short(n) for n in node.input]
        node.output[:] = [short(n) for n in node.output]


def metadata(loaded: LoadedModel, precision: str) -> dict:
    """What the ``.onnx`` says about itself (``onnx_model`` reads it back), with a checksum of
    each field (``onnx_model.checksums``) of its values as JSON holds them."""
    record = json.loads(json.dumps({
        "format": FORMAT, "format_version": FORMAT_VERSION, "version": loaded.version,
        "model": loaded.name, "model_kwargs": loaded.model.kwargs,
        "features": loaded.features.to_dict(), "classes": loaded.classes,
        "fixed_frames": loaded.fixed_frames, "precision": precision,
        "train_config": loaded.train_config, "metrics": loaded.metrics,
        "source": str(loaded.path), **stream_metadata(loaded)}, default=str))
    return {**record, "checksums": checksums(record)}


def _finish(loaded: LoadedModel, graph: Path, out: Path, precision: str) -> None:
    import onnx

    model = onnx.load(str(graph))
    if precision == "int8":
        compact_names(model)
    del model.metadata_props[:]
    entry = model.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, json.dumps(metadata(loaded, precision))
    model.producer_name = "propdiag diag export"
    onnx.checker.check_model(model, full_check=True)
    try:
        with atomic_path(out) as tmp:
            onnx.save(model, tmp)
    except OSError as exc:
        raise UserError(f"{out}: cannot write the ONNX model: {exc.strerror or exc}") from None


def onnx_graph_bytes(loaded: LoadedModel) -> bytes:
    """The fp32 graph of ``diag export``, in memory (no metadata): for a runtime that judges
    many windows of a ``.pt`` model, such as ``diag latency``'s replay."""
    buffer = io.BytesIO()  # in memory: no scratch file for a kill to leave behind
    _trace(loaded, buffer)
    return buffer.getvalue()
