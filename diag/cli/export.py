"""``diag export``: a model as ONNX for ONNX Runtime on the drone."""

from __future__ import annotations


def _export_args(p) -> None:
    p.add_argument("--model", required=True, metavar="MODEL.pt", help="model file to export")
    p.add_argument("--out", required=True, metavar="MODEL.onnx", help="ONNX file to write")
    p.add_argument("--int8", action="store_true",
                   help="statically quantised to int8 (needs --calibration)")
    p.add_argument("--calibration", nargs="+", metavar="FILE",
                   help="audio files or folders whose clips set the int8 activation ranges")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out that is not an ONNX model from diag export")


def _export(args) -> int:
    from diag.core.model_file import load_model
    from diag.core.onnx_export import export_onnx
    from diag.core.streaming_model import is_streaming
    from diag.online.detector_file import carry_detector_file, read_detector_file

    out = export_onnx(args.model, args.out, args.int8, args.calibration or (), args.force)
    inputs = ("each hop's new spectrogram frames and the stream's state (a streamnet's step)"
              if is_streaming(load_model(args.model)) else "spectrogram windows")
    print(f"wrote {out}: {'int8' if args.int8 else 'fp32'}, {out.stat().st_size / 1024:.0f} KiB, "
          f"input: {inputs} (diag.core.numpy_features makes them)")
    carried = carry_detector_file(args.model, out)
    if carried:
        by = read_detector_file(out).get("calibrated_by", "diag latency")
        print(f"wrote {carried}: the alarm settings {by} calibrated for {args.model}")
    return 0
