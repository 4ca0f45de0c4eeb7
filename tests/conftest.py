"""Fixtures shared by tests/propsim and tests/diag."""

from pathlib import Path

import pytest


def realdata_folder():
    """The shared real recordings (PROPDIAG_REALDATA, else ../shared/realdata), or None."""
    import os

    folder = Path(os.environ.get("PROPDIAG_REALDATA")
                  or Path(__file__).resolve().parents[1].parent / "shared" / "realdata")
    return folder if (folder / "alemadi").is_dir() else None


@pytest.fixture(scope="session")
def realdata():
    folder = realdata_folder()
    if folder is None:
        pytest.skip("no real recordings (../shared/realdata or PROPDIAG_REALDATA)")
    return folder
