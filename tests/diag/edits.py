"""Edits of a settings record by dotted key, for the fuzzes of detector and ONNX metadata."""


def apply_edits(record: dict, edits) -> None:
    """Set each ``(key, value)``: ``outer`` at the top, ``outer.inner`` inside a mapping that
    is there (an edit into a missing or non-mapping ``outer`` is skipped)."""
    for key, value in edits:
        outer, _, inner = key.partition(".")
        if not inner:
            record[outer] = value
        elif isinstance(record.get(outer), dict):
            record[outer][inner] = value
