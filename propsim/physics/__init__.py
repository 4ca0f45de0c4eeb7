"""One clip's sound, from a recipe: rotors and their tones, a broken blade, broadband noise,
a room or open air, the recorder, real noise mixed in. Nothing here knows of airframe files,
datasets or real recordings; ``render(recipe)`` is the face."""

from propsim.physics.synth import render, render_with_rpm

__all__ = ["render", "render_with_rpm"]
