"""The models: the paper's one-convolution CNN, propnet (our small modern CNN) and the
enrolled detector of one drone, a pretrained embedding (propnet's or streamnet's) judged against
that drone's own healthy sound.

Each takes a batch of spectrograms (batch, freq, time) and returns logits; softmax lives in the
loss and in ``clip_probabilities``. Every model keeps the keyword arguments it was built with
in ``.kwargs`` (plain types), so the model file can rebuild it; the two classifiers have a
``.head`` that ``reset_head`` replaces for fine-tuning.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from diag.core.streaming_model import StreamNet
from diag.core.streaming_model import window_arguments as stream_window_arguments
from diag.core.verdict import window_starts
from propsim.io.errors import UserError


class PaperCNN(nn.Module):
    """Liu, Chen, Zheng: one convolution, ReLU, max pooling, one fully connected layer.

    The fully connected layer fixes the input size, so the model sees windows of exactly
    ``n_frames`` frames; a longer clip is judged by averaging over its windows.
    """

    def __init__(self, n_freq: int, n_frames: int, n_classes: int = 2, channels: int = 16,
                 kernel: int = 5, pool: int = 4):
        super().__init__()
        self.kwargs = dict(n_freq=n_freq, n_frames=n_frames, n_classes=n_classes,
                           channels=channels, kernel=kernel, pool=pool)
        self.fixed_frames = n_frames
        self.conv = nn.Conv2d(1, channels, kernel, padding=kernel // 2)
        self.pool = nn.MaxPool2d(pool)
        self.head = nn.Linear(self._flat_size(), n_classes)

    def _flat_size(self) -> int:
        k = self.kwargs
        return k["channels"] * (k["n_freq"] // k["pool"]) * (k["n_frames"] // k["pool"])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        expected = (self.kwargs["n_freq"], self.fixed_frames)
        if tuple(x.shape[-2:]) != expected:
            raise ValueError(f"paper_cnn takes (batch, {expected[0]}, {expected[1]}) spectrograms, "
                             f"got {tuple(x.shape)}")
        h = self.conv(x.unsqueeze(1))
        if torch.is_grad_enabled():  # training: the layers as built (their gradients)
            return self.head(self.pool(F.relu(h)).flatten(1))
        # Inference: the same values, bit for bit, faster. ReLU commutes with a max, so it runs
        # on the pooled quarter; pooling a channels-last tensor is several times cheaper.
        h = F.relu(self.pool(h.contiguous(memory_format=torch.channels_last)))
        return self.head(h.contiguous().flatten(1))

    def reset_head(self, n_classes: int) -> None:
        self.head = nn.Linear(self.head.in_features, n_classes)
        self.kwargs["n_classes"] = n_classes


class ConvBlock(nn.Sequential):
    def __init__(self, c_in: int, c_out: int):
        super().__init__(nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out),
                         nn.ReLU(inplace=True), nn.MaxPool2d(2, ceil_mode=True))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if torch.is_grad_enabled():  # training: the layers as built (their gradients)
            return super().forward(x)
        # Inference: the same values, faster. On one CPU core MaxPool2d's kernel costs more than
        # the convolution; a reshape and amax over each 2x2 cell is several times cheaper.
        return max_pool2_ceil(self[2](self[1](self[0](x))))


def max_pool2_ceil(x: torch.Tensor) -> torch.Tensor:
    """``F.max_pool2d(x, 2, ceil_mode=True)`` of (batch, channels, H, W), exactly."""
    h, w = x.shape[-2:]
    if h % 2 or w % 2:
        x = F.pad(x, (0, w % 2, 0, h % 2), value=float("-inf"))
    rows = torch.maximum(x[:, :, 0::2], x[:, :, 1::2])
    return torch.maximum(rows[..., 0::2], rows[..., 1::2])


def moving_mean(x: torch.Tensor, k: int) -> torch.Tensor:
    """Mean over the ``k`` (odd) rows centred on each row of (batch, 1, rows, cols), edges
    averaging only the rows that exist: ``avg_pool2d(x, (k, 1), 1, (k // 2, 0),
    count_include_pad=False)`` by cumulative sums, O(rows) instead of O(rows * k)."""
    rows, half = x.shape[2], k // 2
    c = F.pad(x.double().cumsum(dim=2), (0, 0, 1, 0))
    hi = torch.arange(rows).add(half + 1).clamp_max(rows)
    lo = torch.arange(rows).sub(half).clamp_min(0)
    count = (hi - lo).to(c.dtype).view(1, 1, -1, 1)
    return ((c[:, :, hi] - c[:, :, lo]) / count).to(x.dtype)


class PropNet(nn.Module):
    """Local spectral whitening, five conv blocks, mean over time, mean+max over frequency.

    Whitening subtracts each frame's running mean over ``whiten_bins`` neighbouring bins, so the
    input is "how far each bin stands above its neighbourhood": rotor tones and sidebands stay,
    the room's colouring, the broadband tilt and the noise colour go. Pooling over both axes
    makes the decision depend on which tonal patterns exist, not on where they sit, which is
    what lets it transfer to airframes whose shaft rates differ (40 Hz to 470 Hz here).
    """

    def __init__(self, n_classes: int = 2, channels: tuple = (8, 16, 32, 64, 128),
                 whiten_bins: int = 31, dropout: float = 0.2, n_freq: int | None = None):
        super().__init__()
        channels = tuple(int(c) for c in channels)
        self.kwargs = dict(n_classes=n_classes, channels=list(channels), whiten_bins=whiten_bins,
                           dropout=dropout, n_freq=n_freq)
        self.fixed_frames = None
        self.whiten_bins = whiten_bins
        self.blocks = nn.Sequential(*[ConvBlock(a, b) for a, b in zip((1,) + channels, channels)])
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(2 * channels[-1], n_classes))

    def whiten(self, x: torch.Tensor) -> torch.Tensor:
        if self.whiten_bins <= 1:
            return x
        k = self.whiten_bins | 1  # odd, so the mean is centred on the bin
        if torch.is_grad_enabled():
            local = F.avg_pool2d(x, (k, 1), stride=1, padding=(k // 2, 0), count_include_pad=False)
        else:  # the same mean, several times cheaper on one core (the streaming detector)
            local = moving_mean(x, k)
        return x - local

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.embed(x))

    def embed(self, x: torch.Tensor) -> torch.Tensor:
        """What the head sees: (batch, 2 * last channels), the tonal patterns of the window."""
        h = self.whiten(x.unsqueeze(1))
        if torch.is_grad_enabled():
            h = self.blocks(h)
        else:  # inference: from the second block on, channels-last convolutions are faster
            h = self.blocks[0](h).contiguous(memory_format=torch.channels_last)
            h = self.blocks[1:](h)
        # Mean over time first: a max over time would grow with clip length and bias long
        # clips towards "faulty". Then mean and max over frequency (fixed by the settings).
        spectrum = h.mean(dim=3)
        return torch.cat([spectrum.mean(dim=2), spectrum.amax(dim=2)], dim=1)

    def reset_head(self, n_classes: int) -> None:
        self.head[-1] = nn.Linear(self.head[-1].in_features, n_classes)
        self.kwargs["n_classes"] = n_classes


TERMS = ("distance", "fault_logit", "stand_in")  # the enrolled detector's scores, in order
# The models that can embed windows for enrolment (each has ``embed`` and a ``head`` on it).
# A file from before trunk_model was recorded has a propnet trunk.
TRUNKS = {"propnet": PropNet, "streamnet": StreamNet}


def trunk_model_name(model: nn.Module) -> str | None:
    """The ``TRUNKS`` name of a model that can embed windows for enrolment; None if it cannot."""
    return next((name for name, kind in TRUNKS.items() if type(model) is kind), None)


def embedding_size(trunk: nn.Module) -> int:
    """How many numbers a trunk's ``embed`` gives a window: what its head reads."""
    return trunk.head[-1].in_features


class EnrolledDetector(nn.Module):
    """One drone's own detector (``diag enroll``), judging each window against that drone's own
    healthy sound with three scores on a pretrained model's embedding (the trunk: a propnet,
    or a streamnet; ``TRUNKS``), each
    standardised by the drone's held-out healthy windows (``TERMS``):

    - ``distance``: the Mahalanobis distance of the window's embedding to the enrolled ones,
      which hears any change of the sound (DCASE's and ICSV's healthy-only setting);
    - ``fault_logit``: the trunk's own log-odds of a fault, which on a real healthy drone sits
      far from propsim's healthy, but moves the way propsim's faults move it: relative to the
      drone's own level it says whether the change looks like damage;
    - ``stand_in``: a linear direction in the standardised embedding that tells this drone's
      healthy windows from faulty stand-ins made of them (damage added at its own rpm):
      the fleet's idea of damage, learnt again in this drone's own sound.

    Their sum (by ``term_weight``: the distance is left out when one recording was enrolled)
    past ``threshold`` (set on held-out healthy windows for a stated false-alarm
    rate), in units of ``spread``, is the log-odds of "faulty", so P(faulty) is 0.5 exactly at
    the enrolled threshold and every consumer of a model (predict, watch, the streaming
    detector, export) uses it unchanged. No recorded fault of this drone is needed. The
    statistics live in buffers, so the model file rebuilds it.
    """

    def __init__(self, trunk: dict, dim: int, window_frames: int, healthy_index: int = 0,
                 n_classes: int = 2, trunk_model: str = "propnet"):
        super().__init__()
        if n_classes != 2:
            raise UserError(f"enrolled detector: healthy/faulty only, got {n_classes} classes")
        if window_frames < 1:
            raise UserError(f"enrolled detector: window_frames must be at least 1, got "
                            f"{window_frames}")
        if trunk_model not in TRUNKS:
            raise UserError(f"enrolled detector: trunk_model must be one of "
                            f"{', '.join(TRUNKS)}, got {trunk_model!r}")
        self.kwargs = dict(trunk=dict(trunk), dim=int(dim), window_frames=int(window_frames),
                           healthy_index=int(healthy_index), n_classes=2,
                           trunk_model=trunk_model)
        self.fixed_frames = None
        self.trunk = TRUNKS[trunk_model](**trunk)
        if not 0 <= healthy_index < self.trunk.kwargs["n_classes"]:
            raise UserError(f"enrolled detector: healthy_index {healthy_index} is not a class "
                            f"of its trunk")
        terms = len(TERMS)
        for name, value in (("centre", torch.zeros(dim)), ("scale", torch.ones(dim)),
                            ("precision", torch.eye(dim)), ("direction", torch.zeros(dim)),
                            ("offset", torch.tensor(0.0)), ("term_centre", torch.zeros(terms)),
                            ("term_scale", torch.ones(terms)), ("term_weight", torch.ones(terms)),
                            ("threshold", torch.tensor(1.0)), ("spread", torch.tensor(1.0))):
            self.register_buffer(name, value)

    def scores(self, x: torch.Tensor) -> torch.Tensor:
        """The raw ``TERMS`` (batch, 3) of each input."""
        return self.embedding_scores(self.trunk.embed(x))

    def embedding_scores(self, embedding: torch.Tensor) -> torch.Tensor:
        """``scores`` of the trunk's embeddings (batch, dim)."""
        z = self.standardised(embedding)
        distance = ((z @ self.precision) * z).sum(dim=1).clamp_min(0.0).sqrt()
        fault_logit = fault_log_odds(self.trunk.head(embedding), self.kwargs["healthy_index"])
        return torch.stack([distance, fault_logit, z @ self.direction + self.offset], dim=1)

    def standardised(self, embedding: torch.Tensor) -> torch.Tensor:
        """Each embedding dimension in units of the drone's enrolled spread."""
        return (embedding - self.centre) / self.scale

    def score(self, x: torch.Tensor) -> torch.Tensor:
        """The scores, each in units of the drone's own healthy spread, summed by weight."""
        return self.embedding_score(self.trunk.embed(x))

    def embedding_score(self, embedding: torch.Tensor) -> torch.Tensor:
        """``score`` of the trunk's embeddings."""
        return enrolled_score(self.embedding_scores(embedding), self.term_centre,
                              self.term_scale, self.term_weight)

    def in_healthy_units(self, terms: torch.Tensor) -> torch.Tensor:
        """Raw ``TERMS`` (batch, 3) in units of the drone's own held-out healthy spread."""
        return healthy_units(terms, self.term_centre, self.term_scale)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (0, log-odds of faulty). The embedding of a longer stretch is not that of its
        windows (its time mean is smoother), so an input longer than the enrolled windows is
        judged as windows of their length (``verdict.window_starts``, as the ONNX Runtime path
        cuts them) and their P(faulty) averaged, as for any model's windows."""
        return self.judged(self.window_embeddings(x))

    def window_embeddings(self, x: torch.Tensor) -> list[torch.Tensor]:
        """The trunk's embedding of each window ``forward`` judges ``x`` by (one: ``x`` whole)."""
        size = self.kwargs["window_frames"]
        starts = window_starts(x.shape[-1], size)
        if len(starts) == 1:
            return [self.trunk.embed(x)]
        return [self.trunk.embed(x[..., a:a + size]) for a in starts]

    def judged(self, embeddings: list[torch.Tensor]) -> torch.Tensor:
        """``forward``'s logits from ``window_embeddings``: a detector on the same trunk judges
        them without embedding the input again."""
        log_odds = [(self.embedding_score(e) - self.threshold) / self.spread for e in embeddings]
        if len(log_odds) > 1:
            p = torch.stack([torch.sigmoid(v) for v in log_odds]).mean(dim=0)
            log_odds = [torch.logit(p.clamp(1e-7, 1 - 1e-7))]
        return torch.stack([torch.zeros_like(log_odds[0]), log_odds[0]], dim=1)

    def reset_head(self, n_classes: int) -> None:
        raise UserError("an enrolled detector has no head to fine-tune; enrol the drone again "
                        "(diag enroll) with more recordings")


def fault_log_odds(logits: torch.Tensor, healthy: int) -> torch.Tensor:
    """log P(not healthy) - log P(healthy) (batch,) from a classifier's logits."""
    others = torch.cat([logits[:, :healthy], logits[:, healthy + 1:]], dim=1)
    return torch.logsumexp(others, dim=1) - logits[:, healthy]


def healthy_units(terms, centre, scale):
    """Raw scores (rows, one column per term) in units of the drone's own healthy spread
    (torch tensors or numpy arrays alike: enrolment scores held-out windows with the same
    rule)."""
    return (terms - centre) / scale


def enrolled_score(terms, centre, scale, weight):
    """The enrolled detector's score of raw ``TERMS`` (rows): each in units of the drone's
    own healthy spread, weighted (``drone_fit.term_weights``) and summed."""
    return (healthy_units(terms, centre, scale) * weight).sum(-1)


MODELS = {"paper_cnn": PaperCNN, "propnet": PropNet, "enrolled": EnrolledDetector,
          "streamnet": StreamNet}


def window_arguments(name: str, settings, window_s: float) -> dict:
    """What a new model of ``name`` takes from its training window: paper_cnn its input
    length, streamnet its window and frame rate (diag/core/streaming_model.py), propnet none."""
    if name == "paper_cnn":
        return {"n_frames": settings.frames_for_seconds(window_s)}
    if name == "streamnet":
        return stream_window_arguments(settings, window_s)
    return {}


def build_model(name: str, **kwargs) -> nn.Module:
    if name not in MODELS:
        raise UserError(f"model: unknown model {name!r}; use one of {', '.join(MODELS)}")
    try:
        return MODELS[name](**kwargs)
    except TypeError as exc:
        raise UserError(f"model {name}: bad arguments: {exc}") from None


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def clip_windows(model: nn.Module, spec: torch.Tensor) -> torch.Tensor:
    """The inputs that judge one clip (windows, freq, time): the whole clip for propnet,
    half-overlapping windows of the fixed size for paper_cnn."""
    size = model.fixed_frames
    if size is None:
        return spec.unsqueeze(0)
    if spec.shape[-1] < size:
        raise UserError(f"clip has {spec.shape[-1]} frames, but this model needs windows of "
                        f"{size} frames")
    return spec.unfold(-1, size, max(1, size // 2)).permute(1, 0, 2)


@torch.no_grad()
def clip_probabilities(model: nn.Module, specs: list, batch_size: int = 64) -> torch.Tensor:
    """Class probabilities per clip (clips, classes): the mean over the clip's windows."""
    model.eval()
    windows = [clip_windows(model, s) for s in specs]
    owner = torch.cat([torch.full((len(w),), i) for i, w in enumerate(windows)])
    flat = [x for w in windows for x in w]
    probs = torch.empty(len(flat), model.kwargs["n_classes"])
    for chunk in equal_shape_batches([tuple(x.shape) for x in flat], batch_size):
        logits = model(torch.stack([flat[i] for i in chunk]).float())
        probs[chunk] = logits.softmax(dim=1)
    out = torch.zeros(len(specs), probs.shape[1]).index_add_(0, owner, probs)
    return out / torch.bincount(owner, minlength=len(specs)).unsqueeze(1)


def equal_shape_batches(shapes: list, batch_size: int) -> list[list[int]]:
    """Indices of items in batches of at most ``batch_size``, each of one shape (a stack needs
    it; clips of one dataset mostly share a length), in order of first appearance."""
    by_shape: dict = {}
    for i, shape in enumerate(shapes):
        by_shape.setdefault(shape, []).append(i)
    return [members[k:k + batch_size] for members in by_shape.values()
            for k in range(0, len(members), batch_size)]
