"""Making datasets: airframe files, the recipe a clip is drawn from, seeds, noise banks,
families and fleets of airframes, and the generation of labelled dataset folders over them."""

from propsim.datasets.airframe import find_airframe, load_airframe
from propsim.datasets.recipe import sample_recipe

__all__ = ["find_airframe", "load_airframe", "sample_recipe"]
