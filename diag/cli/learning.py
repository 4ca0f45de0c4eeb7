"""``diag pretrain`` and ``diag finetune``: train a model, or adapt one to a new airframe."""

from __future__ import annotations

from diag.cli.common import _model_or_shipped, _noise_args, _positive
from diag.core.architectures import TRAINABLE


def _pretrain_args(p) -> None:
    p.add_argument("--data", nargs="+", required=True, metavar="DIR", help="dataset folder(s)")
    p.add_argument("--out", required=True, metavar="MODEL.pt", help="model file to write")
    p.add_argument("--model", default="propnet", choices=TRAINABLE,
                   help="architecture: our propnet, the paper's paper_cnn, or streamnet, whose "
                        "streaming cost per hop is the new frames only (default propnet)")
    p.add_argument("--epochs", type=int, default=40, help="most epochs (default 40)")
    p.add_argument("--seed", type=int, default=0, help="seed of splits and training (default 0)")
    p.add_argument("--classes", default="binary", choices=("binary", "three"),
                   help="healthy/faulty, or healthy/prop_a/prop_b (default binary)")
    p.add_argument("--order-bpf-hz", type=float, default=0.0, metavar="HZ",
                   help="computed order tracking: read every clip at constant blade-pass angle, "
                        "as if its blade-pass tone were HZ (default 0: the plain spectrogram)")
    p.add_argument("--val-whole-airframes", action="store_true",
                   help="in a fleet folder (3 or more airframes), validate on whole airframes "
                        "held out of training rather than on clips of the same airframes")
    _noise_args(p, "also train on a copy of every training clip with this noise mixed in",
                "none")
    _force_arg(p)


def _force_arg(p) -> None:
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out file that is not a model file (default: refuse)")


def _pretrain(args) -> int:
    from diag.core.model_file import check_model_output
    from diag.core.train import TrainConfig, pretrain

    check_model_output(args.out, args.data, args.force)
    cfg = TrainConfig(model=args.model, epochs=_positive(args.epochs, "epochs"), seed=args.seed,
                      classes=args.classes,
                      features={"order_bpf_hz": args.order_bpf_hz} if args.order_bpf_hz else {},
                      val_whole_airframes=args.val_whole_airframes, **_noise_settings(args))
    result = pretrain(args.data, args.out, cfg)
    m = result["metrics"]
    print(f"wrote {args.out}: {args.model}, {m['n_train']} training clips, best epoch "
          f"{m['best_epoch']}, validation accuracy {m.get('val_accuracy', float('nan')):.4f}")
    _say_noise(m)
    return 0


def _finetune_args(p) -> None:
    p.add_argument("--model", default=None, metavar="MODEL.pt",
                   help="pretrained model file (default: the fleet model shipped in the package)")
    p.add_argument("--data", nargs="+", required=True, metavar="DIR",
                   help="dataset folder(s) of the new airframe: real clips, injected faults "
                        "(diag inject), twin clips (propsim generate)")
    p.add_argument("--shots", type=int, default=None, metavar="K",
                   help="clips per class; the rest are scored (default: train on every clip, "
                        "20%% of each folder and class held out for validation)")
    p.add_argument("--out", required=True, metavar="MODEL.pt", help="model file to write")
    p.add_argument("--head-only", action="store_true", help="train the new head alone")
    p.add_argument("--epochs", type=int, default=None, help="epochs (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of splits and training (default 0)")
    _noise_args(p, "also train on a copy of every training clip with this noise mixed in (the "
                   "clips held out are never mixed)", "none")
    _force_arg(p)
    p.add_argument("--stream-windows", metavar="AIRFRAME.yaml",
                   help="then tune the model further on windows of this airframe (the drone's "
                        "twin) as the streaming detector hears them: a break inside the window; "
                        "what makes diag latency's delays short")
    p.add_argument("--stream-clips", type=int, default=300, metavar="N",
                   help="stream windows per class (default 300)")
    p.add_argument("--stream-data", metavar="DIR",
                   help="where the stream windows go (default: OUT.stream_windows; reused)")


def _finetune(args) -> int:
    _model_or_shipped(args, judging=False)
    data = args.stream_data or f"{args.out}.stream_windows"
    if args.stream_windows:
        n = _positive(args.stream_clips, "stream-clips")
        _check_room_for_stream_windows(args.stream_windows, data, n)
    code = _finetune_clips(args)
    if args.stream_windows:
        from diag.online.stream_windows import finetune_stream

        result = finetune_stream(args.out, args.stream_windows, args.out, data, n,
                                 max(1, n // 10), seed=args.seed + 11)
        print(f"tuned {args.out} on {n} stream windows per class of {args.stream_windows} "
              f"({data}); validation accuracy {result['metrics'].get('val_accuracy', 0):.4f}")
    return code


def _check_room_for_stream_windows(airframe: str, data: str, n: int) -> None:
    """Before any training: the disk under ``data`` holds the 2 n stream windows (float32 WAV of
    the training window, 1 s here) unless the folder already has them; the airframe is read
    now, so a bad one is refused before training too."""
    from pathlib import Path

    from diag.core.train import finetune_config
    from propsim.datasets.airframe import load_airframe
    from propsim.io.limits import check_fits, free_disk_bytes

    if (Path(data) / "manifest.csv").exists():
        return
    rate = load_airframe(airframe).sample_rate
    need = 2 * n * (4 * finetune_config().window_s * rate + 1000)  # samples, header and row
    check_fits(need, free_disk_bytes(Path(data)), f"{data}: {2 * n} stream windows",
               "free some disk, give fewer --stream-clips or another --stream-data")


def _finetune_clips(args) -> int:
    from diag.core.cautions import training_cautions
    from diag.core.data import load_datasets
    from diag.core.model_file import check_model_output, load_model
    from diag.core.train import finetune, finetune_all, finetune_config

    check_model_output(args.out, [args.model, *args.data], args.force)
    extra = {} if args.epochs is None else {"epochs": _positive(args.epochs, "epochs")}
    cfg = finetune_config(head_only=args.head_only, seed=args.seed, **extra,
                          **_noise_settings(args))
    if args.shots is None:
        result = finetune_all(args.model, args.data, args.out, cfg)
        m = result["metrics"]
        held = (f" ({m['n_val']} more held out for validation, accuracy "
                f"{m['val_accuracy']:.4f})" if m["n_val"] else "")
        print(f"wrote {args.out}: fine-tuned on {m['n_train']} clips{held}; evidence, all "
              f"{m['n_train'] + m['n_val']}: {_evidence_line(result['train'], result['val'])}")
    else:
        result = finetune(args.model, load_datasets(args.data), _positive(args.shots, "shots"),
                          args.out, cfg)
        test = result["metrics"].get("test")
        tail = f"; accuracy on the other {test['n']} clips {test['accuracy']:.4f}" if test else ""
        print(f"wrote {args.out}: fine-tuned on {args.shots} clips per class{tail}")
    _say_noise(result["metrics"])
    classes = load_model(args.out).classes
    for line in training_cautions(result["train"], result["val"], classes):
        print(line)
    return 0


def _evidence_line(*parts) -> str:
    from diag.core.data import evidence_counts

    counts = evidence_counts(parts[0].subset(c for p in parts for c in p.clips))
    return ", ".join(f"{kind} {'/'.join(f'{n} {label}' for label, n in labels.items())}"
                     for kind, labels in counts.items())


def _say_noise(metrics: dict) -> None:
    if "noise_used" in metrics:
        print(f"noise mixed into a copy of every training clip: {metrics['noise_used']}")


def _noise_settings(args) -> dict:
    """The training config's noise keys from --noise and --noise-snr (the bank is checked when
    training starts, and a bad folder is refused before any clip is read)."""
    if args.noise is None:
        return {}
    from propsim.datasets.noise_bank import parse_snr_range

    return {"noise": args.noise, "noise_snr_db": parse_snr_range(args.noise_snr)}
