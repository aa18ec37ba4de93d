"""truckroad_sim: a physics testbed for synthetic heavy-truck drives.

The pipeline, one subpackage per stage (dependencies point one way)::

    road       ISO 8608 profiles, classification, exports (numpy/scipy only)
    vehicle    the MuJoCo 4x2 tractor model and its parameters
    sim        driving a vehicle over a road (MuJoCo rollout/batch)
    sensors    level sensor and ECU signal chain (numpy/scipy only)
    can        J1939 frames and logs (python-can, cantools)
    estimator  road roughness from the level signal (numpy/scipy only)
    validation closed-loop studies and sweeps
    env        Gymnasium ride-height environment
    cli        the ``truckroad`` command

Importing the top-level package is cheap and pulls in no optional engine
(MuJoCo, Gymnasium, python-can): stages import what they need themselves.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("truckroad_sim")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]

# TruckRoad/RideHeight-v0 is registered with Gymnasium as soon as Gymnasium is imported
# (at once if it already is) -- without importing Gymnasium or MuJoCo here, so the
# numpy-only stages stay light.
from truckroad_sim.env.registration import install_registration_hook as _install_env_hook

_install_env_hook()
