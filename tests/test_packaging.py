"""The built wheel carries the built-in airframes and experiments, and an installed copy finds
them from an unrelated folder (no checkout around it)."""

import subprocess
import sys
import zipfile

import pytest

from diag.experiments.config import EXPERIMENTS
from propsim.datasets.airframe import AIRFRAMES

ROOT = AIRFRAMES.parents[2]


@pytest.mark.slow
def test_the_wheel_ships_the_configs_and_they_load_outside_a_checkout(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q",
                    "-w", str(tmp_path / "wheel")], check=True, capture_output=True)
    wheel = next((tmp_path / "wheel").glob("propdiag-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {f"propsim/configs/airframes/{p.name}" for p in AIRFRAMES.glob("*.yaml")}
    shipped |= {f"diag/experiments/configs/{p.name}" for p in EXPERIMENTS.glob("*.yaml")}
    shipped.add("diag/models/propnet_fleet.pt")  # the fleet model diag finetune starts from
    assert len(shipped) >= 12 and shipped <= names

    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(site), str(wheel)], check=True, capture_output=True)
    probe = ("import gymnasium, diag, propsim\n"
             f"assert propsim.__file__.startswith({str(site)!r}), propsim.__file__\n"
             "from diag.experiments.config import load_experiment\n"
             "from propsim.datasets.airframe import load_airframe\n"
             "exp = load_experiment()\n"
             "assert load_airframe(exp.target).name == 'quad_b'\n"
             "from diag.core.shipped_model import shipped_model_path\n"
             f"assert str(shipped_model_path()).startswith({str(site)!r})\n"
             "env = gymnasium.make('diag/PropFault-v0', flight_s=2.0)\n"
             "print(env.reset(seed=0)[1]['airframe'])\n")
    out = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, capture_output=True,
                         text=True, env={"PYTHONPATH": str(site), "PATH": ""})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() in ("quad_a", "quad_b")
