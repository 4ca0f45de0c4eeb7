"""diag: spectrogram CNNs that tell a damaged propeller from a drone's flight noise.

Importing diag registers the Gymnasium environment ``diag/PropFault-v0`` (diag/online/env.py).
"""

import gymnasium

__version__ = "0.1.0"

if "diag/PropFault-v0" not in gymnasium.registry:
    gymnasium.register(id="diag/PropFault-v0", entry_point="diag.online.env:PropFaultEnv")
