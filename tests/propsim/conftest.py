from pathlib import Path

import pytest

from propsim.datasets.airframe import AIRFRAMES, load_airframe, parse_airframe
from propsim.io.schema import load_yaml_file


@pytest.fixture(scope="session")
def quad_a():
    return load_airframe(AIRFRAMES / "quad_a.yaml")


@pytest.fixture(scope="session")
def quiet_quad_a():
    """quad_a with its noise turned down, so FFT checks see the tones and not the masking noise."""
    data = load_yaml_file(AIRFRAMES / "quad_a.yaml")
    data["background"]["snr_db"] = [40.0, 40.0]
    data["variation"]["broadband_db"] = [-30.0, -30.0]
    return parse_airframe(data, "quiet quad_a")


def realdata_folder():
    """The shared real recordings (PROPDIAG_REALDATA, else ../shared/realdata), or None."""
    import os

    folder = Path(os.environ.get("PROPDIAG_REALDATA")
                  or Path(__file__).resolve().parents[2].parent / "shared" / "realdata")
    return folder if (folder / "alemadi").is_dir() else None


@pytest.fixture(scope="session")
def realdata():
    folder = realdata_folder()
    if folder is None:
        pytest.skip("no real recordings (../shared/realdata or PROPDIAG_REALDATA)")
    return folder
